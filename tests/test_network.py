"""The communication layer (sims.network) against Fig. 1b and Section 5.2.

References: the data sets of Section 5.2 written out by hand for the network
of Fig. 1b (paper numbering: follower 1 hears the leader and followers 2 and
3, followers 2 and 3 hear the leader and follower 1), and, for the lossy
channel, an independent replay of the same random draws that tracks which
message each receiver holds.
"""

from __future__ import annotations

import numpy as np
import pytest

from formctl.consensus import Topology
from formctl.exceptions import DimensionError, NonFiniteError, TopologyError
from sims.network import (
    Channel,
    DelayChannel,
    IdealChannel,
    Inbox,
    LossyChannel,
    Network,
)

N_H = 10  # horizon: trajectories of N + 1 = 11 samples


def states_at(step: int, n_f: int = 3) -> np.ndarray:
    """Follower j's state at a step, recognisable: 1000 step + 10 j + component / 10."""
    return 1000.0 * step + 10.0 * np.arange(n_f)[:, None] + np.arange(8)[None, :] / 10


def horizontal_at(step: int, n_f: int = 3) -> np.ndarray:
    """Follower j's desired positions: x = 1000 step + 100 j + n, y = -x."""
    x = 1000.0 * step + 100.0 * np.arange(n_f)[:, None] + np.arange(N_H + 1)[None, :]
    return np.stack([x, -x], axis=-1)


def vertical_at(step: int) -> np.ndarray:
    return 1000.0 * step + 0.5 * np.arange(N_H + 1)


def run_step(net: Network, step: int, altitudes: bool = False) -> None:
    n_f = net.topology.n_followers
    alt = 1000.0 * step + np.arange(n_f) + 0.25 if altitudes else None
    net.publish_states(step, states_at(step, n_f), alt)
    net.send_trajectories(step, horizontal_at(step, n_f), vertical_at(step))


# --------------------------------------------------------------------------- ideal delivery
def test_fig1b_each_follower_gets_its_data_sets():
    net = Network(Topology.paper())
    run_step(net, 4, altitudes=True)
    # Paper follower 1 (node 0): trajectories of followers 1, 2, 3 and states of 2 and 3.
    box = net.inbox(0)
    assert box.nodes == (0, 1, 2)
    np.testing.assert_array_equal(box.horizontal, horizontal_at(4)[[0, 1, 2]])
    np.testing.assert_array_equal(box.neighbour_states, states_at(4)[[1, 2]])
    np.testing.assert_array_equal(box.neighbour_altitudes, [4001.25, 4002.25])
    # Paper followers 2 and 3 (nodes 1, 2): their own and follower 1's trajectories, 1's state.
    for i in (1, 2):
        box = net.inbox(i)
        assert box.nodes == (i, 0)
        np.testing.assert_array_equal(box.horizontal, horizontal_at(4)[[i, 0]])
        np.testing.assert_array_equal(box.neighbour_states, states_at(4)[[0]])
        np.testing.assert_array_equal(box.neighbour_altitudes, [4000.25])
    for i in range(3):
        box = net.inbox(i)
        assert box.follower == i
        assert box.step == 4
        np.testing.assert_array_equal(box.vertical, vertical_at(4))  # the same for all
        assert box.trajectory_step == 4
        assert box.trajectory_age == 0
        assert box.state_steps == (4,) * (len(box.nodes) - 1)
        assert box.state_ages == (0,) * (len(box.nodes) - 1)
        assert box.complete
    # 4 follower-to-follower links + 3 leader links, all delivered.
    assert (net.messages_sent, net.messages_delivered, net.messages_lost) == (7, 7, 0)


def test_star_topology_sends_only_own_trajectories():
    net = Network(Topology.star(4))
    run_step(net, 0)
    for i in range(4):
        box = net.inbox(i)
        assert box.nodes == (i,)
        np.testing.assert_array_equal(box.horizontal, horizontal_at(0, 4)[[i]])
        assert box.neighbour_states.shape == (0, 8)
        assert box.neighbour_altitudes.shape == (0,)
        assert box.state_steps == ()
        assert box.complete
    assert net.messages_sent == 4


