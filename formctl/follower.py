"""The followers' formation strategy: Fig. 5 / Fig. 11, Section 5.2, one law for the formation.

Each control period follower ``i``

1. rebuilds the complete desired normalised states (velocity, attitude,
   rates) of itself and of its follower in-neighbours from the desired
   formation positions the leader sent, by finite differences (eq. 40);
2. rolls the consensus law of eq. (15) forward over the horizon from its own
   and its neighbours' current states to get its flight path;
3. tracks the flight path with the condensed MPC (eq. 29, weights of eq. 48);
4. vertically, differentiates the desired altitude (eq. 40) and tracks it
   with the LQT (eq. 19, weights of eq. 49);
5. holds its yaw with the dual-loop PI.

The followers of a formation share one design (settings, parameters, gains,
graph), so every block of their step is the same map applied to different
data.  The law is therefore written once, on stacked arrays:
:class:`FollowerFleet` steps ``F`` followers of one :class:`FollowerDesign`
together, every per-vehicle quantity an array with ``F`` rows (a single
follower is the fleet of one, :class:`FollowerStrategy`, which only converts
at its boundary).  FDM is one product per message, the rollouts one pair of
products per group of followers with equal maps
(:class:`formctl.rollout.FleetRollouts`), the closed-form MPC and the LQT one
product each; a QP backend is solved per follower (each keeps its warm start).

Messages that arrive late, or not at all, are handled per row before step 1
(:mod:`formctl.stale`): each follower's trajectory is shifted by its own age
and its innovation carried forward, each neighbour state predicted by ``A^a``
of its own age, and what is missing or too old put on its slot; a follower
that has received nothing yet holds the position of its first step.  What
the followers hold is one :class:`Received`, as the network delivered it.
The topology may switch in flight among graphs whose rollouts were all built,
and checked, with the design (:meth:`FollowerFleet.switch_topology`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import fdm
from .consensus import ConsensusGains
from .dynamics import inertial_velocity
from .exceptions import DimensionError
from .follower_design import FollowerDesign
from .horizontal_mpc import HorizontalSolve, solve_horizontal
from .messages import NO_MESSAGE, Received
from .models import physical_moments
from .mpc import CondensedMPC
from .params import QuadrotorParams
from .plan import Plan
from .rollout import FleetRollouts
from .stale import NEVER, StaleMessages, TrajectoryAger, shift_profile
from .strategy import ControllerSettings
from .topology import Topology
from .yaw import YawPI

__all__ = ["FleetOutput", "FollowerFleet", "FollowerOutput", "FollowerStrategy"]

Array = NDArray[np.float64]
Index = NDArray[np.int64]


@dataclass(frozen=True)
class FleetOutput:
    """What one step of the fleet produces, follower row ``f`` in row ``f``.

    Parameters
    ----------
    controls : numpy.ndarray, shape (F, 4)
        ``[T_total, M_phi, M_theta, M_psi]`` [N, N m].
    horizontal : HorizontalSolve
        The MPC solves: first controls ``[M~theta, M~phi]`` (body axes), the
        yaw-frame ``[x0; r]`` rows, a QP backend's plans, solve time, the
        closed form beside (``record_analytic``).
    flight_paths : numpy.ndarray, shape (F, N+1, 8)
        The consensus flight paths (inertial), before the offset-free correction.
    desired : numpy.ndarray, shape (F, N+1, 8)
        Each follower's own complete desired trajectory (FDM, aged).
    vertical : numpy.ndarray, shape (F, 2 + 2 (N+1))
        The LQT's stacked ``[xv; h_0, w_0, ..., h_N, w_N]`` rows.
    """

    controls: Array
    horizontal: HorizontalSolve
    flight_paths: Array
    desired: Array
    vertical: Array

    @property
    def moments(self) -> Array:
        """The MPCs' first controls ``[M~theta, M~phi]`` (F, 2) (body axes)."""
        return self.horizontal.first

    @property
    def plans(self) -> tuple[Plan, ...] | None:
        """A QP backend's horizontal plans, one per follower (``None``: the closed form)."""
        return self.horizontal.plans

    @property
    def solve_time(self) -> float:
        """Wall time of the horizontal solves of all followers [s]."""
        return self.horizontal.solve_time

    @property
    def analytic(self) -> Array | None:
        """The closed-form first controls (F, 2) (``record_analytic``), else ``None``."""
        return self.horizontal.analytic


