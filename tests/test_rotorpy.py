"""RotorPy as a second plant: frames, parameters, open-loop agreement with ours, a short run.

The frame conversions need only SciPy and are always tested; everything that
flies RotorPy's multirotor is skipped, with the reason, when the optional
extra ``formctl[rotorpy]`` is not installed.
"""

from __future__ import annotations

import importlib.util
import math
import sys

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from tolerances import TOL

from formctl.dynamics import inertial_velocity, mixer, rotation_i2b
from sims.plants.airframe import PlantSettings
from sims.plants.plant import Plant
from sims.plants.rotorpy.frames import (
    controls_from_ctbm,
    ctbm_from_controls,
    euler_from_quaternion,
    quaternion_from_euler,
    rotorpy_state,
    state_from_rotorpy,
    vector_to_enu,
    vector_to_ned,
)
from sims.scenario import Scenario, ScenarioError

needs_rotorpy = pytest.mark.skipif(
    importlib.util.find_spec("rotorpy") is None,
    reason='RotorPy is not installed (optional extra): pip install "formctl[rotorpy]"',
)
VEHICLES = ("hummingbird", "crazyflie")

_angle = st.floats(-math.pi, math.pi)
_tilt = st.floats(-1.4, 1.4)  # away from theta = 90 deg (eq. 9)
_num = st.floats(-1e3, 1e3)


# --------------------------------------------------------------------------- frames
@given(_angle, _tilt, st.floats(-20.0, 20.0))
def test_quaternion_round_trip_keeps_the_wound_up_heading(phi, theta, psi):
    q = quaternion_from_euler([phi, theta, psi])
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=TOL["frames_roundtrip_abs"])
    back = euler_from_quaternion(q, psi_near=psi)
    assert np.allclose(
        rotation_i2b(back), rotation_i2b([phi, theta, psi]), atol=TOL["frames_roundtrip_abs"]
    )
    assert back[2] == pytest.approx(psi, abs=TOL["frames_roundtrip_abs"])


@given(st.lists(_num, min_size=3, max_size=3), st.lists(_num, min_size=3, max_size=3))
def test_world_vectors_round_trip(p, w):
    assert np.allclose(vector_to_ned(vector_to_enu(p)), p, atol=TOL["frames_roundtrip_abs"])
    enu = vector_to_enu(w)
    assert enu[2] == -w[2]  # up is minus down
    assert (enu[0], enu[1]) == (w[1], w[0])  # east, north


@given(
    st.lists(_num, min_size=3, max_size=3),
    st.lists(st.floats(-30, 30), min_size=3, max_size=3),
    _angle,
    _tilt,
    st.floats(-10.0, 10.0),
    st.lists(st.floats(-5, 5), min_size=3, max_size=3),
)
@example([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], math.pi, 1.25, 0.0, [0.0, 0.0, 0.0])  # roll at pi
def test_state_round_trip(pos, vel, phi, theta, psi, rates):
    x = np.array([*pos, *vel, phi, theta, psi, *rates])
    s = rotorpy_state(x, [1.0, 2.0, 3.0, 4.0], [1.0, 2.0, 3.0])
    back = state_from_rotorpy(s, psi_near=psi)
    # Roll is an angle: pi and -pi are one attitude (hypothesis drew phi = pi,
    # decoded as -pi), so it is compared on the circle; the rest as numbers.
    # Angles back from a quaternion at tilts up to 80 deg: round-off times
    # 1 / cos(theta) <= 6, on positions to 1e3 m (measured 2.6e-14).
    assert abs(np.angle(np.exp(1j * (back[6] - phi)))) <= 1e-8
    rest = [i for i in range(12) if i != 6]
    assert np.allclose(back[rest], x[rest], atol=1e-8)
    # RotorPy's v is the world velocity: ours rotated by R_B2I (eq. 7), then to ENU.
    assert np.allclose(
        s["v"], vector_to_enu(inertial_velocity(x)), atol=TOL["frames_roundtrip_abs"]
    )
    assert s["wind"].tolist() == [2.0, 1.0, -3.0]


def test_frames_of_a_level_vehicle_facing_east():
    s = rotorpy_state([0, 0, -10, 2, 0, 0, 0, 0, math.pi / 2, 0.1, 0.2, 0.3], np.zeros(4))
    assert np.allclose(s["x"], [0, 0, 10])  # 10 m up
    assert np.allclose(s["v"], [2, 0, 0])  # body-forward is east = ENU x
    assert np.allclose(s["q"], [0, 0, 0, 1])  # FLU body = ENU world
    assert s["w"].tolist() == [0.1, -0.2, -0.3]  # FRD -> FLU


@given(st.lists(st.floats(-1e2, 1e2), min_size=4, max_size=4))
def test_controls_round_trip_through_cmd_ctbm(u):
    c = ctbm_from_controls(u)
    assert c["cmd_thrust"] == u[0]
    assert np.array_equal(controls_from_ctbm(c["cmd_thrust"], c["cmd_moment"]), u)