def test_altitudes_are_optional():
    net = Network(Topology.paper())
    run_step(net, 0)
    assert np.isnan(net.inbox(0).neighbour_altitudes).all()


def test_nothing_received_before_the_first_step():
    net = Network(Topology.paper())
    box = net.inbox(0)
    assert box.step == -1
    assert box.horizontal is None
    assert box.vertical is None
    assert box.trajectory_step is None
    assert box.trajectory_age is None
    assert np.isnan(box.neighbour_states).all()
    assert box.neighbour_states.shape == (2, 8)
    assert box.state_steps == (None, None)
    assert box.state_ages == (None, None)
    assert not box.complete


def test_trajectories_without_states_are_incomplete():
    net = Network(Topology.paper())
    net.send_trajectories(0, horizontal_at(0), vertical_at(0))
    box = net.inbox(1)
    assert box.trajectory_step == 0
    assert box.state_steps == (None,)
    assert not box.complete


def test_payloads_are_copied_and_read_only():
    net = Network(Topology.paper())
    s, h, v = states_at(1), horizontal_at(1), vertical_at(1)
    net.publish_states(1, s)
    net.send_trajectories(1, h, v)
    s[:] = h[:] = v[:] = -1.0  # the caller reuses its buffers
    box = net.inbox(0)
    np.testing.assert_array_equal(box.horizontal, horizontal_at(1))
    np.testing.assert_array_equal(box.vertical, vertical_at(1))
    np.testing.assert_array_equal(box.neighbour_states, states_at(1)[[1, 2]])
    for arr in (box.horizontal, box.vertical, box.neighbour_states, box.neighbour_altitudes):
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = 0.0


def test_lists_are_accepted_and_non_finite_values_are_carried():
    net = Network(Topology.star(1))
    net.publish_states(0, [[np.nan] * 8])
    net.send_trajectories(0, [[[0.0, 1.0], [2.0, np.inf]]], [1.0, 2.0])
    box = net.inbox(0)
    np.testing.assert_array_equal(box.horizontal, [[[0.0, 1.0], [2.0, np.inf]]])
    np.testing.assert_array_equal(box.vertical, [1.0, 2.0])


def test_a_step_can_be_resent_and_the_newest_wins():
    net = Network(Topology.paper())
    run_step(net, 2)
    net.send_trajectories(2, horizontal_at(7), vertical_at(7))
    np.testing.assert_array_equal(net.inbox(0).horizontal, horizontal_at(7))
    assert net.inbox(0).trajectory_step == 2


def test_known_states_stacks_own_state_first():
    net = Network(Topology.paper())
    run_step(net, 3)
    own = np.arange(8.0)
    stacked = net.inbox(0).known_states(own)
    np.testing.assert_array_equal(stacked, np.vstack([own, states_at(3)[[1, 2]]]))
    with pytest.raises(DimensionError, match=r"own must have shape \(8,\), got shape \(7,\)"):
        net.inbox(0).known_states(np.zeros(7))
    with pytest.raises(NonFiniteError, match="own must be finite"):
        net.inbox(0).known_states(np.full(8, np.nan))


# --------------------------------------------------------------------------- loss
def replay_lossy(topology: Topology, p_loss: float, seed: int, n_steps: int):
    """Independent model: the same draws in the documented order, the newest held."""
    rng = np.random.default_rng(seed)
    n_f = topology.n_followers
    links = [(i, j) for i in range(n_f) for j in topology.known_nodes(i)[1:]]
    held_state = dict.fromkeys(links)
    held_traj: list[int | None] = [None] * n_f
    history, lost = [], 0
    for k in range(n_steps):
        for link in links:  # publish_states: by receiver, then sender
            if rng.random() < p_loss:
                lost += 1
            else:
                held_state[link] = k
        for i in range(n_f):  # send_trajectories: receivers in order
            if rng.random() < p_loss:
                lost += 1
            else:
                held_traj[i] = k
        history.append(
            [
                (held_traj[i], tuple(held_state[i, j] for j in topology.known_nodes(i)[1:]))
                for i in range(n_f)
            ]
        )
    return history, lost


