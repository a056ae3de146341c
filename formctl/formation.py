"""Formation geometry: the leader's heading and the followers' desired positions.

Section 5.1.1 of the paper: each follower ``i`` has a slot ``(rho_par, rho_perp)``
in the frame of the leader's horizontal velocity (Eq. (31)).  The slot is
rotated into the inertial NED frame by the heading ``theta_VL`` of the velocity
(Eqs. (32)-(35)) and added to every point of the leader's predicted trajectory
(Eq. (36)).

Conventions (NED, ``x`` north, ``y`` east):

* ``theta_VL`` is measured from north toward east, ``atan2(v_y, v_x)``, in
  ``(-pi, pi]``.  Eq. (33) prints ``arccos(V_L . i / |V_L|)``, which is blind to
  the sign of ``v_y``: it returns the heading of the velocity mirrored about
  north, so a leader flying west gets ``+90 deg`` and its followers are laid
  out as for a leader flying east (ahead of it, right and left swapped).
  ``atan2`` is the signed angle the rotation of Eq. (32) needs.
* ``rho_par`` is along the velocity (negative = behind the leader) and
  ``rho_perp`` is positive to the **right** of the velocity (east when flying
  north), which is what the rows of Eq. (35) give:
  ``r_L2F,I = rho_par [cos, sin] + rho_perp [-sin, cos]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array, as_positive_int, as_positive_scalar

from .exceptions import DimensionError
from .heading import HeadingTracker, heading, headings, is_loop_track

__all__ = [
    "DEFAULT_SPACING",
    "FormationPattern",
    "HeadingTracker",
    "desired_positions",
    "formation_offsets",
    "heading",
    "headings",
]

#: Formation spacing [m] of the named patterns (not in the paper).
DEFAULT_SPACING = 5.0

#: Two slots closer than this [m] are the same point.  Far below any physical
#: spacing and far above round-off of offsets of order 1-100 m.
COINCIDENCE_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class FormationPattern:
    """Slots of the followers in the leader's velocity frame, Eq. (31).

    Parameters
    ----------
    offsets : array_like, shape (N_F, 2)
        Row ``i`` is ``(rho_par, rho_perp)`` [m] of follower ``i + 1``:
        ``rho_par`` along the leader's velocity (negative = behind),
        ``rho_perp`` positive to the right of the velocity.  Stored as a
        read-only copy.
    name : str, default "custom"
        A label for plots and logs.

    Raises
    ------
    DimensionError
        If ``offsets`` is not of shape (N_F, 2) with N_F >= 1.
    NonFiniteError
        If an offset is NaN or inf.
    ValueError
        If a slot is on the leader or two slots coincide (closer than
        :data:`COINCIDENCE_TOL`), or ``name`` is empty.
    TypeError
        If ``name`` is not a string.

    Examples
    --------
    >>> p = FormationPattern.triangle(5.0)
    >>> p.offsets.tolist()
    [[-5.0, 0.0], [-5.0, -5.0], [-5.0, 5.0]]
    >>> p.min_separation
    5.0
    """

    # Given as array_like, stored as a read-only float array by __post_init__.
    offsets: NDArray[np.float64]
    name: str = "custom"
    #: Each slot as ``rho_par + i rho_perp``, a column (N_F, 1), for :func:`desired_positions`.
    _slots: NDArray[np.complex128] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        off = as_array("offsets", self.offsets, shape=(None, 2)).copy()
        if off.shape[0] < 1:
            raise DimensionError("offsets must have at least one follower row, got shape (0, 2)")
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a string, got {type(self.name).__name__}")
        if not self.name:
            raise ValueError("name must be a non-empty string, got ''")
        radius = np.hypot(off[:, 0], off[:, 1])
        on_leader = np.flatnonzero(radius < COINCIDENCE_TOL)
        if on_leader.size:
            raise ValueError(
                f"offsets must keep every follower off the leader; follower {on_leader[0] + 1} "
                f"is at {off[on_leader[0]].tolist()} m"
            )
        gaps = _pairwise(off)
        i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
        if gaps[i, j] < COINCIDENCE_TOL:
            raise ValueError(
                f"offsets must give every follower its own slot; followers {i + 1} and "
                f"{j + 1} are {gaps[i, j]:.3g} m apart"
            )
        off.setflags(write=False)
        object.__setattr__(self, "offsets", off)
        object.__setattr__(self, "_slots", (off[:, 0] + 1j * off[:, 1])[:, None])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FormationPattern):
            return NotImplemented
        return self.name == other.name and np.array_equal(self.offsets, other.offsets)

    def __hash__(self) -> int:
        return hash((self.name, self.offsets.tobytes()))

    @property
    def n_followers(self) -> int:
        """Number of followers ``N_F``."""
        return self.offsets.shape[0]

    @property
    def radius(self) -> float:
        """Distance [m] of the farthest slot from the leader (``rho_max``)."""
        return float(np.max(np.hypot(self.offsets[:, 0], self.offsets[:, 1])))

    @property
    def min_separation(self) -> float:
        """Smallest distance [m] between any two vehicles (leader included) in formation."""
        with_leader = np.vstack([np.zeros((1, 2)), self.offsets])
        return float(np.min(_pairwise(with_leader)))

    @classmethod
    def custom(cls, offsets: ArrayLike, name: str = "custom") -> FormationPattern:
        """Any pattern, from rows ``(rho_par, rho_perp)`` [m].

        Parameters
        ----------
        offsets : array_like, shape (N_F, 2)
            The slots ``(rho_par, rho_perp)`` [m], as for the class.
        name : str, default "custom"
            Label of the pattern.

        Returns
        -------
        FormationPattern
            The pattern, validated as the class validates it.
        """
        return cls(as_array("offsets", offsets, shape=(None, 2)), name)

    @classmethod
    def triangle(cls, spacing: float = DEFAULT_SPACING) -> FormationPattern:
        """The paper's triangle (Section 7.2) for three followers.

        The paper gives no coordinates.  The leader is the apex; the followers
        are on the base line ``spacing`` behind it, ``spacing`` apart:
        follower 1 in the middle (directly behind, the hub of Fig. 1b),
        follower 2 on the left, follower 3 on the right.

        Parameters
        ----------
        spacing : float, default 5.0
            Longitudinal and lateral spacing [m], > 0.
        """
        s = as_positive_scalar("spacing", spacing)
        return cls(np.array([[-s, 0.0], [-s, -s], [-s, s]]), "triangle")

    @classmethod
    def line(cls, n: int, spacing: float, abreast: bool = False) -> FormationPattern:
        """A line of ``n`` followers.

        ``abreast=False``: a trail (column) behind the leader at ``k * spacing``.
        ``abreast=True``: a rank through the leader, perpendicular to the
        velocity; followers alternate left and right, ``ceil(k / 2) * spacing``
        out, odd followers on the left (as in :meth:`triangle`).

        Parameters
        ----------
        n : int
            Number of followers, >= 1.
        spacing : float
            Distance [m] between neighbours, > 0.
        abreast : bool, default False
            Line abreast instead of a trail.
        """
        n = as_positive_int("n", n)
        s = as_positive_scalar("spacing", spacing)
        k = np.arange(1, n + 1)
        if abreast:
            side = np.where(k % 2 == 1, -1.0, 1.0)
            off = np.column_stack([np.zeros(n), side * np.ceil(k / 2) * s])
            return cls(off, "line abreast")
        return cls(np.column_stack([-k * s, np.zeros(n)]), "trail")

    @classmethod
    def v_shape(cls, n: int, spacing: float) -> FormationPattern:
        """A V (echelons both sides) of ``n`` followers, the leader at the point.

        Follower ``k`` is ``j = ceil(k / 2)`` steps down an arm at
        ``(-j * spacing, -+j * spacing)``: odd ``k`` on the left arm, even
        ``k`` on the right, so each arm is at 45 deg to the velocity.

        Parameters
        ----------
        n : int
            Number of followers, >= 1.
        spacing : float
            Longitudinal and lateral step [m] along an arm, > 0.
        """
        n = as_positive_int("n", n)
        s = as_positive_scalar("spacing", spacing)
        k = np.arange(1, n + 1)
        j = np.ceil(k / 2)
        side = np.where(k % 2 == 1, -1.0, 1.0)
        return cls(np.column_stack([-j * s, side * j * s]), "v")

    @classmethod
    def diamond(cls, spacing: float) -> FormationPattern:
        """A diamond of three followers with the leader at the front.

        Follower 1 left ``(-s, -s)``, follower 2 right ``(-s, s)``,
        follower 3 at the tail ``(-2 s, 0)``.

        Parameters
        ----------
        spacing : float
            Longitudinal and lateral step [m], > 0.
        """
        s = as_positive_scalar("spacing", spacing)
        return cls(np.array([[-s, -s], [-s, s], [-2.0 * s, 0.0]]), "diamond")


def _pairwise(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distances between rows, with ``inf`` on and below the diagonal."""
    d = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    d[np.tril_indices(len(points))] = np.inf
    return d


