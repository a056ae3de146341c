"""Distributed consensus control, eq. (15): its gains, link weights and stability.

Follower ``i`` of Section 5.2.1 / Fig. 11 rolls the consensus law of eq. (15)
forward over the prediction horizon on the normalised discrete model of
eq. (44) to obtain its *flight path* (:mod:`formctl.rollout`).  This module
holds the law's gains (:class:`ConsensusGains`, eq. 47), its link weights
(:func:`coupling_matrix`) and the stability of its rollouts
(:func:`closed_loop_matrix`, :func:`rollout_radii`, :func:`coupling_radius`);
the graph is :class:`formctl.topology.Topology` (importable from here too).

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
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_matrix, as_positive_scalar

from . import paper
from .topology import Topology

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "GAIN_SCALINGS",
    "ConsensusGains",
    "Topology",
    "UnstableRolloutWarning",
    "closed_loop_matrix",
    "coupling_matrix",
    "coupling_radius",
    "model_matrices",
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


@dataclass(frozen=True)
class ConsensusGains:
    """Gains ``(beta_1, beta_2, beta_3, beta_4)`` of eq. (15) on the blocks of eq. (41).

    Parameters
    ----------
    beta : tuple of 4 float, default (13, 30, 60, 5)
        Gains on the position [1/s^4], velocity [1/s^3], attitude [1/s^2] and
        body-rate [1/s] errors of the normalised state of eq. (43), each >= 0;
        the input is the normalised moment [m/s^4].  Default eq. (47)
        (:data:`formctl.paper.CONSENSUS_GAINS`).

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
    def matrix(self) -> NDArray[np.float64]:
        """``K_c = [b1 I2, b2 I2, b3 I2, b4 I2]``, (2, 8), a new array.

        Rows give ``[M~_theta, M~_phi]`` (pitch, roll commands, Section 5.2.1)
        from the state order of eq. (43) ``[x, y | u, v | th~, ph~ | q~, p~]``.
        """
        return np.kron(np.array([self.beta]), np.eye(N_INPUTS))