def test_lossy_channel_holds_the_last_message_and_ages_grow():
    topo, seed, p_loss, n_steps = Topology.paper(), 11, 0.4, 60
    net = Network(topo, LossyChannel(p_loss, np.random.default_rng(seed)))
    want, want_lost = replay_lossy(topo, p_loss, seed, n_steps)
    ages = []
    for k in range(n_steps):
        run_step(net, k, altitudes=True)
        for i in range(3):
            box = net.inbox(i)
            traj_step, state_steps = want[k][i]
            assert box.trajectory_step == traj_step
            assert box.state_steps == state_steps
            assert box.trajectory_age == (None if traj_step is None else k - traj_step)
            ages.append(box.trajectory_age)
            if traj_step is not None:  # the content is that of the step it was sent
                np.testing.assert_array_equal(
                    box.horizontal, horizontal_at(traj_step)[list(box.nodes)]
                )
                np.testing.assert_array_equal(box.vertical, vertical_at(traj_step))
            for row, (j, sent) in enumerate(zip(box.nodes[1:], state_steps, strict=True)):
                if sent is None:
                    assert np.isnan(box.neighbour_states[row]).all()
                else:
                    np.testing.assert_array_equal(box.neighbour_states[row], states_at(sent)[j])
                    assert box.neighbour_altitudes[row] == 1000.0 * sent + j + 0.25
    assert net.messages_lost == want_lost
    assert net.messages_sent == 7 * n_steps
    assert net.messages_delivered == net.messages_sent - net.messages_lost
    assert 0.3 < want_lost / (7 * n_steps) < 0.5  # the draws behaved like p = 0.4
    assert max(a for a in ages if a is not None) >= 2  # some message was held for a while


def test_lossy_channel_is_reproducible_from_its_seed():
    def history(seed: int) -> list:
        net = Network(Topology.paper(), LossyChannel(0.5, np.random.default_rng(seed)))
        out = []
        for k in range(30):
            run_step(net, k)
            out.append(
                [(net.inbox(i).trajectory_step, net.inbox(i).state_steps) for i in range(3)]
            )
        return out

    assert history(3) == history(3)
    assert history(3) != history(4)


def test_loss_probability_extremes():
    always = Network(Topology.paper(), LossyChannel(1.0, np.random.default_rng(0)))
    never = Network(Topology.paper(), LossyChannel(0.0, np.random.default_rng(0)))
    for k in range(5):
        run_step(always, k)
        run_step(never, k)
    assert always.messages_lost == always.messages_sent == 35
    assert never.messages_lost == 0
    for i in range(3):
        assert always.inbox(i).trajectory_step is None
        assert never.inbox(i).trajectory_step == 4
        assert never.inbox(i).state_ages == (0,) * (len(never.inbox(i).nodes) - 1)


# --------------------------------------------------------------------------- delay
@pytest.mark.parametrize("d", [1, 3])
def test_delay_channel_delivers_exactly_d_steps_late(d):
    net = Network(Topology.paper(), DelayChannel(d))
    for k in range(10):
        run_step(net, k)
        for i in range(3):
            box = net.inbox(i)
            if k < d:
                assert box.trajectory_step is None
                assert not box.complete
                continue
            assert box.trajectory_step == k - d
            assert box.trajectory_age == d
            assert box.state_ages == (d,) * (len(box.nodes) - 1)
            np.testing.assert_array_equal(box.horizontal, horizontal_at(k - d)[list(box.nodes)])
            np.testing.assert_array_equal(
                box.neighbour_states, states_at(k - d)[list(box.nodes[1:])]
            )
    assert net.messages_delivered == 7 * (10 - d)  # the last d steps are still in flight


def test_delay_zero_is_ideal():
    net = Network(Topology.paper(), DelayChannel(0))
    run_step(net, 0)
    assert net.inbox(0).complete


class ScriptedChannel:
    """Delays per (sender, receiver, step) from a table; missing entries are immediate."""

    def __init__(self, table: dict) -> None:
        self.table = table
        self.calls: list[tuple[int, int, int]] = []

    def delay(self, sender: int, receiver: int, step: int) -> int | None:
        self.calls.append((sender, receiver, step))
        return self.table.get((sender, receiver, step), 0)


