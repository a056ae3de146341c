"""Constraints of a quadrotor MPC, as data the QP transcriptions understand.

Three kinds cover what a quadrotor MPC needs:

- :class:`InputBox`: ``lower <= u_k <= upper`` for every step of the horizon;
- :class:`InputRateBox`: ``lower <= u_k - u_{k-1} <= upper``, with ``u_{-1}``
  the input applied at the previous control period;
- :class:`StateConstraint`: ``lower <= E x_k <= upper`` on the predicted
  states ``x_1..x_N``, hard or soft (slack-penalised, so a disturbed state
  never makes the problem infeasible).

:func:`tilt_limit` and :func:`speed_limit` express the usual limits on the
normalised horizontal state of eq. (43), and :class:`HorizontalLimits` holds
them as settings.  Infinite bounds mean "no bound".
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.problem import check_bounds
from solvers.validation import as_array, as_matrix, as_positive_int, as_positive_scalar

from .params import QuadrotorParams

__all__ = [
    "MAX_TILT_DEG",
    "Constraint",
    "HorizontalLimits",
    "InputBox",
    "InputRateBox",
    "StateConstraint",
    "speed_limit",
    "tilt_limit",
    "validate_constraints",
]


def _bounds(
    lower: ArrayLike, upper: ArrayLike, n: int | None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    lo = as_array("lower", lower, ndim=1, finite=False)
    hi = as_array("upper", upper, ndim=1, finite=False)
    if lo.shape != hi.shape:
        raise ValueError(
            f"lower and upper must have the same shape, got {lo.shape} and {hi.shape}"
        )
    if n is not None and lo.shape != (n,):
        raise ValueError(f"lower and upper must have shape ({n},), got {lo.shape}")
    check_bounds("lower", lo, "upper", hi)
    lo.setflags(write=False)
    hi.setflags(write=False)
    return lo, hi


@dataclass(frozen=True, eq=False)
class _Box:
    """Elementwise bounds on the inputs, validated and read-only."""

    # Given as array_like, stored as read-only float arrays by __post_init__.
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]

    def __post_init__(self) -> None:
        lo, hi = _bounds(self.lower, self.upper, None)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)


@dataclass(frozen=True, eq=False)
class InputBox(_Box):
    """``lower <= u_k <= upper`` for ``k = 0..N-1`` [input units].

    Parameters
    ----------
    lower, upper : array_like, shape (m,)
        Bounds per input [input units]; ``-inf`` / ``inf`` for none.  Stored as
        read-only float arrays.

    Raises
    ------
    ValueError
        If the bounds are not 1-D of one shape, are NaN, or ``lower > upper``.

    Examples
    --------
    >>> InputBox([-1.0, -2.0], [1.0, 2.0]).upper
    array([1., 2.])
    """

    @classmethod
    def symmetric(cls, limit: ArrayLike) -> InputBox:
        """The box ``-limit <= u_k <= limit``.

        Parameters
        ----------
        limit : array_like, shape (m,)
            Bound per input [input units], >= 0 (``inf`` for none).

        Returns
        -------
        InputBox
            The symmetric box.

        Raises
        ------
        ValueError
            If any ``limit`` is negative.
        """
        lim = as_array("limit", limit, ndim=1, finite=False)
        if np.any(lim < 0):
            raise ValueError(f"limit must be >= 0, got {lim.tolist()}")
        return cls(-lim, lim)


@dataclass(frozen=True, eq=False)
class InputRateBox(_Box):
    """``lower <= u_k - u_{k-1} <= upper`` [input units per control period].

    ``u_{-1}`` is the input applied at the previous control period, passed
    to the controller's ``solve`` (``u_prev``); zero if never given.

    Parameters
    ----------
    lower, upper : array_like, shape (m,)
        Bounds on the change of each input per control period; ``-inf`` /
        ``inf`` for none.  Stored as read-only float arrays.

    Raises
    ------
    ValueError
        If the bounds are not 1-D of one shape, are NaN, or ``lower > upper``.
    """


@dataclass(frozen=True, eq=False)
class StateConstraint:
    """``lower <= E x_k <= upper`` on the predicted states ``x_1..x_N``.

    Parameters
    ----------
    matrix : array_like, shape (p, n)
        ``E``; rows select or combine states.
    lower, upper : array_like, shape (p,)
        Bounds; ``-inf`` / ``inf`` for none.
    soft : bool, default False
        Replace the hard bound by ``lower - s <= E x_k <= upper + s``,
        ``s >= 0``, adding ``penalty/2 s^2 + linear_penalty s`` to the cost.
        A linear penalty larger than the constraint's Lagrange multiplier
        makes the soft constraint exact whenever the hard one is feasible.
    penalty : float, default 1e3
        Quadratic slack weight (> 0).
    linear_penalty : float, default 1e4
        Linear slack weight (>= 0).
    name : str, default "state"
        Label used in reports.

    Raises
    ------
    TypeError
        If ``soft`` is not a bool.
    ValueError
        If the shapes disagree, a bound is NaN, ``lower > upper``, or a
        penalty is out of range.
    """

    # Given as array_like, stored as read-only float arrays by __post_init__.
    matrix: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    soft: bool = False
    penalty: float = 1e3
    linear_penalty: float = 1e4
    name: str = "state"

    def __post_init__(self) -> None:
        E = as_matrix("matrix", self.matrix)
        lo, hi = _bounds(self.lower, self.upper, E.shape[0])
        E.setflags(write=False)
        object.__setattr__(self, "matrix", E)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        if not isinstance(self.soft, bool):
            raise TypeError(f"soft must be a bool, got {type(self.soft).__name__}")
        object.__setattr__(self, "penalty", as_positive_scalar("penalty", self.penalty))
        object.__setattr__(
            self,
            "linear_penalty",
            as_positive_scalar("linear_penalty", self.linear_penalty, allow_zero=True),
        )

    @property
    def rows(self) -> int:
        """Number of rows ``p`` of ``E``."""
        return self.matrix.shape[0]

    @classmethod
    def box(
        cls,
        lower: ArrayLike,
        upper: ArrayLike,
        *,
        soft: bool = False,
        penalty: float = 1e3,
        linear_penalty: float = 1e4,
        name: str = "state",
    ) -> StateConstraint:
        """The box ``lower <= x_k <= upper`` on every state (``E = I``).

        Parameters
        ----------
        lower, upper : array_like, shape (n,)
            Bounds per state; ``-inf`` / ``inf`` for none.
        soft : bool, default False
            Slack-penalised instead of hard, as in the class.
        penalty : float, default 1e3
            Quadratic slack weight (> 0).
        linear_penalty : float, default 1e4
            Linear slack weight (>= 0).
        name : str, default "state"
            Label used in reports.

        Returns
        -------
        StateConstraint
            The constraint with ``matrix = I``.
        """
        lo = as_array("lower", lower, ndim=1, finite=False)
        return cls(
            np.eye(lo.shape[0]),
            lo,
            as_array("upper", upper, ndim=1, finite=False),
            soft=soft,
            penalty=penalty,
            linear_penalty=linear_penalty,
            name=name,
        )


#: Any one of the three constraint kinds a transcription understands.
Constraint = InputBox | InputRateBox | StateConstraint


def tilt_limit(
    max_deg: float = 25.0,
    params: QuadrotorParams | None = None,
    *,
    margin_deg: float = 0.0,
    soft: bool = False,
    penalty: float = 1e3,
    linear_penalty: float = 1e4,
) -> StateConstraint:
    """``|theta|, |phi| <= max_deg - margin_deg`` on the normalised state of eq. (43).

    With ``th~ = -g theta`` and ``ph~ = g phi`` the bound is
    ``|th~|, |ph~| <= g * radians(max_deg - margin_deg)`` (linear in the
    angle, as the model of eq. 44 is).  ``margin_deg`` leaves room for what
    the linear model does not see on the nonlinear plant.

    Parameters
    ----------
    max_deg : float, default 25.0
        Tilt limit [deg], > 0.
    params : QuadrotorParams, optional
        The vehicle (its ``g``); Table 4 by default.
    margin_deg : float, default 0.0
        Taken off ``max_deg`` [deg], ``0 <= margin_deg < max_deg``.
    soft : bool, default False
        Slack-penalised instead of hard (:class:`StateConstraint`).
    penalty : float, default 1e3
        Quadratic slack weight (> 0), used when ``soft``.
    linear_penalty : float, default 1e4
        Linear slack weight (>= 0), used when ``soft``.

    Returns
    -------
    StateConstraint
        Two rows, on ``th~`` and ``ph~`` (entries 4 and 5 of the state of eq. 43), named
        ``"tilt"``.

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`~formctl.params.QuadrotorParams`.
    ValueError
        If ``max_deg <= 0``, ``margin_deg < 0`` or ``margin_deg >= max_deg``.
    """
    if params is not None and not isinstance(params, QuadrotorParams):
        raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
    p = params or QuadrotorParams()
    max_deg = as_positive_scalar("max_deg", max_deg)
    margin_deg = as_positive_scalar("margin_deg", margin_deg, allow_zero=True)
    if margin_deg >= max_deg:
        raise ValueError(f"margin_deg must be < max_deg ({max_deg}), got {margin_deg}")
    bound = p.g * math.radians(max_deg - margin_deg)
    E = np.zeros((2, 8))
    E[0, 4] = E[1, 5] = 1.0
    lo, hi = np.full(2, -bound), np.full(2, bound)
    return StateConstraint(
        E, lo, hi, soft=soft, penalty=penalty, linear_penalty=linear_penalty, name="tilt"
    )


def speed_limit(
    max_speed: float,
    *,
    sides: int = 8,
    soft: bool = False,
    penalty: float = 1e3,
    linear_penalty: float = 1e4,
) -> StateConstraint:
    """Horizontal speed ``||(u, v)|| <= max_speed`` [m/s] as an inscribed polygon.

    The rows ``[cos a_i, sin a_i] . (u, v) <= max_speed cos(pi / sides)``
    for ``sides`` equally spaced directions describe a regular polygon
    inscribed in the circle, so every admitted velocity satisfies the limit;
    the polygon admits at least ``cos(pi/sides)`` of it in every direction.

    Parameters
    ----------
    max_speed : float
        Speed limit [m/s], > 0.
    sides : int, default 8
        Number of sides of the polygon, >= 3.
    soft : bool, default False
        Slack-penalised instead of hard (:class:`StateConstraint`).
    penalty : float, default 1e3
        Quadratic slack weight (> 0), used when ``soft``.
    linear_penalty : float, default 1e4
        Linear slack weight (>= 0), used when ``soft``.

    Returns
    -------
    StateConstraint
        ``sides`` rows on ``(u, v)`` (entries 2 and 3 of the state of eq. 43), named
        ``"speed"``.

    Raises
    ------
    TypeError
        If ``sides`` is not an integer.
    ValueError
        If ``max_speed <= 0`` or ``sides < 3``.
    """
    vmax = as_positive_scalar("max_speed", max_speed)
    sides = as_positive_int("sides", sides, minimum=3)
    a = 2 * np.pi * np.arange(sides) / sides
    E = np.zeros((sides, 8))
    E[:, 2], E[:, 3] = np.cos(a), np.sin(a)
    bound = vmax * math.cos(math.pi / sides)
    return StateConstraint(
        E,
        np.full(sides, -np.inf),
        np.full(sides, bound),
        soft=soft,
        penalty=penalty,
        linear_penalty=linear_penalty,
        name="speed",
    )


def validate_constraints(
    constraints: Constraint | Iterable[Constraint] | None, n: int, m: int
) -> tuple[Constraint, ...]:
    """Check constraints against a model with ``n`` states and ``m`` inputs.

    Parameters
    ----------
    constraints : Constraint, iterable of Constraint, or None
        At most one :class:`InputBox` and one :class:`InputRateBox`; any
        number of :class:`StateConstraint`.  ``None`` for none.
    n : int
        Number of states of the model.
    m : int
        Number of inputs of the model.

    Returns
    -------
    tuple of Constraint
        The constraints, in the order given.

    Raises
    ------
    TypeError
        If an item is not one of the three constraint classes.
    ValueError
        If a kind appears twice or a constraint does not fit ``n`` / ``m``.
    """
    if constraints is None:
        return ()
    if isinstance(constraints, (InputBox, InputRateBox, StateConstraint)):
        constraints = (constraints,)
    if not isinstance(constraints, Iterable):
        raise TypeError(
            f"constraints must be a sequence of InputBox, InputRateBox, StateConstraint, "
            f"got {type(constraints).__name__}"
        )
    out: list[Constraint] = []
    kinds: set[type] = set()
    for i, c in enumerate(constraints):
        if isinstance(c, (InputBox, InputRateBox)):
            if type(c) in kinds:
                raise ValueError(f"constraints[{i}]: at most one {type(c).__name__} is allowed")
            kinds.add(type(c))
            if c.lower.shape != (m,):
                raise ValueError(
                    f"constraints[{i}] ({type(c).__name__}) must bound {m} inputs, "
                    f"got bounds of shape {c.lower.shape}"
                )
        elif isinstance(c, StateConstraint):
            if c.matrix.shape[1] != n:
                raise ValueError(
                    f"constraints[{i}] (StateConstraint {c.name!r}) must act on {n} states, "
                    f"got a matrix of shape {c.matrix.shape}"
                )
        else:
            raise TypeError(
                f"constraints[{i}] must be an InputBox, InputRateBox or StateConstraint, "
                f"got {type(c).__name__}"
            )
        out.append(c)
    return tuple(out)


#: Largest admissible tilt limit [deg]: at 90 deg the vehicle has no lift.
MAX_TILT_DEG = 90.0


@dataclass(frozen=True)
class HorizontalLimits:
    """The usual limits of a quadrotor's horizontal MPC, as settings (all optional).

    Parameters
    ----------
    tilt_limit_deg : float, optional
        ``|roll|, |pitch| <=`` this on the predicted states [deg], in (0, 90)
        (:func:`tilt_limit`); unset: no tilt constraint.
    tilt_margin_deg : float, optional
        Taken off ``tilt_limit_deg`` [deg], >= 0 and below it (default 0); only
        with ``tilt_limit_deg``.
    tilt_soft : bool, optional
        Slack-penalised instead of hard (default false); only with
        ``tilt_limit_deg``.
    max_speed : float, optional
        Horizontal speed limit [m/s], > 0 (:func:`speed_limit`).
    input_limit : float, optional
        ``|M~theta|, |M~phi| <=`` this [m/s^4], the normalised moments of
        eq. (43), > 0.
    input_rate_limit : float, optional
        Change of each normalised moment per control period [m/s^4], > 0.

    Raises
    ------
    TypeError, ValueError
        On a bad value or a key that does not apply, naming the field.

    Examples
    --------
    >>> HorizontalLimits(tilt_limit_deg=25.0, tilt_margin_deg=1.0).constraints()[0].name
    'tilt'
    >>> HorizontalLimits().has_constraints
    False
    """

    tilt_limit_deg: float | None = None
    tilt_margin_deg: float | None = None
    tilt_soft: bool | None = None
    max_speed: float | None = None
    input_limit: float | None = None
    input_rate_limit: float | None = None

    def __post_init__(self) -> None:
        for name in ("max_speed", "input_limit", "input_rate_limit"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, as_positive_scalar(name, value))
        limit = self.tilt_limit_deg
        if limit is None:
            for name in ("tilt_margin_deg", "tilt_soft"):
                if getattr(self, name) is not None:
                    raise ValueError(f"{name} is not used without tilt_limit_deg; remove it")
            return
        limit = as_positive_scalar("tilt_limit_deg", limit)
        if limit >= MAX_TILT_DEG:
            raise ValueError(f"tilt_limit_deg must be < {MAX_TILT_DEG:g} deg, got {limit}")
        margin = self.tilt_margin_deg
        if margin is not None:
            margin = as_positive_scalar("tilt_margin_deg", margin, allow_zero=True)
            if margin >= limit:
                raise ValueError(
                    f"tilt_margin_deg must be < tilt_limit_deg ({limit:g}), got {margin}"
                )
        if self.tilt_soft is not None and not isinstance(self.tilt_soft, bool):
            raise TypeError(
                f"tilt_soft must be true or false, got {type(self.tilt_soft).__name__} "
                f"{self.tilt_soft!r}"
            )
        object.__setattr__(self, "tilt_limit_deg", limit)
        object.__setattr__(self, "tilt_margin_deg", margin)

    @property
    def has_constraints(self) -> bool:
        """True when any limit is set (the analytic backend cannot honour them)."""
        limits = (self.tilt_limit_deg, self.max_speed, self.input_limit, self.input_rate_limit)
        return any(v is not None for v in limits)

    def constraints(self, params: QuadrotorParams | None = None) -> tuple[Constraint, ...]:
        """The constraint objects of the set limits, for :class:`formctl.CondensedMPC`.

        Parameters
        ----------
        params : QuadrotorParams, optional
            The vehicle (``g`` for the tilt bound); Table 4 by default.

        Returns
        -------
        tuple of Constraint
            An :class:`InputBox`, an :class:`InputRateBox`, the tilt and the
            speed constraints, those that are set, in this order.
        """
        out: list[Constraint] = []
        if self.input_limit is not None:
            out.append(InputBox.symmetric([self.input_limit] * 2))
        if self.input_rate_limit is not None:
            r = self.input_rate_limit
            out.append(InputRateBox(np.full(2, -r), np.full(2, r)))
        if self.tilt_limit_deg is not None:
            out.append(
                tilt_limit(
                    self.tilt_limit_deg,
                    params,
                    margin_deg=self.tilt_margin_deg or 0.0,
                    soft=bool(self.tilt_soft),
                )
            )
        if self.max_speed is not None:
            out.append(speed_limit(self.max_speed))
        return tuple(out)
