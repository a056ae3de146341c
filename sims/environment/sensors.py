"""What the controllers see: the true states plus sensor noise, sampled and held.

The paper's controllers read the exact state.  A ``[sensors]`` section
(:class:`SensorSettings`) adds zero-mean Gaussian noise, independent per
vehicle, component and sample, drawn from the run's generator:

* position ``x, y, z`` [m];
* velocity ``u, v, w`` [m/s], the body components of the state;
* attitude ``phi, theta, psi`` [deg];
* body rates ``p, q, r`` [deg/s].

With ``rate_hz`` the measurement is sampled at that rate and held between
samples (a sample at ``t = j / rate_hz``; each control step reads the latest
at or before its time); without it, or at a rate at or above the control
rate, every control step gets a fresh sample.  The plant, the metrics and the
figures keep the true states; the log also keeps what the controllers saw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from solvers.validation import as_positive_scalar

__all__ = ["SensorSettings", "Sensors"]


@dataclass(frozen=True)
class SensorSettings:
    """Sensor noise (1 sigma) and sample rate (``[sensors]``); defaults: perfect.

    Parameters
    ----------
    position_noise : float, default 0.0
        Of each position component [m], >= 0.
    velocity_noise : float, default 0.0
        Of each body velocity component [m/s], >= 0.
    attitude_noise_deg : float, default 0.0
        Of each Euler angle [deg], >= 0.
    rate_noise_deg_s : float, default 0.0
        Of each body rate [deg/s], >= 0.
    rate_hz : float, optional
        Sample rate [Hz], > 0; measurements are held between samples.
        Default: every control step.

    Raises
    ------
    TypeError, ValueError
        On a value of the wrong type or range, naming the field.

    Examples
    --------
    >>> SensorSettings(position_noise=0.02).is_perfect
    False
    """

    position_noise: float = 0.0
    velocity_noise: float = 0.0
    attitude_noise_deg: float = 0.0
    rate_noise_deg_s: float = 0.0
    rate_hz: float | None = None

    def __post_init__(self) -> None:
        for name in ("position_noise", "velocity_noise", "attitude_noise_deg", "rate_noise_deg_s"):
            value = as_positive_scalar(name, getattr(self, name), allow_zero=True)
            object.__setattr__(self, name, value)
        if self.rate_hz is not None:
            object.__setattr__(self, "rate_hz", as_positive_scalar("rate_hz", self.rate_hz))

    @property
    def sigma(self) -> np.ndarray:
        """1-sigma of each of the 12 state components (SI units, radians)."""
        a = math.radians(self.attitude_noise_deg)
        r = math.radians(self.rate_noise_deg_s)
        return np.repeat([self.position_noise, self.velocity_noise, a, r], 3)

    @property
    def is_perfect(self) -> bool:
        """True when the controllers see the true state at every step."""
        return not self.sigma.any() and self.rate_hz is None


class Sensors:
    """Measurements of every vehicle's state at each control step.

    Parameters
    ----------
    settings : SensorSettings
    control_period : float
        [s].
    rng : numpy.random.Generator
        The run's generator (not drawn from with perfect sensors).

    Examples
    --------
    >>> import numpy as np
    >>> s = Sensors(SensorSettings(), 0.1, np.random.default_rng(0))
    >>> bool((s.measure(0, np.ones((2, 12))) == 1.0).all())
    True
    """

    def __init__(
        self, settings: SensorSettings, control_period: float, rng: np.random.Generator
    ) -> None:
        if not isinstance(settings, SensorSettings):
            raise TypeError(f"settings must be a SensorSettings, got {type(settings).__name__}")
        self.settings = settings
        self._dt = as_positive_scalar("control_period", control_period)
        self._rng = rng
        self._sigma = settings.sigma
        self._noisy = bool(self._sigma.any())
        self._perfect = settings.is_perfect  # settings are frozen: once, not every step
        self._held: np.ndarray | None = None
        self._sample = -1  # index of the held sample

    def measure(self, k: int, states: np.ndarray) -> np.ndarray:
        """What the controllers see at a control step.

        Parameters
        ----------
        k : int
            The control step.
        states : numpy.ndarray, shape (V, 12)
            The true states.

        Returns
        -------
        numpy.ndarray, shape (V, 12)
            The measured states: ``states`` itself with perfect sensors, else
            a new array, noisy and held between samples.
        """
        if self._perfect:
            return states
        rate = self.settings.rate_hz
        sample = k if rate is None else math.floor(k * self._dt * rate + 1e-9)
        if self._held is None or sample != self._sample:
            noise = self._rng.standard_normal(states.shape) * self._sigma if self._noisy else 0.0
            self._held = states + noise
            self._sample = sample
        return self._held.copy()