def _check_pattern(pattern: object) -> FormationPattern:
    if not isinstance(pattern, FormationPattern):
        raise TypeError(f"pattern must be a FormationPattern, got {type(pattern).__name__}")
    return pattern


def formation_offsets(pattern: FormationPattern, heading: ArrayLike) -> NDArray[np.float64]:
    r"""Slots rotated into the inertial frame, ``r_L2F,I`` of Eqs. (32) and (35).

    .. math::

        r_{L2F,I} = \rho_\parallel [\cos\theta_{VL}, \sin\theta_{VL}]
                  + \rho_\perp [-\sin\theta_{VL}, \cos\theta_{VL}]

    Parameters
    ----------
    pattern : FormationPattern
        The followers' slots.
    heading : float or array_like
        ``theta_VL`` [rad], any shape ``S``.

    Returns
    -------
    numpy.ndarray, shape (N_F, S..., 2)
        ``[north, east]`` offset [m] of each follower from the leader.

    Raises
    ------
    TypeError
        If ``pattern`` is not a :class:`FormationPattern`.
    NonFiniteError
        If a heading is NaN or inf.

    Examples
    --------
    >>> import math
    >>> p = FormationPattern.custom([[0.0, 1.0]])  # one slot 1 m to the right
    >>> formation_offsets(p, -math.pi / 2).round(12).tolist()  # flying west: north
    [[1.0, 0.0]]
    """
    pattern = _check_pattern(pattern)
    th = as_array("heading", heading)
    c, s = np.cos(th)[None, ..., None], np.sin(th)[None, ..., None]
    # Follower axis first, then the heading axes, then [north, east].
    shape = (pattern.n_followers,) + (1,) * (th.ndim + 1)
    rho_par = pattern.offsets[:, 0].reshape(shape)
    rho_perp = pattern.offsets[:, 1].reshape(shape)
    along = np.concatenate([c, s], axis=-1)
    right = np.concatenate([-s, c], axis=-1)
    return rho_par * along + rho_perp * right


