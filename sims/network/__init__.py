"""The network block of the closed loop: what each follower receives, and when.

* :mod:`~sims.network.network`: :class:`Network`, the communication layer
  of Fig. 1b (trajectories from the leader, states between followers, each
  receiver's :class:`Inbox`);
* :mod:`~sims.network.channels`: the fate of each message (lost, or
  delivered after some steps): :class:`IdealChannel`, :class:`LossyChannel`,
  :class:`DelayChannel` and the scenario's :class:`FaultChannel`.

The names of :mod:`sims.network.network` are re-exported here:
``from sims.network import Network``.
"""

from .network import (
    Channel,
    DelayChannel,
    FaultChannel,
    IdealChannel,
    Inbox,
    LossyChannel,
    Network,
)

__all__ = [
    "Channel",
    "DelayChannel",
    "FaultChannel",
    "IdealChannel",
    "Inbox",
    "LossyChannel",
    "Network",
]
