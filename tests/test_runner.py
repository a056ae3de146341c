"""The closed loop (sims.runner) on the shipped scenarios: the 6DOF closed loop's requirements.

The comprehensive maneuver (Section 7.2) is flown once per module and every
acceptance item is checked on that one run, measured from the log where the
item is a property of the flight (attitude, climb rates, altitude error) and
cross-checked against :func:`sims.evaluation.metrics.compute_metrics`.  Every exit status
of :class:`sims.log.ExitStatus` is produced by a real mechanism on a short
run: a NaN injected into a step's output, tight runaway limits, an infeasible
hard constraint, a progress callback that raises ``KeyboardInterrupt``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest
from tolerances import TOL

import solvers
from formctl.params import QuadrotorParams
from sims.evaluation.metrics import compute_metrics, formation_errors, inertial_velocities
from sims.log import ExitStatus
from sims.output.outputs import CSV_COLUMNS
from sims.plants.plant import Plant, RunawayLimits
from sims.runner import SimulationResult, build, run, simulate
from sims.scenario import load_scenario

#: The closed loop's required numbers (requirements, not numerical tolerances).
ACCEPTANCE = {
    "hover_drift_m": 0.01,  # hover: drift < 1 cm over 10 s
    "tilt_deg": 25.0,  # |roll|, |pitch| (the paper's claim, Section 8)
    "yaw_deg": 3.0,
    "straight_rms_m": 1.5,  # per follower, straight legs
    "straight_max_m": 4.0,
    "turn_max_m": 5.0,  # improved formation mode, through the 90 deg turns
    "climb_rate_abs": 0.3,  # the 4 and -4 m/s ramps: +-0.3 m/s
    "climb_target_abs": 0.5,  # 20 m and 60 m: +-0.5 m
    "altitude_rms_m": 0.2,  # followers vs the leader
}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
HAVE_DAQP = "daqp" in solvers.available()
HAVE_OSQP = "osqp" in solvers.available()


def short(name: str, duration: float, **controller) -> object:
    """A shipped scenario cut to ``duration`` [s], with ``[controller]`` overrides."""
    overrides = {"duration": duration}
    if controller:
        overrides["controller"] = controller
    return load_scenario(name).with_overrides(**overrides)


def climb_rate(leader_states: np.ndarray) -> np.ndarray:
    """The leader's climb rate ``h_dot = -z_dot`` [m/s] (Eq. (8))."""
    return -inertial_velocities(leader_states)[:, 2]


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def comprehensive():
    """The comprehensive maneuver with the defaults, flown once (~3 s)."""
    scenario = load_scenario("comprehensive")
    vehicles = build(scenario)
    log = run(vehicles)
    metrics = compute_metrics(log, initial_heading=scenario.leader.psi)
    return SimpleNamespace(scenario=scenario, vehicles=vehicles, log=log, metrics=metrics)


@pytest.fixture(scope="module")
def turn_modes():
    """The one-turn scenario in both formation modes."""
    return {mode: simulate("turn", formation_mode=mode) for mode in ("paper", "improved")}


def followers(metrics: dict) -> dict:
    return {n: v for n, v in metrics["vehicles"].items() if v["role"] == "follower"}


# --------------------------------------------------------------------------- hover, straight
def test_hover_stays_put_for_10_s():
    result = simulate("hover")
    log = result.log
    assert log.exit_status is ExitStatus.COMPLETED
    assert log.t[-1] >= 10.0 - log.control_period - TOL["time_grid_abs"]
    drift = np.linalg.norm(log.states[:, :, :3] - log.states[:1, :, :3], axis=-1)
    assert drift.max() < ACCEPTANCE["hover_drift_m"]
    # Standing still takes exactly the weight (Section 6.2: T = m g + dT, dT = 0).
    thrust = log.controls[:, :, 0]
    np.testing.assert_allclose(thrust, QuadrotorParams().hover_thrust, rtol=TOL["roundoff_rel"])


def test_straight_formation_converges_from_off_slot_starts():
    log = simulate("straight").log
    assert log.exit_status is ExitStatus.COMPLETED
    err = formation_errors(log.states, log.offsets)  # (K, N_F)
    t = log.t
    initial = err[0]
    assert np.all(initial > 3.0), "the scenario must start the followers off their slots"
    assert np.all(err[-1] < TOL["straight_converged_abs"])
    last = t >= t[-1] - 5.0
    assert np.all(err[last].max(axis=0) < TOL["straight_decay_ratio"] * initial)
    # No regrowth once converged: after 10 s the only disturbance left is the
    # leader braking onto the end point.
    later = t >= 10.0
    assert np.all(err[later].max(axis=0) < 2 * TOL["straight_decay_ratio"] * initial)