def desired_positions(
    leader_positions: ArrayLike, headings: ArrayLike, pattern: FormationPattern
) -> NDArray[np.float64]:
    """Desired formation trajectories of all followers, Eq. (36) at every horizon point.

    Parameters
    ----------
    leader_positions : array_like, shape (N+1, 2)
        The leader's current and predicted ``[x, y]`` [m] (NED), k = 0..N.
    headings : float or array_like, shape (N+1,)
        The formation's heading [rad] at each point (see
        :class:`formctl.heading.FormationHeading`), or one heading for all points.
    pattern : FormationPattern
        The followers' slots.

    Returns
    -------
    numpy.ndarray, shape (N_F, N+1, 2)
        ``r_d,F`` [m] of each follower at each horizon step.

    Raises
    ------
    DimensionError
        If ``leader_positions`` is not (N+1, 2) or ``headings`` is neither a
        scalar nor of length N+1.
    NonFiniteError
        If an input holds NaN or inf.
    TypeError
        If ``pattern`` is not a :class:`FormationPattern`.

    Examples
    --------
    >>> p = FormationPattern.triangle(5.0)
    >>> desired_positions([[0.0, 0.0], [1.0, 0.0]], 0.0, p)[:, 1].tolist()
    [[-4.0, 0.0], [-4.0, -5.0], [-4.0, 5.0]]
    """
    # Any: is_loop_track checks the types, which mypy does not see through.
    r: Any = leader_positions
    th: Any = headings
    if is_loop_track(r, th, ()) and isinstance(pattern, FormationPattern):
        # Every control step (the leader's arrays): the checks below only when the
        # result is not finite, which they then explain (a NaN in, a NaN out).
        out = _slot_positions(r, th, pattern)
        if math.isfinite(float(out.sum())):
            return out
    r = as_array("leader_positions", leader_positions, shape=(None, 2))
    th = as_array("headings", headings)
    if th.ndim != 0 and th.shape != (r.shape[0],):
        raise DimensionError(
            f"headings must be a scalar or have shape ({r.shape[0]},) to match "
            f"leader_positions, got shape {th.shape}"
        )
    return _slot_positions(r, th, _check_pattern(pattern))


def _slot_positions(
    r: NDArray[np.float64], th: NDArray[np.float64], pattern: FormationPattern
) -> NDArray[np.float64]:
    """Eq. (36) on checked arrays, in complex numbers: the leader at ``x + i y`` plus each
    slot ``rho_par + i rho_perp`` turned by ``e^(i theta)``, i.e. ``formation_offsets``
    with its products written out (``x + rho_par cos - rho_perp sin``, ...)."""
    leader = r[:, 0] + 1j * r[:, 1]
    turn = np.cos(th) + 1j * np.sin(th)
    out = leader + pattern._slots * turn  # (N_F, N+1) complex
    return out.view(np.float64).reshape(pattern.n_followers, r.shape[0], 2)
