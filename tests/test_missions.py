"""Any mission, any heading, any formation: random missions and rotated ones, flown.

* :func:`sims.missions.random_mission` draws valid, reproducible scenarios in
  the documented ranges;
* twenty of them fly to completion with the default controllers (drawn from a
  fixed campaign seed under CI, from a fresh one locally; the seed is in every
  failure message), with the formation back within 1 m after every corner of
  at most 90 deg within 10 s;
* the ``turn`` mission rotated to any of ``psi = 0, +-90, 180`` deg (route,
  initial yaw and slots together) flies the same to 5 %: the yaw frame of the
  MPC makes the closed loop invariant to the direction it faces;
* a start facing away from the first leg is flown as a turn of the formation.
"""

from __future__ import annotations

import math
import os
import secrets
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from tolerances import TOL

from formctl.heading import FormationHeading
from sims.missions import MISSION_PATTERNS, random_mission, topology_adjacency
from sims.runner import simulate
from sims.scenario import load_scenario

#: The required numbers for missions nobody tuned on (requirements, not tolerances).
ACCEPTANCE = {
    "recovery_s": 10.0,  # back under 1 m within 10 s after a corner of <= 90 deg
    "corner_deg": 90.0,
    "rotation_rel": 0.05,  # rotated missions: the same metrics to 5 %
}
#: Under CI the campaign is the same every run; locally each run draws a new one.
CAMPAIGN_SEED = 2026 if os.environ.get("CI") else secrets.randbits(32)
N_MISSIONS = 20


def _fly(index: int) -> dict:
    scenario = random_mission(np.random.default_rng([CAMPAIGN_SEED, index]), name=f"m{index}")
    m = simulate(scenario).metrics
    return {
        "index": index,
        "description": scenario.description,
        "exit_status": m["exit_status"],
        "exit_message": m["exit_message"],
        "corners": m["corners"],
        "min_separation_m": m["min_separation_m"],
    }


@pytest.fixture(scope="module")
def campaign() -> list[dict]:
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        return list(pool.map(_fly, range(N_MISSIONS)))


# --- the generator -----------------------------------------------------------------------


def test_random_missions_are_reproducible_and_in_range():
    kinds = set()
    for i in range(40):
        s = random_mission(np.random.default_rng([7, i]))
        assert s == random_mission(np.random.default_rng([7, i]))
        wp = s.waypoint_array()
        assert 3 <= len(wp) <= 8
        legs = np.linalg.norm(np.diff(np.vstack([[0.0, 0.0], wp]), axis=0), axis=1)
        # The waypoints are rounded to 1 mm, which moves a leg's length by <= 1.5 mm.
        assert np.all((legs >= 40.0 - 1e-2) & (legs <= 150.0 + 1e-2))
        courses = np.arctan2(*np.diff(np.vstack([[0.0, 0.0], wp]), axis=0).T[::-1])
        turns = np.degrees(np.abs(np.angle(np.exp(1j * np.diff(courses)))))
        # Slack for recomputing the angles; rounding the waypoints moves a turn by up
        # to ~3e-3 deg, so a turn drawn that close to 150 deg would fail this.
        assert np.all(turns <= 150.0 + 1e-6)
        assert np.all((s.leg_speeds() >= 2.0) & (s.leg_speeds() <= 6.0))
        assert 1 <= s.n_followers <= 8
        assert s.formation_pattern().min_separation >= 4.0 - TOL["limit_slack"]
        kinds.add(s.followers.pattern)
    assert kinds >= {"line", "v", "custom"}
    # Three followers: every pattern, the fixed-size ones too.
    threes = {
        random_mission(np.random.default_rng([9, i]), n_followers=(3, 3)).followers.pattern
        for i in range(40)
    }
    assert threes == {"triangle", "diamond", "line", "v", "custom"}
    # The first legs point every way.
    first = [random_mission(np.random.default_rng([8, i])).waypoint_array()[0] for i in range(40)]
    angles = np.degrees(np.arctan2([p[1] for p in first], [p[0] for p in first]))
    assert angles.min() < -90.0
    assert angles.max() > 90.0


