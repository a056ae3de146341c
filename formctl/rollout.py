"""The followers' flight-path generator: eq. (15) rolled forward over the horizon (Fig. 11).

Follower ``i`` of Section 5.2.1 knows its own state, the states of its
follower in-neighbours and the desired trajectories of all of them
(:meth:`formctl.topology.Topology.known_nodes`).  It rolls the consensus law of
eq. (15) forward over the prediction horizon on the normalised discrete model
of eq. (44); its own rolled-out states are its *flight path*, the reference
its MPC then tracks.

The law is linear, so each follower's flight path is a fixed linear map of its
known nodes' current states and desired trajectories, built once
(:class:`RolloutPlan`).  :class:`ConsensusRollout` is the rollout of one
graph; :class:`FleetRollouts` applies the maps of many followers at once,
followers with equal matrices in one product: a formation of a hundred is a
few matrix products per control period.

References
----------
The paper, Section 4.1 (eq. 15), Section 5.2.1 (eqs. 41-42), Section 6.2
(Fig. 11).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array, as_positive_int, read_only

from .consensus import (
    GAIN_SCALINGS,
    N_STATES,
    ConsensusGains,
    UnstableRolloutWarning,
    coupling_matrix,
    model_matrices,
)
from .exceptions import TopologyError
from .topology import Topology

if TYPE_CHECKING:
    import control as ct

__all__ = ["ConsensusRollout", "FleetRollouts", "RolloutPlan"]


@dataclass(frozen=True)
class RolloutPlan:
    """One follower's rollout of eq. (15) as fixed maps (:meth:`ConsensusRollout.plan`).

    With ``S(k)`` the stacked states of the follower's known nodes (itself
    first) and ``D(k)`` their desired states, eq. (15) on the model gives
    ``S(k+1) = M S(k) + G D(k)``, ``G = L kron B K_c``.  The desired states
    enter only through ``K_c d_j(k)``, two numbers per node and step, so the
    follower's own rows ``s_i(0..N)`` are

    .. math::

        s_i = \\Phi\\, S(0) + \\Gamma\\, V, \\qquad
        V = (K_c\\, d_j(t))_{j,\\ t < N} \\ \\text{(node-major)}.

    Parameters
    ----------
    nodes : tuple of int
        The known nodes, the follower first.
    L : numpy.ndarray, shape (n, n)
        The coupling matrix of eq. (15) between them.
    M, G : numpy.ndarray, shape (8 n, 8 n)
        The one-step maps above.
    Phi : numpy.ndarray, shape (8 (N+1), 8 n)
        The flight path's response to the current states.
    Gamma : numpy.ndarray, shape (8 (N+1), 2 n N)
        Its response to the nodes' ``K_c d_j(t)``.
    """

    nodes: tuple[int, ...]
    L: NDArray[np.float64]
    M: NDArray[np.float64]
    G: NDArray[np.float64]
    Phi: NDArray[np.float64]
    Gamma: NDArray[np.float64]

    @property
    def spectral_radius(self) -> float:
        """Largest eigenvalue modulus of ``M`` (the rollout converges below 1)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.M))))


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
        The communication graph.
    sysd : control.StateSpace or (A, B)
        The normalised horizontal model of eq. (44) discretised with ZOH at
        0.1 s (Section 6.1), A (8, 8), B (8, 2); see
        :func:`formctl.consensus.closed_loop_matrix` for why not forward Euler.
    gains : ConsensusGains
        ``beta`` of eq. (47).
    horizon : int
        Number of steps ``N`` >= 1; trajectories have ``N + 1`` samples.
    followers : sequence of int, optional
        The followers whose rollouts are prepared, default all; a follower's
        own controller needs only its own.
    scaling : {"paper", "normalised"}, default "paper"
        Link weights of eq. (15), :func:`formctl.consensus.coupling_matrix`.
    on_unstable : {"raise", "warn"}, default "raise"
        What a prepared follower's unstable rollout (spectral radius >= 1)
        does: a :class:`TopologyError` that names the follower, its radius and
        the remedies, or an :class:`formctl.consensus.UnstableRolloutWarning`
        (for studies of gains, where a diverging flight path is the object of
        study).

    Raises
    ------
    TypeError, ValueError, DimensionError
        As :func:`formctl.consensus.closed_loop_matrix`, if ``horizon`` is not
        an integer >= 1, or if ``followers`` are not distinct follower indices.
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

    The map of each prepared follower (:class:`RolloutPlan`) holds
    ``16 n^2 N (N+1)`` floats for ``n`` known nodes (about 0.5 MB for
    ``n = 3``, ``N = 30``); :meth:`flight_paths` (all known nodes, an
    auxiliary output) runs the stacked recursion instead.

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
        sysd: ct.StateSpace | Sequence[ArrayLike],
        gains: ConsensusGains,
        horizon: int,
        *,
        followers: Sequence[int] | None = None,
        scaling: str = "paper",
        on_unstable: str = "raise",
    ) -> None:
        if not isinstance(topology, Topology):
            raise TypeError(f"topology must be a Topology, got {type(topology).__name__}")
        if not isinstance(gains, ConsensusGains):
            raise TypeError(f"gains must be a ConsensusGains, got {type(gains).__name__}")
        self._topology = topology
        self._A, self._B = (read_only(m.copy()) for m in model_matrices(sysd))
        self._gains = gains
        self._N = as_positive_int("horizon", horizon)
        if on_unstable not in ("raise", "warn"):
            raise ValueError(f"on_unstable must be 'raise' or 'warn', got {on_unstable!r}")
        if scaling not in GAIN_SCALINGS:
            raise ValueError(f"scaling must be one of {GAIN_SCALINGS}, got {scaling!r}")
        self._scaling = scaling
        self._L = read_only(
            coupling_matrix(topology, scaling, sysd=(self._A, self._B), gains=self._gains)
        )
        prepared = topology.followers(followers, "followers")
        self._plans = {i: self._plan(i) for i in prepared}
        self._check_stability(on_unstable)

    def _check_stability(self, on_unstable: str) -> None:
        for i, plan in self._plans.items():
            rho = plan.spectral_radius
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
        """Spectral radius of follower ``i``'s one-step rollout matrix (stable below 1).

        Parameters
        ----------
        i : int
            A prepared follower.

        Returns
        -------
        float
        """
        return self.plan(i).spectral_radius

    def plan(self, i: int) -> RolloutPlan:
        """Follower ``i``'s rollout maps (read-only).

        Parameters
        ----------
        i : int
            A prepared follower (:attr:`followers`).

        Returns
        -------
        RolloutPlan

        Raises
        ------
        TypeError, ValueError
            If ``i`` is not a prepared follower index.
        """
        i = self._topology.follower("i", i)
        if i not in self._plans:
            raise ValueError(f"i must be one of the prepared followers {self.followers}, got {i}")
        return self._plans[i]

    def _plan(self, i: int) -> RolloutPlan:
        nodes = self._topology.known_nodes(i)
        N, ns, n = self._N, N_STATES, len(nodes)
        L = self._L[np.ix_(nodes, nodes)]
        LB = np.kron(L, self._B)
        G = np.kron(L, self._B @ self._gains.matrix)
        M = np.kron(np.eye(n), self._A) - G
        # Stacked: S(k) = M^k S(0) + sum_{t<k} M^(k-1-t) G D(t); node i is rows 0:8.
        R = np.empty((N + 1, ns, n * ns))
        R[0] = np.eye(ns, n * ns)
        for k in range(N):
            R[k + 1] = R[k] @ M
        # Gamma, row block k, column block (node j, t): own rows of M^(k-1-t) (L kron B).
        RB = (R[:N] @ LB).reshape(N, ns, n, -1)  # (N, 8, n, 2)
        gamma = np.zeros((N + 1, ns, n, N, self._B.shape[1]))
        for k in range(1, N + 1):
            gamma[k, :, :, :k] = RB[k - 1 :: -1].transpose(1, 2, 0, 3)
        return RolloutPlan(
            nodes=nodes,
            L=read_only(L),
            M=read_only(M),
            G=read_only(G),
            Phi=read_only(R.reshape((N + 1) * ns, n * ns)),
            Gamma=read_only(gamma.reshape((N + 1) * ns, n * N * self._B.shape[1])),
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
        """The link weights of eq. (15), :func:`formctl.consensus.coupling_matrix`."""
        return self._scaling

    @property
    def A(self) -> NDArray[np.float64]:
        """State matrix of the discrete model, (8, 8), read-only."""
        return self._A

    @property
    def B(self) -> NDArray[np.float64]:
        """Input matrix of the discrete model, (8, 2), read-only."""
        return self._B

    @property
    def followers(self) -> tuple[int, ...]:
        """The followers whose rollouts are prepared."""
        return tuple(self._plans)

    def known_nodes(self, i: int) -> tuple[int, ...]:
        """Nodes of follower ``i``'s rollout, in the order of the stacked arguments.

        Parameters
        ----------
        i : int
            A follower index.

        Returns
        -------
        tuple of int
        """
        return self._topology.known_nodes(i)

    def _inputs(
        self,
        i: int,
        states: ArrayLike | Mapping[int, ArrayLike],
        desired: ArrayLike | Mapping[int, ArrayLike],
    ) -> tuple[RolloutPlan, NDArray[np.float64], NDArray[np.float64]]:
        """The plan of ``i``, ``S(0)`` (8 n,) and the desired trajectories (n, N+1, 8)."""
        plan = self.plan(i)
        n, N = len(plan.nodes), self._N
        s = _stack("states", states, plan.nodes, (N_STATES,))
        d = _stack("desired", desired, plan.nodes, (N + 1, N_STATES))
        return plan, s.reshape(n * N_STATES), d

    def flight_path(
        self,
        i: int,
        states: ArrayLike | Mapping[int, ArrayLike],
        desired: ArrayLike | Mapping[int, ArrayLike],
    ) -> NDArray[np.float64]:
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
        drive = d[:, : self._N] @ self._gains.matrix.T  # (n, N, 2): K_c d_j(t)
        path = _paths(plan.Phi.T, plan.Gamma.T, s[None, :], drive.reshape(1, -1))
        return path.reshape(self._N + 1, N_STATES)

    def flight_paths(
        self,
        i: int,
        states: ArrayLike | Mapping[int, ArrayLike],
        desired: ArrayLike | Mapping[int, ArrayLike],
    ) -> NDArray[np.float64]:
        """Flight paths of all of follower ``i``'s known nodes, (n, N+1, 8).

        In the order of ``known_nodes(i)``, so ``[0]`` is :meth:`flight_path`.
        Section 2: they are computed, only follower ``i``'s own is used.

        Parameters
        ----------
        i : int
            As :meth:`flight_path`.
        states : array_like (n, 8) or mapping node -> (8,)
            As :meth:`flight_path`.
        desired : array_like (n, N+1, 8) or mapping node -> (N+1, 8)
            As :meth:`flight_path`.

        Returns
        -------
        numpy.ndarray, shape (n, N+1, 8)

        Raises
        ------
        ValueError, DimensionError, NonFiniteError, TypeError
            As :meth:`flight_path`.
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


def _paths(
    phi_t: NDArray[np.float64],
    gamma_t: NDArray[np.float64],
    s0: NDArray[np.float64],
    drive: NDArray[np.float64],
) -> NDArray[np.float64]:
    """``Phi S(0) + Gamma V`` for ``g`` followers of equal maps: (g, 8 (N+1)).

    ``s0`` (g, 8 n) and ``drive`` (g, 2 n N) are their stacked known nodes' states
    and ``K_c d_j(t)``; ``phi_t``, ``gamma_t`` the transposed maps.
    """
    path = s0 @ phi_t
    path += drive @ gamma_t
    return path


def _stack(
    name: str,
    value: ArrayLike | Mapping[int, ArrayLike],
    nodes: tuple[int, ...],
    shape: tuple[int, ...],
) -> NDArray[np.float64]:
    """Per-node data as an array (n, *shape) in the order of ``nodes``."""
    if isinstance(value, Mapping):
        missing = [j for j in nodes if j not in value]
        if missing:
            raise ValueError(f"{name} must hold nodes {list(nodes)}, missing {missing}")
        return np.stack([as_array(f"{name}[{j}]", value[j], shape=shape) for j in nodes])
    return as_array(name, value, shape=(len(nodes), *shape))


class FleetRollouts:
    """Many followers' flight paths at once: the rollouts of one graph, grouped.

    The followers ``rows`` (node numbers, in the order of their rows) each
    read their known nodes' states and desired states from stacked *row
    arrays*: follower after follower, each follower's known nodes in the order
    of :meth:`Topology.known_nodes` (itself first), :attr:`offsets` saying
    where each follower's rows start.  Followers whose maps are equal (the same
    number of known nodes and the same coupling) are one group and one pair of
    matrix products (:class:`RolloutPlan`).

    Parameters
    ----------
    rollout : ConsensusRollout
        The rollout of the graph, prepared for every follower of ``rows``.
    rows : sequence of int
        The followers, distinct.

    Raises
    ------
    ValueError
        If a follower of ``rows`` is not prepared by ``rollout``.
    """

    def __init__(self, rollout: ConsensusRollout, rows: Sequence[int]) -> None:
        if not isinstance(rollout, ConsensusRollout):
            raise TypeError(f"rollout must be a ConsensusRollout, got {type(rollout).__name__}")
        self.rollout = rollout
        plans = [rollout.plan(i) for i in rollout.topology.followers(rows, "rows")]
        sizes = np.array([len(p.nodes) for p in plans])
        #: Where each follower's rows start in the row arrays, and their total (last).
        self.offsets = np.concatenate([[0], np.cumsum(sizes)])
        #: The known node of every row, and the follower row (0 .. F-1) it belongs to.
        self.nodes = np.array([j for p in plans for j in p.nodes], dtype=int)
        self.owner = np.repeat(np.arange(len(plans)), sizes)
        groups: dict[bytes, list[int]] = {}
        for f, plan in enumerate(plans):
            key = len(plan.nodes).to_bytes(4, "little") + plan.L.tobytes()
            groups.setdefault(key, []).append(f)
        self._gain_t = rollout.gains.matrix.T.copy()
        N = rollout.horizon
        #: Per group: its followers and their rows (slices where they are consecutive,
        #: as they are unless the graph interleaves them), Phi^T and Gamma^T.  Gamma^T
        #: has zero rows for the drive of the last sample, so the drive of every row's
        #: N + 1 samples enters as it is, (n (N+1) 2) per follower, without a copy.
        self._groups: list[tuple[Any, Any, NDArray[np.float64], NDArray[np.float64]]] = []
        for members in groups.values():
            plan = plans[members[0]]
            n = len(plan.nodes)
            index = np.array([self.offsets[f] + np.arange(n) for f in members])
            gamma = plan.Gamma.T.reshape(n, N, 2, -1)
            padded = np.zeros((n, N + 1, 2, gamma.shape[-1]))
            padded[:, :N] = gamma
            if members == list(range(members[0], members[0] + len(members))):
                first, last = members[0], members[-1] + 1
                who: Any = slice(first, last)
                where: Any = slice(int(self.offsets[first]), int(self.offsets[last]))
            else:
                who, where = np.array(members), index
            self._groups.append(
                (who, where, plan.Phi.T.copy(), padded.reshape(n * (N + 1) * 2, -1))
            )

    def flight_paths(self, states: ArrayLike, desired: ArrayLike) -> NDArray[np.float64]:
        """Every follower's flight path (F, N+1, 8).

        Parameters
        ----------
        states : numpy.ndarray, shape (R, 8)
            The known nodes' current normalised states (eq. 43), in rows.
        desired : numpy.ndarray, shape (R, N+1, 8)
            Their desired states, in the same rows.

        Returns
        -------
        numpy.ndarray, shape (F, N+1, 8)
            A new array; follower row ``f``'s path in row ``f``.
        """
        s = np.asarray(states, dtype=float)
        d = np.asarray(desired, dtype=float)
        R, M = d.shape[0], self.rollout.horizon + 1
        drive = (d.reshape(R * M, N_STATES) @ self._gain_t).reshape(R, 2 * M)  # K_c d_j(t)
        out = np.empty((len(self.offsets) - 1, M * N_STATES))
        for who, where, phi_t, gamma_t in self._groups:
            if type(who) is slice:  # consecutive rows: views, and the products in place
                g = who.stop - who.start
                mine = out[who]
                np.matmul(s[where].reshape(g, -1), phi_t, out=mine)
                mine += drive[where].reshape(g, -1) @ gamma_t
            else:
                g = len(who)
                out[who] = _paths(
                    phi_t, gamma_t, s[where].reshape(g, -1), drive[where].reshape(g, -1)
                )
        return out.reshape(-1, M, N_STATES)
