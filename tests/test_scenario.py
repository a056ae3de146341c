"""Scenario files: schema validation, round trips, helpers, and the shipped missions' design."""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from tolerances import TOL

from formctl import Topology, paper
from formctl.constraints import InputBox, InputRateBox, StateConstraint
from formctl.formation import FormationPattern
from formctl.strategy import ControllerSettings
from sims.environment.sensors import SensorSettings
from sims.environment.wind import Gust, WindSettings
from sims.plants.airframe import PlantSettings
from sims.scenario import (
    AltitudeEvent,
    ControllerSection,
    FollowersSection,
    LeaderSection,
    LimitsSection,
    NetworkLink,
    NetworkOutage,
    NetworkSection,
    Scenario,
    ScenarioError,
    Timing,
    TopologySection,
    TopologySwitch,
    Waypoint,
    available_scenarios,
    load_scenario,
)

SHIPPED = ("comprehensive", "hover", "straight", "turn")
DOCS = Path(__file__).resolve().parents[1] / "docs" / "scenarios.md"


def _legs(s: Scenario) -> np.ndarray:
    """Leg vectors of the route, starting at the leader's initial position."""
    pts = np.vstack([[s.leader.x, s.leader.y], s.waypoint_array()])
    return np.diff(pts, axis=0)


def _headings_deg(legs: np.ndarray) -> np.ndarray:
    return np.degrees(np.arctan2(legs[:, 1], legs[:, 0]))


def _turns_deg(legs: np.ndarray) -> np.ndarray:
    """Signed heading change at each interior vertex, in (-180, 180]."""
    return (np.diff(_headings_deg(legs)) + 180.0) % 360.0 - 180.0


def _planned_time(s: Scenario) -> float:
    return float(np.sum(np.linalg.norm(_legs(s), axis=1) / s.leg_speeds()))


# --- shipped scenarios -----------------------------------------------------------------


def test_every_shipped_scenario_is_listed():
    assert set(SHIPPED) <= set(available_scenarios())


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_loads_and_round_trips(name, tmp_path):
    s = load_scenario(name)
    assert s.name == name
    assert Scenario.from_dict(s.to_dict()) == s
    assert tomllib.loads(s.to_toml()) == s.to_dict()
    path = tmp_path / f"{name}-copy.toml"
    path.write_text(s.to_toml(), encoding="utf-8")
    assert load_scenario(path) == s


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_helpers_have_consistent_shapes(name):
    s = load_scenario(name)
    w, v = len(s.waypoints), s.n_followers + 1
    assert s.waypoint_array().shape == (w, 2)
    assert s.leg_speeds().shape == (w,)
    assert s.initial_states().shape == (v, 12)
    assert len(s.vehicle_names) == v
    assert s.vehicle_names[0] == "leader"
    assert s.graph().n_followers == s.n_followers == s.formation_pattern().n_followers
    # The planned flight and the hold fit in the simulated time.
    assert _planned_time(s) + s.hold_time <= s.duration


def test_load_by_name_equals_load_by_path():
    path = Path(__file__).resolve().parents[1] / "sims" / "scenarios" / "turn.toml"
    assert load_scenario(path) == load_scenario("turn")
    assert load_scenario(str(path)) == load_scenario("turn")


# --- the comprehensive maneuver (Section 7.2) -----------------------------------------


@pytest.fixture(scope="module")
def comprehensive() -> Scenario:
    return load_scenario("comprehensive")


def test_comprehensive_has_the_papers_47_waypoints_and_settings(comprehensive):
    s = comprehensive
    assert len(s.waypoints) == paper.N_WAYPOINTS == 47
    assert [wp.label for wp in s.waypoints] == [f"WP{i}" for i in range(1, 48)]
    assert s.n_followers == paper.N_FOLLOWERS
    assert s.followers.pattern == "triangle"
    assert s.formation_pattern() == FormationPattern.triangle(5.0)
    assert s.topology.kind == "paper"
    assert np.array_equal(s.graph().adjacency, Topology.paper().adjacency)
    assert (s.controller.horizon, s.controller.solver) == (20, "analytic")
    assert s.controller.formation_mode == "improved"
    # "the zero reference altitude": everybody starts at 0 m.
    assert np.all(s.initial_positions()[:, 2] == 0.0)


