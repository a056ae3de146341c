"""Wind: a mean wind, discrete 1-cosine gusts and Dryden turbulence.

The air velocity seen by the formation is

.. math::

    \\mathbf w(t) = \\bar{\\mathbf w} + \\sum_i \\mathbf g_i(t) + R\\,[u_g, v_g, w_g]^T(t),

a constant mean :math:`\\bar{\\mathbf w}`, any number of discrete
1-cosine gusts :math:`\\mathbf g_i` (:class:`Gust`) and the continuous random
turbulence of the Dryden model (MIL-F-8785C section 3.7.2, the same model in
MIL-HDBK-1797), low-altitude form.  Everything is in the NED frame (``x``
north, ``y`` east, ``z`` down), in m and s; a wind velocity is the velocity
of the air, the direction it blows *to*.

Turbulence axes: ``u`` along the horizontal mean wind (north when the mean is
calm), ``v`` horizontal and to its right, ``w`` down; :math:`R` rotates them
into NED.  The scale lengths and intensities follow from the altitude and the
severity (:func:`~sims.environment.dryden.dryden_parameters`), the time
scales from the airspeed ``V`` of the frozen-turbulence (Taylor)
hypothesis: the turbulence is a spatial
field, frozen, that moves past the vehicle at ``V``, so a spatial frequency
:math:`\\Omega` is felt at :math:`\\omega = V\\Omega`.  For a hovering
quadrotor ``V`` is the wind speed itself; it is floored at 5 m/s because the
hypothesis (and the time scales ``L/V``) break down in still air.

One realisation is shared by all vehicles of a formation: their separations
(a few metres) are much shorter than the scale lengths (tens to hundreds of
metres), so the field is nearly the same at every vehicle.

Each Dryden component is white noise through its shaping filter, discretised
exactly and started in its stationary distribution
(:mod:`sims.environment.dryden`); the gusts are :mod:`sims.environment.gusts`.

Examples
--------
>>> import numpy as np
>>> wind = WindSettings(mean=(0.0, 3.0, 0.0), turbulence="light", altitude=20.0)
>>> w = wind.series(3000, 0.01, np.random.default_rng(0))
>>> w.shape
(3000, 3)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from solvers.validation import as_positive_int, as_positive_scalar

from .dryden import (
    TURBULENCE_LEVELS,
    ShapingFilter,
    as_turbulence_level,
    dryden_parameters,
    shaping_filter,
)
from .gusts import Gust, as_gusts, as_vector3

__all__ = ["TURBULENCE_LEVELS", "WIND_SOURCES", "Gust", "WindSettings"]

#: Whose models make the wind: ours or RotorPy's (:mod:`sims.plants.rotorpy.wind`).
WIND_SOURCES = ("formctl", "rotorpy")

#: Floor of the default airspeed [m/s] of the frozen-turbulence hypothesis.
_MIN_AIRSPEED = 5.0


@dataclass(frozen=True)
class WindSettings:
    """The wind of a scenario: mean, gusts and Dryden turbulence.

    Parameters
    ----------
    mean : tuple of 3 float, default (0, 0, 0)
        Mean wind [m/s, NED], the velocity of the air (the direction it blows
        *to*).
    gusts : sequence of Gust or of mappings, default ()
        Discrete gusts; a mapping has exactly the keys ``start``,
        ``duration``, ``amplitude`` (as in a scenario file).  Stored as a
        tuple of :class:`Gust`.
    turbulence : str, default "none"
        Severity, one of :data:`TURBULENCE_LEVELS`.
    altitude : float, default 50.0
        Height above ground [m] at which the Dryden scale lengths and
        intensities are evaluated, > 0.  Clamped to the low-altitude model's
        validity, 10 ft (3.048 m) .. 1000 ft (304.8 m).
    airspeed : float or None, default None
        Speed ``V`` [m/s] at which the frozen turbulence field passes the
        vehicles (Taylor's hypothesis), > 0; sets the time scales ``L/V``.
        ``None``: the horizontal mean wind speed, at least 5 m/s.
    source : {"formctl", "rotorpy"}, default "formctl"
        Whose models make the mean and the turbulence: ours (this module) or
        RotorPy's ``ConstantWind`` and Dryden model (:mod:`sims.plants.rotorpy.wind`,
        the optional extra ``formctl[rotorpy]``; ``airspeed`` is then not
        used).  Gusts are ours either way.

    Raises
    ------
    TypeError, ValueError
        A field is malformed; the message names it, e.g. ``"wind.turbulence
        must be one of ('none', 'light', 'moderate', 'severe'), got
        'strong'"``.

    Examples
    --------
    >>> wind = WindSettings(
    ...     mean=(2.0, 0.0, 0.0),
    ...     gusts=[{"start": 1.0, "duration": 2.0, "amplitude": (0.0, 3.0, 0.0)}],
    ... )
    >>> wind.series(4, 1.0, np.random.default_rng(0)).tolist()
    [[2.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 3.0, 0.0], [2.0, 0.0, 0.0]]
    """

    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gusts: tuple[Gust, ...] = ()
    turbulence: str = "none"
    altitude: float = 50.0
    airspeed: float | None = None
    source: str = "formctl"

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", as_vector3("wind.mean", self.mean))
        object.__setattr__(self, "gusts", as_gusts("wind.gusts", self.gusts))
        object.__setattr__(
            self, "turbulence", as_turbulence_level("wind.turbulence", self.turbulence)
        )
        object.__setattr__(self, "altitude", as_positive_scalar("wind.altitude", self.altitude))
        if self.airspeed is not None:
            object.__setattr__(
                self, "airspeed", as_positive_scalar("wind.airspeed", self.airspeed)
            )
        if not isinstance(self.source, str) or self.source not in WIND_SOURCES:
            raise ValueError(
                f"wind.source must be one of {', '.join(WIND_SOURCES)}, got {self.source!r}"
            )
        if self.source == "rotorpy" and self.airspeed is not None:
            raise ValueError(
                "wind.airspeed is not used by RotorPy's Dryden model (wind.source = 'rotorpy'); "
                "remove it"
            )

    @property
    def is_calm(self) -> bool:
        """True when the wind is identically zero: no mean, no (non-zero) gust, no turbulence."""
        return (
            not any(self.mean)
            and not any(any(g.amplitude) for g in self.gusts)
            and self.turbulence == "none"
        )

    def _airspeed(self) -> float:
        """``V`` [m/s] of the frozen-turbulence hypothesis."""
        if self.airspeed is not None:
            return self.airspeed
        return max(math.hypot(self.mean[0], self.mean[1]), _MIN_AIRSPEED)

    def _axes(self) -> np.ndarray:
        """``R`` (3, 3): columns are the turbulence axes u, v, w in NED."""
        north, east = self.mean[0], self.mean[1]
        speed = math.hypot(north, east)
        c, s = (north / speed, east / speed) if speed > 0.0 else (1.0, 0.0)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def _filters(self, dt: float) -> tuple[ShapingFilter, ShapingFilter, ShapingFilter]:
        s_u, s_v, s_w, L_u, L_v, L_w = dryden_parameters(self.turbulence, self.altitude)
        V = self._airspeed()
        return (
            shaping_filter(s_u, L_u, V, dt, False),
            shaping_filter(s_v, L_v, V, dt, True),
            shaping_filter(s_w, L_w, V, dt, True),
        )

    def series(self, n_steps: int, dt: float, rng: np.random.Generator) -> np.ndarray:
        """Wind velocity [m/s, NED] at ``t_k = k dt``, ``k = 0 .. n_steps - 1``.

        Parameters
        ----------
        n_steps : int
            Number of samples, >= 0.
        dt : float
            Sample period [s], > 0.
        rng : numpy.random.Generator
            Source of the turbulence; not drawn from when ``turbulence ==
            "none"``.  The same generator state gives the same series, and a
            shorter series is a prefix of a longer one.

        Returns
        -------
        numpy.ndarray, shape (n_steps, 3)
            Mean + gusts + turbulence.

        Raises
        ------
        TypeError, ValueError
            ``n_steps``, ``dt`` or ``rng`` is malformed.
        """
        n = as_positive_int("n_steps", n_steps, minimum=0)
        dt = as_positive_scalar("dt", dt)
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        t = dt * np.arange(n)
        if self.source == "rotorpy":
            # Lazy: RotorPy's wind is the optional plant package's, not needed otherwise.
            from sims.plants.rotorpy.wind import rotorpy_wind_series

            out = rotorpy_wind_series(self.mean, self.turbulence, self.altitude, n, dt, rng)
            for gust in self.gusts:
                out += gust.velocity(t)
            return out
        out = np.tile(np.asarray(self.mean), (n, 1))
        for gust in self.gusts:
            out += gust.velocity(t)
        if self.turbulence != "none" and n > 0:
            f_u, f_v, f_w = self._filters(dt)
            z = rng.standard_normal((n, f_u.order + f_v.order + f_w.order))
            k_v = f_u.order + f_v.order
            uvw = np.column_stack(
                [
                    f_u.simulate(z[:, : f_u.order]),
                    f_v.simulate(z[:, f_u.order : k_v]),
                    f_w.simulate(z[:, k_v:]),
                ]
            )
            out += uvw @ self._axes().T
        return out
