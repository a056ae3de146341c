"""Late, lost and missing messages at a follower: shift, extrapolate, predict, degrade.

The paper assumes every message arrives at once (Section 2).  On a real
network a follower holds, at control step ``k``, the newest trajectory
message the leader sent at step ``k - a`` (its *age* ``a``) and the newest
state of each follower in-neighbour, each with its own age, or nothing yet.
:class:`StaleMessages` says what the follower makes of them, in one of two
modes (``compensation``):

``"none"`` (the paper, literally)
    Use what is held as if it were fresh.
``"shift"``
    * a trajectory of age ``a`` is advanced by ``a`` samples (its first
      sample is the one meant for step ``k``) and extended past its end:
      horizontally its desired states (eq. 40 of the trajectory as sent) by
      :func:`shift_states`, the model's continuation of its end, fading;
      vertically by :func:`shift_profile` (the rate and its change at the
      end, fading);
    * a neighbour's state of age ``a`` is predicted ``a`` steps forward with
      the model, ``A^a x`` (no input: the neighbour's snap is unknown);
    * beyond ``max_state_age`` a neighbour's state is dropped from the
      consensus: it is taken to be on its desired trajectory, so its error
      term of eq. (15) vanishes;
    * beyond ``max_trajectory_age`` the extrapolated formation brakes to a
      hover at ``brake_accel`` on its extrapolated path (the leader is
      presumed lost) and the altitude holds.

In both modes a follower that has received no trajectory yet holds the
position it had at its first step (:func:`hold_path`; no consensus: there is
nothing to agree on), and a neighbour whose state never arrived is taken to
be on its slot: a missing message never stops a follower.

References
----------
The paper, Section 2 (the communication assumptions) and Section 9 (loss of
communication as future work).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array, as_positive_int, as_positive_scalar

__all__ = [
    "COMPENSATIONS",
    "NEVER",
    "TAIL_TIME",
    "StaleMessages",
    "TrajectoryAger",
    "extend_profile",
    "hold_path",
    "shift_profile",
    "shift_states",
]

#: Modes of :class:`StaleMessages`.
COMPENSATIONS = ("none", "shift")
#: Below this speed [m/s] an extrapolated path holds its last point (no heading).
_STILL = 1e-6
#: How long [s] a shifted trajectory continues as the cubic its end implies,
#: and then the time constant of its fading acceleration (:func:`shift_states`).
TAIL_TIME = 1.0
#: The same for :func:`extend_profile`, in samples (control steps of 0.1 s).
TAIL_TIME_STEPS = 10.0
#: States of the normalised horizontal model, eq. (43).
_N_STATES = 8
#: The send step of "no message" (:meth:`TrajectoryAger.desired`): one no message has.
NEVER = int(np.iinfo(np.int64).min)


@dataclass(frozen=True)
class StaleMessages:
    """How a follower treats messages that are old or missing.

    Parameters
    ----------
    compensation : {"none", "shift"}, default "shift"
        ``"none"``: what is held is used as if fresh (the paper);
        ``"shift"``: aged messages are shifted and predicted (module text).
    max_state_age : float, default 1.0
        A neighbour's state older than this [s] is dropped from the
        consensus (taken on its slot); ``"shift"`` only.
    max_trajectory_age : float, default 10.0
        A trajectory older than this [s] brakes to a hover; ``"shift"`` only.
    brake_accel : float, default 1.0
        The deceleration of that braking [m/s^2], > 0.
    innovation_gain : float, default 0.5
        In [0, 1]: how much of the change between two successive trajectory
        messages (per step of their send times) is carried forward over the
        age of the newest (:class:`TrajectoryAger`).  In a turn the leader's
        prediction drifts the same way every step; 0.5 halved the error of
        the first control against a fresh message at ages of 0.3-1 s on the
        comprehensive maneuver, 1.0 over-corrects, 0 is the plain shift.

    Examples
    --------
    >>> StaleMessages().state_steps(0.1), StaleMessages().trajectory_steps(0.1)
    (10, 100)
    """

    compensation: str = "shift"
    max_state_age: float = 1.0
    max_trajectory_age: float = 10.0
    brake_accel: float = 1.0
    innovation_gain: float = 0.5

    def __post_init__(self) -> None:
        if self.compensation not in COMPENSATIONS:
            raise ValueError(
                f"compensation must be one of {', '.join(COMPENSATIONS)}, "
                f"got {self.compensation!r}"
            )
        for name in ("max_state_age", "max_trajectory_age"):
            object.__setattr__(
                self, name, as_positive_scalar(name, getattr(self, name), allow_zero=True)
            )
        object.__setattr__(
            self, "brake_accel", as_positive_scalar("brake_accel", self.brake_accel)
        )
        gain = as_positive_scalar("innovation_gain", self.innovation_gain, allow_zero=True)
        if gain > 1.0:
            raise ValueError(f"innovation_gain must be in [0, 1], got {gain}")
        object.__setattr__(self, "innovation_gain", gain)

    @property
    def shifts(self) -> bool:
        """True when aged messages are compensated (``"shift"``)."""
        return self.compensation == "shift"

    def state_steps(self, dt: float) -> int:
        """``max_state_age`` in whole control steps (rounded down).

        Parameters
        ----------
        dt : float
            Control period [s].

        Returns
        -------
        int
        """
        return math.floor(self.max_state_age / dt + 1e-9)

    def trajectory_steps(self, dt: float) -> int:
        """``max_trajectory_age`` in whole control steps (rounded down).

        Parameters
        ----------
        dt : float
            Control period [s].

        Returns
        -------
        int
        """
        return math.floor(self.max_trajectory_age / dt + 1e-9)


def extend_profile(
    values: ArrayLike, count: int, *, hold_after: int | None = None
) -> NDArray[np.float64]:
    """A profile (e.g. the desired altitude) continued smoothly past its end.

    The rate ``r`` and its change ``c`` at the last sample (one-sided
    differences) continue as ``r + c tau (1 - exp(-t / tau))`` (``tau`` =
    :data:`TAIL_TIME`), so value, rate and its change are continuous; a
    ramp continues as a ramp, a plateau as a plateau.

    Parameters
    ----------
    values : array_like, shape (M,) or (k, M)
        Samples, ``M >= 1``, one control step apart; or ``k`` profiles in rows.
    count : int
        Samples to append, >= 0.
    hold_after : int, optional
        From this appended sample on (0-based) the value holds.

    Returns
    -------
    numpy.ndarray, shape (M + count,) or (k, M + count)

    Examples
    --------
    >>> np.round(extend_profile([1.0, 2.0, 3.0], 3), 12).tolist()
    [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    >>> np.round(extend_profile([1.0, 2.0, 3.0], 3, hold_after=1), 12).tolist()
    [1.0, 2.0, 3.0, 4.0, 4.0, 4.0]
    """
    v = as_array("values", values)
    if v.ndim not in (1, 2) or v.shape[-1] < 1:
        raise ValueError(f"values must have shape (M,) or (k, M) with M >= 1, got shape {v.shape}")
    count = as_positive_int("count", count, minimum=0)
    rows = v if v.ndim == 2 else v[None, :]
    m = rows.shape[1]
    if m >= 3:
        rate = (3.0 * rows[:, -1] - 4.0 * rows[:, -2] + rows[:, -3]) / 2.0
        change = rows[:, -1] - 2.0 * rows[:, -2] + rows[:, -3]
    else:
        rate = rows[:, -1] - rows[:, -2] if m == 2 else np.zeros(len(rows))
        change = np.zeros(len(rows))
    k = np.arange(1, count + 1, dtype=float) - 0.5
    steps = rate[:, None] + change[:, None] * TAIL_TIME_STEPS * (
        1.0 - np.exp(-k / TAIL_TIME_STEPS)
    )
    if hold_after is not None:
        steps = np.where(np.arange(count) < hold_after, steps, 0.0)
    out = np.concatenate([rows, rows[:, -1:] + np.cumsum(steps, axis=1)], axis=1)
    return out if v.ndim == 2 else out[0]


def _ages(age: int | NDArray[np.int64], rows: int) -> NDArray[np.int64]:
    """``age`` as one integer >= 0 per row, (rows,)."""
    if isinstance(age, np.ndarray) and age.ndim == 1:
        if age.shape != (rows,) or age.dtype.kind not in "iu":
            raise ValueError(f"age must be {rows} integers, got {age.dtype} of shape {age.shape}")
        if age.size and age.min() < 0:
            raise ValueError(f"age must be >= 0, got {int(age.min())}")
        return age
    return np.full(rows, as_positive_int("age", age, minimum=0))


def _continued(
    rows: NDArray[np.float64], age: NDArray[np.int64], tail: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Each row of ``rows`` (k, M, ...) advanced by its own ``age`` samples, the samples
    past its end taken from ``tail`` (k, J, ...), ``J >= max(age)``."""
    m = rows.shape[1]
    index = np.arange(m)[None, :] + age[:, None]  # (k, M) into [rows, tail]
    both = np.concatenate([rows, tail], axis=1)
    return np.take_along_axis(both, index.reshape(*index.shape, *([1] * (rows.ndim - 2))), axis=1)


def shift_states(
    states: ArrayLike,
    age: int | NDArray[np.int64],
    A: ArrayLike,
    dt: float,
    *,
    brake_after: int | None = None,
    brake_accel: float = 1.0,
) -> NDArray[np.float64]:
    """Desired horizontal state sequences sent ``age`` steps ago, as meant for now.

    ``states`` are the desired normalised states (eq. 43, by eq. 40) of the
    trajectory as it was sent.  The first ``age`` samples (the past) are
    dropped and ``age`` samples appended after the last one, propagated
    with the model ``A`` (eq. 44 with no input): the cubic continuation that
    the end of the sent trajectory already implies (eq. 40's cubic boundary),
    for :data:`TAIL_TIME`; after that the jerk states are zero and the
    acceleration states fade with the time constant :data:`TAIL_TIME`, so
    the continuation of a long outage stays bounded.  From ``brake_after``
    steps after the send step on, the velocity falls at ``brake_accel`` to a
    stop (acceleration and jerk zero).

    Parameters
    ----------
    states : array_like, shape (n, M, 8)
        Desired normalised states ``[x, y, u, v, theta~, phi~, q~, p~]``.
    age : int or numpy.ndarray of int, shape (n,)
        Steps since the trajectory was sent, >= 0: one for all rows, or one
        per row (each row a trajectory of its own age).
    A : array_like, shape (8, 8)
        The discrete normalised model of eq. (44).
    dt : float
        Control period [s].
    brake_after : int, optional
        Steps after the send step from which the continuation brakes.
    brake_accel : float, default 1.0
        The braking deceleration [m/s^2], > 0.

    Returns
    -------
    numpy.ndarray, shape (n, M, 8)
        A new array.

    Examples
    --------
    >>> from formctl.discretization import discretize
    >>> from formctl.models import horizontal
    >>> A = np.asarray(discretize(horizontal(), 0.1).A)
    >>> line = np.zeros((1, 3, 8))
    >>> line[0, :, 0] = [0.0, 0.1, 0.2]
    >>> line[0, :, 2] = 1.0
    >>> np.round(shift_states(line, 2, A, 0.1)[0, :, 0], 12).tolist()
    [0.2, 0.3, 0.4]
    """
    d = as_array("states", states)
    if d.ndim != 3 or d.shape[2] != _N_STATES or d.shape[1] < 1:
        raise ValueError(f"states must have shape (n, M, 8) with M >= 1, got shape {d.shape}")
    ages = _ages(age, len(d))
    A = as_array("A", A, shape=(_N_STATES, _N_STATES))
    h = as_positive_scalar("dt", dt)
    brake = as_positive_scalar("brake_accel", brake_accel)
    n, m, _ = d.shape
    count = int(ages.max()) if n else 0
    if count == 0:
        return d.copy()
    # The model's continuation is linear: sample j past the end is last @ P_j.
    P = _continuation(A.tobytes(), h, count)
    tail = (
        d[:, -1]
        @ P.reshape(count, _N_STATES, _N_STATES)
        .transpose(1, 0, 2)
        .reshape(_N_STATES, count * _N_STATES)
    ).reshape(n, count, _N_STATES)
    if brake_after is not None and m + count - 1 > brake_after:
        _brake(d, ages, tail, brake_after, brake * h, h, P)
    return _continued(d, ages, tail)


@functools.lru_cache(maxsize=16)
def _continuation_cached(a: bytes, h: float, count: int) -> NDArray[np.float64]:
    A_t = np.frombuffer(a).reshape(_N_STATES, _N_STATES).T
    cubic = max(0, round(TAIL_TIME / h))
    fade = np.diag([1.0, 1.0, 1.0, 1.0] + [math.exp(-h / TAIL_TIME)] * 2 + [0.0, 0.0])
    faded = fade @ A_t
    P = np.empty((count, _N_STATES, _N_STATES))
    step = np.eye(_N_STATES)
    for j in range(count):
        step = step @ (A_t if j < cubic else faded)
        P[j] = step
    P.setflags(write=False)
    return P


def _continuation(a: bytes, h: float, count: int) -> NDArray[np.float64]:
    """``P_j`` (count, 8, 8): sample ``j`` past the end of a trajectory is ``last @ P_j``,
    the model run on (``A^T``) with, from :data:`TAIL_TIME` on, no jerk and a fading
    acceleration; cached in blocks of 32 samples."""
    blocks = -(-count // 32) * 32
    return _continuation_cached(a, h, blocks)[:count]


def _brake(
    d: NDArray[np.float64],
    ages: NDArray[np.int64],
    tail: NDArray[np.float64],
    brake_after: int,
    slow: float,
    h: float,
    P: NDArray[np.float64],
) -> None:
    """Overwrite, in place, the samples of ``tail`` sent more than ``brake_after`` steps
    ago: the velocity falls by ``slow`` per step to a stop, no acceleration or jerk."""
    m = d.shape[1]
    first = max(brake_after - m + 1, 0)  # the first tail sample that brakes
    rows = np.flatnonzero(ages > first)
    last = d[rows, -1] @ P[first - 1] if first else d[rows, -1].copy()
    for j in range(first, int(ages[rows].max())):
        last[:, 4:] = 0.0
        speed = np.hypot(last[:, 2], last[:, 3])
        scale = np.where(
            speed > _STILL, np.maximum(speed - slow, 0.0) / np.maximum(speed, _STILL), 0.0
        )
        last[:, 2:4] *= scale[:, None]
        last[:, 0:2] += h * last[:, 2:4]
        tail[rows, j] = last


class TrajectoryAger:
    """The followers' views of the leader's trajectory messages, aged to the current step.

    Holds, for each of ``count`` followers, the desired states of the newest
    message it received and the change from the message before it (the
    *innovation*, per step of their send times), and returns the newest as
    meant for now: :func:`shift_states` by its age, plus ``innovation_gain *
    age`` innovations shifted alike (``"shift"``; with ``"none"`` the message
    as held).

    A follower's message holds the desired states of its known nodes; their
    rows are stacked, follower after follower (``owner`` says whose each row is).

    Parameters
    ----------
    A : array_like, shape (8, 8)
        The discrete normalised model of eq. (44).
    dt : float
        Control period [s].
    settings : StaleMessages
    count : int, default 1
        Followers.
    """

    def __init__(self, A: ArrayLike, dt: float, settings: StaleMessages, count: int = 1) -> None:
        self._A = as_array("A", A, shape=(_N_STATES, _N_STATES))
        self._dt = as_positive_scalar("dt", dt)
        if not isinstance(settings, StaleMessages):
            raise TypeError(f"settings must be a StaleMessages, got {type(settings).__name__}")
        self.settings = settings
        self.count = as_positive_int("count", count)
        self._brake = settings.trajectory_steps(self._dt)
        self._gap = max(1, settings.state_steps(self._dt))
        self.reset()

    def reset(self) -> None:
        """Forget the messages (a topology switch changes the nodes they hold)."""
        self._sent = np.full(self.count, NEVER)
        self._before = np.full(self.count, NEVER)
        self._states: NDArray[np.float64] | None = None  # newest message's rows (R, M, 8)
        self._previous: NDArray[np.float64] | None = None  # the one before it, the same rows

    def _shift(
        self, states: NDArray[np.float64], age: int | NDArray[np.int64]
    ) -> NDArray[np.float64]:
        return shift_states(
            states,
            age,
            self._A,
            self._dt,
            brake_after=self._brake,
            brake_accel=self.settings.brake_accel,
        )

    def desired(
        self,
        states: NDArray[np.float64],
        owner: NDArray[np.int64],
        sent: NDArray[np.int64],
        age: NDArray[np.int64],
    ) -> NDArray[np.float64]:
        """The desired states of each follower's newest message, as meant for now.

        Parameters
        ----------
        states : numpy.ndarray, shape (R, M, 8)
            The messages' desired states (eq. 40 of their positions), the rows
            of every follower's known nodes, follower after follower.
        owner : numpy.ndarray of int, shape (R,)
            The follower of each row, ``0 .. count - 1``, non-decreasing.
        sent : numpy.ndarray of int, shape (count,)
            Each follower's message's send step (any counter; only
            differences matter); :data:`NEVER` for a follower that holds none
            (its rows are returned as given; its ``age`` must be 0).
        age : numpy.ndarray of int, shape (count,)
            Steps since each was sent, >= 0.

        Returns
        -------
        numpy.ndarray, shape (R, M, 8)
            ``states`` itself where nothing is to be aged, else a new array.
        """
        if not self.settings.shifts:
            return states
        new = sent != self._sent
        # Held by reference and replaced, never written into: the caller's arrays
        # are not changed and need not be copied (a new message for every
        # follower, the paper's network, costs nothing here).
        held, previous = self._states, self._previous
        if held is None or previous is None or held.shape != states.shape:
            held, previous = states, np.full(states.shape, np.nan)
            self._before = np.full(self.count, NEVER)
        elif np.count_nonzero(new) == len(new):
            held, previous = states, held
            self._before = self._sent
        elif np.count_nonzero(new):
            rows = new[owner][:, None, None]
            held, previous = np.where(rows, states, held), np.where(rows, held, previous)
            self._before = np.where(new, self._sent, self._before)
        self._states, self._previous = held, previous
        self._sent = sent.copy()
        if not np.count_nonzero(age):
            return states
        row_age = age[owner]
        aged = np.flatnonzero(row_age > 0)
        out = states.copy()
        out[aged] = self._shift(states[aged], row_age[aged])
        gain = self.settings.innovation_gain
        if not gain:
            return out
        gap = sent - self._before
        known = (self._before != NEVER) & (gap > 0) & (gap <= self._gap) & (age > 0)
        known &= age < states.shape[1]
        rows = np.flatnonzero(known[owner])
        if rows.size:
            g = gap[owner[rows]]
            innovation = (states[rows] - self._shift(previous[rows], g)) / g[:, None, None]
            a = row_age[rows]
            moved = _continued(innovation, a, np.repeat(innovation[:, -1:], int(a.max()), axis=1))
            out[rows] += (gain * a)[:, None, None] * moved
        return out


def shift_profile(
    values: ArrayLike, age: int | NDArray[np.int64], *, hold_after: int | None = None
) -> NDArray[np.float64]:
    """A profile sent ``age`` steps ago, advanced by ``age`` samples (:func:`extend_profile`).

    Parameters
    ----------
    values : array_like, shape (M,) or (k, M)
        One profile, or ``k`` in rows.
    age : int or numpy.ndarray of int, shape (k,)
        Steps since it was sent, >= 0 (one per row for ``k`` profiles).
    hold_after : int, optional
        Steps after the send step from which the value holds.

    Returns
    -------
    numpy.ndarray, the shape of ``values``

    Examples
    --------
    >>> shift_profile([0.0, 1.0, 2.0], 2).tolist()
    [2.0, 3.0, 4.0]
    """
    v = as_array("values", values)
    rows = v if v.ndim == 2 else v.reshape(1, -1)
    ages = _ages(age, len(rows))
    m = rows.shape[1]
    count = int(ages.max()) if len(rows) else 0
    hold = None if hold_after is None else max(hold_after - (m - 1), 0)
    both = extend_profile(rows, count, hold_after=hold)
    out = _continued(rows, ages, both[:, m:])
    return out if v.ndim == 2 else out[0]


def hold_path(position: ArrayLike, n_nodes: int, samples: int) -> NDArray[np.float64]:
    """``n_nodes`` paths that stay at ``position`` ``[x, y]`` for ``samples`` samples.

    What a follower flies before its first trajectory message: it holds
    the position it had at its first step.

    Parameters
    ----------
    position : array_like, shape (2,)
        ``[x, y]`` [m].
    n_nodes : int
        How many paths (the follower's known nodes).
    samples : int
        Samples of each (``N + 1``).

    Returns
    -------
    numpy.ndarray, shape (n_nodes, samples, 2)
        A new array.

    Examples
    --------
    >>> hold_path([1.0, 2.0], 2, 3).shape
    (2, 3, 2)
    """
    p = as_array("position", position, shape=(2,))
    return np.broadcast_to(p, (n_nodes, samples, 2)).copy()