def test_comprehensive_altitude_events_are_the_papers(comprehensive):
    events = {
        i: (wp.altitude_event.altitude, wp.altitude_event.climb_rate)
        for i, wp in enumerate(comprehensive.waypoints)
        if wp.altitude_event is not None
    }
    assert events == {
        4: (paper.TERRAIN_ALTITUDE, paper.TERRAIN_CLIMB_RATE),  # WP5: 20 m at 4 m/s
        6: (0.0, paper.TERRAIN_DESCENT_RATE),  # WP7: 0 m at -4 m/s
        14: (paper.CIRCLE_TOP_ALTITUDE, paper.CIRCLE_CLIMB_RATE),  # WP15: 60 m at 0.45 m/s
        37: (0.0, paper.FINAL_DESCENT_RATE),  # WP38: 0 m at -2 m/s
    }
    commands = comprehensive.altitude_events()
    assert {i: c.case for i, c in commands.items()} == dict.fromkeys(events, "IV")
    assert (commands[4].target, commands[4].rate) == (20.0, 4.0)


def test_comprehensive_circle_waypoints_lie_on_one_circle(comprehensive):
    pts = comprehensive.waypoint_array()[14:32]  # WP15..WP32
    assert len(pts) == 18
    # Algebraic (Kasa) circle fit: x^2 + y^2 = 2 a x + 2 b y + c, least squares.
    lhs = np.column_stack([2 * pts[:, 0], 2 * pts[:, 1], np.ones(len(pts))])
    (a, b, c), *_ = np.linalg.lstsq(lhs, (pts**2).sum(axis=1), rcond=None)
    radius = math.sqrt(c + a * a + b * b)
    dist = np.hypot(pts[:, 0] - a, pts[:, 1] - b)
    assert np.max(np.abs(dist - radius)) <= TOL["toml_coordinate_abs"]


def test_comprehensive_climb_on_the_circle_ends_as_the_circle_does(comprehensive):
    s = comprehensive
    legs = _legs(s)
    # Legs 15..31 are WP15 -> WP16 ... WP31 -> WP32 (leg i ends at waypoint i).
    circle_time = float(np.sum(np.linalg.norm(legs[15:32], axis=1) / s.leg_speeds()[15:32]))
    climb_time = paper.CIRCLE_TOP_ALTITUDE / paper.CIRCLE_CLIMB_RATE
    assert abs(circle_time - climb_time) <= TOL["circle_climb_sync_s"]


def test_comprehensive_mapping_is_a_lawnmower_of_straight_legs_and_right_angles(comprehensive):
    legs = _legs(comprehensive)[:9]  # start -> WP1 ... WP8 -> WP9
    # Every leg is along north or east, and every heading change is 0 or 90 deg.
    assert np.all(np.min(np.abs(legs), axis=1) == 0.0)
    turns = np.abs(_turns_deg(legs))
    assert set(np.round(turns, 9)) <= {0.0, 90.0}
    assert np.count_nonzero(turns) >= 4


def test_comprehensive_legs_leave_room_for_the_climbs_and_descents(comprehensive):
    s = comprehensive
    wp, speeds = s.waypoint_array(), s.leg_speeds()
    # Climb over the terrain from WP5 (index 4) completes before WP6.
    climb_time = paper.TERRAIN_ALTITUDE / paper.TERRAIN_CLIMB_RATE
    assert np.linalg.norm(wp[5] - wp[4]) >= climb_time * speeds[5]
    # Descent from WP7 completes before the next corner (WP8).
    descent_time = paper.TERRAIN_ALTITUDE / -paper.TERRAIN_DESCENT_RATE
    assert np.linalg.norm(wp[7] - wp[6]) >= descent_time * speeds[7]
    # Final descent from WP38 (index 37): 60 m at 2 m/s, on straight legs.
    final_time = paper.CIRCLE_TOP_ALTITUDE / -paper.FINAL_DESCENT_RATE
    legs = np.diff(wp[37:], axis=0)
    covered = np.cumsum(np.linalg.norm(legs, axis=1) / speeds[38:])
    n_straight = int(np.searchsorted(covered, final_time)) + 1
    assert covered[-1] >= final_time
    assert np.all(_turns_deg(legs[:n_straight]) == 0.0)


def test_comprehensive_mission_lasts_300_to_400_s(comprehensive):
    assert 300.0 <= _planned_time(comprehensive) <= 400.0