# --------------------------------------------------------------------------- schema
def _scenario(**plant):
    return {"name": "t", "duration": 1.0, "plant": plant, "waypoints": [{"x": 10.0, "y": 0.0}]}


@pytest.mark.parametrize(
    ("plant", "location", "words"),
    [
        ({"model": "gazebo"}, "plant.model", "must be one of formctl, rotorpy"),
        ({"model": "rotorpy", "vehicle": "x"}, "plant.vehicle", "hummingbird, crazyflie"),
        ({"vehicle": "crazyflie"}, "plant.vehicle", "only used with model = 'rotorpy'"),
        ({"model": "rotorpy", "drag": [0.1, 0.1, 0.1]}, "plant.drag", "its own drag"),
        ({"model": "rotorpy", "thrust_scale": 0.9}, "plant.thrust_scale", "own k_eta"),
        ({"aero": False}, "plant.aero", "only used with model = 'rotorpy'"),
    ],
)
def test_plant_model_errors_are_located(plant, location, words):
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(_scenario(**plant), source="t.toml")
    assert info.value.location == location
    assert words in str(info.value)
    assert str(info.value).startswith(f"t.toml: {location} ")


def test_wind_on_rotorpy_needs_no_drag_but_aero():
    doc = _scenario(model="rotorpy") | {"wind": {"mean": [0.0, 2.0, 0.0]}}
    assert Scenario.from_dict(doc).plant.vehicle_name == "hummingbird"
    doc["plant"]["aero"] = False
    with pytest.raises(ScenarioError, match=r"wind has no effect with plant\.aero = false"):
        Scenario.from_dict(doc)