def test_progress_is_reported_every_50_steps_and_at_the_end():
    calls = []
    log = simulate("hover", progress=lambda k, n: calls.append((k, n))).log
    k_max = round(10.0 / log.control_period)
    assert calls == [(0, k_max), (50, k_max), (k_max, k_max)]


# --------------------------------------------------------------------------- exit statuses
def assert_clean_log(log, rows: int) -> None:
    """``rows`` complete control steps, every logged state finite."""
    assert log.t.shape == (rows,)
    assert log.states.shape[0] == log.controls.shape[0] == log.desired.shape[0] == rows
    assert np.isfinite(log.states).all()
    np.testing.assert_allclose(log.t, np.arange(rows) * log.control_period)


def test_nan_controls_end_the_run_as_non_finite_before_the_plant_sees_them():
    vehicles = build(short("straight", 10.0))
    # follower2's controls turn NaN from the 21st step on.
    block = vehicles.followers
    step, calls = block.step, []

    def poisoned(*args, **kwargs):
        out = step(*args, **kwargs)
        calls.append(None)
        if len(calls) <= 20:
            return out
        controls = out.controls.copy()
        controls[1] = np.nan
        return dataclasses.replace(out, controls=controls)

    block.step = poisoned
    log = run(vehicles)
    assert log.exit_status is ExitStatus.NON_FINITE
    assert log.exit_message == "t = 2.0 s: follower2 controls not finite: T_total = nan"
    # The step that produced the NaN is kept, with the controls as commanded.
    assert_clean_log(log, 21)
    assert np.isfinite(log.controls[:-1]).all()
    assert np.isnan(log.controls[-1, 2]).all()
    assert np.isfinite(log.controls[-1, [0, 1, 3]]).all()


def test_nan_state_from_the_plant_ends_the_run_as_non_finite():
    vehicles = build(short("straight", 10.0))
    plant_step, calls = vehicles.plant.step, []

    def diverging(x, u, wind=None):
        out = plant_step(x, u, wind)
        calls.append(None)
        if len(calls) == 31:
            out[3, 4] = np.nan  # follower 3's v
        return out

    vehicles.plant.step = diverging
    log = run(vehicles)
    assert log.exit_status is ExitStatus.NON_FINITE
    assert log.exit_message == "t = 3.1 s: follower3 state not finite: v = nan"
    # The NaN state is the step's result, never logged: the log ends on the step that made it.
    assert_clean_log(log, 31)
    assert np.isfinite(log.controls).all()


@pytest.mark.parametrize(
    ("limits", "pattern"),
    [
        (
            RunawayLimits(max_tilt_deg=5.0),
            r"^t = \d+\.\d s: \w+ tilted past 5 deg: (phi|theta) = ",
        ),
        (
            RunawayLimits(max_speed=2.0),
            r"^t = \d+\.\d s: \w+ speed 2\.\d\d m/s exceeds max_speed = 2 m/s$",
        ),
    ],
    ids=["tilt", "speed"],
)
def test_runaway_limits_end_the_run_and_keep_the_log(limits, pattern):
    scenario = short("straight", 20.0)
    vehicles = build(scenario)
    old = vehicles.plant
    vehicles.plant = Plant(
        old.params,
        old.n_vehicles,
        integration_step=old.integration_step,
        control_period=old.control_period,
        limits=limits,
        vehicle_names=old.vehicle_names,
    )
    log = run(vehicles)
    assert log.exit_status is ExitStatus.RUNAWAY
    assert re.match(pattern, log.exit_message), log.exit_message
    rows = log.t.size
    assert 1 <= rows < 200
    assert_clean_log(log, rows)
    # The message's time is that of the state that broke the limit: one period after the last row.
    t_msg = float(log.exit_message.split(" ")[2])
    # The message prints t with 1 decimal: half a unit in that place (half a period).
    assert math.isclose(t_msg, rows * log.control_period, abs_tol=0.05)


