"""The batched follower law against the follower written for one vehicle (the oracle).

Every step of a closed loop the fleet (:class:`formctl.follower.FollowerFleet`,
what the runner flies) and one :class:`follower_oracle.OracleFollower` per
follower are given the same inputs: the measured states and what the network
delivered.  Their published states, controls, flight paths and MPC moments
must agree to round-off at every step, whatever the scenario: every shipped
one, and message faults (loss, delay, jitter, outages, bursts), wind,
turbulence, sensor noise, a heavier vehicle than designed, rotor limits, a
topology switch, a QP backend with the tilt box, both stale-message modes.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from follower_oracle import OracleFollower
from tolerances import TOL

from formctl.exceptions import DimensionError, NonFiniteError
from formctl.follower import FollowerFleet
from formctl.messages import NO_MESSAGE, Received
from sims.missions import random_mission
from sims.runner import build, run
from sims.scenario import Scenario, available_scenarios, load_scenario

#: The agreement asked for: per step, relative to the largest number of the step.
AGREE = TOL["follower_oracle_rel"]


class Shadowed:
    """The runner's fleet, with the oracle followers stepped beside it and compared."""

    def __init__(self, fleet: FollowerFleet, scenario: Any) -> None:
        self.fleet = fleet
        d = fleet.design
        self.oracles = [
            OracleFollower(
                int(i),
                d.topologies,
                d.params,
                d.settings,
                d.rollouts[0].gains,
                fdm_boundary=d.fdm_boundary,
                gain_scaling=d.rollouts[0].scaling,
                stale=d.stale,
                initial_yaw=scenario.leader.psi,
            )
            for i in fleet.rows
        ]
        self.steps = 0
        self.worst = 0.0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.fleet, name)

    def switch_topology(self, which: int) -> None:
        self.fleet.switch_topology(which)
        for o in self.oracles:
            o.switch_topology(which)

    def observe(self, states: np.ndarray) -> np.ndarray:
        published = self.fleet.observe(states)
        expected = np.array([o.estimate(x)[2] for o, x in zip(self.oracles, states, strict=True)])
        self._agree("published states", published, expected, max(1.0, np.max(np.abs(expected))))
        return published

    def step(self, states: np.ndarray, received: Received) -> Any:
        out = self.fleet.step(states, received)
        links = iter(zip(received.neighbour_states, received.state_age, strict=True))
        topology = self.fleet.topology
        for f, (o, x) in enumerate(zip(self.oracles, states, strict=True)):
            known = topology.known_nodes(o.index)
            held = received.trajectory[f]
            nb = [next(links) for _ in known[1:]]
            expected = o.step(
                x,
                None if held == NO_MESSAGE else received.formation[held][list(known)],
                None if held == NO_MESSAGE else received.altitude[held],
                np.array([s for s, _ in nb]).reshape(len(nb), 8),
                None if held == NO_MESSAGE else int(received.trajectory_age[f]),
                [None if a < 0 else int(a) for _, a in nb],
            )
            # The step's largest numbers are its positions (the flight path): every
            # product of the step rounds at their size.
            scale = max(1.0, float(np.max(np.abs(expected.flight_path))))
            self._agree("controls", out.controls[f], expected.controls, scale)
            self._agree("flight path", out.flight_paths[f], expected.flight_path, scale)
            self._agree("MPC moments", out.moments[f], expected.moments, scale)
            if out.analytic is not None:
                self._agree("closed form", out.analytic[f], expected.analytic, scale)
            if out.plans is not None:
                plan = out.plans[f]
                assert plan.status == expected.plan.status
                assert plan.fallback == expected.plan.fallback
        self.steps += 1
        return out

    def _agree(self, what: str, got: np.ndarray, expected: np.ndarray, scale: float) -> None:
        err = float(np.max(np.abs(got - expected))) / scale
        self.worst = max(self.worst, err)
        assert err <= AGREE, f"step {self.steps}: {what} differ by {err:.3g} (relative)"


def fly_shadowed(scenario: Any, **build_kwargs: Any) -> tuple[Any, Shadowed]:
    vehicles = build(scenario, **build_kwargs)
    shadow = Shadowed(vehicles.followers, scenario)
    vehicles.followers = shadow  # type: ignore[assignment]
    return run(vehicles), shadow


#: Faults, disturbances and settings flown on top of a scenario.
VARIANTS: dict[str, dict[str, Any]] = {
    "as shipped": {},
    "loss, delay and jitter": {"network": {"loss": 0.2, "delay": 0.2, "jitter": 0.2}},
    "bursts and an outage, no compensation": {
        "network": {
            "loss": 0.3,
            "burst_length": 3.0,
            "compensation": "none",
            "outages": [{"sender": "leader", "receiver": "*", "start": 3.0, "end": 5.5}],
        }
    },
    "wind, noise, mass mismatch, rotor limits": {
        "wind": {"mean": [2.0, 1.0, 0.0], "turbulence": "light"},
        "sensors": {"position_noise": 0.05},
        "plant": {"mass_scale": 1.15, "drag": [0.1, 0.1, 0.2], "rotor_limits": [0.0, 9.0]},
    },
    "topology switch, lost links": {
        "network": {"switches": [{"at": 4.0, "kind": "star"}], "loss": 0.1, "delay": 0.3},
    },
    "daqp with the tilt box and the rotor budget, body velocities, course yaw": {
        "controller": {
            "solver": "daqp",
            "tilt_limit_deg": 20.0,
            "input_limit": "rotor",
            "velocity": "body",
            "yaw_mode": "course",
        },
        "plant": {"rotor_limits": [0.0, 5.5]},
        "network": {"loss": 0.1},
    },
}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_the_fleet_is_the_oracle_step_by_step_on_a_short_turn(variant):
    sc = load_scenario("turn").with_overrides(duration=12.0, **VARIANTS[variant])
    log, shadow = fly_shadowed(sc, record_analytic=True)
    assert shadow.steps == len(log.t) > 100


