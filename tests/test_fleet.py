"""The batched followers (formctl.fleet) fly exactly as the followers one by one.

Reference: the same scenario built with ``batch=False``, every follower a
:class:`FollowerStrategy` stepped on its own.  The two runs may differ only
by the order of floating-point operations (a batched product against a
matrix-vector product), so their states agree to ~1e-12 over tens of seconds
of closed loop; a wrong block (a missed correction, a transposed gather)
moves them by centimetres within a step.
"""

from __future__ import annotations

import numpy as np
import pytest

from formctl.fleet import FollowerFleet
from formctl.params import QuadrotorParams
from formctl.strategy import ControllerSettings
from sims.runner import build, run
from sims.scenario import load_scenario

#: States [m, m/s, rad, rad/s] and controls [N, N m] of the two runs.
TOL = 1e-9

CASES = {
    "paper topology, offset-free": ("comprehensive", 25.0, {}),
    "star, V of 6, course yaw, no offset-free": (
        "turn",
        20.0,
        {
            "followers": {"pattern": "v", "count": 6, "initial_positions": None},
            "topology": {"kind": "star"},
            "controller": {"yaw_mode": "course", "offset_free": False},
        },
    ),
    "daqp with the tilt box, body velocities": (
        "turn",
        15.0,
        {"controller": {"solver": "daqp", "tilt_limit_deg": 25.0, "velocity": "body"}},
    ),
    "switch to star, wind, noise, heavier vehicle": (
        "comprehensive",
        20.0,
        {
            "network": {"switches": [{"at": 8.0, "kind": "star"}]},
            "sensors": {"position_noise": 0.05},
            "wind": {"mean": [2.0, 1.0, 0.0], "turbulence": "light"},
            "plant": {"drag": [0.1, 0.1, 0.2], "mass_scale": 1.1, "rotor_limits": [0.0, 9.0]},
        },
    ),
}


def _runs(name: str, duration: float, overrides: dict, **kwargs):
    sc = load_scenario(name).with_overrides(duration=duration, **overrides)
    per_vehicle = build(sc, batch=False, **kwargs)
    batched = build(sc, **kwargs)
    assert per_vehicle.fleet is None
    assert batched.fleet is not None
    return run(per_vehicle), run(batched)


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_fleet_flies_as_the_followers_one_by_one(case):
    a, b = _runs(*CASES[case])
    assert a.exit_status is b.exit_status
    assert len(a.t) == len(b.t) > 100
    assert np.max(np.abs(a.states - b.states)) <= TOL
    assert np.max(np.abs(a.controls - b.controls)) <= TOL
    if a.disturbance is not None:
        assert np.max(np.abs(a.disturbance - b.disturbance)) <= TOL
    assert a.solver_stats.statuses == b.solver_stats.statuses
    assert np.array_equal(a.trajectory_age, b.trajectory_age)
    assert np.array_equal(a.desired, b.desired)


def test_fleet_records_the_closed_form_beside_the_moments():
    a, b = _runs("turn", 10.0, {}, record_analytic=True)
    for field in ("moments", "analytic_moments"):
        assert np.max(np.abs(getattr(a, field) - getattr(b, field))) <= TOL
    assert np.array_equal(a.active_constraints, b.active_constraints)


def test_a_faulty_network_steps_the_followers_one_by_one():
    """Aged and lost messages are each follower's own: no fleet then."""
    sc = load_scenario("turn").with_overrides(network={"loss": 0.2})
    assert build(sc).fleet is None


def test_followers_of_different_designs_are_not_a_fleet():
    vehicles = build(load_scenario("hover"), batch=False)
    followers = list(vehicles.followers)
    assert FollowerFleet.mismatch(followers) is None
    assert "index" in FollowerFleet.mismatch(followers[::-1])
    with pytest.raises(ValueError, match="cannot be stepped as one fleet: there are no followers"):
        FollowerFleet([])


def test_a_follower_built_from_a_template_is_the_follower_built_alone():
    """Shared designs (closed-form MPC, LQT, observer filters), own state."""
    from formctl import ControllerSettings, QuadrotorParams, Topology
    from formctl.follower import FollowerStrategy

    topology, params = Topology.paper(), QuadrotorParams()
    for settings in (ControllerSettings.follower(), _daqp_settings()):
        first = FollowerStrategy(0, topology, params, settings)
        alone = FollowerStrategy(1, topology, params, settings)
        shared = FollowerStrategy(1, topology, params, settings, template=first)
        assert shared.lqt is first.lqt
        assert (shared.mpc is first.mpc) == (first.mpc.backend is None)
        assert shared.offset_free is not first.offset_free
        assert shared.offset_free.horizontal.gain is first.offset_free.horizontal.gain
        rng = np.random.default_rng(3)
        for _ in range(15):
            state = np.zeros(12)
            state[:2], state[2] = rng.normal(0.0, 1.0, 2), -10.0
            n = len(alone.known)
            formation = rng.normal(0.0, 5.0, (n, settings.horizon + 1, 2))
            altitude = np.full(settings.horizon + 1, 10.0)
            neighbours = rng.normal(0.0, 0.5, (n - 1, 8))
            a = alone.step(state, formation, altitude, neighbours)
            b = shared.step(state, formation, altitude, neighbours)
            assert np.array_equal(a.controls, b.controls)
            # The template flies on: its own state must not leak into the others.
            first.step(
                state,
                rng.normal(0.0, 5.0, (len(first.known), settings.horizon + 1, 2)),
                altitude,
                rng.normal(0.0, 0.5, (len(first.known) - 1, 8)),
            )


