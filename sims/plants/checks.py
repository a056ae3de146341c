"""Is a plant's step still a flight?  Non-finite and runaway states, for every plant.

:func:`check_runaway` classifies the states and controls after a step: fine,
non-finite (:attr:`~sims.log.ExitStatus.NON_FINITE`) or lost
(:attr:`~sims.log.ExitStatus.RUNAWAY`, past a bound of
:class:`RunawayLimits`), with a message a user can read that names the
vehicle, the quantity, its value and the limit.  Our plant
(:meth:`sims.plants.plant.Plant.check`) and RotorPy's
(:class:`sims.plants.rotorpy.plant.RotorPyPlant`) both call it, on arrays
checked by :func:`as_block`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from formctl.dynamics import CONTROLS, STATES
from formctl.exceptions import DimensionError
from sims.log import ExitStatus
from solvers.validation import as_positive_scalar

__all__ = ["RunawayLimits", "as_block", "check_runaway", "safe_bounds", "validated_names"]

_N_STATES = len(STATES)
# Indices into the 12-state, see formctl.models.STATES.
_POSITION = slice(0, 3)
_VELOCITY = slice(3, 6)
_TILT = slice(6, 8)  # phi, theta; psi is free to wind up
_RATES = slice(9, 12)


@dataclass(frozen=True)
class RunawayLimits:
    """Bounds past which a vehicle is declared lost (:attr:`ExitStatus.RUNAWAY`).

    None of them is in the paper; they only have to lie far outside any flight
    the controllers are meant to fly (Section 7: ``|phi|, |theta| <= 25 deg``,
    cruise speeds of a few m/s, a maneuver a few hundred metres wide) and
    inside the range where the model still means something (eq. 9 is singular
    at ``theta = 90 deg``).

    Parameters
    ----------
    max_tilt_deg : float, default 80.0
        Largest ``|phi|`` and ``|theta|`` [deg], in ``(0, 90)``.
    max_speed : float, default 50.0
        Largest speed ``||(u, v, w)||`` [m/s] (the body velocity has the
        inertial speed's norm).
    max_distance : float, default 10000.0
        Largest distance ``||(x, y, z)||`` from the origin of frame I [m].
    max_rate : float, default 10.0
        Largest body angular speed ``||(p, q, r)||`` [rad/s].  Default 10
        (573 deg/s, several times what a hover-linearised attitude loop
        commands).

    Raises
    ------
    TypeError
        If a field is not a real number.
    ValueError
        If a field is not positive, or ``max_tilt_deg >= 90``.
    NonFiniteError
        If a field is NaN or inf.

    Examples
    --------
    >>> RunawayLimits(max_tilt_deg=60.0).max_speed
    50.0
    """

    max_tilt_deg: float = 80.0
    max_speed: float = 50.0
    max_distance: float = 10_000.0
    max_rate: float = 10.0

    def __post_init__(self) -> None:
        for name in ("max_tilt_deg", "max_speed", "max_distance", "max_rate"):
            object.__setattr__(self, name, as_positive_scalar(name, getattr(self, name)))
        if self.max_tilt_deg >= 90.0:
            raise ValueError(
                "max_tilt_deg must be < 90 (eq. (9) is singular at theta = 90 deg), "
                f"got {self.max_tilt_deg}"
            )


def as_block(name: str, value: Any, shape: tuple[int, int]) -> np.ndarray:
    """A float array of exactly ``shape``; finiteness is the plant's ``check``'s job.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : array_like
        The states or controls given.
    shape : (int, int)
        The shape required, ``(V, 12)`` or ``(V, 4)``.

    Returns
    -------
    numpy.ndarray
        ``value`` as floats (a new array unless it already was one).

    Raises
    ------
    TypeError
        If ``value`` is not a real numeric array.
    DimensionError
        If it does not have ``shape``.
    """
    if isinstance(value, (str, bytes)) or np.iscomplexobj(value):
        raise TypeError(f"{name} must be a real numeric array, got {type(value).__name__}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(
            f"{name} must be a real numeric array, got {type(value).__name__}"
        ) from exc
    if arr.shape != shape:
        raise DimensionError(f"{name} must have shape {shape}, got shape {arr.shape}")
    return arr


def validated_names(names: Sequence[str] | None, n: int) -> tuple[str, ...]:
    """The vehicles' names for messages, leader first.

    Parameters
    ----------
    names : sequence of str, optional
        One name per vehicle; default ``"leader"``, ``"follower 1"``, ...
    n : int
        Number of vehicles ``V``.

    Returns
    -------
    tuple of str

    Raises
    ------
    TypeError
        If ``names`` is not a sequence of strings.
    ValueError
        If it does not name ``n`` vehicles.
    """
    if names is None:
        return ("leader", *(f"follower {i}" for i in range(1, n)))
    if isinstance(names, str) or not all(isinstance(s, str) for s in names):
        raise TypeError(f"vehicle_names must be a sequence of str, got {names!r}")
    out = tuple(names)
    if len(out) != n:
        raise ValueError(f"vehicle_names must name all {n} vehicles, got {len(out)} names")
    return out


def check_runaway(
    x: np.ndarray,
    u: np.ndarray,
    limits: RunawayLimits,
    safe: np.ndarray,
    names: Sequence[str],
) -> tuple[ExitStatus | None, str]:
    """The check of every plant: non-finite values, then the runaway limits.

    Parameters
    ----------
    x : numpy.ndarray, shape (V, 12)
        The states, validated (:func:`as_block`).
    u : numpy.ndarray, shape (V, 4)
        The controls ``[T_total, M_phi, M_theta, M_psi]`` [N, N m], validated.
    limits : RunawayLimits
        The bounds.
    safe : numpy.ndarray, shape (12,)
        :func:`safe_bounds` of ``limits``.
    names : sequence of str
        The vehicles' names, for the message.

    Returns
    -------
    status : ExitStatus or None
        ``None`` when every vehicle is within the limits, else
        :attr:`~sims.log.ExitStatus.NON_FINITE` or
        :attr:`~sims.log.ExitStatus.RUNAWAY`.
    message : str
        Which vehicle and which quantity (``""`` with no status).
    """
    # Per-component bounds inside the norm limits: one comparison settles the
    # usual case; NaN fails it too and falls through to the exact checks.
    if (np.abs(x) <= safe).all() and np.isfinite(u).all():
        return None, ""
    for name, block, labels in (("controls", u, CONTROLS), ("state", x, STATES)):
        bad = ~np.isfinite(block)
        if bad.any():
            v, c = np.argwhere(bad)[0]
            return ExitStatus.NON_FINITE, (
                f"{names[v]} {name} not finite: {labels[c]} = {block[v, c]}"
            )
    lim = limits
    tilt = np.degrees(np.abs(x[:, _TILT]))
    over = tilt > lim.max_tilt_deg
    if over.any():
        v, c = np.argwhere(over)[0]
        angle = STATES[6 + c]
        return ExitStatus.RUNAWAY, (
            f"{names[v]} tilted past {lim.max_tilt_deg:g} deg: "
            f"{angle} = {np.degrees(x[v, 6 + c]):.3g} deg"
        )
    norms = (
        ("speed", _VELOCITY, lim.max_speed, "m/s", "max_speed"),
        ("distance from the origin", _POSITION, lim.max_distance, "m", "max_distance"),
        ("body angular speed", _RATES, lim.max_rate, "rad/s", "max_rate"),
    )
    for label, part, bound, unit, field in norms:
        # hypot: the norm of components near 1e154 (whose squares overflow) is exact.
        size = np.hypot.reduce(x[:, part], axis=1)
        if (size > bound).any():
            v = int(np.argmax(size > bound))
            size_text = _magnitude(size[v])
            return ExitStatus.RUNAWAY, (
                f"{names[v]} {label} {size_text} {unit} exceeds {field} = {bound:g} {unit}"
            )
    return None, ""


def _magnitude(value: float) -> str:
    """``value`` to 0.01 where that is readable, else to three digits (1.34e+154)."""
    return f"{value:.2f}" if value < 1e9 else f"{value:.3g}"


def safe_bounds(lim: RunawayLimits) -> np.ndarray:
    """Per-component bounds that imply every limit of :func:`check_runaway`.

    Parameters
    ----------
    lim : RunawayLimits
        The limits.

    Returns
    -------
    numpy.ndarray, shape (12,)
        A read-only bound on ``|x_i|`` per state component, in its unit.
    """
    safe = np.full(_N_STATES, np.finfo(float).max)  # psi: any finite value
    root3 = math.sqrt(3.0)
    safe[_POSITION] = lim.max_distance / root3
    safe[_VELOCITY] = lim.max_speed / root3
    safe[_TILT] = math.radians(lim.max_tilt_deg)
    safe[_RATES] = lim.max_rate / root3
    safe.setflags(write=False)
    return safe