def test_topology_families():
    rng = np.random.default_rng(0)
    for kind in ("star", "chain", "ring", "random"):
        a = topology_adjacency(kind, 5, rng)
        assert a.shape == (6, 6)
        assert np.all(a[:5, 5] == 1)
        assert not a[5].any()
    ring = topology_adjacency("ring", 5, rng)[:5, :5]
    assert np.array_equal(ring, ring.T)
    assert np.all(ring.sum(axis=1) == 2)
    chain = topology_adjacency("chain", 5, rng)[:5, :5]
    assert np.array_equal(chain, chain.T)
    assert chain.sum() == 8
    with pytest.raises(ValueError, match=r"kind must be one of"):
        topology_adjacency("mesh", 3, rng)
    with pytest.raises(ValueError, match="patterns must be a non-empty subset"):
        random_mission(rng, patterns=("hexagon",))
    with pytest.raises(TypeError, match=r"rng must be a numpy\.random\.Generator"):
        random_mission(3)
    assert set(MISSION_PATTERNS) >= {"triangle", "custom"}


# --- twenty of them, flown ---------------------------------------------------------------


@pytest.mark.slow
def test_every_random_mission_completes(campaign):
    failed = [r for r in campaign if r["exit_status"] != "completed"]
    assert not failed, f"campaign seed {CAMPAIGN_SEED}: " + "; ".join(
        f"mission {r['index']} ({r['description']}): {r['exit_message']}" for r in failed
    )


@pytest.mark.slow
def test_the_formation_recovers_after_every_corner(campaign):
    slow = [
        (r["index"], c)
        for r in campaign
        for c in r["corners"]
        if c["angle_deg"] <= ACCEPTANCE["corner_deg"]
        and (c["recovery_s"] is None or c["recovery_s"] > ACCEPTANCE["recovery_s"])
    ]
    assert not slow, f"campaign seed {CAMPAIGN_SEED}: slow recoveries {slow}"
    assert all(r["min_separation_m"] > 2.0 for r in campaign)


# --- rotated missions fly alike ------------------------------------------------------------


def rotated_turn(psi: float):
    """The ``turn`` mission turned by ``psi`` about its start: route, yaw and slots."""
    base = load_scenario("turn")
    c, s = math.cos(psi), math.sin(psi)
    waypoints = [
        {**wp, "x": c * wp["x"] - s * wp["y"], "y": s * wp["x"] + c * wp["y"]}
        for wp in base.to_dict()["waypoints"]
    ]
    return base.with_overrides(waypoints=waypoints, leader={"psi": psi})


def summary(metrics: dict) -> dict[str, float]:
    followers = [v for v in metrics["vehicles"].values() if v["role"] == "follower"]
    tilt = max(
        max(v["max_abs_roll_deg"], v["max_abs_pitch_deg"]) for v in metrics["vehicles"].values()
    )
    return {
        "tilt_deg": tilt,
        "formation_rms": max(v["formation_error_m"]["rms"] for v in followers),
        "formation_max": max(v["formation_error_m"]["max"] for v in followers),
        "straight_rms": max(v["formation_error_m"]["rms_straight"] for v in followers),
        "altitude_rms": max(abs(v["altitude_error_m"]["rms"]) for v in followers),
        "sim_time_s": metrics["sim_time_s"],
    }


@pytest.fixture(scope="module")
def rotations() -> dict[str, dict[str, float]]:
    angles = {"0": 0.0, "+90": math.pi / 2, "-90": -math.pi / 2, "180": math.pi}
    return {k: summary(simulate(rotated_turn(a)).metrics) for k, a in angles.items()}


@pytest.mark.slow
@pytest.mark.parametrize("yaw", ["+90", "-90", "180"])
def test_the_turn_mission_flies_the_same_facing_any_way(rotations, yaw):
    ref, got = rotations["0"], rotations[yaw]
    for key, value in ref.items():
        # 5 % of the value, or 1 cm / 0.1 deg where the value is tiny.
        floor = 0.1 if key == "tilt_deg" else 0.01
        assert got[key] == pytest.approx(value, rel=ACCEPTANCE["rotation_rel"], abs=floor), key