class FollowerFleet:
    """Followers of one design stepped together: Fig. 5 on stacked arrays.

    Parameters
    ----------
    design : FollowerDesign
        What the followers share.
    rows : sequence of int, optional
        The followers (node numbers) of the fleet, in the order of its rows;
        default every follower of the design.
    initial_yaw : float, optional
        The yaw reference at the start [rad] (default: each follower's yaw
        measured at its first step); see ``settings.yaw_mode``.
    record_analytic : bool, default False
        Also return the closed-form first controls of eq. (29) at the same
        states and flight paths (:attr:`FleetOutput.analytic`): one extra
        product per step, outside the timed solve.

    Notes
    -----
    Per step: :meth:`observe` (measure and estimate; what each follower
    publishes), then :meth:`step` with what the network delivered.
    """

    def __init__(
        self,
        design: FollowerDesign,
        rows: Sequence[int] | None = None,
        *,
        initial_yaw: float | None = None,
        record_analytic: bool = False,
    ) -> None:
        if not isinstance(design, FollowerDesign):
            raise TypeError(f"design must be a FollowerDesign, got {type(design).__name__}")
        if not isinstance(record_analytic, bool):
            raise TypeError(
                f"record_analytic must be a bool, got {type(record_analytic).__name__}"
            )
        self.design = design
        chosen = design.followers if rows is None else tuple(rows)
        unknown = sorted(set(chosen) - set(design.followers))
        if unknown or len(set(chosen)) != len(chosen):
            raise ValueError(
                f"rows must be distinct followers of the design {design.followers}, got "
                f"{list(chosen)}"
            )
        self.rows = np.array(chosen, dtype=np.int64)
        self.n = F = len(chosen)
        self.record_analytic = record_analytic
        s, p = design.settings, design.params
        self.settings, self.params = s, p
        self._graphs = [FleetRollouts(r, chosen) for r in design.rollouts]
        self._mpc: CondensedMPC | list[CondensedMPC] = (
            design.mpc if design.closed_form else [s.build_mpc(p) for _ in range(F)]
        )
        self.offset_free = None if design.offset_free is None else design.offset_free.fresh(F)
        self.yaw = YawPI(design.yaw, count=F)
        self.yaw_reference = s.build_yaw_reference(initial_yaw, count=F)
        A = design.rollouts[0].A
        self._ager = TrajectoryAger(A, s.dt, design.stale, F)
        self._state_steps = design.stale.state_steps(s.dt)
        self._trajectory_steps = design.stale.trajectory_steps(s.dt)
        self._hold: Array | None = None  # (F, 3) [x, y, h] of the first step
        self._step = 0  # steps taken: the clock of the trajectory messages' ages
        self._estimated: tuple[Array, Array, Array] | None = None
        self._fdm_cache: dict[int, Array] = {}
        self._nobody = np.zeros(F, dtype=bool)
        self._zero_age = np.zeros(F, dtype=np.int64)
        self._nobody.setflags(write=False)
        self._zero_age.setflags(write=False)
        self.switch_topology(0)

    # ------------------------------------------------------------------ topology
    def switch_topology(self, which: int) -> None:
        """Make topology ``which`` of the design active (its rollouts were built with it).

        Parameters
        ----------
        which : int
            Index into :attr:`FollowerDesign.topologies`.

        Raises
        ------
        ValueError
            If ``which`` is not a topology index.
        """
        graphs = self.design.topologies
        if not isinstance(which, (int, np.integer)) or not 0 <= which < len(graphs):
            raise ValueError(
                f"which must be a topology index in 0..{len(graphs) - 1}, got {which!r}"
            )
        self.active_topology = int(which)
        self.topology = graphs[which]
        fr = self._graphs[which]
        self._rollouts = fr
        own = np.zeros(len(fr.nodes), dtype=bool)
        own[fr.offsets[:-1]] = True
        self._own = fr.offsets[:-1]  # each follower's own row
        self._neighbours = np.flatnonzero(~own)  # the rows of the links, in link order
        self._needed = np.unique(fr.nodes)  # the nodes whose desired states are read
        self._position = np.zeros(self.topology.n_followers, dtype=np.int64)
        self._position[self._needed] = np.arange(len(self._needed))
        self._gather = self._position[fr.nodes]  # each row's node among the needed
        # Every follower's slot is read (the usual graph): the message's rows as they are.
        self._every_node = len(self._needed) == self.topology.n_followers
        F, M = self.n, self.settings.horizon + 1
        E = len(self._neighbours)
        # What a Received must hold (_check): trajectories, formation rows, altitude, links.
        self._shapes = ((F,), (F,), (self.topology.n_followers, M, 2), M, (E, 8), (E,))
        # The nodes each follower's message holds have changed.
        self._ager.reset()
        self._fdm_cache = {}

    # ------------------------------------------------------------------ estimates
    def observe(self, states: ArrayLike, measured: tuple[Array, Array] | None = None) -> Array:
        """Measure and estimate every follower; what each publishes to its neighbours (F, 8).

        Their normalised horizontal states (eq. 43) of the measured states;
        with offset-free tracking, the estimates with the tilt pair replaced
        by the net acceleration (:meth:`OffsetFree.compensated`), the state the
        neighbours' consensus rollouts (design model) predict right.  Call once
        per step, before :meth:`step`.

        Parameters
        ----------
        states : array_like, shape (F, 12)
            The followers' measured 6DOF states.
        measured : (xh (F, 8), xv (F, 2)), optional
            Their controller states (:meth:`ControllerSettings.measure`), when
            the caller has already computed them.

        Returns
        -------
        numpy.ndarray, shape (F, 8)
        """
        x = np.asarray(states, dtype=float)
        xh, xv = self.settings.measure(x, self.params) if measured is None else measured
        of = self.offset_free
        if of is not None:
            xh, xv = of.estimate(xh, xv)
        published = xh if of is None else of.compensated(xh)
        self._estimated = (xh, xv, published)
        return published

    @property
    def estimates(self) -> tuple[Array, Array]:
        """This step's controller states ``(xh (F, 8), xv (F, 2))`` (after :meth:`observe`)."""
        if self._estimated is None:
            raise RuntimeError("observe() must be called before the step")
        return self._estimated[0], self._estimated[1]

    @property
    def disturbances(self) -> Array:
        """The observers' estimates ``[a_n, a_e, d]`` (F, 3) [m/s^2, N]; zeros without."""
        if self.offset_free is None:
            return np.zeros((self.n, 3))
        return self.offset_free.disturbances.reshape(self.n, 3)

    # ------------------------------------------------------------------ the step
    def step(self, states: ArrayLike, received: Received) -> FleetOutput:
        """One control period of every follower.

        Parameters
        ----------
        states : array_like, shape (F, 12)
            The followers' measured states (those given to :meth:`observe`).
        received : Received
            What they hold.

        Returns
        -------
        FleetOutput

        Raises
        ------
        RuntimeError
            If :meth:`observe` was not called for this step.
        DimensionError
            If ``received`` does not match the fleet and its active graph.
        SolverError, NonFiniteError
            From the MPC solve.
        """
        if self._estimated is None:
            raise RuntimeError("observe() must be called before the step")
        xh, xv, published = self._estimated
        self._estimated = None
        x = states if type(states) is np.ndarray else np.asarray(states, dtype=float)
        s, p, stale = self.settings, self.params, self.design.stale
        F, fr = self.n, self._rollouts
        self._check(received)
        if self._hold is None:
            self._hold = np.column_stack([xh[:, 0], xh[:, 1], xv[:, 0]])
        # The paper's network (one message, just sent, every state fresh) is the
        # common case; it takes the same blocks with nothing to age or choose.
        current = received.current
        held = received.trajectory
        if current:
            alone, age = self._nobody, self._zero_age
        else:
            alone = held == NO_MESSAGE
            age = np.where(alone, 0, received.trajectory_age) if stale.shifts else self._zero_age
        # Eq. (40) of every message once, then each follower's known nodes gathered.
        desired = self._desired(received, held, alone, current)
        if stale.shifts:
            sent = np.full(F, self._step) if current else np.where(alone, NEVER, self._step - age)
            desired = self._ager.desired(desired, fr.owner, sent, age)
        self._step += 1
        rows = np.empty((len(fr.nodes), 8))
        rows[self._own] = published
        rows[self._neighbours] = self._neighbour_states(received, desired, current)
        path = fr.flight_paths(rows, desired)
        own = desired[self._own]
        if not current and np.count_nonzero(alone):  # nothing to agree on: the hold
            path[alone] = own[alone]
            path[alone, 0] = xh[alone]
        of = self.offset_free
        psi = x[:, 8]
        target = path if of is None else of.reference(path)
        hs = solve_horizontal(self._mpc, xh, target, psi, analytic=self.record_analytic)
        vertical = self._vertical(xv, received, held, alone, age, current)
        dT = self.design.lqt.first_controls(vertical)[:, 0]
        first = hs.first
        m_theta, m_phi = physical_moments(first, p)
        tilt = s.tilt_factor(x)  # once for the thrust and its inverse
        thrust = s.thrust(x, p, dT if of is None else of.thrust(dT), tilt)
        velocity = xh[:, 2:4] if s.velocity == "inertial" else inertial_velocity(x)[:, :2]
        psi_ref = self.yaw_reference.step_many(psi, velocity)
        m_psi = s.yaw_moment(p, self.yaw.step_many(psi, x[:, 11], psi_ref))
        if of is not None:
            of.applied(first, psi, s.applied_dT(x, p, thrust, tilt))
        controls = np.empty((F, 4))
        for column, values in enumerate((thrust, m_phi, m_theta, m_psi)):
            controls[:, column] = values
        return FleetOutput(controls, hs, path, own, vertical)

    def _check(self, received: Received) -> None:
        f = received.formation
        T = len(f)
        got = (
            received.trajectory.shape,
            received.trajectory_age.shape,
            f.shape[1:],
            received.altitude.shape,
            received.sent.shape,
            received.neighbour_states.shape,
            received.state_age.shape,
        )
        if got == (*self._shapes[:3], (T, self._shapes[3]), (T,), *self._shapes[4:]):
            return
        # Not the usual shapes: say which of them is wrong.
        F, E, M = self.n, len(self._neighbours), self.settings.horizon + 1
        problems = []
        if got[0] != (F,) or got[1] != (F,):
            problems.append(f"trajectory and trajectory_age must have shape ({F},)")
        if f.ndim != 4 or got[2] != self._shapes[2]:
            problems.append(
                f"formation must have shape (T, {self.topology.n_followers}, {M}, 2), "
                f"got {f.shape}"
            )
        elif got[3] != (T, M) or got[4] != (T,):
            problems.append(f"altitude must have shape ({T}, {M}) and sent ({T},)")
        if got[5] != (E, 8) or got[6] != (E,):
            problems.append(
                f"neighbour_states must have shape ({E}, 8) and state_age ({E},) "
                "(the links of the active topology)"
            )
        raise DimensionError("received does not match the fleet: " + "; ".join(problems))

    def _desired(
        self, received: Received, held: Index, alone: NDArray[np.bool_], current: bool
    ) -> Array:
        """Every follower's known nodes' desired states (R, N+1, 8), as sent (eq. 40)."""
        fr, eq40 = self._rollouts, self.design.desired_states
        if current:  # one message for all: eq. (40) once, every row gathered from it
            f = received.formation[0]
            d = eq40.horizontal(f if self._every_node else f[self._needed])
            self._fdm_cache = {int(received.sent[0]): d}
            return d[self._gather]
        cache: dict[int, Array] = {}
        out = np.empty((len(fr.nodes), self.settings.horizon + 1, 8))
        for t in range(len(received.sent)):
            rows = np.flatnonzero(held[fr.owner] == t)
            if not rows.size:
                continue
            sent = int(received.sent[t])
            held_d = self._fdm_cache.get(sent)
            if held_d is None:
                held_d = eq40.horizontal(received.formation[t][self._needed])
            cache[sent] = d = held_d
            out[rows] = d[self._position[fr.nodes[rows]]]
        self._fdm_cache = cache  # the messages no follower holds any more are let go
        if np.count_nonzero(alone):  # the hold of the first step, eq. (40) of a constant
            assert self._hold is not None  # set at the first step
            rows = np.flatnonzero(alone[fr.owner])
            hold = np.broadcast_to(
                self._hold[fr.owner[rows], None, :2], (len(rows), out.shape[1], 2)
            )
            out[rows] = eq40.horizontal(hold)
        return out

    def _neighbour_states(self, received: Received, desired: Array, current: bool) -> Array:
        """The links' states for the consensus: predicted by their age, or on the slot.

        A state older than ``max_state_age`` (with ``"shift"``), never
        received or not finite is taken to be on its neighbour's desired
        state now (its error term of eq. 15 vanishes).
        """
        states = received.neighbour_states
        # All fresh and finite (one sum tells; an overflow to inf takes the full path).
        if current and math.isfinite(float(states.sum())):
            return states
        states = states.copy()
        age = received.state_age
        missing = (age < 0) | ~np.isfinite(states).all(axis=1)
        if self.design.stale.shifts:
            missing |= age > self._state_steps
            aged = np.flatnonzero(~missing & (age > 0))
            if aged.size:
                states[aged] = np.einsum("eij,ej->ei", self.design.powers[age[aged]], states[aged])
        if np.count_nonzero(missing):
            states[missing] = desired[self._neighbours[missing], 0]
        return states

    def _vertical(
        self,
        xv: Array,
        received: Received,
        held: Index,
        alone: NDArray[np.bool_],
        age: Index,
        current: bool,
    ) -> Array:
        """The LQT's rows ``[xv; h_0, w_0, ..., h_N, w_N]`` (F, 2 + 2 (N+1))."""
        F, M = self.n, self.settings.horizon + 1
        out = np.empty((F, 2 + 2 * M))
        out[:, :2] = xv
        eq40 = self.design.desired_states
        if current:  # one altitude for all: eq. (40) once
            out[:, 2:] = eq40.vertical(received.altitude[:1]).reshape(1, -1)
            return out
        altitude = received.altitude[np.where(alone, 0, held)] if len(received.altitude) else None
        if altitude is None:
            altitude = np.empty((F, M))
        if np.count_nonzero(alone):
            assert self._hold is not None
            altitude[alone] = self._hold[alone, 2:3]
        if np.count_nonzero(age):
            altitude = shift_profile(altitude, age, hold_after=self._trajectory_steps)
        out[:, 2:] = eq40.vertical(altitude).reshape(F, -1)
        return out


