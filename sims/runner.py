"""The closed loop: a scenario's leader, followers, network and plant, step by step.

One control period ``k`` reads like the paper's block diagrams (Figs. 3, 5, 6):

1. the followers publish their (estimated) normalised states on the network;
2. the leader steps (Fig. 3): its controls, and the desired formation
   trajectories it sends over the network;
3. the network hands all followers one :class:`formctl.messages.Received`, and
   the one batched law :meth:`formctl.follower.FollowerFleet.step` steps them (Fig. 5);
4. the plant integrates all vehicles over the period (ZOH controls, RK4);
5. the run ends on a non-finite or runaway state, a solver failure (with
   ``fallback="raise"``), the scenario's duration, or ``hold_time`` after the
   leader finished its mission: reached its last waypoint and came within
   ``limits.altitude_tolerance_m`` of its last altitude target.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import solvers
from formctl.exceptions import SolverError
from formctl.follower import FollowerFleet
from formctl.follower_design import FollowerDesign
from formctl.leader import LeaderStrategy
from formctl.params import QuadrotorParams
from formctl.references import WaypointReference
from solvers.exceptions import FormctlError

from .environment.sensors import Sensors
from .evaluation.verdict import describe
from .log import ExitStatus, SimulationLog, SolverStats
from .network import Network
from .plants.interface import PlantInterface, make_plant, nominal_params
from .scenario import DEFAULT_TURN_RADIUS, Scenario, load_scenario
from .scenario.work import check_work, estimate_work

__all__ = [
    "BuildError",
    "SimulationResult",
    "build",
    "simulate",
]

logger = logging.getLogger("formctl.sims.runner")

#: ``progress(k, k_max)`` is called every this many control steps.
PROGRESS_EVERY = 50


class BuildError(FormctlError, ValueError):
    """A scenario whose controllers cannot be built (e.g. weights with no stabilising DARE)."""


#: Vehicle-steps (control steps x vehicles) from which a run's plant is compiled to
#: native code (:mod:`sims.compiled`): the comprehensive maneuver's 13 640 save
#: about 0.5 s a run against a one-off compilation of ~1 s (then cached on disk).
NATIVE_FROM = 10_000


@dataclass
class SimulationResult:
    """A finished run: the log, its metrics, and where its files went (if written).

    Parameters
    ----------
    log : SimulationLog
        Everything the run produced, up to its last completed control step.
    metrics : dict
        The run's numbers, JSON-ready
        (:func:`sims.evaluation.metrics.compute_metrics`, its ``violations``
        of the scenario's limits included).
    files : dict of str to pathlib.Path, optional
        What :meth:`write` wrote (``None`` until it is called).
    """

    log: SimulationLog
    metrics: dict[str, Any]
    files: dict[str, Path] | None = None

    def write(self, out_dir: str | Path, *, figures: bool = True) -> dict[str, Path]:
        """Write ``metrics.json``, ``timeseries.csv``, figures and ``summary.md``.

        Parameters
        ----------
        out_dir : str or pathlib.Path
            Folder, created if missing; existing files of the same names are
            replaced.
        figures : bool, default True
            Also write the PNG figures.

        Returns
        -------
        dict of str to pathlib.Path
            ``"metrics"``, ``"timeseries"``, ``"summary"`` and one entry per
            figure (its file stem) to its path; also kept as :attr:`files`.

        Raises
        ------
        TypeError
            If ``out_dir`` is not a path or ``figures`` is not a bool.
        NotADirectoryError
            If ``out_dir`` exists and is not a folder.
        """
        from .output.outputs import write_outputs

        self.files = write_outputs(self.log, out_dir, figures=figures, metrics=self.metrics)
        return self.files


@dataclass
class Vehicles:
    """The blocks a scenario wires together."""

    scenario: Scenario
    params: QuadrotorParams
    leader: LeaderStrategy
    #: Every follower, stepped together (:class:`formctl.follower.FollowerFleet`).
    followers: FollowerFleet
    network: Network
    plant: PlantInterface
    #: The network's generator, seeded with the scenario's ``seed``; the wind
    #: and the sensors draw from their own streams of the same seed
    #: (:meth:`Scenario.rng`), so adding noise does not change the losses drawn.
    rng: np.random.Generator
    sensors: Sensors


def build(
    scenario: Scenario,
    params: QuadrotorParams | None = None,
    *,
    record_analytic: bool = False,
) -> Vehicles:
    """Build every block of ``scenario`` (the MPCs' QPs are set up here, once).

    The leader's waypoint reference and :class:`formctl.leader.LeaderStrategy`,
    the followers' :class:`formctl.follower_design.FollowerDesign` over every
    graph of the scenario and their :class:`formctl.follower.FollowerFleet`,
    the plant, the :class:`~sims.network.network.Network` on the first graph with the
    scenario's channel, and the sensors.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario.
    params : QuadrotorParams, optional
        The parameters the controllers are designed with and the plant flies;
        default the plant's nominal vehicle
        (:func:`sims.plants.interface.nominal_params`: Table 4, or RotorPy's
        vehicle).
    record_analytic : bool, default False
        Every strategy also returns the closed-form first control of eq. (29)
        at its own state and reference, and :func:`run` logs it beside the
        applied one (``SimulationLog.analytic_moments``).

    Returns
    -------
    Vehicles
        The blocks: ``scenario``, ``params``, ``leader``, ``followers``,
        ``network``, ``plant``, ``rng`` (the network's generator, seeded from
        the scenario) and ``sensors``; what :func:`run` flies.

    Raises
    ------
    solvers.BackendNotAvailableError
        If the scenario's solver is not installed (the message lists those
        that are).
    BuildError
        If a controller cannot be built numerically (e.g. weights with no
        stabilising DARE).
    formctl.TopologyError
        If a follower's consensus rollout is unstable in one of the graphs.
    PlantNotAvailableError
        For ``plant.model = "rotorpy"`` without RotorPy installed.
    """
    # is_available probes only the named family: the closed form imports no QP solver.
    if not solvers.is_available(scenario.controller.solver):
        raise solvers.BackendNotAvailableError(
            f"scenario {scenario.name!r} asks for solver {scenario.controller.solver!r}, "
            f"which is not installed; installed backends: {', '.join(solvers.available())}"
        )
    rng = scenario.rng()
    p = params or nominal_params(scenario.plant)  # the flown vehicle's own numbers
    c, lead = scenario.controller, scenario.leader
    turn_radius = lead.turn_radius
    if turn_radius is None:
        turn_radius = 0.0 if c.formation_mode == "paper" else DEFAULT_TURN_RADIUS
    route = WaypointReference(
        scenario.waypoint_array(),
        scenario.leg_speeds(),
        c.horizon,
        scenario.timing.control_period,
        switch_radius=lead.switch_radius,
        arrival_radius=lead.arrival_radius,
        mode=lead.reference_mode,
        max_lead=lead.max_lead,
        turn_radius=turn_radius,
        acceleration=lead.acceleration or None,
    )
    graphs = scenario.graphs()
    topology = graphs[0]
    with _building("the leader", "[leader] weights and [controller] settings"):
        leader = LeaderStrategy(
            route,
            scenario.formation_pattern(),
            p,
            scenario.leader_settings(),
            altitude_events=scenario.altitude_events(),
            default_climb_rate=lead.default_climb_rate,
            formation_mode=c.formation_mode,
            initial_heading=lead.psi,
            turn_accel=lead.formation_turn_accel,
            initial_yaw=lead.psi,
            record_analytic=record_analytic,
        )
    with _building("the followers", "[followers] weights, gains and [controller] settings"):
        design = FollowerDesign(
            graphs,
            p,
            scenario.follower_settings(),
            gains=scenario.consensus_gains(),
            fdm_boundary=c.fdm_boundary,
            gain_scaling=scenario.followers.gain_scaling,
            stale=scenario.stale_messages(),
        )
        followers = FollowerFleet(design, initial_yaw=lead.psi, record_analytic=record_analytic)
    work = estimate_work(scenario)
    with _building("the plant", "[plant]"):
        plant = make_plant(
            scenario.plant,
            p,
            scenario.n_followers + 1,
            integration_step=scenario.timing.integration_step,
            control_period=scenario.timing.control_period,
            vehicle_names=scenario.vehicle_names,
            # Native code where the run is long enough to repay a first compilation
            # (then cached; sims.compiled): ~40 us saved per vehicle and step.
            native=True if work.control_steps * work.vehicles >= NATIVE_FROM else None,
        )
    network = Network(topology, scenario.channel(rng))
    dt = scenario.timing.control_period
    sensors = Sensors(scenario.sensors, dt, scenario.rng("sensors"))
    return Vehicles(scenario, p, leader, followers, network, plant, rng, sensors)


@contextmanager
def _building(who: str, where: str) -> Iterator[None]:
    """Numerical failures of building ``who``'s controllers as a :class:`BuildError`."""
    try:
        yield
    except SolverError as exc:
        raise BuildError(
            f"cannot build the controllers of {who} from the scenario's {where}: {exc}"
        ) from exc


def simulate(
    scenario: Scenario | str | Path,
    *,
    solver: str | None = None,
    horizon: int | None = None,
    formation_mode: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    params: QuadrotorParams | None = None,
    record_analytic: bool = False,
    force: bool = False,
) -> SimulationResult:
    """Run a scenario (name, path or :class:`Scenario`) and compute its metrics.

    The scenario is loaded, its overrides applied, its size checked
    (:func:`sims.scenario.work.check_work`), its blocks built (:func:`build`) and flown
    (:func:`run`); the metrics are computed against the scenario's limits.
    A run that ends early (a lost vehicle, a solver or controller failure)
    is not an error: its log says how it ended (``exit_status``).

    Parameters
    ----------
    scenario : Scenario, str or pathlib.Path
        The scenario, a shipped scenario's name or a TOML file
        (:func:`~sims.scenario.files.load_scenario`).
    solver : str, optional
        Overrides ``[controller] solver``: the QP backend's registry name.
    horizon : int, optional
        Overrides ``[controller] horizon`` [steps].
    formation_mode : {"paper", "improved"}, optional
        Overrides ``[controller] formation_mode``.
    progress : callable, optional
        ``progress(k, k_max)``, called every :data:`PROGRESS_EVERY` control
        steps and once at the end with ``(k, k)``.
    params : QuadrotorParams, optional
        The vehicles' parameters, as in :func:`build`.
    record_analytic : bool, default False
        Log the closed-form first controls beside the applied ones, as in
        :func:`build`.
    force : bool, default False
        Run even a run beyond reason (:func:`sims.scenario.work.check_work`).

    Returns
    -------
    SimulationResult
        The log and its metrics (nothing written yet:
        :meth:`SimulationResult.write`).

    Raises
    ------
    ScenarioError
        If the scenario cannot be loaded or an override makes it invalid.
    WorkTooLargeError
        Before anything is built, when the run is beyond reason
        (:func:`sims.scenario.work.estimate_work`: vehicle steps, integration steps, log memory);
        ``force=True`` runs it anyway.
    BuildError, formctl.TopologyError, solvers.BackendNotAvailableError
        The controllers cannot be built from the scenario.
    """
    from .evaluation.metrics import compute_metrics

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    overrides = {
        k: v
        for k, v in (("solver", solver), ("horizon", horizon), ("formation_mode", formation_mode))
        if v is not None
    }
    if overrides:
        scenario = scenario.with_overrides(controller=overrides)
    check_work(scenario, force=force)
    t0 = time.perf_counter()
    vehicles = build(scenario, params, record_analytic=record_analytic)
    logger.info("controllers built in %.2f s", time.perf_counter() - t0)
    log = run(vehicles, progress=progress)
    logger.info(
        "flew %.1f s in %.2f s wall: %s (%s)",
        log.t[-1] + log.control_period if len(log.t) else 0.0,
        log.wall_time_s,
        log.exit_status.value,
        log.exit_message,
    )
    t0 = time.perf_counter()
    metrics = compute_metrics(
        log, initial_heading=scenario.leader.psi, limits=scenario.verdict_limits()
    )
    logger.info("metrics computed in %.2f s", time.perf_counter() - t0)
    for v in metrics["violations"]:
        logger.warning("violation: %s", describe(v))
    return SimulationResult(log, metrics)


def run(
    vehicles: Vehicles, *, progress: Callable[[int, int], None] | None = None
) -> SimulationLog:
    """Fly the closed loop until it ends; everything up to the end is logged."""
    sc, plant, net = vehicles.scenario, vehicles.plant, vehicles.network
    leader, followers = vehicles.leader, vehicles.followers
    dt = sc.timing.control_period
    n_f = followers.n
    V = n_f + 1
    k_max = round(sc.duration / dt)
    states = np.empty((k_max, V, 12))
    controls = np.empty((k_max, V, 4))
    desired = np.full((k_max, n_f, 3), np.nan)
    active = np.zeros(k_max, dtype=int)
    heading = np.zeros(k_max)
    reference = np.full((k_max, 3), np.nan)
    target = np.full(k_max, np.nan)
    ages = np.full((k_max, n_f), -1, dtype=np.int32)
    graphs = followers.design.topologies
    switch_at = dict(zip(sc.network.switch_steps(dt), range(1, len(graphs)), strict=False))
    switched: list[dict[str, Any]] = []
    recording = leader.record_analytic and followers.record_analytic
    shadow = _Shadow(k_max, V) if recording else None
    stats = SolverStats(sc.controller.solver)
    x = sc.initial_states()
    u = np.empty((V, 4))
    wind = sc.wind.series(k_max, dt, sc.rng("wind"))
    calm = sc.wind.is_calm
    sensors = vehicles.sensors
    seen = None if sc.sensors.is_perfect else np.empty((k_max, V, 12))
    estimating = leader.offset_free is not None and followers.offset_free is not None
    disturbance = np.full((k_max, V, 3), np.nan) if estimating else None
    status, message = ExitStatus.COMPLETED, f"reached t = {sc.duration:g} s (duration)"
    tol = sc.verdict_limits().altitude_tolerance_m
    hold_until: float | None = None
    done_at: float | None = None
    route_at: float | None = None
    names = sc.vehicle_names
    wall0 = time.perf_counter()
    k = 0
    # A start beyond the plant's limits ends the run before any controller sees it.
    start, why = plant.check(x, np.zeros((V, 4)))
    if start is not None:
        status, message, k_max = start, f"t = 0.0 s: {why}", 0
    try:
        for k in range(k_max):
            t = k * dt
            states[k] = x
            if k in switch_at:  # instantaneous: every rollout was built before flight
                which = switch_at[k]
                net.switch_topology(graphs[which])
                followers.switch_topology(which)
                switched.append({"t_s": t, "topology": which, "edges": _edges(graphs[which])})
                logger.info("t = %.1f s: topology switched to %r", t, graphs[which])
            y = sensors.measure(k, x)
            if seen is not None:
                seen[k] = y
            # What each follower publishes: its (estimated) state, eq. (43).
            published = followers.observe(y[1:])
            net.publish_states(k, published, followers.estimates[1][:, 0])
            lo = leader.step(y[0])
            u[0] = lo.controls
            _record(
                stats,
                shadow,
                k,
                t,
                names,
                _LEADER,
                (lo.horizontal,),
                lo.solve_time,
                lo.horizontal.first[None],
                None if lo.analytic is None else lo.analytic[None],
            )
            net.send_trajectories(k, lo.formation, lo.altitude)
            active[k] = lo.active_waypoint
            heading[k] = lo.formation_heading
            if lo.reference is not None:
                reference[k] = lo.reference
            target[k] = lo.altitude_target
            desired[k, :, :2] = lo.formation[:, 0]
            desired[k, :, 2] = lo.altitude[0]
            received = net.received()
            fl = followers.step(y[1:], received)
            u[1:] = fl.controls
            ages[k] = received.trajectory_age
            _record(
                stats,
                shadow,
                k,
                t,
                names,
                _FOLLOWERS,
                fl.plans,
                fl.solve_time,
                fl.moments,
                fl.analytic,
            )
            controls[k] = u
            if disturbance is not None and leader.offset_free is not None:
                disturbance[k, 0] = leader.offset_free.disturbances
                disturbance[k, 1:] = followers.disturbances
            # x is the state the last check passed (the start's, then each step's),
            # so only the new controls can fail; the check reads the controls first,
            # so run in full when they fail it says what a full one says.
            bad = None
            if not np.isfinite(u).all():
                bad, why = plant.check(x, u)
            if bad is not None:
                status, message = bad, f"t = {t:.1f} s: {why}"
                k += 1
                break
            x = plant.step(x, u, None if calm else wind[k])
            controls[k] = plant.applied_controls
            bad, why = plant.check(x, u)
            if bad is not None:
                status, message = bad, f"t = {t + dt:.1f} s: {why}"
                k += 1
                break
            # Done: on the last waypoint *and* at the last altitude target
            # (case III, a climb rate, has none); then the hold starts.
            if lo.done and route_at is None:
                route_at = t
            if lo.done and hold_until is None and not abs(-x[0, 2] - lo.altitude_target) > tol:
                hold_until = t + sc.hold_time
                done_at = t
            if hold_until is not None and t >= hold_until:
                status = ExitStatus.COMPLETED
                message = f"leader reached the last waypoint; held {sc.hold_time:g} s"
                k += 1
                break
            if progress is not None and k % PROGRESS_EVERY == 0:
                progress(k, k_max)
        else:
            k = k_max
    except SolverError as exc:
        status, message = ExitStatus.SOLVER_FAILURE, f"t = {k * dt:.1f} s: {exc}"
    except KeyboardInterrupt:
        status, message = ExitStatus.INTERRUPTED, f"t = {k * dt:.1f} s: interrupted by the user"
    except (FormctlError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        # A controller refusing its input mid-flight: the run so far is kept.
        status = ExitStatus.CONTROLLER_ERROR
        message = f"t = {k * dt:.1f} s: {type(exc).__name__}: {exc}"
        logger.error("run ended by a controller error: %s", message)
    wall = time.perf_counter() - wall0
    if progress is not None:  # the run is over: show it whole, however it ended
        progress(k, k)
    return SimulationLog(
        t=np.arange(k) * dt,
        states=states[:k].copy(),
        controls=controls[:k].copy(),
        desired=desired[:k].copy(),
        offsets=np.array(leader.pattern.offsets),
        waypoints=sc.waypoint_array(),
        active_waypoint=active[:k].copy(),
        formation_heading=heading[:k].copy(),
        leader_reference=reference[:k].copy(),
        altitude_target=target[:k].copy(),
        mission_done_s=done_at,
        route_done_s=route_at,
        trajectory_age=ages[:k].copy(),
        network=_network_record(net, sc, switched),
        wind=None if calm else wind[:k].copy(),
        measured=None if seen is None else seen[:k].copy(),
        disturbance=None if disturbance is None else disturbance[:k].copy(),
        vehicle_names=tuple(sc.vehicle_names),
        exit_status=status,
        exit_message=message,
        solver=sc.controller.solver,
        solver_stats=stats,
        scenario=sc.name,
        control_period=dt,
        wall_time_s=wall,
        meta={
            "seed": sc.seed,
            "horizon": sc.controller.horizon,
            "formation_mode": sc.controller.formation_mode,
            "turn_radius_m": leader.waypoints.turn_radius,
            "velocity": sc.controller.velocity,
            "tilt_compensation": sc.controller.tilt_compensation,
            "waypoint_labels": [wp.label for wp in sc.waypoints],
            "yaw_mode": sc.controller.yaw_mode,
            "gain_scaling": sc.followers.gain_scaling,
            "offset_free": sc.controller.offset_free,
            # Which plant flew: our EOM or RotorPy's multirotor (and which vehicle).
            "plant": sc.plant.model,
            "vehicle": sc.plant.vehicle_name,
        },
        **({} if shadow is None else shadow.fields(k)),
    )


#: The log's rows of the leader and of the followers.
_LEADER, _FOLLOWERS = slice(0, 1), slice(1, None)


def _edges(topology: Any) -> list[list[int]]:
    """A graph's links ``[receiver, sender]`` (node numbers), for the record."""
    a = topology.adjacency
    return [[int(i), int(j)] for i, j in zip(*np.nonzero(a), strict=True)]


def _network_record(net: Network, sc: Scenario, switched: list[dict[str, Any]]) -> dict[str, Any]:
    """What the network did in the run (``SimulationLog.network``)."""
    n_f = sc.n_followers

    def name(node: int | None) -> str:
        if node is None:
            return "*"
        return "leader" if node == n_f else f"follower{node + 1}"

    outages = [
        {
            "sender": name(o.sender),
            "receiver": name(o.receiver),
            "start_s": o.start,
            "end_s": o.end,
        }
        for o in getattr(net.channel, "outages", ())
    ]
    return {
        "channel": repr(net.channel),
        "compensation": sc.network.compensation,
        "messages": {
            "sent": net.messages_sent,
            "lost": net.messages_lost,
            "delivered": net.messages_delivered,
            "late": net.messages_late,
            "dropped_by_switch": net.messages_dropped,
        },
        "outages": outages,
        "switches": switched,
    }


class _Shadow:
    """Per step and vehicle: the MPC's first control, the closed form's, active rows."""

    def __init__(self, k_max: int, n_vehicles: int) -> None:
        self.moments = np.full((k_max, n_vehicles, 2), np.nan)
        self.analytic = np.full((k_max, n_vehicles, 2), np.nan)
        self.active = np.zeros((k_max, n_vehicles), dtype=int)

    def record(
        self,
        k: int,
        rows: slice,
        moments: np.ndarray,
        analytic: np.ndarray | None,
        plans: tuple[Any, ...] | None,
    ) -> None:
        self.moments[k, rows] = moments
        if analytic is not None:
            self.analytic[k, rows] = analytic
        if plans is not None:
            self.active[k, rows] = [
                0 if p.solution is None else p.solution.active_constraints for p in plans
            ]

    def fields(self, k: int) -> dict[str, np.ndarray]:
        return {
            "moments": self.moments[:k].copy(),
            "analytic_moments": self.analytic[:k].copy(),
            "active_constraints": self.active[:k].copy(),
        }


def _record(
    stats: SolverStats,
    shadow: _Shadow | None,
    k: int,
    t: float,
    names: tuple[str, ...],
    rows: slice,
    plans: tuple[Any, ...] | None,
    solve_time: float,
    moments: np.ndarray,
    analytic: np.ndarray | None,
) -> None:
    """One step's horizontal solves of the vehicles ``names[rows]`` (the leader, or the
    followers): a QP backend's plans one by one (status, fallback, its own time,
    iterations); the closed form's one product shared out equally."""
    if plans is None or plans[0].solution is None:
        n = len(moments)
        stats.record_many(n, solve_time / n, "optimal")
    else:
        for plan, name in zip(plans, names[rows], strict=True):
            sol = plan.solution
            stats.record(sol.solve_time, sol.status.value, plan.fallback, sol.iterations)
            if plan.fallback is not None:
                _log_fallback(stats, t, name, plan)
    if shadow is not None:
        shadow.record(k, rows, moments, analytic, plans)


#: Fallbacks logged one by one; the rest are counted in the metrics.
LOGGED_FALLBACKS = 5


def _log_fallback(stats: SolverStats, t: float, vehicle: str, plan: Any) -> None:
    stats.n_fallbacks += 1
    n = stats.n_fallbacks
    if n <= LOGGED_FALLBACKS:
        logger.warning(
            "t = %.1f s: %s's QP solve ended %s; controls from the %s fallback%s",
            t,
            vehicle,
            plan.solution.status.value,
            plan.fallback,
            " (further fallbacks are only counted)" if n == LOGGED_FALLBACKS else "",
        )