# --- the small scenarios ----------------------------------------------------------------


def test_hover_starts_on_its_only_waypoint_with_followers_on_their_slots():
    s = load_scenario("hover")
    assert s.waypoint_array().tolist() == [[s.leader.x, s.leader.y]]
    slots = s.leader.position[:2] + FormationPattern.triangle(5.0).offsets  # heading north
    assert np.allclose(s.initial_positions()[1:, :2], slots, rtol=0, atol=TOL["geometry_abs"])
    assert s.duration == 10.0


def test_straight_followers_start_a_few_metres_off_their_slots():
    s = load_scenario("straight")
    assert len(s.waypoints) == 1
    assert np.linalg.norm(s.waypoint_array()[0] - s.leader.position[:2]) >= 90.0
    slots = s.leader.position[:2] + s.formation_pattern().offsets  # heading north
    off = np.linalg.norm(s.initial_positions()[1:, :2] - slots, axis=1)
    assert np.all((off >= 1.0) & (off <= 5.0))


def test_turn_has_exactly_one_right_angle():
    turns = _turns_deg(_legs(load_scenario("turn")))
    assert turns.tolist() == [90.0]


# --- helpers ---------------------------------------------------------------------------


def _minimal(**top) -> dict:
    return {"name": "t", "duration": 60.0, "waypoints": [{"x": 10.0, "y": 0.0}], **top}


def test_leg_speeds_apply_from_the_leg_that_starts_at_the_waypoint():
    wps = [{"x": 10.0 * (i + 1), "y": 0.0} for i in range(5)]
    wps[1]["speed"] = 2.0
    wps[3]["speed"] = 3.0
    s = Scenario.from_dict(_minimal(leader={"cruise_speed": 4.0}, waypoints=wps))
    # Leg i ends at waypoint i: leg 0 (start -> WP1) and leg 1 at cruise speed,
    # legs 2-3 after WP2 at 2 m/s, leg 4 after WP4 at 3 m/s.
    assert s.leg_speeds().tolist() == [4.0, 4.0, 2.0, 2.0, 3.0]


def test_altitude_events_map_to_table3_cases():
    wps = [
        {"x": 10.0, "y": 0.0, "altitude_event": {"altitude": 5.0}},
        {"x": 20.0, "y": 0.0, "altitude_event": {"climb_rate": 0.5}},
        {"x": 30.0, "y": 0.0, "altitude_event": {"altitude": 0.0, "climb_rate": -1.0}},
        {"x": 40.0, "y": 0.0},
    ]
    events = Scenario.from_dict(_minimal(waypoints=wps)).altitude_events()
    assert {i: c.case for i, c in events.items()} == {0: "II", 1: "III", 2: "IV"}
    assert (events[2].target, events[2].rate) == (0.0, -1.0)


def test_default_initial_positions_are_the_slots_for_the_leaders_heading():
    s = Scenario.from_dict(
        _minimal(leader={"x": 1.0, "y": 2.0, "altitude": 3.0, "psi": math.pi / 2})
    )
    # Facing east: "behind" is west (-y), "left" is north (+x).  Triangle slots
    # (-5, 0), (-5, -5) left, (-5, 5) right.
    expected = [[1.0, 2.0, 3.0], [1.0, -3.0, 3.0], [6.0, -3.0, 3.0], [-4.0, -3.0, 3.0]]
    assert np.allclose(s.initial_positions(), expected, rtol=0, atol=TOL["geometry_abs"])
    states = s.initial_states()
    assert np.allclose(states[:, 2], -3.0)
    assert np.allclose(states[:, 8], math.pi / 2)
    assert np.all(states[:, [3, 4, 5, 6, 7, 9, 10, 11]] == 0.0)


def test_constraints_from_the_controller_settings():
    c = ControllerSection(
        tilt_limit_deg=25.0, tilt_margin_deg=2.0, input_limit=3.0, input_rate_limit=0.5
    )
    box, rate, tilt = c.constraints()
    assert isinstance(box, InputBox)
    assert box.upper.tolist() == [3.0, 3.0]
    assert box.lower.tolist() == [-3.0, -3.0]
    assert isinstance(rate, InputRateBox)
    assert rate.upper.tolist() == [0.5, 0.5]
    assert isinstance(tilt, StateConstraint)
    assert not tilt.soft
    # th~ = -g theta, ph~ = g phi (eq. 43): the bound is g * radians(25 - 2).
    bound = paper.GRAVITY * math.radians(23.0)
    assert np.allclose(tilt.upper, bound, rtol=TOL["closed_form_rel"], atol=0)
    assert c.has_constraints
    assert ControllerSection().constraints() == ()
    assert not ControllerSection().has_constraints
    (speed,) = ControllerSection(max_speed=6.0).constraints()
    assert speed.name == "speed"