@dataclass(frozen=True)
class FollowerOutput:
    """What one follower's step produces (:meth:`FollowerStrategy.step`).

    Parameters
    ----------
    controls : numpy.ndarray, shape (4,)
        ``[T_total, M_phi, M_theta, M_psi]`` [N, N m].
    flight_path : numpy.ndarray, shape (N+1, 8)
        The consensus flight path the MPC tracked.
    desired : numpy.ndarray, shape (N+1, 8)
        The follower's own complete desired trajectory (FDM).
    horizontal, vertical : Plan
        The MPC and LQT plans.
    solve_time : float
        Wall time of the horizontal MPC solve [s].
    analytic : numpy.ndarray or None, shape (2,)
        The unconstrained closed-form first control of eq. (29) at the same
        state and flight path (``record_analytic``).
    """

    controls: Array
    flight_path: Array
    desired: Array
    horizontal: Plan
    vertical: Plan
    solve_time: float = float("nan")
    analytic: Array | None = None


class FollowerStrategy:
    """Follower ``index`` of Fig. 5 on its own: the fleet of one, with one vehicle's arguments.

    Parameters
    ----------
    index : int
        Zero-based follower index (node of ``topology``).
    topology : Topology or sequence of Topology
        As :class:`FollowerDesign`.
    params : QuadrotorParams, optional
        As :class:`FollowerDesign`.
    settings : ControllerSettings, optional
        As :class:`FollowerDesign`.
    gains : ConsensusGains, optional
        As :class:`FollowerDesign`.
    fdm_boundary : str, default "cubic"
        As :class:`FollowerDesign`.
    gain_scaling : {"paper", "normalised"}, default "paper"
        As :class:`FollowerDesign`.
    initial_yaw : float, optional
        As :class:`FollowerFleet`.
    record_analytic : bool, default False
        As :class:`FollowerFleet`.
    stale : StaleMessages, optional
        As :class:`FollowerDesign`.

    Raises
    ------
    TypeError, ValueError, formctl.TopologyError, SolverError
        As :class:`FollowerDesign`.
    """

    def __init__(
        self,
        index: int,
        topology: Topology | Sequence[Topology],
        params: QuadrotorParams | None = None,
        settings: ControllerSettings | None = None,
        *,
        gains: ConsensusGains | None = None,
        fdm_boundary: str = fdm.DEFAULT_BOUNDARY,
        gain_scaling: str = "paper",
        initial_yaw: float | None = None,
        record_analytic: bool = False,
        stale: StaleMessages | None = None,
    ) -> None:
        self.design = FollowerDesign(
            topology,
            params,
            settings,
            gains=gains,
            followers=[index],
            fdm_boundary=fdm_boundary,
            gain_scaling=gain_scaling,
            stale=stale,
        )
        self.fleet = FollowerFleet(
            self.design, initial_yaw=initial_yaw, record_analytic=record_analytic
        )
        self.index = self.design.followers[0]
        self.params, self.settings = self.design.params, self.design.settings

    @property
    def known(self) -> tuple[int, ...]:
        """Itself, then its follower in-neighbours (the active graph's known nodes)."""
        return self.fleet.topology.known_nodes(self.index)

    def switch_topology(self, which: int) -> None:
        """Make topology ``which`` active (:meth:`FollowerFleet.switch_topology`).

        Parameters
        ----------
        which : int
            The topology's index.
        """
        self.fleet.switch_topology(which)

    def published_state(
        self, state: ArrayLike, measured: tuple[Array, Array] | None = None
    ) -> Array:
        """What this follower tells its neighbours of its horizontal state (8,) this step.

        Parameters
        ----------
        state : array_like, shape (12,)
            The follower's measured state.
        measured : (xh (8,), xv (2,)), optional
            Its controller states, when the caller has them.

        Returns
        -------
        numpy.ndarray, shape (8,)
            :meth:`FollowerFleet.observe` of the one follower.
        """
        rows = None if measured is None else (measured[0][None], measured[1][None])
        return self.fleet.observe(np.asarray(state, dtype=float)[None], rows)[0]

    def step(
        self,
        state: ArrayLike,
        formation: ArrayLike | None,
        altitude: ArrayLike | None,
        neighbour_states: ArrayLike,
        *,
        measured: tuple[Array, Array] | None = None,
        trajectory_age: int | None = 0,
        state_ages: Sequence[int | None] | None = None,
    ) -> FollowerOutput:
        """One control period (observes the state first unless :meth:`published_state` did).

        Parameters
        ----------
        state : array_like, shape (12,)
            The follower's measured state.
        formation : array_like (n, N+1, 2) or None
            Desired formation positions from the leader for this follower's
            known nodes (:attr:`known`: itself first, then its follower
            in-neighbours); ``None`` before the first message (the follower
            holds the position of its first step).
        altitude : array_like (N+1,) or None
            Desired altitude over the horizon (the leader's prediction), sent
            with ``formation``.
        neighbour_states : array_like, shape (n - 1, 8)
            Normalised horizontal states (eq. 43) of the follower in-neighbours,
            in the same order; a row of NaN where none was received.
        measured : (xh (8,), xv (2,)), optional
            This follower's controller states of ``state``, when the caller
            has them.
        trajectory_age : int or None, default 0
            Control steps since ``formation`` and ``altitude`` were sent.
        state_ages : sequence of (int or None), optional
            Steps since each neighbour state was sent (``None``: never
            received); default all fresh.

        Returns
        -------
        FollowerOutput
        """
        fleet = self.fleet
        x = np.asarray(state, dtype=float)[None]
        if fleet._estimated is None:
            self.published_state(state, measured)
        known = self.known
        M = self.settings.horizon + 1
        nb = np.asarray(neighbour_states, dtype=float).reshape(len(known) - 1, 8)
        ages = [0] * len(nb) if state_ages is None else list(state_ages)
        if len(ages) != len(nb):
            raise ValueError(f"state_ages must hold {len(nb)} ages, got {len(ages)}")
        alone = formation is None or altitude is None
        full = np.zeros((1, self.fleet.topology.n_followers, M, 2))
        if not alone:
            full[0, list(known)] = np.asarray(formation, dtype=float)
        received = Received(
            formation=full,
            altitude=np.zeros((1, M)) if alone else np.asarray(altitude, dtype=float)[None],
            sent=np.array([fleet._step - (trajectory_age or 0)]),
            trajectory=np.array([NO_MESSAGE if alone else 0]),
            trajectory_age=np.array([-1 if alone else (trajectory_age or 0)]),
            neighbour_states=nb,
            state_age=np.array([-1 if a is None else a for a in ages], dtype=np.int64),
        )
        out = fleet.step(x, received)
        hs, mpc = out.horizontal, self.design.mpc
        plan_h = hs.plans[0] if hs.plans is not None else mpc.solve_stacked(hs.xr[0])
        plan_v = self.design.lqt.solve_stacked(out.vertical[0])
        return FollowerOutput(
            controls=out.controls[0],
            flight_path=out.flight_paths[0],
            desired=out.desired[0],
            horizontal=plan_h,
            vertical=plan_v,
            solve_time=hs.solve_time,
            analytic=None if hs.analytic is None else hs.analytic[0],
        )
