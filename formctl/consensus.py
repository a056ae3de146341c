"""Distributed consensus control, eq. (15), and the follower's flight-path generator.

A follower of Section 5.2.1 / Fig. 11 rolls the consensus law of eq. (15)
forward over the prediction horizon on the normalised discrete model of
eq. (44) to obtain its *flight path*, the reference its MPC then tracks.

Nodes are numbered from zero: followers ``0 .. N_F - 1`` (the paper's
followers 1 .. N_F) and the leader ``N_F`` (the paper's node ``N_F + 1``).

References
----------
The paper, Section 2 (Fig. 1b), Section 4.1 (eq. 15), Section 5.2.1
(eqs. 41-42), Section 6.1 (eqs. 43-44), Section 6.2 (Fig. 11), Section 7.1
(eq. 47).
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from solvers.validation import as_array, as_matrix, as_positive_int, as_positive_scalar

from . import paper
from .exceptions import TopologyError

if TYPE_CHECKING:
    pass

__all__ = [
    "GAIN_SCALINGS",
    "ConsensusGains",
    "ConsensusRollout",
    "Topology",
    "UnstableRolloutWarning",
    "closed_loop_matrix",
    "coupling_matrix",
    "coupling_radius",
    "rollout_radii",
    "rollout_stable",
    "spectral_radius",
]

#: States and inputs of the normalised horizontal model, eqs. (43)-(44).
N_STATES = 8
N_INPUTS = 2

#: How the gains of eq. (15) are weighted per link, see :func:`coupling_matrix`.
GAIN_SCALINGS = ("paper", "normalised")
#: Leader-to-neighbour split of ``"normalised"`` on a graph whose follower links
#: are all two-way: the neighbours share this weight, the leader has the rest.
SYMMETRIC_COUPLING = 0.5
#: Fraction of the small-gain radius used on a graph with one-way follower links.
DIRECTED_COUPLING_MARGIN = 0.9


class UnstableRolloutWarning(UserWarning):
    """A follower's consensus rollout (eq. 15 on the discrete model) is unstable."""


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class Topology:
    """Directed communication graph of eq. (15).

    Parameters
    ----------
    adjacency : array_like, shape (N_F + 1, N_F + 1)
        ``adjacency[i, j] = a_ij = 1`` when node ``i`` receives data from node
        ``j``, else 0.  Booleans or the numbers 0 and 1.  Nodes ``0 .. N_F-1``
        are followers, node ``N_F`` is the leader.

    Raises
    ------
    TopologyError
        If ``adjacency`` is not square with at least two nodes, holds entries
        other than 0/1, has a self loop, gives the leader an incoming edge
        (the leader receives nothing, Section 2), or leaves a follower that no
        directed path ``leader -> ... -> follower`` reaches.
    TypeError, NonFiniteError
        If ``adjacency`` is not real numeric data, or not finite.

    Notes
    -----
    Only the communication *status* 0/1 of eq. (15) is accepted, no weights:
    the paper's ``a_ij`` is a status, and the strength of the law is set by
    the gains ``beta`` (:class:`ConsensusGains`), so weights would be a second,
    redundant knob.

    Examples
    --------
    >>> topo = Topology.paper()
    >>> topo.n_followers, topo.leader, topo.in_neighbours(0)
    (3, 3, (1, 2, 3))
    >>> topo.laplacian.tolist()
    [[3.0, -1.0, -1.0], [-1.0, 2.0, 0.0], [-1.0, 0.0, 2.0]]
    """

    def __init__(self, adjacency: Any) -> None:
        a = as_array("adjacency", adjacency)
        if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] < 2:
            raise TopologyError(
                "adjacency must be a square matrix over >= 2 nodes (followers + leader), "
                f"got shape {a.shape}"
            )
        bad = np.argwhere((a != 0) & (a != 1))
        if bad.size:
            i, j = bad[0]
            raise TopologyError(
                "adjacency entries must be 0 or 1 (communication status of eq. (15)), "
                f"got {a[i, j]:g} at [{i}, {j}]"
            )
        loops = np.flatnonzero(np.diag(a))
        if loops.size:
            raise TopologyError(
                f"adjacency must have a zero diagonal (no self loops), got loops at nodes "
                f"{loops.tolist()}"
            )
        n_f = a.shape[0] - 1
        if a[n_f].any():
            raise TopologyError(
                f"adjacency row {n_f} (the leader) must be zero, the leader receives nothing, "
                f"got edges from nodes {np.flatnonzero(a[n_f]).tolist()}"
            )
        unreachable = _unreachable(a)
        if unreachable:
            raise TopologyError(
                f"followers {unreachable} are not reachable from the leader (node {n_f}) "
                "along directed edges j -> i (adjacency[i, j] = 1)"
            )
        self._a = _readonly(a)
        self._n_f = n_f
        self._in = tuple(tuple(np.flatnonzero(row).tolist()) for row in a)
        self._laplacian = _readonly(np.diag(a[:n_f].sum(axis=1)) - a[:n_f, :n_f])

    @classmethod
    def from_edges(cls, n_followers: int, edges: Iterable[tuple[int, int]]) -> Topology:
        """A topology from ``(receiver, sender)`` pairs, i.e. ``a[receiver, sender] = 1``.

        The leader is node ``n_followers``.  Duplicated pairs count once.

        Raises
        ------
        TypeError
            If ``n_followers`` or a node index is not an integer.
        ValueError
            If ``n_followers < 1``, a pair does not have two entries, or an
            index is outside ``0 .. n_followers``.
        TopologyError
            As :class:`Topology`.

        Examples
        --------
        >>> Topology.from_edges(2, [(0, 2), (1, 0)]).in_neighbours(1)
        (0,)
        """
        n_f = as_positive_int("n_followers", n_followers)
        a = np.zeros((n_f + 1, n_f + 1))
        for edge in edges:
            if len(edge) != 2:
                raise ValueError(f"edges must be (receiver, sender) pairs, got {edge!r}")
            i, j = (_node_index(f"edge {tuple(edge)!r}", v, n_f) for v in edge)
            a[i, j] = 1.0
        return cls(a)

    @classmethod
    def paper(cls) -> Topology:
        """The network of Fig. 1b: three followers, each hearing the leader.

        Follower 1 (node 0) also hears followers 2 and 3 (nodes 1, 2), and
        followers 2 and 3 hear follower 1.
        """
        return cls.from_edges(3, [(0, 3), (1, 3), (2, 3), (0, 1), (0, 2), (1, 0), (2, 0)])

    @classmethod
    def star(cls, n_followers: int) -> Topology:
        """Every follower hears only the leader."""
        n_f = as_positive_int("n_followers", n_followers)
        return cls.from_edges(n_f, [(i, n_f) for i in range(n_f)])

    @property
    def adjacency(self) -> np.ndarray:
        """``a_ij`` of eq. (15), (N_F+1, N_F+1), read-only."""
        return self._a

    @property
    def n_followers(self) -> int:
        """Number of followers ``N_F``."""
        return self._n_f

    @property
    def leader(self) -> int:
        """Index of the leader, ``N_F``."""
        return self._n_f

    @property
    def laplacian(self) -> np.ndarray:
        """Grounded Laplacian ``D - A_ff``, (N_F, N_F), read-only.

        ``D`` holds each follower's in-degree *including* its edge from the
        leader and ``A_ff`` is the follower-follower block of the adjacency;
        it is the matrix of eq. (15) with the leader's error set to zero.
        """
        return self._laplacian

    def in_neighbours(self, i: int) -> tuple[int, ...]:
        """Nodes node ``i`` receives from (``a_ij = 1``), ascending; the leader's is empty."""
        return self._in[_node_index("i", i, self._n_f)]

    def known_nodes(self, i: int) -> tuple[int, ...]:
        """Follower ``i`` then its follower in-neighbours: the nodes whose states it knows.

        Raises
        ------
        ValueError
            If ``i`` is not a follower index ``0 .. N_F - 1``.
        """
        i = _node_index("i", i, self._n_f - 1)
        return (i, *(j for j in self._in[i] if j != self._n_f))

    def __repr__(self) -> str:
        edges = [(i, j) for i, row in enumerate(self._in) for j in row]
        return f"Topology.from_edges({self._n_f}, {edges})"