def test_weights_default_to_eqs_45_to_49():
    q, r = LeaderSection().weights.horizontal()
    assert np.array_equal(q, paper.leader_horizontal_weights()[0])
    assert np.array_equal(r, paper.leader_horizontal_weights()[1])
    for got, want in zip(
        FollowersSection().weights.vertical(), paper.follower_vertical_weights(), strict=True
    ):
        assert np.array_equal(got, want)
    assert FollowersSection().consensus_gains().beta == paper.CONSENSUS_GAINS


def test_patterns_and_topologies_other_than_the_papers():
    s = Scenario.from_dict(
        _minimal(
            followers={"pattern": "line", "count": 4, "spacing": 3.0}, topology={"kind": "star"}
        )
    )
    assert s.formation_pattern() == FormationPattern.line(4, 3.0)
    assert s.graph().in_neighbours(0) == (4,)
    adjacency = [[0, 0, 1], [1, 0, 1], [0, 0, 0]]
    s = Scenario.from_dict(
        _minimal(
            followers={"pattern": "custom", "offsets": [[-4.0, -4.0], [-4.0, 4.0]]},
            topology={"adjacency": adjacency},
        )
    )
    assert s.graph().adjacency.tolist() == adjacency
    assert s.formation_pattern().n_followers == 2


def test_with_overrides_merges_sections_and_revalidates():
    s = load_scenario("comprehensive")
    t = s.with_overrides(controller={"horizon": 30, "solver": "osqp"}, seed=3)
    assert (t.controller.horizon, t.controller.solver, t.seed) == (30, "osqp", 3)
    assert t.controller.formation_mode == s.controller.formation_mode
    assert t.waypoints == s.waypoints
    assert s.controller.horizon == 20  # the original is untouched
    # None resets a key to its default.
    u = t.with_overrides(controller={"solver": None})
    assert u.controller.solver == "analytic"
    with pytest.raises(
        ScenarioError,
        match=r"^comprehensive\.toml \(overrides\): controller\.horizon must be >= 1",
    ):
        s.with_overrides(controller={"horizon": 0})


def test_dataclasses_replace_revalidates():
    c = ControllerSection()
    assert dataclasses.replace(c, horizon=5).horizon == 5
    with pytest.raises(ScenarioError, match=r"^horizon must be >= 1, got 0$"):
        dataclasses.replace(c, horizon=0)


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {
            "controller": {"input_limit": "rotor", "solver": "osqp"},
            "plant": {"rotor_limits": [0.0, 8.0]},
        },
    ],
    ids=["defaults", "rotor_limits"],
)
def test_each_vehicles_settings_are_built_once_with_its_own_weights(monkeypatch, overrides):
    # ControllerSettings validates everything it holds at construction; a scenario
    # builds the leader's and the followers' settings once each, never a placeholder
    # that is then copied with other weights.
    built = []
    check = ControllerSettings.__post_init__

    def counted(self):
        built.append(self.weights)
        check(self)

    data = load_scenario("turn").to_dict()
    for key, table in overrides.items():
        data[key] = {**data.get(key, {}), **table}
    monkeypatch.setattr(ControllerSettings, "__post_init__", counted)
    s = Scenario.from_dict(data)
    leader, followers = s.leader_settings(), s.follower_settings()
    assert built == [s.leader.weights, s.followers.weights]
    assert (leader.weights, followers.weights) == (s.leader.weights, s.followers.weights)
    rotor = s.plant.rotor_limits if s.controller.input_limit == "rotor" else None
    assert leader.rotor_limits == followers.rotor_limits == rotor
    assert leader.dt == followers.dt == s.timing.control_period


def test_unknown_solver_names_are_left_to_the_runner():
    s = Scenario.from_dict(_minimal(controller={"solver": "no_such_backend"}))
    assert s.controller.solver == "no_such_backend"