# --------------------------------------------------------------------------- CLI
def test_plant_rotorpy_without_rotorpy_exits_2_with_the_install_hint(
    monkeypatch, tmp_path, capsys
):
    from sims.cli import main

    for name in [m for m in sys.modules if m == "rotorpy" or m.startswith("rotorpy.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "rotorpy", None)  # import rotorpy -> ImportError
    out = tmp_path / "run"
    code = main(["simulate", "--scenario", "hover", "--plant", "rotorpy", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert 'pip install "formctl[rotorpy]"' in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


# --------------------------------------------------------------------------- RotorPy
@needs_rotorpy
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_params_from_the_parameter_file(vehicle):
    from sims.plants.rotorpy.vehicles import quadrotor_params, rotor_thrust_limits, vehicle_params

    quad = vehicle_params(vehicle)
    p = quadrotor_params(quad)
    assert (p.m, p.Ixx, p.Iyy, p.Izz, p.g) == (
        quad["mass"],
        quad["Ixx"],
        quad["Iyy"],
        quad["Izz"],
        9.81,
    )
    roundoff = TOL["roundoff_rel"]
    assert pytest.approx(np.linalg.norm(quad["rotor_pos"]["r1"]), rel=roundoff) == p.L
    assert p.k_tau == pytest.approx(quad["k_m"] / quad["k_eta"], rel=roundoff)
    t_min, t_max = rotor_thrust_limits(quad)
    assert t_min == 0.0
    assert 4 * t_max > p.hover_thrust  # it can hover


@needs_rotorpy
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_rotorpy_allocation_is_our_mixer(vehicle):
    """RotorPy's f_to_TM, in our frames and rotor order, is eq. (12) with k_tau = k_m / k_eta."""
    from rotorpy.vehicles.multirotor import Multirotor

    from sims.plants.rotorpy.vehicles import quadrotor_params, vehicle_params

    quad = vehicle_params(vehicle)
    ours = mixer(quadrotor_params(quad))
    theirs = np.diag([1.0, 1.0, -1.0, -1.0]) @ Multirotor(quad).f_to_TM  # FLU -> FRD rows
    # Ours: 1 front-left, 2 rear-left, 3 rear-right, 4 front-right; RotorPy r1..r4 =
    # front-left, front-right, rear-right, rear-left.
    order = [0, 3, 2, 1]
    # Built from the same parameter file values by RotorPy and by us: equal to an ulp
    # (measured 1e-16 relative); a swapped rotor or sign is off by O(1).
    assert np.allclose(theirs[:, order], ours, rtol=1e-9, atol=TOL["ulp_abs"])


def _pair(vehicle, *, aero=False, lag=True, n=1):
    from sims.plants.rotorpy.plant import TIGHT_INTEGRATOR, RotorPyPlant
    from sims.plants.rotorpy.vehicles import quadrotor_params, vehicle_params

    quad = vehicle_params(vehicle)
    p = quadrotor_params(quad)
    settings = PlantSettings(model="rotorpy", vehicle=vehicle, aero=aero)
    theirs = RotorPyPlant(p, n, settings=settings, integrator=TIGHT_INTEGRATOR)
    truth = PlantSettings(motor_time_constant=quad["tau_m"] if lag else 0.0)
    ours = Plant(p, n, truth=truth, backend="numpy", integration_step=0.001)
    return p, theirs, ours


def _fly(plant, x, schedule):
    out = [x]
    for u in schedule:
        out.append(plant.step(out[-1], u))
    return np.array(out)[:, 0]


@needs_rotorpy
@pytest.mark.parametrize("aero", [False, True])
def test_hover_stays_put(aero):
    p, theirs, _ = _pair("hummingbird", aero=aero)
    x = np.zeros((1, 12))
    x[0, 2], x[0, 8] = -10.0, 0.7
    path = _fly(theirs, x, [np.array([[p.hover_thrust, 0.0, 0.0, 0.0]])] * 20)
    assert np.abs(path - x[0]).max() < TOL["rotorpy_hover_abs"]
    assert theirs.check(path[-1:], theirs.applied_controls) == (None, "")
    hover = [[p.hover_thrust, 0, 0, 0]]
    assert np.allclose(theirs.applied_controls, hover, atol=TOL["roundoff_abs"])


def _doublet(p, axis, size):
    """+size for 0.2 s, -size for 0.2 s, then hover for 0.6 s, on control ``axis``."""
    du = np.zeros(4)
    du[axis] = size
    hover = np.array([p.hover_thrust, 0.0, 0.0, 0.0])
    return [(hover + s * du)[None] for s in (1, 1, -1, -1, 0, 0, 0, 0, 0, 0)]


@pytest.mark.slow
@needs_rotorpy
@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize(("axis", "moved"), [(1, [1, 6]), (2, [0, 7]), (3, [8])])
def test_attitude_doublets_and_yaw_match_our_plant(vehicle, axis, moved):
    """Roll moves east (y), pitch north (x), yaw psi: same numbers as ours, same signs."""
    p, theirs, ours = _pair(vehicle)
    inertia = (p.Ixx, p.Iyy, p.Izz)[axis - 1]
    x = np.zeros((1, 12))
    x[0, 2], x[0, 8] = -10.0, 0.4
    schedule = _doublet(p, axis, 0.2 * inertia)  # 0.2 rad/s^2
    a, b = _fly(theirs, x, schedule), _fly(ours, x, schedule)
    assert np.abs(a - b).max() < TOL["rotorpy_attitude_abs"]
    assert np.abs(b[:, moved] - x[0, moved]).max() > 100 * TOL["rotorpy_attitude_abs"]


@pytest.mark.slow
@needs_rotorpy
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_thrust_doublet_matches_our_plant(vehicle):
    p, theirs, ours = _pair(vehicle)
    x = np.zeros((1, 12))
    x[0, 2] = -10.0
    schedule = _doublet(p, 0, 0.1 * p.hover_thrust)
    a, b = _fly(theirs, x, schedule), _fly(ours, x, schedule)
    excursion = np.abs(b[:, 2] - x[0, 2]).max()
    assert b[:, 2].min() < x[0, 2]  # it climbed (z down)
    assert np.abs(a[:, 2] - b[:, 2]).max() < TOL["rotorpy_thrust_rel"][vehicle] * excursion


@needs_rotorpy
def test_unmatched_lag_is_seen():
    """The comparison can fail: our plant without RotorPy's rotor lag differs by far more."""
    p, theirs, ours = _pair("hummingbird", lag=False)
    x = np.zeros((1, 12))
    x[0, 2] = -10.0
    schedule = _doublet(p, 1, 0.2 * p.Ixx)
    a, b = _fly(theirs, x, schedule), _fly(ours, x, schedule)
    assert np.abs(a - b).max() > 50 * TOL["rotorpy_attitude_abs"]


@needs_rotorpy
def test_wind_pushes_downwind_through_rotorpy_aero():
    p, theirs, _ = _pair("hummingbird", aero=True)
    x = np.zeros((1, 12))
    x[0, 2] = -10.0
    hover = np.array([[p.hover_thrust, 0.0, 0.0, 0.0]])
    for _ in range(10):
        x = theirs.step(x, hover, wind=[0.0, 3.0, 0.0])  # blowing to the east
    v = inertial_velocity(x[0])
    assert v[1] > 0.1
    assert abs(v[0]) < 1e-3 * v[1]  # no drift across the wind: a thousandth of the speed


@needs_rotorpy
def test_non_finite_state_is_reported_not_raised():
    p, theirs, _ = _pair("hummingbird", n=2)
    x = np.zeros((2, 12))
    x[1, 3] = np.nan
    u = np.tile([p.hover_thrust, 0.0, 0.0, 0.0], (2, 1))
    x1 = theirs.step(x, u)
    status, message = theirs.check(x1, theirs.applied_controls)
    assert status is not None
    assert message.startswith("follower 1 ")
    assert np.isfinite(x1[0]).all()


@needs_rotorpy
def test_make_plant_and_nominal_params_follow_the_model():
    from sims.plants.interface import PlantInterface, make_plant, nominal_params
    from sims.plants.rotorpy.plant import RotorPyPlant

    settings = PlantSettings(model="rotorpy", vehicle="crazyflie", mass_scale=1.1)
    p = nominal_params(settings)
    plant = make_plant(settings, p, 3)
    assert isinstance(plant, RotorPyPlant)
    assert isinstance(plant, PlantInterface)
    assert p.m == 0.03
    assert plant.flown_params.m == pytest.approx(0.033)
    assert isinstance(make_plant(PlantSettings(), p, 3), Plant)


@needs_rotorpy
def test_rotorpy_wind_series_is_reproducible_and_leaves_no_trace():
    from sims.environment.wind import WindSettings

    wind = WindSettings(
        mean=(1.0, 2.0, 0.0),
        turbulence="moderate",
        altitude=20.0,
        source="rotorpy",
        gusts=[{"start": 1.0, "duration": 2.0, "amplitude": (0.0, 0.0, 4.0)}],
    )
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    a = wind.series(600, 0.1, np.random.default_rng(3))
    b = wind.series(600, 0.1, np.random.default_rng(3))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, wind.series(600, 0.1, np.random.default_rng(4)))
    assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    assert a[20, 2] > 3.5  # our 1-cosine gust peaks at t = 2 s, 4 m/s down
    # The mean of 50 s of moderate turbulence, correlated over seconds, is within a
    # few tenths of the mean wind (measured 0.06 m/s); a mean left out is 1-2 m/s off.
    assert np.allclose(a[100:].mean(axis=0)[:2], [1.0, 2.0], atol=0.3)
    steady = WindSettings(mean=(1.0, 2.0, 0.0), source="rotorpy")
    calm = steady.series(5, 0.1, np.random.default_rng(0))
    assert np.array_equal(calm, np.tile([1.0, 2.0, 0.0], (5, 1)))


@pytest.mark.slow
@needs_rotorpy
def test_short_scenario_flies_on_rotorpy():
    from sims.runner import simulate
    from sims.scenario import load_scenario

    sc = load_scenario("straight").with_overrides(
        plant={"model": "rotorpy"}, duration=6.0, controller={"solver": "daqp"}
    )
    result = simulate(sc)
    log = result.log
    assert log.exit_status.value == "completed", log.exit_message
    assert len(log.t) == 60
    assert np.isfinite(log.states).all()
    tilt = np.degrees(np.abs(log.states[:, :, 6:8])).max()
    assert 1.0 < tilt < 25.0  # it flew, within the paper's tilt
    assert np.abs(-log.states[:, :, 2] - 10.0).max() < 0.1  # altitude held
    # The outputs say which plant and vehicle flew.
    assert (result.metrics["meta"]["plant"], result.metrics["meta"]["vehicle"]) == (
        "rotorpy",
        "hummingbird",
    )


@needs_rotorpy
@pytest.mark.parametrize(
    ("argv", "model", "vehicle"),
    [
        (["--plant", "rotorpy"], "rotorpy", "hummingbird"),
        (["--vehicle", "crazyflie"], "rotorpy", "crazyflie"),  # implies --plant rotorpy
        (["--plant", "formctl"], "formctl", None),
    ],
)
def test_plant_options_map_to_the_plant_section(argv, model, vehicle):
    from sims.cli import build_parser
    from sims.cli.simulate import apply_plant_options
    from sims.scenario import load_scenario

    args = build_parser().parse_args(["simulate", *argv])
    plant = apply_plant_options(load_scenario("hover"), args).plant
    assert (plant.model, plant.vehicle_name) == (model, vehicle)


def test_vehicle_with_our_plant_is_a_usage_error():
    from sims.cli import build_parser
    from sims.cli.simulate import apply_plant_options
    from sims.scenario import load_scenario

    args = build_parser().parse_args(["simulate", "--plant", "formctl", "--vehicle", "crazyflie"])
    with pytest.raises(SystemExit, match="--vehicle needs --plant rotorpy"):
        apply_plant_options(load_scenario("hover"), args)


@needs_rotorpy
def test_malformed_wind_is_refused_by_name():
    from solvers.exceptions import DimensionError

    p, theirs, _ = _pair("hummingbird", n=2)
    x, u = np.zeros((2, 12)), np.tile([p.hover_thrust, 0.0, 0.0, 0.0], (2, 1))
    with pytest.raises(DimensionError, match=r"wind must have shape \(3,\) or \(2, 3\)"):
        theirs.step(x, u, wind=[1.0, 2.0])