def _daqp_settings():
    import dataclasses

    from formctl import ControllerSettings

    s = ControllerSettings.follower()
    return dataclasses.replace(s, mpc=dataclasses.replace(s.mpc, solver="daqp"))


@pytest.mark.parametrize("scenario", ["comprehensive", "turn"])
def test_the_closed_form_map_is_the_chain_block_by_block(scenario):
    """The fleet's one linear map gives the controls of FDM, rollouts, correction, turn
    and gains applied one after the other, at any inputs and yaws (to round-off)."""
    fleet = build(load_scenario(scenario)).fleet
    rng = np.random.default_rng(3)
    F, M = fleet.n, fleet.settings.horizon + 1
    fleet.estimate(rng.normal(size=(F, 8)), rng.normal(size=(F, 2)))
    if fleet._of is not None:  # a disturbance estimate that is not zero
        fleet._of.applied(rng.normal(size=(F, 2)), rng.uniform(-3, 3, F), rng.normal(size=F))
    xh, xv = fleet.estimate(rng.normal(size=(F, 8)), rng.normal(size=(F, 2)))
    psi = rng.uniform(-3.0, 3.0, F)
    formation = 50.0 * rng.normal(size=(F, M, 2))
    altitude = 10.0 + rng.normal(size=M)
    published = 5.0 * rng.normal(size=(F, 8))
    d = fleet.horizontal_disturbances if fleet._of is not None else None
    assert d is None or np.max(np.abs(d)) > 1e-3
    both = np.column_stack([fleet.horizontal_disturbances, fleet.vertical_disturbances])
    np.testing.assert_array_equal(fleet.disturbances, both)  # the runner's log of them
    fast = fleet._closed_form().first_controls(xh, xv, psi, formation, altitude, published, d)
    assert fast is not None
    first, dT, *_ = fleet._chain(xh, xv, psi, formation, altitude, published)
    np.testing.assert_allclose(fast[0], first, rtol=1e-11, atol=1e-11 * np.max(np.abs(first)))
    np.testing.assert_allclose(fast[1], dT, rtol=1e-11, atol=1e-11 * np.max(np.abs(dT)))


def test_a_non_finite_input_leaves_the_step_to_the_chain():
    """A NaN where the map would spread it is the chain's to handle (raise, or put a
    neighbour on its slot), as the followers one by one do."""
    fleet = build(load_scenario("turn")).fleet
    F, M = fleet.n, fleet.settings.horizon + 1
    xh, xv = fleet.estimate(np.zeros((F, 8)), np.zeros((F, 2)))
    published = np.zeros((F, 8))
    published[0, 0] = np.nan
    d = fleet.horizontal_disturbances if fleet._of is not None else None
    out = fleet._closed_form().first_controls(
        xh, xv, np.zeros(F), np.zeros((F, M, 2)), np.zeros(M), published, d
    )
    assert out is None


@pytest.mark.parametrize("compensate", [True, False])
def test_the_thrust_and_its_inverse_with_a_shared_tilt_factor(compensate):
    """thrust and applied_dT with the step's tilt factor passed in give what they give
    computing it themselves, and applied_dT inverts thrust (unclipped)."""
    rng = np.random.default_rng(11)
    s = ControllerSettings.follower(tilt_compensation=compensate)
    p = QuadrotorParams()
    for states, dT in (
        (rng.normal(0.0, 0.4, 12), 0.3),
        (rng.normal(0.0, 0.4, (3, 12)), rng.normal(size=3)),
    ):
        tilt = s.tilt_factor(states)
        thrust = s.thrust(states, p, dT, tilt)
        assert np.array_equal(thrust, s.thrust(states, p, dT))
        assert np.array_equal(
            s.applied_dT(states, p, thrust, tilt), s.applied_dT(states, p, thrust)
        )
        np.testing.assert_allclose(s.applied_dT(states, p, thrust, tilt), dT, rtol=1e-12)
