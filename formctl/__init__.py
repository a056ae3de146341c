"""formctl: quadrotor formation control by distributed consensus and MPC."""

from .params import QuadrotorParams

__all__ = ["QuadrotorParams"]
__version__ = "0.1.0.dev0"
