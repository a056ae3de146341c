"""The followers of one formation stepped together: Fig. 5 on stacked arrays.

:class:`~formctl.follower.FollowerStrategy` is one follower's block diagram,
written for one vehicle; a formation of a hundred runs it a hundred times per
control period, each call a few dozen small NumPy operations whose cost is
their Python overhead, not their arithmetic.  The followers of a formation
usually share one design (settings, parameters, gains), so every block of
their step is the *same* linear map applied to different data:

- eq. (40), FDM: one product for every follower's formation trajectory;
- eq. (15), the consensus rollouts: the flight paths of all followers with
  the same rollout matrices in one matrix product (a star topology: one
  group; in general one product per group of equal matrices);
- eq. (29), the closed-form MPC, and eq. (19), the LQT: one product of the
  gain with the stacked ``[x0; r]`` of every follower;
- the offset-free observers, the thrust, the yaw reference and the yaw PI:
  element-wise on stacked states.

With the closed form and a small fleet (up to :data:`COMPOSE_UP_TO`
followers), the chain from the leader's trajectories to every follower's
first controls is one map composed at build (:class:`_ClosedForm`), one
product per step; larger fleets step the chain block by block, whose cost
grows as the number of followers where the composed map's grows as its square.

:class:`FollowerFleet` does that, and gives what stepping every follower's
:class:`FollowerStrategy` would give, to round-off (``tests/test_fleet.py``
flies both).  It serves the paper's network, on which every message arrives
in the step it is sent (:attr:`sims.scenario.NetworkSection.ideal`): each
follower then holds the leader's newest trajectories and its neighbours'
newest states, which are the arrays the leader and the followers just
produced.  A QP backend's MPC is still solved per follower (each keeps its
warm start); everything around it is batched.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import fdm
from .dynamics import inertial_velocity
from .follower import FollowerStrategy
from .models import physical_moments
from .plan import Plan, _not_finite
from .yawframe import to_yaw_frame

__all__ = ["FleetOutput", "FollowerFleet"]


@dataclass(frozen=True)
class FleetOutput:
    """What one step of the fleet produces, follower ``i`` in row ``i``.

    Attributes
    ----------
    controls : (F, 4) ``[T_total, M_phi, M_theta, M_psi]`` [N, N m]
    moments : (F, 2) the MPCs' first controls ``[M~theta, M~phi]`` (yaw frame)
    plans : tuple of Plan or None
        The horizontal plans of a QP backend (per follower); ``None`` for the
        closed form, whose plans are the rows of :attr:`moments`.
    solve_time : float
        Wall time of the horizontal solves of all followers [s].
    analytic : (F, 2) or None
        The closed-form first controls (``record_analytic``).
    """

    controls: np.ndarray
    moments: np.ndarray
    plans: tuple[Plan, ...] | None
    solve_time: float
    analytic: np.ndarray | None = None


class _Rollouts:
    """Every follower's consensus rollout of one topology, grouped by equal matrices.

    Eq. (15) is linear, so a follower's own flight path is a fixed linear map
    of its known nodes' states ``S(0)`` and desired trajectories ``D``
    (:class:`formctl.ConsensusRollout` builds it as ``Phi S(0) + Psi D``).
    The desired trajectories enter only through ``G D(t) = (L kron B)
    (K_c d_j(t))_j``, two numbers per node and step instead of eight, so the
    map is stored on those: ``s_i(0..N) = Phi S(0) + Gamma V`` with ``V`` the
    nodes' ``K_c d_j(t)``, ``t < N``.  For a group of followers with equal
    matrices that is two matrix products per step (a few hundred kB for three
    known nodes at ``N = 20``), where rolling eq. (15) forward takes ``N``
    dependent small products.
    """

    def __init__(self, followers: Sequence[FollowerStrategy], which: int) -> None:
        groups: dict[bytes, list[int]] = {}
        plans = []
        for i, f in enumerate(followers):
            plan = f.rollouts[which]._plans[i]
            plans.append(plan)
            key = len(plan.nodes).to_bytes(4, "little") + plan.M.tobytes() + plan.G.tobytes()
            groups.setdefault(key, []).append(i)
        rollout = followers[0].rollouts[which]
        #: K_c^T (8, 2): a desired state's consensus input.
        self.gain_t = rollout.gains.matrix.T.copy()
        # (members, known nodes (g, n), Phi^T (8 n, 8 (N+1)), Gamma^T (2 n N, 8 (N+1))) per group
        self.groups = []
        for members in groups.values():
            plan = plans[members[0]]
            nodes = np.array([plans[i].nodes for i in members])
            self.groups.append(
                (np.array(members), nodes, plan.Phi.T.copy(), _gamma(plan, rollout.B).T.copy())
            )

    def flight_paths(self, states: np.ndarray, desired: np.ndarray) -> np.ndarray:
        """Flight paths (F, N+1, 8) from every follower's state (F, 8) and desired (F, N+1, 8).

        Follower ``i`` reads the rows of its known nodes, itself first; a
        neighbour whose state is not finite is put on its slot (its desired
        state now), as :meth:`FollowerStrategy._neighbours` does.
        """
        F, M, ns = desired.shape
        view = states
        if not math.isfinite(float(states.sum())):
            bad = ~np.isfinite(states).all(axis=1)
            view = states.copy()
            view[bad] = desired[bad, 0]
        drive = desired[:, : M - 1] @ self.gain_t  # (F, N, 2): K_c d_j(t)
        out = np.empty((F, M, ns))
        for members, nodes, phi_t, gamma_t in self.groups:
            g = len(members)
            s0 = view[nodes]  # (g, n, 8)
            s0[:, 0] = states[members]  # a follower's own state as it is
            path = s0.reshape(g, -1) @ phi_t
            path += drive[nodes].reshape(g, -1) @ gamma_t
            out[members] = path.reshape(g, M, ns)
        return out


def _gamma(plan: Any, B: np.ndarray) -> np.ndarray:
    """``Gamma`` (8 (N+1), 2 n N): the own flight path from the nodes' ``K_c d_j(t)``.

    Row block ``k``, column block ``(j, t)``: ``[M^(k-1-t) (L kron B)]`` (own rows,
    node ``j``'s columns) for ``t < k``, else zero; node-major like ``Psi``.
    """
    n, ns = len(plan.nodes), B.shape[0]
    N = plan.Phi.shape[0] // ns - 1
    R = plan.Phi.reshape(N + 1, ns, n * ns)  # own rows of M^k
    RB = (R[:N] @ np.kron(plan.L, B)).reshape(N, ns, n, -1)  # (N, 8, n, 2)
    gamma = np.zeros((N + 1, ns, n, N, B.shape[1]))
    for k in range(1, N + 1):
        gamma[k, :, :, :k] = RB[k - 1 :: -1].transpose(1, 2, 0, 3)
    return gamma.reshape((N + 1) * ns, n * N * B.shape[1])


def _quarter_turned(W: np.ndarray) -> np.ndarray:
    """``J W_j`` for every 2-row block ``W_j`` of ``W``, ``J = [[0, -1], [1, 0]]``.

    A planar pair ``p`` turned into the yaw frame is ``cos(psi) p + sin(psi) p J``
    (:func:`formctl.yawframe.to_yaw_frame`), so ``to_yaw_frame(p) W_j`` is
    ``cos(psi) (p W_j) + sin(psi) (p J W_j)``.
    """
    out = np.empty_like(W)
    out[0::2] = -W[1::2]
    out[1::2] = W[0::2]
    return out


#: Largest fleet whose closed form is stepped as the one composed map of
#: :class:`_ClosedForm`.  The map is dense in every follower's inputs (its
#: size grows as F^2: 5 000 x 500 for a hundred followers), while the
#: block-by-block chain's products grow as F.  Measured with
#: ``benchmarks/bench_scale.py``'s V formation: the map wins at 3 followers
#: (0.109 against 0.125 s of loop for 10 s flown), the chain from 6 on (0.131
#: against 0.141 s; at 30, 0.09 against 0.25 s; at 100 the map is 5x slower).
COMPOSE_UP_TO = 4


class _ClosedForm:
    """Every follower's first controls of eqs. (29) and (19) as one linear map of the inputs.

    With the closed form, the horizontal chain of a follower's step -- FDM of
    eq. (40) on the leader's formation trajectories, the consensus rollout of
    eq. (15) (:class:`_Rollouts`), the offset-free correction, the turn into
    the yaw frame and the gain of eq. (29) -- is linear in the followers'
    estimates ``xh``, their published states, the formation trajectories and
    the estimated disturbances, except for the turn, whose ``cos psi`` and
    ``sin psi`` are the follower's own.  The turn moves past the gain
    (:func:`_quarter_turned`): with ``K = [W | J W]`` the map gives four
    numbers ``Y`` per follower and ``u_0 = cos(psi) Y[:2] + sin(psi) Y[2:]``.
    The vertical chain (FDM of the altitude, the LQT gain) is linear outright;
    both are one matrix :attr:`K` on all the step's inputs, five outputs
    ``[Y, dT]`` per follower: one product per step.

    The matrices are the chain's responses to unit inputs, computed by the
    readable blocks themselves (as :func:`formctl.fdm._operator` is), so the
    map is that chain to round-off; ``tests/test_fleet.py`` checks both.
    """

    def __init__(self, fleet: FollowerFleet, rollouts: _Rollouts) -> None:
        F, N = fleet.n, fleet.settings.horizon
        M, dt, boundary, of = N + 1, fleet.settings.dt, fleet._boundary, fleet._of
        W = fleet._first_t  # (8 + 8 M, 2): u_0 of eq. (29) on [x0; r_0..r_N], yaw frame
        K = np.hstack([W, _quarter_turned(W)])
        K_x, K_r = K[:8], K[8:]  # (8, 4) on the own estimate, (8 M, 4) on the own reference
        # The reference chain's response to each unit input z = [published; formation].
        n_z = 8 * F + 2 * M * F
        unit = np.eye(n_z)
        chain = np.empty((n_z, F, 8 * M))
        for k in range(n_z):
            published = unit[k, : 8 * F].reshape(F, 8)
            formation = unit[k, 8 * F :].reshape(F, M, 2)
            desired = fdm.horizontal_desired_states(formation, dt, boundary=boundary)
            chain[k] = rollouts.flight_paths(published, desired).reshape(F, 8 * M)
        G_v = fleet._lqt_G[0]  # dT of eq. (19) on [xv; h_0, w_0, ..., h_N, w_N]
        ref_v = [fdm.vertical_desired_states(e, dt, boundary=boundary) for e in np.eye(M)]
        # One matrix on the inputs [published; formation; xh; d; xv; altitude], the
        # followers' own blocks (xh, d, xv) on their own outputs [Y (4), dT] only.
        self.with_disturbance = of is not None
        n_d = 2 * F if self.with_disturbance else 0
        rows = np.cumsum([0, n_z, 8 * F, n_d, 2 * F, M])
        K_all = np.zeros((rows[-1], F, 5))
        K_all[: rows[1], :, :4] = (chain @ K_r).reshape(n_z, F, 4)
        if of is not None:  # the correction's response to each unit disturbance
            zero = np.zeros((M, 8))
            K_d = np.array([of.corrected(zero, e).ravel() for e in np.eye(2)]) @ K_r
        for i in range(F):
            K_all[rows[1] + 8 * i : rows[1] + 8 * i + 8, i, :4] = K_x
            if of is not None:
                K_all[rows[2] + 2 * i : rows[2] + 2 * i + 2, i, :4] = K_d
            K_all[rows[3] + 2 * i : rows[3] + 2 * i + 2, i, 4] = G_v[:2]
        K_all[rows[4] :, :, 4] = (np.array([r.ravel() for r in ref_v]) @ G_v[2:])[:, None]
        self.K = K_all.reshape(rows[-1], 5 * F)

    def first_controls(
        self,
        xh: np.ndarray,
        xv: np.ndarray,
        psi: np.ndarray,
        formation: np.ndarray,
        altitude: np.ndarray,
        published: np.ndarray,
        d: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """``(u_0 (F, 2), dT (F,))``, or ``None`` when a result is not finite.

        ``d``, the estimated disturbances (F, 2), is required with the offset-free
        layer (:attr:`with_disturbance`).  ``None`` leaves the step to the
        readable chain, which puts a non-finite neighbour on its slot or raises,
        as a follower would.
        """
        parts = [published.ravel(), formation.ravel(), xh.ravel()]
        if self.with_disturbance:
            assert d is not None  # the fleet passes its observers' estimates
            parts.append(d.ravel())
        Y = (np.concatenate([*parts, xv.ravel(), altitude]) @ self.K).reshape(len(psi), 5)
        c, s = np.cos(psi)[:, None], np.sin(psi)[:, None]
        first = c * Y[:, :2] + s * Y[:, 2:4]
        dT = Y[:, 4].copy()
        if not math.isfinite(float(first.sum() + dT.sum())):
            return None
        return first, dT


class FollowerFleet:
    """Followers that share one design, stepped together (see the module docstring).

    Parameters
    ----------
    followers : sequence of FollowerStrategy
        Followers ``0 .. F-1`` in order, built with the same settings and
        parameters objects, FDM boundary and message handling, and as yet
        unstepped; their own state (observers, yaw integrators) is not used
        or changed: the fleet keeps its own.

    Raises
    ------
    ValueError
        If the followers are not one design (:meth:`mismatch` says why).
    """

    def __init__(self, followers: Sequence[FollowerStrategy]) -> None:
        why = self.mismatch(followers)
        if why is not None:
            raise ValueError(f"followers cannot be stepped as one fleet: {why}")
        self.followers = tuple(followers)
        f0 = self.followers[0]
        self.settings, self.params = f0.settings, f0.params
        s = self.settings
        self.n = len(self.followers)
        self.record_analytic = f0.record_analytic
        self._boundary = f0.fdm_boundary
        self._rollouts = [_Rollouts(self.followers, w) for w in range(len(f0.topologies))]
        self._closed_forms: dict[int, _ClosedForm] = {}
        self.switch_topology(f0.active_topology)
        mpc = f0.mpc
        self._closed = mpc.backend is None
        # The first control of eq. (29)'s closed form on [x0; r_0..r_N], for xr @ _first_t.
        self._first_t = mpc._G[:2].T.copy()
        self._lqt_G = f0.lqt._G
        # One layer of each per-vehicle block, holding every follower's state
        # (stacked rows): the observers, the yaw reference and the yaw PI.
        of = f0.offset_free
        self._of = None if of is None else of.fresh()
        self._yaw_ref = s.build_yaw_reference(f0.yaw_reference.reference)
        self._yaw = s.build_yaw()
        self._estimated: tuple[np.ndarray, np.ndarray] | None = None

    @staticmethod
    def mismatch(followers: Sequence[FollowerStrategy]) -> str | None:
        """Why ``followers`` cannot be one fleet (``None``: they can)."""
        if not followers:
            return "there are no followers"
        f0 = followers[0]
        for i, f in enumerate(followers):
            if not isinstance(f, FollowerStrategy):
                return f"follower {i} is a {type(f).__name__}, not a FollowerStrategy"
            if f.index != i:
                return f"follower {i} has index {f.index}"
            if f.settings is not f0.settings or f.params is not f0.params:
                return "the followers do not share one settings and parameters object"
            if (f.fdm_boundary, f.stale, f.record_analytic, f.topologies) != (
                f0.fdm_boundary,
                f0.stale,
                f0.record_analytic,
                f0.topologies,
            ):
                return "the followers differ in FDM boundary, message handling or topologies"
            if f._step:
                return f"follower {i} has already been stepped"
        return None

    def switch_topology(self, which: int) -> None:
        """Make topology ``which`` active (as :meth:`FollowerStrategy.switch_topology`)."""
        for f in self.followers:
            f.switch_topology(which)
        self._active = self._rollouts[which]
        self._active_index = which

    # ------------------------------------------------------------------ estimates
    def estimate(self, xh: np.ndarray, xv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every follower's controller states (F, 8), (F, 2) from the measured ones.

        With offset-free tracking the observers' filtered estimates
        (:meth:`formctl.offset_free.OffsetFree.estimate`, stacked).
        Call once per step, before :meth:`published_states` and :meth:`step`.
        """
        if self._of is not None:
            xh, xv = self._of.estimate(xh, xv)
        self._estimated = (xh, xv)
        return xh, xv

    @property
    def horizontal_disturbances(self) -> np.ndarray:
        """Estimated horizontal acceleration biases (F, 2) [m/s^2] (zeros without observers)."""
        return self._per_follower(None if self._of is None else self._of.horizontal_disturbance, 2)

    @property
    def vertical_disturbances(self) -> np.ndarray:
        """Estimated vertical force biases (F,) [N] (zeros without observers)."""
        return self._per_follower(None if self._of is None else self._of.vertical_disturbance)

    @property
    def disturbances(self) -> np.ndarray:
        """Both biases (F, 3): :attr:`horizontal_disturbances` and
        :attr:`vertical_disturbances` side by side (zeros without observers)."""
        return self._per_follower(None if self._of is None else self._of.disturbances, 3)

    def _per_follower(self, estimate: Any, *width: int) -> np.ndarray:
        """An observer estimate (a new array or a float) as one row per follower, ``(F, *width)``:
        as it is when it has them, broadcast before the first step (one row for all), zeros
        for ``None`` (no observers)."""
        shape = (self.n, *width)
        if estimate is None:
            return np.zeros(shape)
        if isinstance(estimate, np.ndarray) and estimate.shape == shape:
            return estimate
        return np.broadcast_to(estimate, shape).copy()

    def published_states(self) -> np.ndarray:
        """What each follower tells its neighbours (F, 8).

        :meth:`FollowerStrategy.published_state` of every follower.
        """
        xh, _ = self._current()
        return xh if self._of is None else self._of.compensated(xh)

    def _current(self) -> tuple[np.ndarray, np.ndarray]:
        if self._estimated is None:
            raise RuntimeError("estimate() must be called before the step")
        return self._estimated

    # ------------------------------------------------------------------ the step
    def step(
        self,
        states: np.ndarray,
        formation: np.ndarray,
        altitude: np.ndarray,
        published: np.ndarray,
    ) -> FleetOutput:
        """One control period of every follower.

        Parameters
        ----------
        states : (F, 12)
            The followers' measured states.
        formation : (F, N+1, 2)
            The leader's desired formation positions of every follower.
        altitude : (N+1,)
            The leader's desired altitude.
        published : (F, 8)
            What the followers published this step (:meth:`published_states`).
        """
        s, p = self.settings, self.params
        xh, xv = self._current()
        self._estimated = None
        psi = states[:, 8]
        of = self._of
        fast = None
        if self._closed and self.n <= COMPOSE_UP_TO:
            t0 = time.perf_counter()
            d = None if of is None else self.horizontal_disturbances
            fast = self._closed_form().first_controls(
                xh, xv, psi, formation, altitude, published, d
            )
            solve_time = time.perf_counter() - t0
        if fast is None:
            first, dT, plans, solve_time, analytic = self._chain(
                xh, xv, psi, formation, altitude, published
            )
        else:
            first, dT = fast
            plans, analytic = None, first.copy() if self.record_analytic else None
        m_theta, m_phi = physical_moments(first, p)
        tilt = s.tilt_factor(states)  # once for the thrust and its inverse
        thrust = s.thrust(states, p, dT if of is None else of.thrust(dT), tilt)
        velocity = xh[:, 2:4] if s.velocity == "inertial" else inertial_velocity(states)[:, :2]
        psi_ref = self._yaw_ref.step_many(psi, velocity)
        m_psi = s.yaw_moment(p, self._yaw.step_many(psi, states[:, 11], psi_ref))
        if of is not None:
            of.applied(first, psi, s.applied_dT(states, p, thrust, tilt))
        controls = np.empty((self.n, 4))
        for column, values in enumerate((thrust, m_phi, m_theta, m_psi)):
            controls[:, column] = values
        return FleetOutput(controls, first, plans, solve_time, analytic)

    def _closed_form(self) -> _ClosedForm:
        """The closed form of the active topology (built at its first use)."""
        which = self._active_index
        if which not in self._closed_forms:
            self._closed_forms[which] = _ClosedForm(self, self._active)
        return self._closed_forms[which]

    def _chain(
        self,
        xh: np.ndarray,
        xv: np.ndarray,
        psi: np.ndarray,
        formation: np.ndarray,
        altitude: np.ndarray,
        published: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, tuple[Plan, ...] | None, float, np.ndarray | None]:
        """The step's MPC and LQT block by block: ``(u_0, dT, plans, solve time, analytic)``."""
        s = self.settings
        dt = s.dt
        desired = fdm.horizontal_desired_states(formation, dt, boundary=self._boundary)
        path = self._active.flight_paths(published, desired)
        of = self._of
        if of is not None:
            path = of.reference(path)
        x_yaw = to_yaw_frame(xh, psi)
        r_yaw = to_yaw_frame(path, psi[:, None])
        t0 = time.perf_counter()
        plans: tuple[Plan, ...] | None = None
        analytic = None
        if self._closed:
            xr = np.concatenate([x_yaw, r_yaw.reshape(self.n, -1)], axis=1)
            if not math.isfinite(float(np.einsum("ij,ij->", xr, xr))):
                raise _not_finite()  # LinearPlanner.solve's error, as a follower would raise
            first = xr @ self._first_t
            solve_time = time.perf_counter() - t0
            if self.record_analytic:
                analytic = first.copy()
        else:
            plans = tuple(f.mpc.solve(x_yaw[i], r_yaw[i]) for i, f in enumerate(self.followers))
            solve_time = time.perf_counter() - t0
            first = np.array([pl.first for pl in plans])
            if self.record_analytic:
                xr = np.concatenate([x_yaw, r_yaw.reshape(self.n, -1)], axis=1)
                analytic = xr @ self._first_t
        ref_v = fdm.vertical_desired_states(altitude, dt, boundary=self._boundary)
        xrv = np.empty((self.n, 2 + ref_v.size))
        xrv[:, :2] = xv
        xrv[:, 2:] = ref_v.ravel()
        dT = xrv @ self._lqt_G[0]
        return first, dT, plans, solve_time, analytic