@pytest.mark.skipif(not HAVE_DAQP, reason="DAQP (an exact active-set QP solver) not installed")
def test_infeasible_hard_constraint_with_fallback_raise_is_a_solver_failure():
    # 0.5 deg of tilt and a small moment box leave no feasible plan once the
    # followers accelerate toward their slots; DAQP detects infeasibility exactly.
    limits = {"solver": "daqp", "tilt_limit_deg": 0.5, "input_limit": 0.05}
    log = run(build(short("straight", 10.0, fallback="raise", **limits)))
    assert log.exit_status is ExitStatus.SOLVER_FAILURE
    assert re.match(
        r"^t = \d+\.\d s: backend 'daqp' returned status 'primal_infeasible' .*"
        r"choose fallback='previous' or 'analytic'",
        log.exit_message,
    ), log.exit_message
    rows = log.t.size
    assert 1 <= rows < 100
    assert_clean_log(log, rows)
    assert np.isfinite(log.controls).all()  # the failed step is not logged
    # The same problem with a fallback flies on: the policy, not the QP, ends the run.
    rescued = run(build(short("straight", 10.0, fallback="analytic", **limits)))
    assert rescued.exit_status is ExitStatus.COMPLETED
    assert rescued.solver_stats.fallbacks.count("analytic") > 0


def test_keyboard_interrupt_in_the_progress_callback_is_interrupted():
    seen = []

    def progress(k, k_max):
        # One Ctrl-C, as a user presses it while the bar is drawn at step 100.
        seen.append(k)
        if k == 100 and seen.count(k) == 1:
            raise KeyboardInterrupt

    log = simulate(short("straight", 40.0), progress=progress).log
    assert log.exit_status is ExitStatus.INTERRUPTED
    assert log.exit_message == "t = 10.0 s: interrupted by the user"
    assert_clean_log(log, 100)
    assert np.isfinite(log.controls).all()
    assert seen == [0, 50, 100, 100]  # the bar is closed at the step the run stopped


def test_an_uninstalled_solver_is_refused_before_the_run():
    with pytest.raises(solvers.BackendNotAvailableError, match=r"solver 'nope', which is not"):
        simulate("hover", solver="nope")


# --------------------------------------------------------------------------- comprehensive
@pytest.mark.slow
def test_comprehensive_completes_at_the_holding_point(comprehensive):
    log, sc = comprehensive.log, comprehensive.scenario
    assert log.exit_status is ExitStatus.COMPLETED
    assert log.exit_message == f"leader reached the last waypoint; held {sc.hold_time:g} s"
    assert comprehensive.metrics["exit_status"] == "completed"
    assert log.active_waypoint[-1] == len(sc.waypoints) - 1
    assert log.t[-1] < sc.duration
    assert np.linalg.norm(log.states[-1, 0, :2] - sc.waypoint_array()[-1]) < 1.0


@pytest.mark.slow
def test_comprehensive_attitude_stays_within_the_papers_limits(comprehensive):
    log, metrics = comprehensive.log, comprehensive.metrics
    roll, pitch = np.degrees(np.abs(log.states[:, :, 6])), np.degrees(np.abs(log.states[:, :, 7]))
    yaw = np.degrees(np.abs((log.states[:, :, 8] + np.pi) % (2 * np.pi) - np.pi))
    assert roll.max() <= ACCEPTANCE["tilt_deg"]
    assert pitch.max() <= ACCEPTANCE["tilt_deg"]
    assert yaw.max() <= ACCEPTANCE["yaw_deg"]
    for v, name in enumerate(log.vehicle_names):
        m = metrics["vehicles"][name]
        rel = TOL["summary_stat_rel"]
        assert math.isclose(m["max_abs_roll_deg"], roll[:, v].max(), rel_tol=rel)
        assert math.isclose(m["max_abs_pitch_deg"], pitch[:, v].max(), rel_tol=rel)
        # Yaw wrapped to [-180, 180) two ways (here with %, the metrics' own way):
        # round-off of angles wound up by whole turns (measured 6e-14 relative).
        assert math.isclose(m["max_abs_yaw_deg"], yaw[:, v].max(), rel_tol=1e-9)
        assert m["within_tilt_limit"] is True


@pytest.mark.slow
def test_comprehensive_formation_on_straight_legs_and_through_turns(comprehensive):
    metrics = comprehensive.metrics
    # Both statistics see real flight: the 133 s circle alone is turn time;
    # the middle of the 90 m columns and of the long final legs is straight
    # (3 s before and 8 s after each corner count as turn).
    assert metrics["segments"]["turn_s"] >= 130.0
    assert metrics["segments"]["straight_s"] >= 60.0
    for name, m in followers(metrics).items():
        f = m["formation_error_m"]
        assert f["rms_straight"] <= ACCEPTANCE["straight_rms_m"], name
        assert f["max_straight"] <= ACCEPTANCE["straight_max_m"], name
        assert f["max_turn"] <= ACCEPTANCE["turn_max_m"], name
        # Nowhere (transient included) is a follower farther off its slot.
        assert f["max"] <= ACCEPTANCE["turn_max_m"], name