def test_a_late_message_never_replaces_a_newer_one():
    leader = 3
    channel = ScriptedChannel({(leader, 0, 0): 4})  # step 0's trajectories to follower 0: 4 late
    net = Network(Topology.paper(), channel)
    run_step(net, 0)
    assert net.inbox(0).trajectory_step is None
    run_step(net, 1)
    assert net.inbox(0).trajectory_step == 1
    for k in range(2, 6):
        run_step(net, k)
        assert net.inbox(0).trajectory_step == k  # step 0's message arrived at 4, ignored


def test_per_link_loss_and_call_order():
    # Only follower 2's (node 1's) state to follower 1 (node 0) is lost, at every step.
    lost = {(1, 0, k): None for k in range(3)}
    channel = ScriptedChannel(lost)
    net = Network(Topology.paper(), channel)
    for k in range(3):
        run_step(net, k)
    box = net.inbox(0)
    assert box.state_steps == (None, 2)
    assert np.isnan(box.neighbour_states[0]).all()
    np.testing.assert_array_equal(box.neighbour_states[1], states_at(2)[2])
    assert not box.complete
    assert net.inbox(1).complete
    # The documented order: states by receiver then sender, then trajectories by receiver.
    assert channel.calls[:7] == [(1, 0, 0), (2, 0, 0), (0, 1, 0), (0, 2, 0)] + [
        (3, i, 0) for i in range(3)
    ]


def test_channel_protocol():
    assert isinstance(IdealChannel(), Channel)
    assert isinstance(LossyChannel(0.1, np.random.default_rng(0)), Channel)
    assert isinstance(DelayChannel(2), Channel)
    assert isinstance(ScriptedChannel({}), Channel)
    assert DelayChannel(2).steps == 2
    assert LossyChannel(0.25, np.random.default_rng(0)).p_loss == 0.25
    assert repr(Network(Topology.star(1))) == (
        "Network(Topology.from_edges(1, [(0, 1)]), channel=IdealChannel())"
    )
    assert isinstance(Network(Topology.star(1)).channel, IdealChannel)


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("bad", [-1, 1.5, True, "two"])
def test_channel_returning_a_bad_delay_is_an_error(bad):
    net = Network(Topology.star(1), ScriptedChannel({(1, 0, 0): bad}))
    with pytest.raises(
        ValueError, match=r"channel.delay\(1, 0, 0\) must return None or an integer >= 0, got"
    ):
        net.send_trajectories(0, horizontal_at(0, 1), vertical_at(0))


