"""Communication faults (issue 11): channels, stale messages, switching topology, flown.

References: binomial and geometric statistics for the channels, closed forms
(lines, ramps, linear drift) for the compensation, and the nominal closed
loop for the flown faults.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from tolerances import TOL

from formctl import Topology, TopologyError
from formctl.discretization import discretize
from formctl.follower import FollowerStrategy
from formctl.models import horizontal
from formctl.stale import (
    StaleMessages,
    TrajectoryAger,
    extend_profile,
    hold_path,
    shift_profile,
    shift_states,
)
from sims.cli import main
from sims.network import Network
from sims.network.channels import FaultChannel, LinkFault, Outage, latency_steps
from sims.runner import simulate
from sims.scenario import ScenarioError, load_scenario

A = np.asarray(discretize(horizontal(), 0.1).A)


# --- channels ----------------------------------------------------------------------------


def test_latency_rounds_up_to_whole_periods():
    assert [latency_steps(d, 0.1) for d in (0.0, 0.01, 0.1, 0.1000000001, 0.3, 0.31)] == [
        0,
        1,
        1,
        1,
        3,
        4,
    ]


def test_independent_loss_has_the_asked_rate():
    ch = FaultChannel(0.1, 4, np.random.default_rng(1), loss=0.3)
    n = 20000
    lost = sum(ch.delay(3, 0, k) is None for k in range(n))
    sigma = math.sqrt(n * 0.3 * 0.7)
    assert abs(lost - 0.3 * n) < 4 * sigma


def test_bursty_loss_has_the_asked_rate_and_burst_length():
    ch = FaultChannel(0.1, 4, np.random.default_rng(2), loss=0.3, burst_length=5.0)
    fates = [ch.delay(3, 0, k) is None for k in range(40000)]
    share = np.mean(fates)
    bursts, run = [], 0
    for lost in fates:
        if lost:
            run += 1
        elif run:
            bursts.append(run)
            run = 0
    assert abs(share - 0.3) < 0.03  # the chain mixes slowly: a wider band than binomial
    assert abs(np.mean(bursts) - 5.0) < 0.5  # geometric, mean burst_length
    with pytest.raises(ValueError, match="cannot come in bursts"):
        FaultChannel(0.1, 4, np.random.default_rng(0), loss=0.9, burst_length=2.0)


def test_jitter_spreads_arrivals_over_its_window():
    ch = FaultChannel(0.1, 4, np.random.default_rng(3), delay=0.2, jitter=0.3)
    steps = np.array([ch.delay(3, 0, k) for k in range(5000)])
    assert steps.min() >= 2
    assert steps.max() <= 5
    assert set(np.unique(steps)) == {3, 4, 5} | ({2} & set(np.unique(steps)))
    # Uniform latency in [0.2, 0.5] s, rounded up: about a third in each of 3, 4, 5.
    counts = np.bincount(steps)[3:6] / len(steps)
    # 5000 draws: each share's standard error is sqrt(2/9 / 5000) = 0.67 %; 3 % is 4.5 sigma.
    assert np.all(np.abs(counts - 1 / 3) < 0.03)


def test_outages_and_link_overrides_pick_their_links():
    rng = np.random.default_rng(0)
    ch = FaultChannel(
        0.1,
        4,
        rng,
        outages=[Outage(3, None, 1.0, 2.0)],
        links=[LinkFault(None, 2, delay=0.5), LinkFault(0, 2, delay=0.1)],
    )
    assert ch.delay(3, 0, 9) == 0  # before the window
    assert ch.delay(3, 0, 10) is None  # t = 1.0 s: in
    assert ch.delay(3, 1, 19) is None  # t = 1.9 s: in, any receiver
    assert ch.delay(3, 0, 20) == 0  # t = 2.0 s: out (end excluded)
    assert ch.delay(1, 0, 15) == 0  # another sender is not down
    assert ch.delay(1, 2, 0) == 5  # the link override, rounded up
    assert ch.delay(0, 2, 0) == 1  # the last matching override wins


def test_channel_validation_names_the_argument():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"loss must be a probability in \[0, 1\]"):
        FaultChannel(0.1, 4, rng, loss=1.5)
    with pytest.raises(ValueError, match="end must be after start"):
        Outage(None, None, 2.0, 1.0)
    with pytest.raises(ValueError, match=r"outage sender must be a node in 0\.\.3"):
        FaultChannel(0.1, 4, rng, outages=[Outage(7, None, 0.0, 1.0)])
    with pytest.raises(TypeError, match=r"rng must be a numpy\.random\.Generator"):
        FaultChannel(0.1, 4, 0)


def test_a_switch_keeps_the_links_that_remain_and_drops_messages_in_flight():
    paper, star = Topology.paper(), Topology.star(3)
    ch = FaultChannel(0.1, 4, np.random.default_rng(0), links=[LinkFault(2, 0, delay=0.2)])
    net = Network(paper, ch)
    states = np.arange(24.0).reshape(3, 8)
    net.publish_states(0, states)
    net.send_trajectories(0, np.zeros((3, 21, 2)), np.zeros(21))
    assert net.inbox(0).state_steps == (0, None)  # follower 3's state is still in flight
    net.switch_topology(star)
    net.publish_states(2, states)
    net.send_trajectories(2, np.zeros((3, 21, 2)), np.zeros(21))
    box = net.inbox(0)
    assert box.nodes == (0,)
    assert net.messages_dropped >= 1
    net.switch_topology(paper)  # back: the links start empty again
    assert net.inbox(0).state_steps == (None, None)
    with pytest.raises(TopologyError, match="every follower must receive from the leader"):
        net.switch_topology(Topology.from_edges(3, [(0, 3), (1, 3), (2, 1)]))


# --- the compensation ----------------------------------------------------------------------


def _line_states(v: np.ndarray, samples: int, start: float = 0.0) -> np.ndarray:
    """Desired states of constant-velocity paths (n, samples, 8)."""
    n = len(v)
    t = start + 0.1 * np.arange(samples)
    out = np.zeros((n, samples, 8))
    out[:, :, 0:2] = v[:, None, :] * t[None, :, None]
    out[:, :, 2:4] = v[:, None, :]
    return out


@given(
    v=st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), min_size=1, max_size=4),
    age=st.integers(0, 40),
)
def test_a_shifted_straight_line_is_the_line_sent_later(v, age):
    # Constant velocity: the shift must give exactly the trajectory a fresh
    # message would hold (the model's continuation of a line is the line).
    vel = np.array(v)
    old = _line_states(vel, 21)
    fresh = _line_states(vel, 21, start=0.1 * age)
    # Up to 40 steps of the model's continuation on lines up to 10 m/s x 6 s: round-off
    # of positions up to ~1e2 m (measured 5e-14); a wrong continuation is off by metres.
    assert np.allclose(shift_states(old, age, A, 0.1), fresh, atol=1e-9, rtol=TOL["roundoff_rel"])


def test_a_long_shift_stays_bounded_and_braking_stops():
    accel = np.zeros((1, 21, 8))
    accel[0, :, 4] = 1.0  # an acceleration state that never ends
    far = shift_states(accel, 200, A, 0.1)
    assert np.all(np.isfinite(far))
    assert np.abs(far[0, -1, 4]) < 1e-6  # it faded: from 1 to below a millionth
    moving = _line_states(np.array([[4.0, 0.0]]), 21)
    stopped = shift_states(moving, 100, A, 0.1, brake_after=30, brake_accel=1.0)
    assert np.allclose(stopped[0, -1, 2:4], 0.0)
    assert np.allclose(stopped[0, -1, 0:2], stopped[0, -2, 0:2])  # it holds


def test_profiles_continue_at_their_rate_and_hold_when_told():
    ramp = np.arange(21) * 0.4
    assert np.allclose(shift_profile(ramp, 5), np.arange(5, 26) * 0.4)
    assert np.allclose(extend_profile([3.0], 4), 3.0)
    held = extend_profile(ramp, 10, hold_after=2)
    assert np.allclose(held[21:], [8.4] + [8.8] * 9)  # two more steps of the ramp, then held
    assert hold_path([1.0, 2.0], 3, 5).shape == (3, 5, 2)


def test_the_innovation_of_a_linear_drift_is_carried_forward():
    # Messages whose every sample moves by the same offset per step: with
    # gain 1 the aged view is exactly the message that would be sent now.
    drift = np.zeros((1, 21, 8))
    drift[0, :, 0] = 0.05
    base = _line_states(np.array([[2.0, 0.0]]), 21)
    ager = TrajectoryAger(A, 0.1, StaleMessages(innovation_gain=1.0))
    owner, zero = np.zeros(1, dtype=int), np.zeros(1, dtype=int)
    for sent in range(5):
        message = shift_states(base, sent, A, 0.1) + sent * drift
        view = ager.desired(message, owner, np.array([sent]), zero)
    now = ager.desired(message, owner, np.array([4]), np.array([3]))
    expected = shift_states(base, 7, A, 0.1) + 7 * drift
    assert np.allclose(now, expected, atol=1e-9)  # round-off of a few shifts (measured 9e-16)
    assert view is message
    none = TrajectoryAger(A, 0.1, StaleMessages(compensation="none"))
    assert none.desired(message, owner, np.array([4]), np.array([3])) is message


def test_the_ager_of_many_followers_ages_each_by_its_own_messages():
    """Three followers (one of two rows), each with its own message history and age: each
    row is what an ager of its follower alone returns."""
    rng = np.random.default_rng(8)
    settings = StaleMessages(innovation_gain=0.5)
    owner = np.array([0, 0, 1, 2])
    together = TrajectoryAger(A, 0.1, settings, count=3)
    alone = [TrajectoryAger(A, 0.1, settings) for _ in range(3)]
    sent = np.zeros(3, dtype=int)
    for step in range(12):
        states = rng.normal(size=(4, 21, 8))
        arrived = rng.random(3) < 0.5
        sent = np.where(arrived, step, sent)
        age = step - sent
        got = together.desired(states, owner, sent, age)
        for f in range(3):
            rows = owner == f
            one = alone[f].desired(
                states[rows], np.zeros(rows.sum(), dtype=int), sent[f : f + 1], age[f : f + 1]
            )
            scale = np.max(np.abs(one))
            np.testing.assert_allclose(
                got[rows], one, rtol=0, atol=TOL["stacked_rows_rel"] * scale
            )


def test_stale_message_settings_are_validated():
    with pytest.raises(ValueError, match="compensation must be one of none, shift"):
        StaleMessages(compensation="magic")
    with pytest.raises(ValueError, match=r"innovation_gain must be in \[0, 1\]"):
        StaleMessages(innovation_gain=2.0)
    with pytest.raises(ValueError, match="max_state_age must be >= 0"):
        StaleMessages(max_state_age=-1.0)


def test_a_follower_holds_before_its_first_message_and_survives_missing_neighbours():
    f = FollowerStrategy(0, Topology.paper())
    state = np.zeros(12)
    state[0:3] = [3.0, -2.0, -10.0]  # NED: 10 m up
    nan = np.full((2, 8), np.nan)
    out = f.step(state, None, None, nan, trajectory_age=None, state_ages=(None, None))
    assert np.all(np.isfinite(out.controls))
    assert np.allclose(out.flight_path[:, 0], 3.0)  # it holds where it is
    assert np.allclose(out.flight_path[:, 1], -2.0)
    formation = np.zeros((3, 21, 2))
    out = f.step(state, formation, np.full(21, 10.0), nan, trajectory_age=4)
    assert np.all(np.isfinite(out.controls))
    with pytest.raises(ValueError, match=r"which must be a topology index in 0\.\.0"):
        f.switch_topology(1)


def test_every_topology_of_a_follower_is_checked_at_construction():
    from formctl import ConsensusGains

    doubled = ConsensusGains((26.0, 60.0, 120.0, 10.0))
    FollowerStrategy(0, Topology.star(3), gains=doubled)  # stable alone
    with pytest.raises(TopologyError, match=r"follower 1 \(node 0\) is unstable"):
        FollowerStrategy(0, [Topology.star(3), Topology.paper()], gains=doubled)


# --- flown -------------------------------------------------------------------------------


def _worst(metrics: dict) -> tuple[float, float]:
    errs = [
        v["formation_error_m"] for v in metrics["vehicles"].values() if "formation_error_m" in v
    ]
    return max(e["rms"] for e in errs), max(e["max"] for e in errs)


@pytest.mark.parametrize(
    "network",
    [
        {"loss": 1.0},
        {"delay": 0.3},
        {"delay": 2.0, "jitter": 1.0},
        {"loss": 0.5, "burst_length": 3.0},
        {"outages": [{"sender": "*", "receiver": "*", "start": 0.0, "end": 1.0}]},
    ],
    ids=["all-lost", "delayed", "late-and-jittered", "bursts", "down-at-start"],
)
@pytest.mark.parametrize("compensation", ["none", "shift"])
def test_loss_or_delay_from_step_0_never_crashes(network, compensation):
    scenario = load_scenario("hover").with_overrides(
        duration=3.0, network={**network, "compensation": compensation}
    )
    result = simulate(scenario)
    assert result.log.exit_status.value == "completed"
    assert np.all(np.isfinite(result.log.states))
    assert result.metrics["network"]["messages"]["sent"] > 0


@pytest.mark.slow
def test_the_seed_fixes_the_draws():
    def run(seed):
        s = load_scenario("turn").with_overrides(
            seed=seed, duration=12.0, network={"loss": 0.3, "jitter": 0.2}
        )
        return simulate(s).metrics

    a, b, c = run(5), run(5), run(6)
    assert a["network"]["messages"] == b["network"]["messages"]
    assert a["vehicles"] == b["vehicles"]
    assert a["network"]["messages"] != c["network"]["messages"]


@pytest.fixture(scope="module")
def turn_nominal():
    return _worst(simulate(load_scenario("turn")).metrics)


def _fly(network, name="turn"):
    return _worst(simulate(load_scenario(name).with_overrides(network=network)).metrics)


@pytest.mark.slow
def test_loss_costs_little_with_the_shift(turn_nominal):
    rms, _ = _fly({"loss": 0.3})
    assert rms <= 1.5 * turn_nominal[0]


@pytest.mark.slow
def test_the_shift_compensates_most_of_a_delay(turn_nominal):
    shifted, _ = _fly({"delay": 0.3, "compensation": "shift"})
    literal, _ = _fly({"delay": 0.3, "compensation": "none"})
    assert shifted <= 2.0 * turn_nominal[0]
    assert shifted < 0.5 * literal


@pytest.mark.slow
def test_a_five_second_outage_on_a_straight_leg_is_flown_through():
    nominal = _fly({}, "straight")
    out = _fly({"outages": [{"sender": "leader", "start": 15.0, "end": 20.0}]}, "straight")
    assert out[1] <= nominal[1] + 0.1
    literal = _fly(
        {"compensation": "none", "outages": [{"sender": "leader", "start": 15.0, "end": 20.0}]},
        "straight",
    )
    assert literal[1] > 5.0  # the paper's follower waits for the leader that flew on


@pytest.mark.slow
def test_switching_to_star_and_back_completes_without_a_transient(turn_nominal):
    scenario = load_scenario("turn").with_overrides(
        network={"switches": [{"at": 8.0, "kind": "star"}, {"at": 16.0, "kind": "paper"}]}
    )
    result = simulate(scenario)
    assert result.log.exit_status.value == "completed"
    switches = result.metrics["network"]["switches"]
    assert [s["t_s"] for s in switches] == pytest.approx([8.0, 16.0])
    assert _worst(result.metrics)[1] <= max(2.0, turn_nominal[1] + 0.5)


@pytest.mark.parametrize(
    ("network", "match"),
    [
        ({"loss": 2.0}, r"network\.loss must be a probability in \[0, 1\], got 2"),
        ({"delay": -1.0}, r"network\.delay must be >= 0"),
        ({"compensation": "yes"}, r"network\.compensation must be one of 'none', 'shift'"),
        (
            {"outages": [{"sender": 7, "start": 0.0, "end": 1.0}]},
            r"network\.outages\[0\]\.sender must be a follower number 1\.\.3, got 7",
        ),
        (
            {"outages": [{"sender": "leader", "start": 5.0, "end": 1.0}]},
            r"network\.outages\[0\]\.end must be after start",
        ),
        ({"links": [{"sender": 1}]}, r"network\.links\[0\] must set loss, delay or jitter"),
        (
            {"switches": [{"at": 5.0, "kind": "ring"}]},
            r"network\.switches\[0\]\.kind must be one of 'paper', 'star'",
        ),
        (
            {"switches": [{"at": 5.0, "kind": "star"}, {"at": 1.0, "kind": "paper"}]},
            r"network\.switches must be in increasing order of at",
        ),
        ({"burst_length": 0.5}, r"network\.burst_length must be >= 1 message"),
        ({"lose": 0.1}, r"network\.lose is not a known key \(did you mean 'loss'\?\)"),
    ],
)
def test_network_keys_are_validated_where_they_are(network, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario("hover").with_overrides(network=network)


@pytest.mark.slow
def test_the_command_line_overrides_the_network(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        ["simulate", "--scenario", "turn", "--loss", "0.2", "--delay", "0.3", "--out", str(out),
         "--no-figures", "--quiet"]
    )  # fmt: skip
    assert code in (0, 3)
    net = json.loads((out / "metrics.json").read_text())["network"]
    assert net["messages"]["lost"] > 0
    assert net["messages"]["late"] > 0
    assert net["trajectory_age_s"]["follower1"]["max"] >= 0.3
    assert "network: " in capsys.readouterr().out