@pytest.mark.slow
def test_comprehensive_followers_track_the_leaders_altitude(comprehensive):
    log, metrics = comprehensive.log, comprehensive.metrics
    h = -log.states[:, :, 2]
    err = h[:, 1:] - h[:, :1]
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert np.all(rms <= ACCEPTANCE["altitude_rms_m"])
    for i, (name, m) in enumerate(followers(metrics).items()):
        # The same statistic of the logged samples (measured 1.2e-15 apart).
        assert math.isclose(m["altitude_error_m"]["rms"], rms[i], rel_tol=1e-9), name


def ramp_windows(scenario, log, decel_time: float) -> list[dict]:
    """When each altitude event's reference ramp is active, rebuilt from the log.

    An event tied to waypoint ``i`` is the leader's command from the step in
    which waypoint ``i`` is passed (``active_waypoint > i``) until the next
    event's waypoint is passed.  Under a command with a target, the reference
    of Eq. (39) is a ramp at the commanded rate while the leader is at least
    ``|rate| * decel_time`` from the target, and the target itself after
    (:class:`formctl.references.VerticalReference`).
    """
    events = sorted(scenario.altitude_events().items())
    h = -log.states[:, 0, 2]
    out = []
    for n, (wp, cmd) in enumerate(events):
        in_force = log.active_waypoint > wp
        if n + 1 < len(events):
            in_force &= log.active_waypoint <= events[n + 1][0]
        ramp = in_force & (np.abs(cmd.target - h) >= abs(cmd.rate) * decel_time)
        last = np.flatnonzero(in_force)[-1]
        out.append({"command": cmd, "ramp": ramp, "in_force": in_force, "end_alt": h[last]})
    return out


@pytest.mark.slow
def test_comprehensive_leader_climbs_and_descends_at_the_commanded_rates(comprehensive):
    sc, log = comprehensive.scenario, comprehensive.log
    decel = comprehensive.vehicles.leader.vertical_reference.decel_time
    rate = climb_rate(log.states[:, 0])
    windows = ramp_windows(sc, log, decel)
    commanded = [(w["command"].target, w["command"].rate) for w in windows]
    assert commanded == [(20.0, 4.0), (0.0, -4.0), (60.0, 0.45), (0.0, -2.0)]
    measured = []
    for w in windows:
        target, rc = w["command"].target, w["command"].rate
        ramp = w["ramp"]
        # The ramp covers the whole climb but the last |rc| * decel_time metres:
        # at least 80 % of that time (the leader lags the ramp by a fraction of
        # a second as it accelerates).
        start_alt = -log.states[np.argmax(w["in_force"]), 0, 2]
        expected_s = (abs(target - start_alt) - abs(rc) * decel) / abs(rc)
        assert ramp.sum() * log.control_period >= 0.8 * expected_s
        # Median: robust to the ~0.5 s acceleration at the start of the ramp,
        # which would bias a mean by ~10 % on the 4 s ramps of the 4 m/s climbs.
        median = float(np.median(rate[ramp]))
        measured.append(median)
        assert abs(median - rc) <= ACCEPTANCE["climb_rate_abs"], (target, rc, median)
        # The target is reached before the next event (20 m, 0 m, 60 m) or the end (0 m).
        assert abs(w["end_alt"] - target) <= ACCEPTANCE["climb_target_abs"], (target, w)
    # Cross-check with the metrics' own segment detection: the same four
    # segments, starting where the ramps do, each peaking at the commanded rate.
    segs = comprehensive.metrics["leader_climb"]
    assert [s["direction"] for s in segs] == ["climb", "descent", "climb", "descent"]
    for s, w, (target, rc) in zip(segs, windows, commanded, strict=True):
        start = log.t[np.argmax(w["ramp"])]
        assert abs(s["start_s"] - start) <= 1.0
        assert abs(s["peak_rate"] - rc) <= ACCEPTANCE["climb_rate_abs"]
        assert abs(s["settled_alt"] - target) <= ACCEPTANCE["climb_target_abs"]
    # On the long ramps (0.45 and -2 m/s) the segment is almost all ramp, so
    # its median rate is the same statistic as ours.  (On the 4 m/s ramps the
    # segment also holds the slow exponential approach to the target, which
    # pulls its median far below the ramp rate: not a climb-rate measure.)
    for s, median in zip(segs[2:], measured[2:], strict=True):
        # Two medians of nearly the same ramp samples: 0.05 m/s, a ninth of the
        # slowest ramp.
        assert abs(s["cruise_rate"] - median) <= 0.05