@pytest.mark.slow
@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize("name", available_scenarios())
def test_the_fleet_is_the_oracle_on_every_shipped_scenario(name, variant):
    sc = load_scenario(name).with_overrides(**VARIANTS[variant])
    log, shadow = fly_shadowed(sc)
    assert shadow.steps == len(log.t)
    assert len(log.t) * log.control_period >= min(sc.duration, 10.0)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12))
def test_the_fleet_is_the_oracle_on_random_missions(seed):
    # Missions nobody tuned on (1-8 followers, every pattern, star/chain/ring/random
    # graphs), each with one of the variants in turn: 40 s of every step compared.
    variant = list(VARIANTS)[seed % len(VARIANTS)]
    sc = random_mission(np.random.default_rng(seed))
    sc = sc.with_overrides(duration=min(sc.duration, 40.0), **VARIANTS[variant])
    log, shadow = fly_shadowed(sc)
    assert shadow.steps == len(log.t) > 100


@pytest.mark.parametrize("network", [{}, {"loss": 0.2, "delay": 0.2}])
def test_the_fleet_is_the_oracle_in_a_large_formation(network):
    # 12 followers in a V: above the row-by-row thresholds of the measurement and the
    # yaw-frame turn, so their vectorised kernels fly, on the paper's network and a lossy one.
    sc = Scenario.from_dict(
        {
            "name": "large",
            "duration": 10.0,
            "leader": {"cruise_speed": 3.0, "altitude": 10.0},
            "followers": {"pattern": "v", "count": 12, "spacing": 5.0},
            "topology": {"kind": "star"},
            "network": network,
            "waypoints": [
                {"label": "a", "x": 120.0, "y": 0.0},
                {"label": "b", "x": 224.0, "y": 60.0},
            ],
        },
        source="test",
    )
    log, shadow = fly_shadowed(sc)
    assert shadow.fleet.n == 12
    assert shadow.steps == len(log.t) == 100


def test_the_rotor_budget_binds_and_is_held_in_flight():
    """input_limit = "rotor": the MPC's moment bound, the thrust clip and the yaw clip of
    the rotor budget (formctl.actuators) are all flown; the commands never leave it, and
    the thrust sits at its bound for part of the climb (the budget is tight)."""
    sc = load_scenario("comprehensive").with_overrides(
        duration=60.0,  # the first climb
        controller={"solver": "daqp", "input_limit": "rotor"},
        plant={"rotor_limits": [0.0, 3.9]},
    )
    vehicles = build(sc)
    budget = vehicles.followers.settings.rotor_budget(vehicles.followers.params)
    assert budget is not None
    log, _ = fly_shadowed(sc)
    thrust, yaw = log.controls[:, 1:, 0], log.controls[:, 1:, 3]
    low, high = budget.thrust
    assert thrust.min() >= low
    assert thrust.max() <= high
    assert np.abs(yaw).max() <= budget.yaw_moment
    assert np.mean(thrust == high) > 0.01  # clipped in the climb, not inside by luck


def _fleet_after_one_step(topology_kind: str = "paper"):
    sc = load_scenario("turn").with_overrides(duration=1.0)
    fleet = build(sc).followers
    x = sc.initial_states()[1:]
    published = fleet.observe(x)
    M = fleet.settings.horizon + 1
    formation = np.zeros((fleet.n, M, 2))
    received = Received.fresh(formation, np.full(M, 10.0), published, fleet.topology)
    return fleet, x, received


def test_a_neighbour_state_that_is_not_finite_is_put_on_its_slot():
    """A NaN state on a link (a corrupted message) is taken on the neighbour's slot, as
    one that never arrived is: the same controls as with the slot's state given."""
    fleet, x, received = _fleet_after_one_step()
    assert len(received.neighbour_states) > 0
    bad = dataclasses.replace(received, neighbour_states=received.neighbour_states.copy())
    bad.neighbour_states[0, 3] = np.nan
    out_bad = fleet.step(x, bad)
    again, x2, received2 = _fleet_after_one_step()
    slot = dataclasses.replace(received2, neighbour_states=received2.neighbour_states.copy())
    slot.neighbour_states[0] = np.zeros(8)  # the formation above puts every slot at rest at 0
    slot.neighbour_states[0, :2] = 0.0
    out_slot = again.step(x2, slot)
    assert np.isfinite(out_bad.controls).all()
    np.testing.assert_allclose(
        out_bad.controls, out_slot.controls, rtol=TOL["roundoff_rel"], atol=TOL["roundoff_abs"]
    )


def test_a_measured_state_that_is_not_finite_is_refused_by_name():
    fleet, x, _ = _fleet_after_one_step()
    x = x.copy()
    x[1, 4] = np.inf
    with pytest.raises(NonFiniteError, match="state12 must be finite"):
        fleet.observe(x)


def test_received_that_does_not_match_the_fleet_is_refused():
    fleet, x, received = _fleet_after_one_step()
    short = dataclasses.replace(received, neighbour_states=received.neighbour_states[:-1])
    with pytest.raises(DimensionError, match="neighbour_states must have shape"):
        fleet.step(x, short)
    with pytest.raises(RuntimeError, match=r"observe\(\) must be called before the step"):
        fleet.step(x, received)