def test_constructor_validation():
    with pytest.raises(TypeError, match="topology must be a Topology, got ndarray"):
        Network(np.ones((2, 2)))
    with pytest.raises(TypeError, match=r"channel must have a method delay\(sender, receiver"):
        Network(Topology.paper(), channel=0.1)
    chain = Topology.from_edges(2, [(0, 2), (1, 0)])  # follower 1 hears only follower 0
    with pytest.raises(
        TopologyError, match=r"every follower must receive from the leader \(node 2\).*\[1\]"
    ):
        Network(chain)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda n: n.publish_states(-1, states_at(0)), ValueError, r"step must be >= 0, got -1"),
        (lambda n: n.publish_states(1.0, states_at(0)), TypeError, "step must be an integer"),
        (lambda n: n.publish_states(True, states_at(0)), TypeError, "step must be an integer"),
        (
            lambda n: n.publish_states(4, states_at(0)),
            ValueError,
            r"step must not go back in time: got 4 after step 5",
        ),
        (
            lambda n: n.publish_states(5, np.zeros((2, 8))),
            DimensionError,
            r"states must have shape \(3, 8\), got shape \(2, 8\)",
        ),
        (
            lambda n: n.publish_states(5, "states"),
            TypeError,
            r"states must be a real numeric array, got str",
        ),
        (
            lambda n: n.publish_states(5, states_at(0), np.zeros(2)),
            DimensionError,
            r"altitudes must have shape \(3,\), got shape \(2,\)",
        ),
        (
            lambda n: n.send_trajectories(5, np.zeros((3, 11, 3)), vertical_at(0)),
            DimensionError,
            r"horizontal must have shape \(3, N\+1, 2\), got shape \(3, 11, 3\)",
        ),
        (
            lambda n: n.send_trajectories(5, np.zeros((11, 2)), vertical_at(0)),
            DimensionError,
            r"horizontal must have shape \(3, N\+1, 2\), got shape \(11, 2\)",
        ),
        (
            lambda n: n.send_trajectories(5, horizontal_at(0), np.zeros(10)),
            DimensionError,
            r"vertical must have shape \(11,\), got shape \(10,\)",
        ),
        (
            lambda n: n.send_trajectories(5, horizontal_at(0).astype(complex), vertical_at(0)),
            TypeError,
            "horizontal must be real, got complex values",
        ),
        (lambda n: n.inbox(3), ValueError, r"follower must be a follower index in 0..2, got 3"),
        (lambda n: n.inbox(-1), ValueError, r"follower must be a follower index in 0..2, got -1"),
        (lambda n: n.inbox(0.0), TypeError, r"follower must be an integer, got float"),
        (lambda n: n.inbox(False), TypeError, r"follower must be an integer, got bool"),
    ],
)
def test_call_validation(call, error, match):
    net = Network(Topology.paper())
    run_step(net, 5)
    with pytest.raises(error, match=match):
        call(net)


def test_numpy_integers_are_accepted():
    net = Network(Topology.paper())
    run_step(net, np.int64(2))
    assert net.inbox(np.int32(1)).trajectory_step == 2
    assert net.step == 2


@pytest.mark.parametrize(
    ("make", "error", "match"),
    [
        (lambda: LossyChannel(1.5, np.random.default_rng(0)), ValueError, r"in \[0, 1\], got 1.5"),
        (lambda: LossyChannel(-0.1, np.random.default_rng(0)), ValueError, r"p_loss must be >= 0"),
        (
            lambda: LossyChannel(0.1, 42),
            TypeError,
            r"rng must be a numpy.random.Generator, got int",
        ),
        (
            lambda: LossyChannel("0.1", np.random.default_rng(0)),
            TypeError,
            "p_loss must be a real",
        ),
        (lambda: DelayChannel(-1), ValueError, r"steps must be >= 0, got -1"),
        (lambda: DelayChannel(0.5), TypeError, r"steps must be an integer, got float"),
    ],
)
def test_channel_validation(make, error, match):
    with pytest.raises(error, match=match):
        make()


def test_inbox_is_immutable():
    net = Network(Topology.star(1))
    box = net.inbox(0)
    assert isinstance(box, Inbox)
    with pytest.raises(AttributeError):
        box.step = 3  # type: ignore[misc]


class _AlwaysOnTime:
    """A channel that delivers everything at once but is not the IdealChannel class:
    the network takes its general, message-by-message path."""

    def delay(self, sender: int, receiver: int, step: int) -> int:
        return 0


@pytest.mark.parametrize("topology", [Topology.paper(), Topology.star(5)], ids=["paper", "star"])
def test_the_ideal_channels_shortcut_delivers_what_message_by_message_delivery_does(topology):
    n_f = topology.n_followers
    fast, slow = Network(topology), Network(topology, _AlwaysOnTime())
    for step in range(4):
        for net in (fast, slow):
            net.publish_states(step, states_at(step, n_f))
            net.send_trajectories(step, horizontal_at(step, n_f), vertical_at(step))
        for i in range(n_f):
            a, b = fast.inbox(i), slow.inbox(i)
            assert np.array_equal(a.horizontal, b.horizontal)
            assert np.array_equal(a.vertical, b.vertical)
            assert a.trajectory_step == b.trajectory_step == step
            assert np.array_equal(a.neighbour_states, b.neighbour_states)
    for count in ("messages_sent", "messages_delivered", "messages_lost", "messages_late"):
        assert getattr(fast, count) == getattr(slow, count), count