# --------------------------------------------------------------------------- formation modes
@pytest.mark.slow
def test_paper_formation_mode_loses_the_formation_in_the_turn(turn_modes):
    paper, improved = turn_modes["paper"], turn_modes["improved"]
    for result in (paper, improved):
        assert result.log.exit_status is ExitStatus.COMPLETED
    assert (paper.log.meta["plant"], paper.log.meta["vehicle"]) == ("formctl", None)
    assert paper.log.meta["formation_mode"] == "paper"
    assert paper.log.meta["turn_radius_m"] == 0.0  # the paper's sharp corner
    assert improved.log.meta["formation_mode"] == "improved"
    p, i = followers(paper.metrics), followers(improved.metrics)
    for name in p:
        p_turn = p[name]["formation_error_m"]["max_turn"]
        i_turn = i[name]["formation_error_m"]["max_turn"]
        assert i_turn <= ACCEPTANCE["turn_max_m"], name
        assert p_turn > i_turn, (name, p_turn, i_turn)
        assert p[name]["within_tilt_limit"]
        assert i[name]["within_tilt_limit"]


# --------------------------------------------------------------------------- outputs, solver
@pytest.mark.slow
def test_write_produces_the_output_folder(comprehensive, tmp_path):
    log, metrics = comprehensive.log, comprehensive.metrics
    result = SimulationResult(log, metrics)
    files = result.write(tmp_path / "run")
    assert result.files == files
    for key in ("metrics", "timeseries", "summary"):
        assert files[key].is_file()
        assert files[key].parent == tmp_path / "run"
    pngs = [p for k, p in files.items() if k not in ("metrics", "timeseries", "summary")]
    assert len(pngs) >= 10  # Figs. 13-22 and the formation error
    for png in pngs:
        assert png.suffix == ".png"
        assert png.read_bytes()[:8] == PNG_MAGIC
    assert json.loads(files["metrics"].read_text()) == metrics
    lines = files["timeseries"].read_text().splitlines()
    assert lines[0] == ",".join(CSV_COLUMNS)
    assert len(lines) == 1 + log.t.size * len(log.vehicle_names)
    last = lines[-1].split(",")
    assert last[1] == log.vehicle_names[-1]
    assert float(last[CSV_COLUMNS.index("x")]) == log.states[-1, -1, 0]
    summary = files["summary"].read_text()
    assert "comprehensive" in summary
    assert "completed" in summary
    assert all(p.name in summary for p in pngs)


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_OSQP, reason="OSQP not installed")
def test_solver_override_runs_osqp_and_matches_the_analytic_run():
    analytic = simulate("straight")
    osqp = simulate("straight", solver="osqp")
    assert osqp.metrics["solver"] == "osqp"
    assert osqp.log.solver_stats.backend == "osqp"
    assert osqp.metrics["solver_stats"]["status_counts"] == {
        "optimal": osqp.metrics["solver_stats"]["n_solves"]
    }
    assert osqp.log.exit_status is ExitStatus.COMPLETED
    # Without constraints both solve the same QP, so the closed loops agree
    # to the OSQP accuracy over the whole run (per control channel, relative
    # to its largest value).
    a, o = analytic.log.controls, osqp.log.controls
    assert a.shape == o.shape
    scale = np.abs(a).max(axis=(0, 1))
    assert np.all(np.abs(a - o).max(axis=(0, 1)) <= TOL["closed_loop_backend_rel"] * scale)
    np.testing.assert_array_equal(osqp.log.t, analytic.log.t)


def test_one_seed_gives_bit_identical_runs():
    # Every random draw of a run comes from the scenario's seed (Scenario.rng),
    # so two runs of one scenario are the same to the last bit.
    s = load_scenario("turn").with_overrides(duration=8.0, seed=11)
    a, b = simulate(s).log, simulate(s).log
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.controls, b.controls)
    np.testing.assert_array_equal(a.formation_heading, b.formation_heading)
    assert s.rng().random() == s.rng().random()
    assert s.with_overrides(seed=12).rng().random() != s.rng().random()
    assert build(s).rng.random() == s.rng().random()


def test_the_work_estimate_knows_rotorpy_is_slower():
    from sims.scenario.work import (
        SECONDS_PER_VEHICLE_STEP,
        SECONDS_PER_VEHICLE_STEP_ROTORPY,
        estimate_work,
    )

    sc = load_scenario("straight")
    ours = estimate_work(sc)
    theirs = estimate_work(sc.with_overrides(plant={"model": "rotorpy"}))
    assert theirs.control_steps == ours.control_steps
    assert theirs.seconds / ours.seconds == pytest.approx(
        SECONDS_PER_VEHICLE_STEP_ROTORPY / SECONDS_PER_VEHICLE_STEP
    )
    assert theirs.seconds > 10 * ours.seconds