def test_scenarios_build_in_python_with_plain_sequences():
    s = Scenario(name="py", duration=5.0, waypoints=[Waypoint(3.0, 4.0, label="a")])
    assert isinstance(s.waypoints, tuple)
    assert s.leg_speeds().tolist() == [LeaderSection().cruise_speed]
    assert s.source == ""


# --- files -----------------------------------------------------------------------------


def test_a_file_without_name_takes_its_stem(tmp_path):
    path = tmp_path / "my_mission.toml"
    path.write_text("duration = 5.0\n[[waypoints]]\nx = 1.0\ny = 0.0\n", encoding="utf-8")
    assert load_scenario(path).name == "my_mission"


def test_errors_in_a_file_name_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(
        "duration = 5.0\n[[waypoints]]\nx = 1.0\ny = 0.0\nspeed = 2\n", encoding="utf-8"
    )
    with pytest.raises(ScenarioError, match=r"bad\.toml: waypoints\[0\]\.speed is not used") as e:
        load_scenario(path)
    assert e.value.source == str(path)
    assert e.value.location == "waypoints[0].speed"


def test_invalid_toml_is_a_scenario_error(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("duration = = 5\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"broken\.toml: is not valid TOML"):
        load_scenario(path)


def test_unknown_bare_name_lists_the_shipped_scenarios():
    with pytest.raises(ScenarioError, match=r"unknown scenario 'nope'; shipped: .*comprehensive"):
        load_scenario("nope")


def test_unreadable_paths_are_scenario_errors(tmp_path):
    absent = tmp_path / "absent.toml"
    with pytest.raises(ScenarioError, match=r"absent\.toml: does not exist$"):
        load_scenario(absent)
    with pytest.raises(ScenarioError, match=r": is a folder, not a scenario file"):
        load_scenario(tmp_path)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00name")
    with pytest.raises(ScenarioError, match=r"binary\.toml: is not UTF-8 text"):
        load_scenario(binary)


def test_a_file_without_read_permission_is_a_scenario_error(tmp_path, monkeypatch):
    path = tmp_path / "locked.toml"
    path.write_text('name = "x"\n')

    def refuse(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(self))

    # Root reads files whatever their mode; the refusal is what the OS would say.
    monkeypatch.setattr(Path, "read_text", refuse)
    with pytest.raises(ScenarioError, match=r"locked\.toml: cannot be read: Permission denied"):
        load_scenario(path)


def test_scenario_error_is_a_value_error():
    assert issubclass(ScenarioError, ValueError)


# --- validation: what is wrong and where -------------------------------------------------


def _set_in(path: str, value):
    """A mutation of the `turn` scenario dict: set `path` (dots and [i]) to `value`."""
    keys = [int(k) if k.isdigit() else k for k in re.findall(r"[^.\[\]]+", path)]

    def mutate(d):
        for k in keys[:-1]:
            d = d[k]
        if value is _DELETE:
            del d[keys[-1]]
        else:
            d[keys[-1]] = value

    return mutate


_DELETE = object()
_UNREACHABLE = [[0, 1, 0, 1], [1, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0]]

INVALID = [
    # unknown keys, top level and nested
    ("durration", 5.0, r"durration is not a known key \(did you mean 'duration'\?\)"),
    (
        "controller.horizn",
        5,
        r"controller\.horizn is not a known key \(did you mean 'horizon'\?\)",
    ),
    ("waypoints[1].spede", 1.0, r"waypoints\[1\]\.spede is not a known key"),
    ("waypoints[0].altitude_event", {"alt": 3.0}, r"waypoints\[0\]\.altitude_event\.alt is not"),
    # wrong types
    ("controller.horizon", "20", r"controller\.horizon must be an integer, got str"),
    ("controller.horizon", 20.0, r"controller\.horizon must be an integer, got float"),
    ("leader.cruise_speed", "fast", r"leader\.cruise_speed must be a real number, got str"),
    ("leader.x", True, r"leader\.x must be a real number, got bool"),
    ("seed", True, r"seed must be an integer, got bool"),
    ("name", 3, r"name must be a string, got int"),
    ("controller", 3, r"controller must be a table, got int 3"),
    ("waypoints", {"x": 1.0}, r"waypoints must be an array of tables \(\[\[waypoints\]\]\)"),
    ("controller.solver", 3, r"controller\.solver must be a backend name \(str\), got int"),
    ("controller.solver_settings", 3, r"controller\.solver_settings must be a table"),
    ("controller.tilt_soft", True, r"controller\.tilt_soft is not used without tilt_limit_deg"),
    ("followers.abreast", True, r"followers\.abreast is not used by pattern 'triangle'"),
    # bad values
    ("waypoints[0].speed", -1.0, r"waypoints\[0\]\.speed must be > 0, got -1\.0"),
    ("waypoints[1].speed", 2.0, r"waypoints\[1\]\.speed is not used on the last waypoint"),
    ("waypoints[1].y", 0.0, r"waypoints\[1\] must differ from waypoints\[0\]"),
    ("waypoints[0].x", _DELETE, r"waypoints\[0\]\.x is required"),
    ("waypoints", [], r"waypoints must hold at least one waypoint, got none"),
    ("waypoints", _DELETE, r"waypoints is required"),
    ("waypoints[0].altitude_event", {}, r"waypoints\[0\]\.altitude_event must give altitude"),
    (
        "waypoints[0].altitude_event",
        {"climb_rate": 0.0},
        r"waypoints\[0\]\.altitude_event\.climb_rate must be nonzero",
    ),
    ("controller.horizon", 0, r"controller\.horizon must be >= 1, got 0"),
    ("controller.horizon", 2, r"controller\.horizon must be >= 3 with fdm_boundary 'cubic'"),
    ("controller.fallback", "retry", r"controller\.fallback must be one of raise, previous, an"),
    ("controller.formation_mode", "tight", r"controller\.formation_mode must be one of 'paper'"),
    ("controller.formulation", "dense", r"controller\.formulation must be one of condensed, sp"),
    ("controller.fdm_boundary", "quartic", r"controller\.fdm_boundary must be one of 'cubic'"),
    ("controller.tilt_margin_deg", 2.0, r"controller\.tilt_margin_deg is not used without"),
    ("controller.tilt_limit_deg", 90.0, r"controller\.tilt_limit_deg must be < 90 deg"),
    ("controller.max_speed", 0.0, r"controller\.max_speed must be > 0, got 0\.0"),
    ("leader.reference_mode", "pursuit", r"leader\.reference_mode must be one of 'carrot'"),
    ("leader.vertical_r", -1.0, r"leader\.vertical_r must be > 0, got -1\.0"),
    ("leader.horizontal_r", [0.5, 0.0], r"leader\.horizontal_r\[1\] must be > 0, got 0\.0"),
    ("leader.horizontal_q", [1.0] * 7, r"leader\.horizontal_q must have shape \(8,\), got sha"),
    ("followers.gains", [13, 30, -60, 5], r"followers\.gains\[2\] must be >= 0, got -60\.0"),
    ("followers.pattern", "square", r"followers\.pattern must be one of 'triangle'"),
    ("followers.spacing", -1.0, r"followers\.spacing must be > 0, got -1\.0"),
    ("followers.count", 4, r"followers\.count must be 3 for pattern 'triangle', got 4"),
    ("followers.offsets", [[-5.0, 0.0]], r"followers\.offsets is not used by pattern 'triangle'"),
    (
        "followers.initial_positions",
        [[0.0, 1.0, 0.0]],
        r"followers\.initial_positions must have 3",
    ),
    (
        "followers.initial_positions",
        [[0.0, 0.0, 10.0], [-5.0, -5.0, 10.0], [-5.0, 5.0, 10.0]],
        r"followers\.initial_positions puts follower 1 and the leader 0 m apart",
    ),
    (
        "followers.initial_positions",
        [[-5.0, 0.0, 10.0], [-5.0, 5.0, 10.0], [-5.0, 5.0, 10.0]],
        r"followers\.initial_positions puts follower 3 and follower 2 0 m apart",
    ),
    ("timing.integration_step", 0.03, r"timing\.integration_step must divide control_period"),
    ("timing.integration_step", 0.2, r"timing\.integration_step must divide control_period"),
    ("timing.control_period", -0.1, r"timing\.control_period must be > 0, got -0\.1"),
    ("duration", -1.0, r"duration must be > 0, got -1\.0"),
    ("duration", 0.05, r"duration must be >= timing\.control_period"),
    ("hold_time", -1.0, r"hold_time must be >= 0, got -1\.0"),
    ("seed", -1, r"seed must be >= 0, got -1"),
    ("name", "  ", r"name must be a non-empty string"),
    # topology
    ("topology.adjacency", _UNREACHABLE, r"topology\.adjacency is invalid: .*not reachable"),
    ("topology.adjacency", [[0, 1], [0, 0]], r"topology\.adjacency must be 4 x 4"),
    ("topology.adjacency", [[0, 2, 0, 1]] * 4, r"topology\.adjacency entries must be 0 or 1"),
    (
        "topology.adjacency",
        [[0, 1], [0]],
        r"topology\.adjacency\[1\] must be an array of 2 numbers, got an array of 1 item$",
    ),
    ("topology.kind", "ring", r"topology\.kind must be one of 'paper', 'star', got str 'ring'"),
]


@pytest.mark.parametrize(("path", "value", "match"), INVALID, ids=[c[0] for c in INVALID])
def test_invalid_values_say_what_and_where(path, value, match):
    data = load_scenario("turn").to_dict()
    _set_in(path, value)(data)
    with pytest.raises(ScenarioError, match=f"^t\\.toml: (?:{match})"):
        Scenario.from_dict(data, source="t.toml")


def _with_followers(**followers) -> dict:
    data = load_scenario("turn").to_dict()
    data["followers"] = {k: v for k, v in followers.items() if v is not None}
    return data


@pytest.mark.parametrize(
    ("followers", "topology", "match"),
    [
        (
            {"pattern": "custom", "offsets": [[-5.0, 0.0], [-5.0, 0.0], [-5.0, 5.0]]},
            None,
            r"followers\.offsets must give every follower its own slot; followers 1 and 2",
        ),
        ({"pattern": "custom", "offsets": [[0.0, 0.0]]}, None, r"followers\.offsets must keep"),
        ({"pattern": "custom"}, None, r"followers\.offsets is required with pattern 'custom'"),
        (
            {"pattern": "custom", "offsets": [[-5.0, 0.0]], "spacing": 5.0},
            None,
            r"followers\.spacing is not used by pattern 'custom'",
        ),
        (
            {"pattern": "custom", "offsets": [[-5.0, 0.0]], "count": 2},
            None,
            r"followers\.count must be 1 for pattern 'custom', got 2",
        ),
        ({"pattern": "v", "count": 0}, None, r"followers\.count must be >= 1, got 0"),
        ({"pattern": "line", "count": 5}, {}, r"topology\.kind 'paper' \(Fig\. 1b\) needs 3"),
        ({}, {"kind": "star", "adjacency": [[0, 1], [0, 0]]}, r"topology must set kind or"),
    ],
)
def test_invalid_formations_and_networks(followers, topology, match):
    data = _with_followers(**followers)
    if topology is not None:
        data["topology"] = topology
    with pytest.raises(ScenarioError, match=f"^t\\.toml: {match}"):
        Scenario.from_dict(data, source="t.toml")


def test_tilt_margin_and_softness_are_checked_with_a_limit():
    with pytest.raises(ScenarioError, match=r"^tilt_margin_deg must be < tilt_limit_deg \(20\)"):
        ControllerSection(tilt_limit_deg=20.0, tilt_margin_deg=20.0)
    with pytest.raises(ScenarioError, match=r"^tilt_soft must be true or false, got int 1$"):
        ControllerSection(tilt_limit_deg=20.0, tilt_soft=1)
    (tilt,) = ControllerSection(tilt_limit_deg=20.0, tilt_soft=True).constraints()
    assert tilt.soft


def test_errors_of_sections_built_in_python_are_located_in_the_section():
    with pytest.raises(ScenarioError, match=r"^speed must be > 0, got -1\.0$"):
        Waypoint(0.0, 0.0, speed=-1.0)
    with pytest.raises(ScenarioError, match=r"^must give altitude and/or climb_rate"):
        AltitudeEvent()
    with pytest.raises(ScenarioError, match=r"^integration_step must divide"):
        Timing(integration_step=0.3)
    with pytest.raises(
        ScenarioError, match=r"^adjacency must have a zero diagonal \(no self loops\)"
    ):
        TopologySection(adjacency=[[1, 1], [0, 0]])
    with pytest.raises(ScenarioError, match=r"^waypoints\[0\]\.altitude_event\.altitude must"):
        Scenario(
            name="x",
            duration=5.0,
            waypoints=[{"x": 1.0, "y": 0.0, "altitude_event": {"altitude": "up"}}],
        )


# --- properties ------------------------------------------------------------------------

_coord = st.floats(-500.0, 500.0, allow_nan=False)
_speed = st.floats(0.1, 10.0)
_event = st.one_of(
    st.none(),
    st.fixed_dictionaries({"altitude": st.floats(0.0, 100.0)}),
    st.fixed_dictionaries({"climb_rate": st.sampled_from([-2.0, 0.45, 4.0])}),
    st.fixed_dictionaries(
        {"altitude": st.floats(0.0, 100.0), "climb_rate": st.sampled_from([-4.0, 1.5])}
    ),
)


@st.composite
def scenario_dicts(draw) -> dict:
    n = draw(st.integers(1, 6))
    waypoints = []
    for i in range(n):
        # Successive waypoints 1 m apart in x at least: consecutive ones differ.
        wp = {"x": 10.0 * i + draw(st.floats(1.0, 9.0)), "y": draw(_coord)}
        if i < n - 1 and draw(st.booleans()):
            wp["speed"] = draw(_speed)
        if (event := draw(_event)) is not None:
            wp["altitude_event"] = event
        if draw(st.booleans()):
            wp["label"] = draw(st.text(max_size=8))
        waypoints.append(wp)
    pattern = draw(st.sampled_from(["triangle", "diamond", "v", "line"]))
    return {
        "name": draw(st.text(min_size=1, max_size=12).filter(str.strip)),
        "seed": draw(st.integers(0, 2**32)),
        "duration": draw(st.floats(1.0, 1e3)),
        "controller": {
            "horizon": draw(st.integers(3, 40)),
            "tilt_limit_deg": draw(st.one_of(st.none(), st.floats(5.0, 45.0))),
            "solver": "osqp",
            "solver_settings": {"eps_abs": draw(st.floats(1e-9, 1e-3)), "verbose": False},
        },
        "leader": {"cruise_speed": draw(_speed), "psi": draw(st.floats(-3.0, 3.0))},
        "followers": {"pattern": pattern, "spacing": draw(st.floats(1.0, 20.0))},
        "topology": {"kind": "paper" if pattern in ("triangle", "diamond") else "star"},
        "waypoints": waypoints,
    }


@pytest.mark.slow
@given(scenario_dicts())
def test_any_valid_scenario_round_trips_through_dict_and_toml(data):
    data["controller"] = {k: v for k, v in data["controller"].items() if v is not None}
    s = Scenario.from_dict(data)
    assert Scenario.from_dict(s.to_dict()) == s
    assert Scenario.from_dict(tomllib.loads(s.to_toml())) == s
    assert len(s.leg_speeds()) == len(s.waypoints)
    assert set(s.altitude_events()) == {
        i for i, wp in enumerate(data["waypoints"]) if "altitude_event" in wp
    }


# --- documentation ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "cls",
    [
        Scenario,
        Timing,
        ControllerSection,
        LeaderSection,
        FollowersSection,
        TopologySection,
        LimitsSection,
        NetworkSection,
        NetworkOutage,
        NetworkLink,
        TopologySwitch,
        PlantSettings,
        WindSettings,
        Gust,
        SensorSettings,
        Waypoint,
        AltitudeEvent,
    ],
)
def test_every_schema_key_is_documented(cls):
    text = DOCS.read_text(encoding="utf-8")
    keys = [f.name for f in dataclasses.fields(cls) if f.init and f.name != "source"]
    # A key is documented in a table row (`| `key``, `` `x`, `y` ``) or as a section heading.
    forms = ("| `{}`", "`, `{}`", "## `[{}]`", "## `[[{}]]`")
    undocumented = [k for k in keys if not any(f.format(k) in text for f in forms)]
    assert undocumented == []


def test_to_dict_is_a_fresh_copy():
    nested = {"solver_kwargs": {"a": [1, 2]}}
    s = load_scenario("hover").with_overrides(
        controller={"solver": "qpsolvers:daqp", "solver_settings": nested}
    )
    d = s.to_dict()
    d["leader"]["x"] = 99.0
    d["controller"]["solver_settings"]["solver_kwargs"]["a"].append(3)
    assert s.leader.x == 0.0
    assert s.to_dict()["controller"]["solver_settings"] == nested