def _node_index(name: str, value: Any, largest: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer node index, got {type(value).__name__}")
    if not 0 <= value <= largest:
        raise ValueError(f"{name} must be a node index in 0..{largest}, got {value}")
    return int(value)


def _unreachable(a: np.ndarray) -> list[int]:
    """Followers without a directed path from the leader (information flows j -> i)."""
    n_f = a.shape[0] - 1
    reached = np.zeros(n_f + 1, dtype=bool)
    reached[n_f] = True
    while True:
        new = (a[:, reached].any(axis=1)) & ~reached
        if not new.any():
            return np.flatnonzero(~reached).tolist()
        reached |= new


@dataclass(frozen=True)
class ConsensusGains:
    """Gains ``(beta_1, beta_2, beta_3, beta_4)`` of eq. (15) on the blocks of eq. (41).

    Attributes
    ----------
    beta : tuple of 4 float
        Gains on the position [1/s^4], velocity [1/s^3], attitude [1/s^2] and
        body-rate [1/s] errors of the normalised state of eq. (43); the input
        is the normalised moment [m/s^4].  Default eq. (47): (13, 30, 60, 5).

    Raises
    ------
    ValueError
        If ``beta`` does not have 4 entries or an entry is negative.
    TypeError, NonFiniteError
        If an entry is not a finite real number.

    Examples
    --------
    >>> ConsensusGains().matrix[0].tolist()
    [13.0, 0.0, 30.0, 0.0, 60.0, 0.0, 5.0, 0.0]
    """

    beta: tuple[float, ...] = paper.CONSENSUS_GAINS

    def __post_init__(self) -> None:
        beta = tuple(self.beta) if isinstance(self.beta, Iterable) else (self.beta,)
        if len(beta) != 4:
            raise ValueError(
                f"beta must have 4 entries (beta_1..beta_4 of eq. (47)), got {len(beta)}"
            )
        checked = tuple(
            as_positive_scalar(f"beta[{k}]", b, allow_zero=True) for k, b in enumerate(beta)
        )
        object.__setattr__(self, "beta", checked)

    @property
    def matrix(self) -> np.ndarray:
        """``K_c = [b1 I2, b2 I2, b3 I2, b4 I2]``, (2, 8), a new array.

        Rows give ``[M~_theta, M~_phi]`` (pitch, roll commands, Section 5.2.1)
        from the state order of eq. (43) ``[x, y | u, v | th~, ph~ | q~, p~]``.
        """
        return np.kron(np.array([self.beta]), np.eye(N_INPUTS))


def _model_matrices(model: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the discrete normalised model, from a StateSpace or a pair."""
    import control as ct  # lazy: `import formctl` stays free of python-control (~1.4 s)

    if isinstance(model, ct.StateSpace):
        if not ct.isdtime(model, strict=True):
            raise ValueError(
                "sysd must be a discrete-time model (see formctl.discretization.discretize), "
                f"got dt={model.dt}"
            )
        A, B = model.A, model.B
    elif isinstance(model, Sequence) and len(model) == 2:
        A, B = model
    else:
        raise TypeError(
            f"sysd must be a discrete control.StateSpace or a pair (A, B), "
            f"got {type(model).__name__}"
        )
    return (
        as_matrix("A", A, shape=(N_STATES, N_STATES)),
        as_matrix("B", B, shape=(N_STATES, N_INPUTS)),
    )


def _check_gains(gains: Any) -> ConsensusGains:
    if not isinstance(gains, ConsensusGains):
        raise TypeError(f"gains must be a ConsensusGains, got {type(gains).__name__}")
    return gains


def _check_topology(topology: Any) -> Topology:
    if not isinstance(topology, Topology):
        raise TypeError(f"topology must be a Topology, got {type(topology).__name__}")
    return topology


def _check_nodes(
    topology: Topology, nodes: Sequence[int] | None, name: str = "nodes"
) -> tuple[int, ...]:
    if nodes is None:
        return tuple(range(topology.n_followers))
    out = tuple(_node_index(f"{name} entry", j, topology.n_followers - 1) for j in nodes)
    if not out or len(set(out)) != len(out):
        raise ValueError(f"{name} must be distinct follower indices, got {list(nodes)}")
    return out


def closed_loop_matrix(
    topology: Topology,
    sysd: Any,
    gains: ConsensusGains,
    nodes: Sequence[int] | None = None,
    *,
    scaling: str = "paper",
) -> np.ndarray:
    """One-step matrix of the stacked consensus error dynamics, eq. (15).

    With ``e_j = s_j - d_j`` and desired trajectories that the model follows
    with zero input (``d_j(k+1) = A d_j(k)``), eq. (15) on ``s(k+1) = A s(k)
    + B u(k)`` gives

    .. math::

        e(k+1) = (I \\otimes A - L_S \\otimes B K_c)\\, e(k),

    ``e`` stacking the ``e_j`` of ``nodes`` in the given order, ``L_S`` the
    principal submatrix of :func:`coupling_matrix` on ``nodes`` (the leader's
    error and that of every node outside ``nodes`` held at zero, degrees of
    the full network) and ``K_c`` = ``gains.matrix``.

    Parameters
    ----------
    topology : Topology
    sysd : control.StateSpace or (A, B)
        Discrete normalised model, A (8, 8), B (8, 2).
    gains : ConsensusGains
    nodes : sequence of int, optional
        Distinct follower indices, default all followers; e.g.
        ``topology.known_nodes(i)`` for follower ``i``'s own rollout.
    scaling : {"paper", "normalised"}, default "paper"
        Link weights, :func:`coupling_matrix`.

    Returns
    -------
    numpy.ndarray, shape (8 n, 8 n)
        ``n = len(nodes)``.

    Raises
    ------
    TypeError
        If an argument has the wrong type.
    ValueError, DimensionError
        If ``sysd`` is continuous-time, A or B has the wrong shape, or
        ``nodes`` are not distinct follower indices.

    Notes
    -----
    Measured with the gains of eq. (47) at 0.1 s.  ZOH
    (:func:`formctl.discretization.discretize`): spectral radius 0.97512
    (star topology), 0.97518 (Fig. 1b, all followers; grounded-Laplacian
    eigenvalues 1, 2, 4) and 0.97518 (known-node subsystems of followers 2
    and 3, ``L_S`` eigenvalues (5 -+ sqrt 5)/2; follower 1's is the whole
    network).  Forward Euler (``A = I + A_c dt``, ``B = B_c dt``): 1.0609
    (star), 1.1619 (Fig. 1b) and 1.1495 (followers 2 and 3), i.e. an
    unstable rollout.  This is why the
    model must be the ZOH discretisation (Section 6.1, Matlab ``c2d``).

    Examples
    --------
    >>> from formctl.discretization import discretize
    >>> from formctl.models import horizontal
    >>> sysd = discretize(horizontal(), 0.1)
    >>> rho = spectral_radius(Topology.paper(), sysd, ConsensusGains())
    >>> round(rho, 4)
    0.9752
    """
    topology = _check_topology(topology)
    A, B = _model_matrices(sysd)
    gains = _check_gains(gains)
    idx = _check_nodes(topology, nodes)
    L = coupling_matrix(topology, scaling, sysd=(A, B), gains=gains)[np.ix_(idx, idx)]
    return np.kron(np.eye(len(idx)), A) - np.kron(L, B @ gains.matrix)


def spectral_radius(
    topology: Topology,
    sysd: Any,
    gains: ConsensusGains,
    nodes: Sequence[int] | None = None,
    *,
    scaling: str = "paper",
) -> float:
    """Largest eigenvalue modulus of :func:`closed_loop_matrix` (< 1: errors decay)."""
    M = closed_loop_matrix(topology, sysd, gains, nodes, scaling=scaling)
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def coupling_radius(sysd: Any, gains: ConsensusGains) -> float:
    r"""Largest ``r`` for which every ``A - lambda B K_c`` with ``|lambda - 1| < r`` is stable.

    With ``A_0 = A - B K_c`` (one follower hearing only the leader) and
    ``lambda = 1 + delta``, the rollout of a mode is
    ``x+ = A_0 x - delta B K_c x``: the loop ``A_0`` closed through the complex
    scalar ``-delta`` from ``w = K_c x`` back to the input.  By the small-gain
    theorem (exact for a complex scalar on a SISO loop; the two axes of the
    normalised model are identical and decoupled) it is stable for every
    ``|delta| < 1 / ||T||_inf`` with ``T(z) = K_c (z I - A_0)^{-1} B``.

    Parameters
    ----------
    sysd : control.StateSpace or (A, B)
        The discrete normalised model (8 states, 2 inputs).
    gains : ConsensusGains

    Returns
    -------
    float
        ``1 / ||T||_inf`` (python-control's :func:`control.norm`), or 0 when
        ``A_0`` itself is not stable (no neighbourhood of ``lambda = 1`` is).

    Examples
    --------
    >>> from formctl.discretization import discretize
    >>> from formctl.models import horizontal
    >>> round(coupling_radius(discretize(horizontal(), 0.1), ConsensusGains()), 3)
    0.177
    """
    A, B = _model_matrices(sysd)
    return _coupling_radius(A.tobytes(), B.tobytes(), _check_gains(gains).beta)


@functools.lru_cache(maxsize=32)
def _coupling_radius(a: bytes, b: bytes, beta: tuple[float, ...]) -> float:
    import control as ct  # lazy: `import formctl` stays free of python-control (~1.4 s)

    A = np.frombuffer(a).reshape(N_STATES, N_STATES)
    B = np.frombuffer(b).reshape(N_STATES, N_INPUTS)
    K = ConsensusGains(beta).matrix
    A0 = A - B @ K
    if np.max(np.abs(np.linalg.eigvals(A0))) >= 1.0:
        return 0.0
    # Any positive dt marks the system discrete; the norm does not depend on it.
    norm = float(ct.norm(ct.ss(A0, B, K, np.zeros((N_INPUTS, N_INPUTS)), True), p="inf"))
    return 1.0 / norm


def coupling_matrix(
    topology: Topology,
    scaling: str = "paper",
    *,
    sysd: Any = None,
    gains: ConsensusGains | None = None,
) -> np.ndarray:
    r"""The weighted grounded Laplacian ``L_w`` of eq. (15): ``u = -(L_w (x) K_c) e``.

    ``"paper"``
        Eq. (15) as printed: every link weighs 1, ``L_w = D - A_ff``
        (:attr:`Topology.laplacian`).  A follower hearing ``d`` nodes has
        gain ``d beta``, and the rollout is stable only while every
        eigenvalue of ``L_w`` lies in the stable set of ``A - lambda B K_c``
        (eq. (47)'s gains at 0.1 s: real ``lambda`` in about (0.27, 4.1), and
        complex ones within a few degrees of the real axis), which a two-way
        ring of five followers (eigenvalues up to 4.6) already leaves.
    ``"normalised"``
        A follower with follower in-neighbours gives its leader link the
        weight ``1 - r`` and each of its ``d_i`` follower links ``r / d_i``
        (its in-degree among followers); a follower that hears only the leader
        keeps weight 1.  Every row of ``L_w`` then has diagonal 1 and
        off-diagonal absolute sum ``r`` (followers that hear the leader), so by
        Gershgorin every eigenvalue of ``L_w``, and of each of its principal
        submatrices (a follower's rollout), lies in the disc
        ``|lambda - 1| <= r``.  Where all follower links are two-way, ``L_w``
        is similar to the symmetric ``I - r D^{-1/2} A_ff D^{-1/2}``: its
        eigenvalues are real, in ``[1 - r, 1 + r]``, and ``r`` =
        :data:`SYMMETRIC_COUPLING` (1/2: ``[0.5, 1.5]``, inside eq. (47)'s
        real stable interval).  Otherwise ``r`` is
        :data:`DIRECTED_COUPLING_MARGIN` times :func:`coupling_radius` (0.16
        for eq. (47)), so the disc lies where the small-gain theorem proves
        stability.  Either way the rollout is stable for every topology of any
        size in which each follower hears the leader; the decisive check at
        build time is still :func:`rollout_radii`.

    Parameters
    ----------
    topology : Topology
    scaling : {"paper", "normalised"}, default "paper"
    sysd : control.StateSpace or (A, B), optional
        The discrete normalised model; needed by ``"normalised"`` on a graph
        with one-way follower links.
    gains : ConsensusGains, optional
        As ``sysd``.

    Returns
    -------
    numpy.ndarray, shape (N_F, N_F)
        A new array.

    Raises
    ------
    ValueError
        If ``scaling`` is unknown, or ``sysd``/``gains`` are missing where needed.

    References
    ----------
    J. A. Fax and R. M. Murray, "Information flow and cooperative control of
    vehicle formations", IEEE TAC 49(9), 2004 (formation stability from the
    eigenvalues of the normalised Laplacian).

    Examples
    --------
    >>> ring = Topology.from_edges(
    ...     3, [(i, 3) for i in range(3)] + [(0, 1), (1, 0), (1, 2), (2, 1), (2, 0), (0, 2)]
    ... )
    >>> coupling_matrix(ring, "normalised").tolist()[0]
    [1.0, -0.25, -0.25]
    """
    topology = _check_topology(topology)
    if scaling not in GAIN_SCALINGS:
        raise ValueError(f"scaling must be one of {GAIN_SCALINGS}, got {scaling!r}")
    L = np.array(topology.laplacian, dtype=float)
    if scaling == "paper":
        return L
    n_f = topology.n_followers
    a_ff = topology.adjacency[:n_f, :n_f]
    if np.array_equal(a_ff, a_ff.T):
        r = SYMMETRIC_COUPLING
    else:
        if sysd is None or gains is None:
            raise ValueError(
                "scaling 'normalised' on a topology with one-way follower links needs "
                "sysd and gains (its coupling radius comes from them)"
            )
        r = min(SYMMETRIC_COUPLING, DIRECTED_COUPLING_MARGIN * coupling_radius(sysd, gains))
    degree = a_ff.sum(axis=1)
    hears_leader = topology.adjacency[:n_f, n_f] > 0
    out = np.eye(n_f)
    for i in range(n_f):
        if degree[i] == 0:
            continue
        share = r if hears_leader[i] else 1.0
        out[i] -= share * a_ff[i] / degree[i]
    return out


def rollout_radii(
    topology: Topology,
    sysd: Any,
    gains: ConsensusGains,
    *,
    scaling: str = "paper",
    followers: Sequence[int] | None = None,
) -> dict[int, float]:
    """Spectral radius of each follower's own rollout (its known nodes), ``{i: rho}``.

    Follower ``i`` rolls eq. (15) out over ``topology.known_nodes(i)`` only
    (:class:`ConsensusRollout`), so its flight path converges when the
    principal subsystem on those nodes is stable: ``rho < 1``.

    Examples
    --------
    >>> from formctl.discretization import discretize
    >>> from formctl.models import horizontal
    >>> radii = rollout_radii(Topology.paper(), discretize(horizontal(), 0.1), ConsensusGains())
    >>> [round(r, 4) for r in radii.values()]
    [0.9752, 0.9752, 0.9752]
    """
    topology = _check_topology(topology)
    idx = _check_nodes(topology, followers, "followers")
    return {
        i: spectral_radius(topology, sysd, gains, topology.known_nodes(i), scaling=scaling)
        for i in idx
    }


def rollout_stable(
    topology: Topology, sysd: Any, gains: ConsensusGains, *, scaling: str = "paper"
) -> bool:
    """True when every follower's rollout is stable (:func:`rollout_radii` all < 1)."""
    radii = rollout_radii(topology, sysd, gains, scaling=scaling)
    return all(r < 1.0 for r in radii.values())


class ConsensusRollout:
    """The follower's flight-path generator (Consensus Algorithm of Fig. 11).

    Follower ``i`` knows its own state, the states of its follower
    in-neighbours and the desired trajectories of all of them
    (``topology.known_nodes(i)``, Section 5.2 / Fig. 11).  For every known node
    ``j`` it rolls eq. (15) forward over the horizon on the model ``sysd``:

    .. math::

        s_j(k+1) &= A s_j(k) + B u_j(k), \\\\
        u_j(k) &= -K_c \\sum_l w_{jl} \\left[(s_j - d_j)(k) - (s_l - d_l)(k)\\right],

    ``k = 0 .. N-1``, and returns ``s_i(0..N)``, the reference of its MPC.

    Parameters
    ----------
    topology : Topology
    sysd : control.StateSpace or (A, B)
        The normalised horizontal model of eq. (44) discretised with ZOH at
        0.1 s (Section 6.1), A (8, 8), B (8, 2); see
        :func:`closed_loop_matrix` for why not forward Euler.
    gains : ConsensusGains
        ``beta`` of eq. (47).
    horizon : int
        Number of steps ``N`` >= 1; trajectories have ``N + 1`` samples.
    followers : sequence of int, optional
        The followers whose rollouts are prepared, default all; a follower's
        own controller needs only its own.
    scaling : {"paper", "normalised"}, default "paper"
        Link weights of eq. (15), :func:`coupling_matrix`.
    on_unstable : {"raise", "warn"}, default "raise"
        What a prepared follower's unstable rollout (spectral radius >= 1)
        does: a :class:`TopologyError` that names the follower, its radius and
        the remedies, or an :class:`UnstableRolloutWarning` (for studies of
        gains, where a diverging flight path is the object of study).

    Raises
    ------
    TypeError, ValueError, DimensionError
        As :func:`closed_loop_matrix`, if ``horizon`` is not an integer >= 1,
        or if ``followers`` are not distinct follower indices.
    TopologyError
        With ``on_unstable="raise"``, if a prepared follower's rollout is unstable.

    Notes
    -----
    Decisions where the paper is silent:

    * The leader's error ``s_L - d_L`` is zero: the desired trajectories are
      built from the leader's own prediction (Section 5.1.1), and the leader
      sends no state to the followers (Section 2).
    * A known neighbour's in-neighbour that follower ``i`` does not know (for
      follower 2, follower 1's edge from follower 3) is taken to be on its
      desired trajectory (error zero), but the edge is kept, so every known
      node keeps its degree (gain) in the full network.
    * ``d_j(N)``, the last desired sample, does not enter the flight path
      (inputs act on ``k = 0 .. N-1``); it is accepted so that the same
      ``(N+1, 8)`` trajectory feeds the MPC.

    Because the law is linear, the map from (stacked current states, stacked
    desired trajectories) to follower ``i``'s flight path is built once here
    and :meth:`flight_path` is two matrix-vector products.  For ``n`` known
    nodes the map holds ``64 n (N+1)^2`` floats (about 1.6 MB for ``n = 3``,
    ``N = 30``); :meth:`flight_paths` (all known nodes, an auxiliary output)
    runs the stacked recursion instead, which needs only ``(8 n)^2`` floats.

    Examples
    --------
    >>> import numpy as np
    >>> from formctl.discretization import discretize
    >>> from formctl.models import horizontal
    >>> roll = ConsensusRollout(
    ...     Topology.star(1), discretize(horizontal(), 0.1), ConsensusGains(), 20
    ... )
    >>> path = roll.flight_path(0, np.zeros((1, 8)), np.ones((1, 21, 8)))
    >>> path.shape
    (21, 8)
    """

    def __init__(
        self,
        topology: Topology,
        sysd: Any,
        gains: ConsensusGains,
        horizon: int,
        *,
        followers: Sequence[int] | None = None,
        scaling: str = "paper",
        on_unstable: str = "raise",
    ) -> None:
        self._topology = _check_topology(topology)
        self._A, self._B = (_readonly(m.copy()) for m in _model_matrices(sysd))
        self._gains = _check_gains(gains)
        self._N = as_positive_int("horizon", horizon)
        if on_unstable not in ("raise", "warn"):
            raise ValueError(f"on_unstable must be 'raise' or 'warn', got {on_unstable!r}")
        if scaling not in GAIN_SCALINGS:
            raise ValueError(f"scaling must be one of {GAIN_SCALINGS}, got {scaling!r}")
        self._scaling = scaling
        self._L = _readonly(
            coupling_matrix(topology, scaling, sysd=(self._A, self._B), gains=self._gains)
        )
        prepared = _check_nodes(topology, followers, "followers")
        self._plans = {i: self._plan(i) for i in prepared}
        self._check_stability(on_unstable)

    def _check_stability(self, on_unstable: str) -> None:
        for i, plan in self._plans.items():
            rho = float(np.max(np.abs(np.linalg.eigvals(plan.M))))
            if rho < 1.0:
                continue
            what = (
                f"the consensus rollout of follower {i + 1} (node {i}) is unstable: spectral "
                f"radius {rho:.4f} >= 1 with gains {self._gains.beta}, gain scaling "
                f"{self._scaling!r} and known nodes {plan.nodes}; its flight path diverges "
                "over the horizon"
            )
            if on_unstable == "warn":
                warnings.warn(what, UnstableRolloutWarning, stacklevel=3)
                continue
            remedy = (
                "use gain scaling 'normalised' (followers.gain_scaling), which is stable "
                "on every topology where each follower hears the leader, or smaller gains"
                if self._scaling == "paper"
                else "use smaller gains or a topology in which every follower hears the leader"
            )
            raise TopologyError(f"{what}; {remedy}")

    def spectral_radius(self, i: int) -> float:
        """Spectral radius of follower ``i``'s one-step rollout matrix (stable below 1)."""
        plan = self._plans[_node_index("i", i, self._topology.n_followers - 1)]
        return float(np.max(np.abs(np.linalg.eigvals(plan.M))))

    def _plan(self, i: int) -> _Plan:
        nodes = self._topology.known_nodes(i)
        N, ns = self._N, N_STATES
        L = self._L[np.ix_(nodes, nodes)]
        M = np.kron(np.eye(len(nodes)), self._A) - np.kron(L, self._B @ self._gains.matrix)
        G = np.kron(L, self._B @ self._gains.matrix)
        width = len(nodes) * ns
        # Stacked: S(k) = M^k S(0) + sum_{t<k} M^(k-1-t) G D(t); node i is rows 0:8.
        R = np.empty((N + 1, ns, width))
        R[0] = np.eye(ns, width)
        for k in range(N):
            R[k + 1] = R[k] @ M
        RG = R[:N] @ G
        # Built time-major, [t, node, state]; stored node-major over all N + 1
        # samples, [node, t, state], so the per-step input is desired.reshape(-1)
        # as given (no transpose, no copy); d(N) gets zero weight.
        n = len(nodes)
        Psi = np.zeros((N + 1, ns, N + 1, width))
        for k in range(1, N + 1):
            Psi[k, :, :k] = RG[k - 1 :: -1].transpose(1, 0, 2)
        Psi = Psi.reshape((N + 1) * ns, N + 1, n, ns).transpose(0, 2, 1, 3)
        return _Plan(
            nodes=nodes,
            L=_readonly(L),
            M=_readonly(M),
            G=_readonly(G),
            Phi=_readonly(R.reshape((N + 1) * ns, width)),
            Psi=_readonly(np.ascontiguousarray(Psi).reshape((N + 1) * ns, n * (N + 1) * ns)),
        )

    @property
    def topology(self) -> Topology:
        """The communication graph."""
        return self._topology

    @property
    def gains(self) -> ConsensusGains:
        """The gains ``beta`` of eq. (15)."""
        return self._gains

    @property
    def horizon(self) -> int:
        """Number of steps ``N``; paths have ``N + 1`` samples."""
        return self._N

    @property
    def scaling(self) -> str:
        """The link weights of eq. (15), :func:`coupling_matrix`."""
        return self._scaling

    @property
    def A(self) -> np.ndarray:
        """State matrix of the discrete model, (8, 8), read-only."""
        return self._A

    @property
    def B(self) -> np.ndarray:
        """Input matrix of the discrete model, (8, 2), read-only."""
        return self._B

    @property
    def followers(self) -> tuple[int, ...]:
        """The followers whose rollouts are prepared."""
        return tuple(self._plans)

    def known_nodes(self, i: int) -> tuple[int, ...]:
        """Nodes of follower ``i``'s rollout, in the order of the stacked arguments."""
        return self._topology.known_nodes(i)

    def _inputs(self, i: Any, states: Any, desired: Any) -> tuple[_Plan, np.ndarray, np.ndarray]:
        """The plan of ``i``, ``S(0)`` (8 n,) and the desired trajectories (n, N+1, 8)."""
        i = _node_index("i", i, self._topology.n_followers - 1)
        if i not in self._plans:
            raise ValueError(f"i must be one of the prepared followers {self.followers}, got {i}")
        plan = self._plans[i]
        n, N = len(plan.nodes), self._N
        s = _stack("states", states, plan.nodes, (N_STATES,))
        d = _stack("desired", desired, plan.nodes, (N + 1, N_STATES))
        return plan, s.reshape(n * N_STATES), d

    def flight_path(self, i: int, states: Any, desired: Any) -> np.ndarray:
        """Flight path of follower ``i`` over the horizon, the MPC reference of Fig. 11.

        Parameters
        ----------
        i : int
            Follower index ``0 .. N_F - 1`` (one of :attr:`followers`).
        states : array_like (n, 8) or mapping node -> (8,)
            Current normalised states (eq. 43) of ``known_nodes(i)``: an array
            in that order, or a mapping holding at least those nodes (other
            entries are ignored, so one mapping of all followers serves all).
        desired : array_like (n, N+1, 8) or mapping node -> (N+1, 8)
            Desired normalised trajectories of the same nodes, e.g. from
            :func:`formctl.fdm.horizontal_desired_states`.

        Returns
        -------
        numpy.ndarray, shape (N+1, 8)
            ``s_i(0)`` (the state of ``i``) through ``s_i(N)``.

        Raises
        ------
        ValueError
            If ``i`` is not a prepared follower or a mapping lacks a known node.
        DimensionError, NonFiniteError, TypeError
            If ``states`` or ``desired`` has the wrong shape, is not finite or
            not numeric, or ``i`` is not an integer.
        """
        plan, s, d = self._inputs(i, states, desired)
        return (plan.Phi @ s + plan.Psi @ d.reshape(-1)).reshape(self._N + 1, N_STATES)

    def flight_paths(self, i: int, states: Any, desired: Any) -> np.ndarray:
        """Flight paths of all of follower ``i``'s known nodes, (n, N+1, 8).

        In the order of ``known_nodes(i)``, so ``[0]`` is :meth:`flight_path`.
        Section 2: they are computed, only follower ``i``'s own is used.
        Arguments and errors as :meth:`flight_path`.
        """
        plan, s, d = self._inputs(i, states, desired)
        # Time-major D(0..N-1), (N, 8 n), for the stacked recursion.
        d = d[:, : self._N].transpose(1, 0, 2).reshape(self._N, -1)
        drive = d @ plan.G.T
        S = np.empty((self._N + 1, s.size))
        S[0] = s
        for k in range(self._N):
            S[k + 1] = plan.M @ S[k] + drive[k]
        return S.reshape(self._N + 1, len(plan.nodes), N_STATES).transpose(1, 0, 2)


@dataclass(frozen=True)
class _Plan:
    """Per-follower constants: stacked one-step maps and the flight-path maps.

    ``L`` is the coupling matrix of eq. (15) between the known nodes (``G = L
    kron B K_c``).
    """

    nodes: tuple[int, ...]
    L: np.ndarray
    M: np.ndarray
    G: np.ndarray
    Phi: np.ndarray
    Psi: np.ndarray


def _stack(name: str, value: Any, nodes: tuple[int, ...], shape: tuple[int, ...]) -> np.ndarray:
    """Per-node data as an array (n, *shape) in the order of ``nodes``."""
    if isinstance(value, Mapping):
        missing = [j for j in nodes if j not in value]
        if missing:
            raise ValueError(f"{name} must hold nodes {list(nodes)}, missing {missing}")
        return np.stack([as_array(f"{name}[{j}]", value[j], shape=shape) for j in nodes])
    return as_array(name, value, shape=(len(nodes), *shape))