def model_matrices(
    model: ct.StateSpace | Sequence[ArrayLike],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(A, B)`` of the discrete normalised model of eq. (44), checked.

    Parameters
    ----------
    model : control.StateSpace or (A, B)
        The discrete-time model, or its matrices ``A`` (8, 8) and ``B`` (8, 2).

    Returns
    -------
    A : numpy.ndarray, shape (8, 8)
    B : numpy.ndarray, shape (8, 2)

    Raises
    ------
    TypeError
        If ``model`` is neither.
    ValueError, DimensionError
        If it is continuous-time or a matrix has the wrong shape.
    """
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


def _check_gains(gains: object) -> ConsensusGains:
    if not isinstance(gains, ConsensusGains):
        raise TypeError(f"gains must be a ConsensusGains, got {type(gains).__name__}")
    return gains


def _check_topology(topology: object) -> Topology:
    if not isinstance(topology, Topology):
        raise TypeError(f"topology must be a Topology, got {type(topology).__name__}")
    return topology


def closed_loop_matrix(
    topology: Topology,
    sysd: ct.StateSpace | Sequence[ArrayLike],
    gains: ConsensusGains,
    nodes: Sequence[int] | None = None,
    *,
    scaling: str = "paper",
) -> NDArray[np.float64]:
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
    A, B = model_matrices(sysd)
    gains = _check_gains(gains)
    idx = topology.followers(nodes)
    L = coupling_matrix(topology, scaling, sysd=(A, B), gains=gains)[np.ix_(idx, idx)]
    return np.kron(np.eye(len(idx)), A) - np.kron(L, B @ gains.matrix)


def spectral_radius(
    topology: Topology,
    sysd: ct.StateSpace | Sequence[ArrayLike],
    gains: ConsensusGains,
    nodes: Sequence[int] | None = None,
    *,
    scaling: str = "paper",
) -> float:
    r"""Largest eigenvalue modulus of :func:`closed_loop_matrix` (< 1: errors decay).

    .. math::

        \rho = \max_k |\lambda_k(I \otimes A - L_S \otimes B K_c)|,

    the spectral radius of the stacked error dynamics of eq. (15) on ``nodes``.
    The consensus errors of the rollout decay geometrically when ``rho < 1``.

    Parameters
    ----------
    topology : Topology
        The communication graph.
    sysd : control.StateSpace or (A, B)
        Discrete normalised model of eq. (44), A (8, 8), B (8, 2).
    gains : ConsensusGains
        ``beta_1 .. beta_4`` of eq. (47).
    nodes : sequence of int, optional
        Distinct follower indices, default all followers, as in
        :func:`closed_loop_matrix`.
    scaling : {"paper", "normalised"}, default "paper"
        Link weights, :func:`coupling_matrix`.

    Returns
    -------
    float
        ``rho`` >= 0 (dimensionless).

    Raises
    ------
    TypeError
        If an argument has the wrong type.
    ValueError, DimensionError
        As :func:`closed_loop_matrix`.
    """
    M = closed_loop_matrix(topology, sysd, gains, nodes, scaling=scaling)
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def coupling_radius(sysd: ct.StateSpace | Sequence[ArrayLike], gains: ConsensusGains) -> float:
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
    A, B = model_matrices(sysd)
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
    sysd: ct.StateSpace | Sequence[ArrayLike] | None = None,
    gains: ConsensusGains | None = None,
) -> NDArray[np.float64]:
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
    sysd: ct.StateSpace | Sequence[ArrayLike],
    gains: ConsensusGains,
    *,
    scaling: str = "paper",
    followers: Sequence[int] | None = None,
) -> dict[int, float]:
    """Spectral radius of each follower's own rollout (its known nodes), ``{i: rho}``.

    Follower ``i`` rolls eq. (15) out over ``topology.known_nodes(i)`` only
    (:class:`formctl.rollout.ConsensusRollout`), so its flight path converges
    when the principal subsystem on those nodes is stable: ``rho < 1``.

    Parameters
    ----------
    topology : Topology
        The communication graph.
    sysd : control.StateSpace or (A, B)
        Discrete normalised model of eq. (44), A (8, 8), B (8, 2).
    gains : ConsensusGains
        ``beta_1 .. beta_4`` of eq. (47).
    scaling : {"paper", "normalised"}, default "paper"
        Link weights, :func:`coupling_matrix`.
    followers : sequence of int, optional
        Distinct follower indices whose rollouts are measured, default all.

    Returns
    -------
    dict of int to float
        :func:`spectral_radius` of ``topology.known_nodes(i)`` for each
        follower ``i`` of ``followers``, in that order.

    Raises
    ------
    TypeError
        If an argument has the wrong type.
    ValueError, DimensionError
        If ``sysd`` is continuous-time, A or B has the wrong shape, or
        ``followers`` are not distinct follower indices.

    Examples
    --------
    >>> from formctl.discretization import discretize
    >>> from formctl.models import horizontal
    >>> radii = rollout_radii(Topology.paper(), discretize(horizontal(), 0.1), ConsensusGains())
    >>> [round(r, 4) for r in radii.values()]
    [0.9752, 0.9752, 0.9752]
    """
    topology = _check_topology(topology)
    idx = topology.followers(followers, "followers")
    return {
        i: spectral_radius(topology, sysd, gains, topology.known_nodes(i), scaling=scaling)
        for i in idx
    }


def rollout_stable(
    topology: Topology,
    sysd: ct.StateSpace | Sequence[ArrayLike],
    gains: ConsensusGains,
    *,
    scaling: str = "paper",
) -> bool:
    """True when every follower's rollout is stable (:func:`rollout_radii` all < 1).

    Parameters
    ----------
    topology : Topology
        The communication graph.
    sysd : control.StateSpace or (A, B)
        Discrete normalised model of eq. (44), A (8, 8), B (8, 2).
    gains : ConsensusGains
        ``beta_1 .. beta_4`` of eq. (47).
    scaling : {"paper", "normalised"}, default "paper"
        Link weights, :func:`coupling_matrix`.

    Returns
    -------
    bool
        Whether the rollout of eq. (15) of every follower over its known nodes
        has spectral radius < 1.

    Raises
    ------
    TypeError
        If an argument has the wrong type.
    ValueError, DimensionError
        If ``sysd`` is continuous-time or A or B has the wrong shape.

    Examples
    --------
    The paper's ZOH model at 0.1 s is stable on Fig. 1b, its forward-Euler
    discretisation is not (:func:`closed_loop_matrix`, Notes):

    >>> from formctl.discretization import discretize
    >>> from formctl.models import horizontal
    >>> c = horizontal()
    >>> euler = (np.eye(8) + 0.1 * c.A, 0.1 * c.B)
    >>> rollout_stable(Topology.paper(), discretize(c, 0.1), ConsensusGains())
    True
    >>> rollout_stable(Topology.paper(), euler, ConsensusGains())
    False
    """
    radii = rollout_radii(topology, sysd, gains, scaling=scaling)
    return all(r < 1.0 for r in radii.values())