def test_a_start_facing_away_from_the_first_leg_is_flown_as_a_turn():
    # The first report: (0, -80) then (-80, -80), vehicles facing north.
    s = load_scenario("turn").with_overrides(
        waypoints=[{"x": 0.0, "y": -80.0}, {"x": -80.0, "y": -80.0}], duration=70.0
    )
    result = simulate(s)
    m = result.metrics
    assert m["exit_status"] == "completed", m["exit_message"]
    start = m["corners"][0]
    assert start["label"] == "start"
    assert start["angle_deg"] == pytest.approx(90.0)
    # The formation heading turned from north to west, then south, within its limits.
    psi = np.unwrap(result.log.formation_heading)
    assert psi[0] == 0.0
    assert psi[-1] == pytest.approx(-math.pi, abs=0.02)  # settled by the end: 1 deg
    limit = FormationHeading(s.formation_pattern().radius, 0.1).max_rate
    assert np.max(np.abs(np.diff(psi))) <= limit * 0.1 * (1 + TOL["limit_slack"])
    worst = max(
        v["formation_error_m"]["max"] for v in m["vehicles"].values() if v["role"] == "follower"
    )
    assert worst < 2.0


# --- topologies the consensus cannot fly are refused before flight ------------------------


def ring_of_five(gain_scaling: str | None = None):
    adjacency = topology_adjacency("ring", 5, np.random.default_rng(0)).astype(int).tolist()
    followers = {"pattern": "line", "count": 5, "abreast": True, "initial_positions": None}
    if gain_scaling is not None:
        followers["gain_scaling"] = gain_scaling
    return load_scenario("straight").with_overrides(
        followers=followers, topology={"adjacency": adjacency, "kind": None}, duration=40.0
    )


def test_a_ring_of_five_with_the_papers_gains_is_refused_before_flight():
    from formctl.exceptions import TopologyError
    from sims.runner import build

    with pytest.raises(
        TopologyError,
        match=r"follower 1 \(node 0\) is unstable: spectral radius 1\.4325 >= 1 .*"
        r"use gain scaling 'normalised' \(followers\.gain_scaling\)",
    ):
        build(ring_of_five())


def test_the_cli_refuses_it_in_one_line(tmp_path, capsys):
    from sims.cli import main

    path = tmp_path / "ring5.toml"
    path.write_text(ring_of_five().to_toml(), encoding="utf-8")
    assert (
        main(["simulate", "--scenario", str(path), "--quiet", "--out", str(tmp_path / "o")]) == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "spectral radius 1.4325" in err[0]
    assert "normalised" in err[0]
    assert not (tmp_path / "o").exists()


def test_a_ring_of_five_with_normalised_gains_flies():
    m = simulate(ring_of_five("normalised")).metrics
    assert m["exit_status"] == "completed", m["exit_message"]
    followers = [v for v in m["vehicles"].values() if v["role"] == "follower"]
    assert max(v["formation_error_m"]["rms_straight"] for v in followers) < 0.5


# --- yaw: held where it started, or turned with the course ---------------------------------


def test_a_formation_facing_west_holds_its_yaw():
    m = simulate(rotated_turn(-math.pi / 2)).metrics
    # Every vehicle keeps facing west (no spin to north): yaw stays within 3 deg of -90.
    for v in m["vehicles"].values():
        assert abs(v["max_abs_yaw_deg"] - 90.0) <= 3.0


@pytest.mark.skipif("daqp" not in __import__("solvers").available(), reason="daqp not installed")
def test_course_yaw_flies_the_turn_with_the_tilt_box_held_in_the_body_axes():
    s = load_scenario("turn").with_overrides(
        controller={
            "yaw_mode": "course",
            "solver": "daqp",
            "tilt_limit_deg": 10.0,
            "tilt_margin_deg": 0.5,
        }
    )
    result = simulate(s)
    m = result.metrics
    assert m["exit_status"] == "completed", m["exit_message"]
    # The leader ends facing east, its course on the second leg.
    final_yaw = result.log.states[-60:, 0, 8]
    assert np.all(np.abs(final_yaw - math.pi / 2) < math.radians(5.0))
    # The yaw turned while the tilt box bounded body pitch and roll: 10 deg + linearisation.
    tilt = max(max(v["max_abs_roll_deg"], v["max_abs_pitch_deg"]) for v in m["vehicles"].values())
    assert tilt <= 10.5
