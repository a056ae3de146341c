"""Consensus control of eq. (15) and the follower's flight-path rollout (Fig. 11)."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from tolerances import TOL

from formctl import paper
from formctl.consensus import (
    ConsensusGains,
    Topology,
    UnstableRolloutWarning,
    closed_loop_matrix,
    coupling_matrix,
    coupling_radius,
    rollout_radii,
    spectral_radius,
)
from formctl.discretization import discretize
from formctl.exceptions import DimensionError, NonFiniteError, TopologyError
from formctl.fdm import horizontal_desired_states
from formctl.models import horizontal
from formctl.rollout import ConsensusRollout, FleetRollouts

DT = paper.SAMPLE_TIME


@pytest.fixture(scope="module")
def sysd() -> ct.StateSpace:
    return discretize(horizontal(), DT)


def chain_topology() -> Topology:
    """Leader -> F0 -> F1 -> F2 with F1 also hearing F2: F1's neighbour F2 hears F1 only."""
    return Topology.from_edges(3, [(0, 3), (1, 0), (2, 1), (1, 2)])


TOPOLOGIES = {
    "paper": Topology.paper,
    "star": lambda: Topology.star(3),
    "chain": chain_topology,
}


def reference_rollout(
    adjacency: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    beta: tuple[float, ...],
    nodes: tuple[int, ...],
    s0: np.ndarray,
    desired: np.ndarray,
) -> np.ndarray:
    """Eq. (15) written out term by term, one node and one gain block at a time.

    Error of the leader and of nodes outside ``nodes``: zero (the documented
    decision); degrees are those of the full adjacency.
    """
    horizon = desired.shape[1] - 1
    s = {j: s0[m].copy() for m, j in enumerate(nodes)}
    d = {j: desired[m] for m, j in enumerate(nodes)}
    out = {j: [s[j].copy()] for j in nodes}
    for k in range(horizon):
        err = {j: s[j] - d[j][k] for j in nodes}
        new = {}
        for j in nodes:
            u = np.zeros(2)
            for l in range(adjacency.shape[0]):
                if adjacency[j, l]:
                    diff = err[j] - err.get(l, np.zeros(8))
                    for ks in range(4):
                        u -= beta[ks] * diff[2 * ks : 2 * ks + 2]
            new[j] = A @ s[j] + B @ u
        s = new
        for j in nodes:
            out[j].append(s[j].copy())
    return np.array([out[j] for j in nodes])


def random_inputs(rng, n: int, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    states = rng.normal(size=(n, 8)) * [5, 5, 2, 2, 1, 1, 3, 3]
    desired = rng.normal(size=(n, horizon + 1, 8)).cumsum(axis=1)
    return states, desired


# --- Topology ------------------------------------------------------------------


def test_paper_topology_matches_fig_1b():
    topo = Topology.paper()
    assert topo.n_followers == 3
    assert topo.leader == 3
    want = np.array([[0, 1, 1, 1], [1, 0, 0, 1], [1, 0, 0, 1], [0, 0, 0, 0]])
    np.testing.assert_array_equal(topo.adjacency, want)
    assert topo.in_neighbours(0) == (1, 2, 3)
    assert topo.in_neighbours(1) == (0, 3)
    assert topo.in_neighbours(3) == ()
    assert topo.known_nodes(0) == (0, 1, 2)
    assert topo.known_nodes(1) == (1, 0)
    assert topo.known_nodes(2) == (2, 0)
    # D - A_ff with D = (3, 2, 2); its characteristic polynomial
    # (2 - l)(l - 1)(l - 4) gives eigenvalues 1, 2, 4.
    np.testing.assert_array_equal(topo.laplacian, [[3, -1, -1], [-1, 2, 0], [-1, 0, 2]])
    np.testing.assert_allclose(np.linalg.eigvalsh(topo.laplacian), [1.0, 2.0, 4.0])


def test_star_and_chain():
    star = Topology.star(4)
    np.testing.assert_array_equal(star.laplacian, np.eye(4))
    assert all(star.known_nodes(i) == (i,) for i in range(4))
    chain = chain_topology()
    np.testing.assert_array_equal(chain.laplacian, [[1, 0, 0], [-1, 2, -1], [0, -1, 1]])
    assert chain.known_nodes(1) == (1, 0, 2)
    assert chain.known_nodes(2) == (2, 1)


def test_adjacency_accepts_bool_and_is_read_only():
    topo = Topology(Topology.paper().adjacency.astype(bool))
    np.testing.assert_array_equal(topo.adjacency, Topology.paper().adjacency)
    with pytest.raises(ValueError, match="read-only"):
        topo.adjacency[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        topo.laplacian[0, 0] = 1.0


def test_reachability_through_other_followers():
    # F1 hears only F0, which hears the leader: reachable in two hops.
    topo = Topology.from_edges(2, [(0, 2), (1, 0)])
    assert topo.in_neighbours(1) == (0,)


def test_repr_round_trips():
    topo = Topology.paper()
    assert repr(topo).startswith("Topology.from_edges(3, ")
    rebuilt = eval(repr(topo), {"Topology": Topology})
    np.testing.assert_array_equal(rebuilt.adjacency, topo.adjacency)


@pytest.mark.parametrize(
    ("adjacency", "match"),
    [
        (np.zeros((3, 4)), r"adjacency must be a square matrix .*got shape \(3, 4\)"),
        (np.zeros((1, 1)), r"over >= 2 nodes .*got shape \(1, 1\)"),
        (np.zeros(3), r"adjacency must be a square matrix .*got shape \(3,\)"),
        ([[0, 0.5], [0, 0]], r"entries must be 0 or 1 .*got 0\.5 at \[0, 1\]"),
        ([[0, 2], [0, 0]], r"entries must be 0 or 1 .*got 2 at \[0, 1\]"),
        ([[0, -1], [0, 0]], r"entries must be 0 or 1 .*got -1 at \[0, 1\]"),
        ([[1, 1, 1], [0, 0, 1], [0, 0, 0]], r"zero diagonal \(no self loops\), .*nodes \[0\]"),
        (
            [[0, 0, 1], [0, 0, 1], [1, 0, 0]],
            r"row 2 \(the leader\) must be zero.*from nodes \[0\]",
        ),
        ([[0, 1, 0], [1, 0, 0], [0, 0, 0]], r"followers \[0, 1\] are not reachable"),
        ([[0, 0, 1], [0, 0, 0], [0, 0, 0]], r"followers \[1\] are not reachable .*node 2"),
    ],
)
def test_topology_rejects(adjacency, match):
    with pytest.raises(TopologyError, match=match):
        Topology(adjacency)


def test_topology_rejects_nonnumeric_and_nonfinite():
    with pytest.raises(TypeError, match="adjacency must be a real numeric array"):
        Topology("ab")
    with pytest.raises(NonFiniteError, match="adjacency must be finite"):
        Topology([[0, np.nan], [0, 0]])


def test_from_edges_rejects():
    with pytest.raises(ValueError, match=r"edges must be \(receiver, sender\) pairs, got \(0,\)"):
        Topology.from_edges(1, [(0,)])
    with pytest.raises(ValueError, match=r"edge \(0, 5\) must be a node index in 0\.\.2, got 5"):
        Topology.from_edges(2, [(0, 5)])
    with pytest.raises(TypeError, match=r"edge \(0, 1\.0\) must be an integer node index"):
        Topology.from_edges(1, [(0, 1.0)])
    with pytest.raises(ValueError, match="n_followers must be >= 1, got 0"):
        Topology.from_edges(0, [])
    with pytest.raises(ValueError, match="n_followers must be >= 1, got 0"):
        Topology.star(0)
    with pytest.raises(TopologyError, match=r"row 1 \(the leader\) must be zero"):
        Topology.from_edges(1, [(0, 1), (1, 0)])


def test_node_queries_reject_bad_indices():
    topo = Topology.paper()
    with pytest.raises(ValueError, match=r"i must be a node index in 0\.\.2, got 3"):
        topo.known_nodes(3)
    with pytest.raises(ValueError, match=r"i must be a node index in 0\.\.3, got -1"):
        topo.in_neighbours(-1)
    with pytest.raises(TypeError, match="i must be an integer node index, got bool"):
        topo.known_nodes(True)


# --- gains -----------------------------------------------------------------------


def test_gains_default_is_eq_47_and_matrix_layout():
    g = ConsensusGains()
    assert g.beta == (13.0, 30.0, 60.0, 5.0)
    K = g.matrix
    assert K.shape == (2, 8)
    # Row 0 (M~_theta) acts on x, u, th~, q~; row 1 (M~_phi) on y, v, ph~, p~ (eq. 43).
    np.testing.assert_array_equal(K[0, 0::2], g.beta)
    np.testing.assert_array_equal(K[1, 1::2], g.beta)
    assert not K[0, 1::2].any()
    assert not K[1, 0::2].any()


def test_gains_accept_arrays_and_zero():
    assert ConsensusGains(np.array([1, 0, 2, 3])).beta == (1.0, 0.0, 2.0, 3.0)


@pytest.mark.parametrize(
    ("beta", "exc", "match"),
    [
        ((1.0, 2.0, 3.0), ValueError, r"beta must have 4 entries .*got 3"),
        ((1.0,) * 5, ValueError, r"beta must have 4 entries .*got 5"),
        (7.0, ValueError, r"beta must have 4 entries .*got 1"),
        ((1.0, -2.0, 3.0, 4.0), ValueError, r"beta\[1\] must be >= 0, got -2\.0"),
        ((1.0, 2.0, np.inf, 4.0), NonFiniteError, r"beta\[2\] must be finite"),
        ((1.0, 2.0, 3.0, "4"), TypeError, r"beta\[3\] must be a real number, got str"),
    ],
)
def test_gains_reject(beta, exc, match):
    with pytest.raises(exc, match=match):
        ConsensusGains(beta)


# --- closed-loop stability ----------------------------------------------------------


def test_closed_loop_eigenvalues_decouple_over_the_laplacian(sysd):
    # Second algorithm: L = V diag(l) V^-1 block-diagonalises I (x) A - L (x) B K, so
    # the spectrum is the union of spec(A - l B K) over the eigenvalues l of L.
    topo, g = Topology.paper(), ConsensusGains()
    got = np.linalg.eigvals(closed_loop_matrix(topo, sysd, g))
    BK = sysd.B @ g.matrix
    want = np.concatenate([np.linalg.eigvals(sysd.A - lam * BK) for lam in (1, 2, 4)])

    def canonical(z: np.ndarray) -> np.ndarray:
        # Both axes repeat every eigenvalue: order by rounded parts, not by noise.
        return z[np.lexsort((np.round(z.imag, 8), np.round(z.real, 8)))]

    # Each eigenvalue appears twice (one per axis), where eigenvalues are most
    # sensitive to round-off: the two spectra agree only to ~cond * eps, and 1e-9
    # still separates the two closest distinct ones (2.7e-5 apart).
    np.testing.assert_allclose(canonical(got), canonical(want), atol=1e-9)


@pytest.mark.parametrize("name", TOPOLOGIES)
def test_zoh_rollout_is_stable(sysd, name):
    topo, g = TOPOLOGIES[name](), ConsensusGains()
    assert spectral_radius(topo, sysd, g) < 1.0
    for i in range(topo.n_followers):
        assert spectral_radius(topo, sysd, g, topo.known_nodes(i)) < 1.0


def test_documented_spectral_radii(sysd):
    topo, g = Topology.paper(), ConsensusGains()
    # Documented with 5 decimals: to a unit in the last printed place.
    assert spectral_radius(topo, sysd, g) == pytest.approx(0.97518, abs=1e-5)
    assert spectral_radius(Topology.star(3), sysd, g) == pytest.approx(0.97512, abs=1e-5)
    assert spectral_radius(topo, sysd, g, topo.known_nodes(1)) == pytest.approx(0.97518, abs=1e-5)


def test_forward_euler_rollout_is_unstable():
    # The reason the model must be the ZOH one: Euler at 0.1 s diverges.
    ct_sys = horizontal()
    euler = (np.eye(8) + DT * ct_sys.A, DT * ct_sys.B)
    g = ConsensusGains()
    # Documented with 4 decimals: to a unit in the last printed place.
    assert spectral_radius(Topology.star(3), euler, g) == pytest.approx(1.0609, abs=1e-4)
    assert spectral_radius(Topology.paper(), euler, g) == pytest.approx(1.1619, abs=1e-4)
    for i in range(3):
        assert spectral_radius(Topology.paper(), euler, g, Topology.paper().known_nodes(i)) > 1.0


def test_closed_loop_matrix_node_order(sysd):
    topo, g = Topology.paper(), ConsensusGains()
    M = closed_loop_matrix(topo, sysd, g, (1, 0))
    # Block (0, 1) couples node 1 to node 0: -a_10 (-1) ... = +B K in I(x)A - L(x)BK.
    np.testing.assert_allclose(M[:8, 8:], sysd.B @ g.matrix)
    np.testing.assert_allclose(M[:8, :8], sysd.A - 2.0 * sysd.B @ g.matrix)
    np.testing.assert_allclose(M[8:, 8:], sysd.A - 3.0 * sysd.B @ g.matrix)


def test_closed_loop_rejects(sysd):
    topo, g = Topology.paper(), ConsensusGains()
    with pytest.raises(ValueError, match="sysd must be a discrete-time model"):
        closed_loop_matrix(topo, horizontal(), g)
    with pytest.raises(TypeError, match=r"sysd must be a discrete control\.StateSpace or a pair"):
        closed_loop_matrix(topo, np.eye(8), g)
    with pytest.raises(DimensionError, match=r"A must have shape \(8, 8\), got shape \(2, 2\)"):
        closed_loop_matrix(topo, (np.eye(2), np.ones((2, 1))), g)
    with pytest.raises(DimensionError, match=r"B must have shape \(8, 2\), got shape \(8, 1\)"):
        closed_loop_matrix(topo, (np.eye(8), np.ones((8, 1))), g)
    with pytest.raises(TypeError, match="gains must be a ConsensusGains, got tuple"):
        closed_loop_matrix(topo, sysd, (13, 30, 60, 5))
    with pytest.raises(TypeError, match="topology must be a Topology, got ndarray"):
        closed_loop_matrix(topo.adjacency, sysd, g)
    with pytest.raises(ValueError, match=r"nodes must be distinct follower indices, got \[0, 0\]"):
        closed_loop_matrix(topo, sysd, g, [0, 0])
    with pytest.raises(ValueError, match=r"nodes must be distinct follower indices, got \[\]"):
        closed_loop_matrix(topo, sysd, g, [])
    with pytest.raises(ValueError, match=r"nodes entry must be a node index in 0\.\.2, got 3"):
        closed_loop_matrix(topo, sysd, g, [3])


# --- rollout -------------------------------------------------------------------------


@pytest.mark.parametrize("name", TOPOLOGIES)
def test_flight_path_matches_step_by_step_eq_15(sysd, name, rng):
    topo, g, horizon = TOPOLOGIES[name](), ConsensusGains(), 30
    roll = ConsensusRollout(topo, sysd, g, horizon)
    for i in range(topo.n_followers):
        nodes = topo.known_nodes(i)
        states, desired = random_inputs(rng, len(nodes), horizon)
        want = reference_rollout(topo.adjacency, sysd.A, sysd.B, g.beta, nodes, states, desired)
        scale = np.max(np.abs(want))
        path = roll.flight_path(i, states, desired)
        assert path.shape == (horizon + 1, 8)
        np.testing.assert_allclose(path, want[0], atol=TOL["consensus_loop_rel"] * scale)
        paths = roll.flight_paths(i, states, desired)
        assert paths.shape == (len(nodes), horizon + 1, 8)
        np.testing.assert_allclose(paths, want, atol=TOL["consensus_loop_rel"] * scale)


@pytest.mark.filterwarnings("ignore::formctl.consensus.UnstableRolloutWarning")
@given(
    n=st.integers(1, 6),
    edges=st.sets(st.tuples(st.integers(0, 6), st.integers(0, 6)), max_size=20),
    rows=st.permutations(range(6)),
    keep=st.integers(1, 6),
    seed=st.integers(0, 2**32 - 1),
)
def test_property_fleet_rollouts_are_each_followers_rollout(n, edges, rows, keep, seed):
    # Any graph in which every follower hears the leader (its rollout may still be
    # unstable with the paper's link weights: the test is about the maps), any subset
    # of followers in any order: followers with equal maps share a product, in
    # consecutive rows or interleaved with others.
    pairs = {(i, j) for i, j in edges if i < n and j <= n and i != j} | {(i, n) for i in range(n)}
    topo = Topology.from_edges(n, sorted(pairs))
    order = [f for f in rows if f < n][: max(1, min(keep, n))]
    horizon = 8
    sysd, g = discretize(horizontal(), DT), ConsensusGains()
    roll = ConsensusRollout(topo, sysd, g, horizon, on_unstable="warn")
    fleet = FleetRollouts(roll, order)
    rng = np.random.default_rng(seed)
    states, desired = random_inputs(rng, len(fleet.nodes), horizon)
    paths = fleet.flight_paths(states, desired)
    assert paths.shape == (len(order), horizon + 1, 8)
    for row, i in enumerate(order):
        mine = slice(fleet.offsets[row], fleet.offsets[row + 1])
        assert tuple(fleet.nodes[mine]) == topo.known_nodes(i)
        nodes = topo.known_nodes(i)
        want = reference_rollout(
            topo.adjacency, sysd.A, sysd.B, g.beta, nodes, states[mine], desired[mine]
        )[0]
        scale = max(1.0, np.max(np.abs(want)))
        np.testing.assert_allclose(paths[row], want, atol=TOL["consensus_loop_rel"] * scale)


# Random gains are often unstable; the test is about the map, not stability.
@pytest.mark.filterwarnings("ignore::formctl.consensus.UnstableRolloutWarning")
@given(
    beta=st.lists(st.floats(0.0, 80.0), min_size=4, max_size=4),
    horizon=st.integers(1, 12),
    seed=st.integers(0, 2**32 - 1),
)
def test_property_flight_path_equals_loop(beta, horizon, seed):
    # Any gains (also unstable ones): the precomputed maps are exact algebra.
    sysd = discretize(horizontal(), DT)
    topo, g = Topology.paper(), ConsensusGains(tuple(beta))
    roll = ConsensusRollout(topo, sysd, g, horizon, followers=[1], on_unstable="warn")
    rng = np.random.default_rng(seed)
    states, desired = random_inputs(rng, 2, horizon)
    want = reference_rollout(topo.adjacency, sysd.A, sysd.B, g.beta, (1, 0), states, desired)
    got = roll.flight_path(1, states, desired)
    np.testing.assert_allclose(got, want[0], atol=TOL["consensus_loop_rel"] * np.max(np.abs(want)))


def test_first_sample_is_the_current_state_and_last_desired_is_unused(sysd, rng):
    roll = ConsensusRollout(Topology.paper(), sysd, ConsensusGains(), 10)
    states, desired = random_inputs(rng, 3, 10)
    path = roll.flight_path(0, states, desired)
    np.testing.assert_array_equal(path[0], states[0])
    changed = desired.copy()
    changed[:, -1] += 100.0
    np.testing.assert_array_equal(roll.flight_path(0, states, changed), path)


def test_star_follower_ignores_the_others_and_tracks_alone(sysd, rng):
    # Star: u = -K (s - d), one agent; the rollout must equal that single-agent loop.
    roll = ConsensusRollout(Topology.star(3), sysd, ConsensusGains(), 15)
    states, desired = random_inputs(rng, 1, 15)
    K = ConsensusGains().matrix
    s, want = states[0], [states[0]]
    for k in range(15):
        s = sysd.A @ s - sysd.B @ K @ (s - desired[0, k])
        want.append(s)
    got = roll.flight_path(2, states, desired)
    np.testing.assert_allclose(got, want, atol=TOL["consensus_loop_rel"] * np.max(np.abs(want)))


def test_followers_on_feasible_desired_trajectories_stay_on_them(sysd, rng):
    # Cubic positions give zero-input model trajectories (fdm test); started on
    # them, every consensus error and input is zero, so the path is the desired one.
    horizon = 30
    t = DT * np.arange(horizon + 1)
    desired = np.stack(
        [
            horizontal_desired_states(
                np.column_stack([np.polyval(rng.normal(size=4), t) for _ in range(2)]), DT
            )
            for _ in range(3)
        ]
    )
    roll = ConsensusRollout(Topology.paper(), sysd, ConsensusGains(), horizon)
    for i in range(3):
        nodes = roll.known_nodes(i)
        d = desired[list(nodes)]
        paths = roll.flight_paths(i, d[:, 0], d)
        scale = np.max(np.abs(d))
        np.testing.assert_allclose(paths, d, atol=TOL["consensus_loop_rel"] * scale)
        path = roll.flight_path(i, d[:, 0], d)
        np.testing.assert_allclose(path, d[0], atol=TOL["consensus_loop_rel"] * scale)


def test_error_from_off_start_follows_closed_loop_matrix_and_decays(sysd, rng):
    horizon = 300
    topo, g = Topology.paper(), ConsensusGains()
    A = sysd.A
    d0 = rng.normal(size=(3, 8))
    desired = np.stack(
        [[np.linalg.matrix_power(A, k) @ d for k in range(horizon + 1)] for d in d0]
    )
    e0 = rng.normal(size=(3, 8))
    roll = ConsensusRollout(topo, sysd, g, horizon, followers=[0])
    paths = roll.flight_paths(0, desired[:, 0] + e0, desired)
    err = (paths - desired).transpose(1, 0, 2).reshape(horizon + 1, 24)
    M = closed_loop_matrix(topo, sysd, g)
    # One step x+ = M x of the error, against the rollout's, relative to the largest
    # error: round-off of products with M's entries (up to 18), measured 2e-13.
    np.testing.assert_allclose(err[1:], err[:-1] @ M.T, atol=1e-10 * np.max(np.abs(err)))
    # Slowest mode |z| = 0.97518: 0.97518**300 = 5e-4, times a transient gain < 10.
    rho = spectral_radius(topo, sysd, g)
    assert np.linalg.norm(err[-1]) < 10.0 * rho**horizon * np.linalg.norm(err[0])
    assert np.linalg.norm(err[-1]) < 1e-2 * np.linalg.norm(err[0])


def test_mapping_arguments(sysd, rng):
    roll = ConsensusRollout(Topology.paper(), sysd, ConsensusGains(), 8)
    states, desired = random_inputs(rng, 2, 8)
    # Follower 1 knows (1, 0); extra entries (node 2) are ignored.
    s_map = {1: states[0], 0: states[1], 2: np.full(8, 1e6)}
    d_map = {1: desired[0], 0: desired[1], 2: np.zeros((9, 8))}
    np.testing.assert_array_equal(
        roll.flight_path(1, s_map, d_map), roll.flight_path(1, states, desired)
    )


def test_statespace_and_pair_agree(sysd, rng):
    a = ConsensusRollout(Topology.paper(), sysd, ConsensusGains(), 6)
    b = ConsensusRollout(Topology.paper(), (sysd.A, sysd.B), ConsensusGains(), 6)
    states, desired = random_inputs(rng, 3, 6)
    np.testing.assert_array_equal(
        a.flight_path(0, states, desired), b.flight_path(0, states, desired)
    )
    assert a.horizon == 6
    assert a.followers == (0, 1, 2)
    np.testing.assert_array_equal(a.A, sysd.A)
    np.testing.assert_array_equal(a.B, sysd.B)


def test_rollout_rejects(sysd):
    topo, g = Topology.paper(), ConsensusGains()
    with pytest.raises(ValueError, match="horizon must be >= 1, got 0"):
        ConsensusRollout(topo, sysd, g, 0)
    with pytest.raises(TypeError, match="horizon must be an integer, got float"):
        ConsensusRollout(topo, sysd, g, 10.0)
    with pytest.raises(ValueError, match=r"followers must be distinct follower indices"):
        ConsensusRollout(topo, sysd, g, 5, followers=[1, 1])
    with pytest.raises(ValueError, match="sysd must be a discrete-time model"):
        ConsensusRollout(topo, horizontal(), g, 5)
    roll = ConsensusRollout(topo, sysd, g, 5, followers=[1])
    good_s, good_d = np.zeros((2, 8)), np.zeros((2, 6, 8))
    with pytest.raises(ValueError, match=r"i must be one of the prepared followers \(1,\), got 0"):
        roll.flight_path(0, np.zeros((3, 8)), np.zeros((3, 6, 8)))
    with pytest.raises(ValueError, match=r"i must be a node index in 0\.\.2, got 3"):
        roll.flight_path(3, good_s, good_d)
    with pytest.raises(
        DimensionError, match=r"states must have shape \(2, 8\), got shape \(3, 8\)"
    ):
        roll.flight_path(1, np.zeros((3, 8)), good_d)
    with pytest.raises(
        DimensionError, match=r"states must have shape \(2, 8\), got shape \(16,\)"
    ):
        roll.flight_path(1, np.zeros(16), good_d)
    with pytest.raises(
        DimensionError, match=r"desired must have shape \(2, 6, 8\), got shape \(2, 5, 8\)"
    ):
        roll.flight_paths(1, good_s, np.zeros((2, 5, 8)))
    with pytest.raises(NonFiniteError, match="states must be finite"):
        roll.flight_path(1, np.full((2, 8), np.nan), good_d)
    with pytest.raises(ValueError, match=r"states must hold nodes \[1, 0\], missing \[0\]"):
        roll.flight_path(1, {1: np.zeros(8)}, good_d)
    with pytest.raises(DimensionError, match=r"desired\[0\] must have shape \(6, 8\)"):
        roll.flight_path(1, good_s, {1: np.zeros((6, 8)), 0: np.zeros((6, 7))})


def test_unstable_rollout_is_refused_or_warned_and_reports_its_spectral_radius():
    sysd = discretize(horizontal(), 0.1)
    stable = ConsensusRollout(Topology.paper(), sysd, ConsensusGains(), 10)
    # Fig. 1b with eq. 47's gains: every known-node subsystem below 1 (0.975...).
    assert all(stable.spectral_radius(i) < 1.0 for i in range(3))
    doubled = ConsensusGains((26.0, 60.0, 120.0, 10.0))
    with pytest.raises(
        TopologyError,
        match=r"follower 1 \(node 0\) is unstable: spectral radius \d\.\d{4} >= 1 .*"
        r"use gain scaling 'normalised' \(followers\.gain_scaling\)",
    ):
        ConsensusRollout(Topology.paper(), sysd, doubled, 10)
    with pytest.warns(UnstableRolloutWarning, match=r"follower \d \(node \d\) is unstable"):
        bad = ConsensusRollout(Topology.paper(), sysd, doubled, 10, on_unstable="warn")
    assert bad.spectral_radius(0) >= 1.0
    with pytest.raises(ValueError, match="on_unstable must be 'raise' or 'warn'"):
        ConsensusRollout(Topology.paper(), sysd, ConsensusGains(), 10, on_unstable="ignore")
    with pytest.raises(ValueError, match=r"scaling must be one of \('paper', 'normalised'\)"):
        ConsensusRollout(Topology.paper(), sysd, ConsensusGains(), 10, scaling="unit")


# --- gain scaling: stability decided before flight ----------------------------------------


def graph(kind: str, n: int, rng: np.random.Generator | None = None) -> Topology:
    """Every follower hears the leader; ``kind`` gives the follower-follower links."""
    a = np.zeros((n + 1, n + 1))
    a[:n, n] = 1.0
    if kind in ("chain", "ring", "one_way_ring"):
        for i in range(n - 1):
            a[i + 1, i] = 1.0
            if kind != "one_way_ring":
                a[i, i + 1] = 1.0
        if kind != "chain" and n >= 3:
            a[0, n - 1] = 1.0
            if kind == "ring":
                a[n - 1, 0] = 1.0
    elif kind == "complete":
        a[:n, :n] = 1.0 - np.eye(n)
    elif kind in ("random", "random_directed"):
        links = rng.random((n, n)) < rng.uniform(0.05, 0.9)
        if kind == "random":
            links = np.triu(links, 1)
            links = links | links.T
        np.fill_diagonal(links, False)
        a[:n, :n] = links
    return Topology(a)


def two_way_ring(n: int) -> Topology:
    return graph("ring", n)


def test_two_way_ring_of_five_is_unstable_with_the_papers_weights(sysd):
    radii = rollout_radii(two_way_ring(5), sysd, ConsensusGains())
    # Grounded Laplacian 1 + ring Laplacian: eigenvalues up to 1 + (5 + sqrt 5) / 2 = 4.6,
    # beyond eq. (47)'s stable interval (about 0.27 to 4.1).
    assert all(r == pytest.approx(1.4325, abs=1e-4) for r in radii.values())  # 4 decimals
    with pytest.raises(
        TopologyError, match=r"follower 1 \(node 0\) is unstable: spectral radius 1\.4325"
    ):
        ConsensusRollout(two_way_ring(5), sysd, ConsensusGains(), 20)
    normalised = rollout_radii(two_way_ring(5), sysd, ConsensusGains(), scaling="normalised")
    assert max(normalised.values()) < 1.0


def test_normalised_rows_are_the_documented_weights(sysd):
    ring = two_way_ring(4)
    L = coupling_matrix(ring, "normalised")
    # Diagonal 1, each of the two follower links 1/2 / 2: the leader keeps the other half.
    np.testing.assert_allclose(np.diag(L), 1.0)
    np.testing.assert_allclose(L[0], [1.0, -0.25, 0.0, -0.25])
    np.testing.assert_allclose(coupling_matrix(Topology.star(3), "normalised"), np.eye(3))
    np.testing.assert_array_equal(coupling_matrix(ring, "paper"), ring.laplacian)
    one_way = graph("one_way_ring", 4)
    r = 0.9 * coupling_radius(sysd, ConsensusGains())
    Ld = coupling_matrix(one_way, "normalised", sysd=sysd, gains=ConsensusGains())
    np.testing.assert_allclose(Ld[1], [-r, 1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="needs sysd and gains"):
        coupling_matrix(one_way, "normalised")


def test_coupling_radius_is_the_small_gain_radius(sysd):
    # Every A - lambda B K with |lambda - 1| < r is stable; just outside, some is not.
    g = ConsensusGains()
    r = coupling_radius(sysd, g)
    assert r == pytest.approx(0.1773, abs=1e-4)  # documented with 4 decimals
    K = g.matrix
    circle = 1.0 + np.exp(1j * np.linspace(0.0, 2.0 * np.pi, 721))
    inside = [
        np.max(np.abs(np.linalg.eigvals(sysd.A - lam * sysd.B @ K)))
        for lam in 0.99 * r * (circle - 1) + 1
    ]
    outside = [
        np.max(np.abs(np.linalg.eigvals(sysd.A - lam * sysd.B @ K)))
        for lam in 1.05 * r * (circle - 1) + 1
    ]
    assert max(inside) < 1.0 < max(outside)
    # Gains whose one-follower loop is unstable have no such neighbourhood.
    assert coupling_radius(sysd, ConsensusGains((0.0, 0.0, 0.0, 0.0))) == 0.0


def _stable_by_eigenvalues(topology: Topology, sysd, scaling: str) -> float:
    """Spectral radius of the whole network from the eigenvalues of L_w (block Schur form)."""
    g = ConsensusGains()
    L = coupling_matrix(topology, scaling, sysd=sysd, gains=g)
    BK = sysd.B @ g.matrix
    return max(
        np.max(np.abs(np.linalg.eigvals(sysd.A - lam * BK))) for lam in np.linalg.eigvals(L)
    )


@pytest.mark.parametrize("kind", ["chain", "ring", "one_way_ring", "complete"])
@pytest.mark.parametrize("n", [2, 5, 12, 50])
def test_normalised_is_stable_on_every_family_up_to_fifty(sysd, kind, n):
    topo = graph(kind, n)
    assert _stable_by_eigenvalues(topo, sysd, "normalised") < 1.0
    if n <= 12:  # each follower's own rollout, directly (400 x 400 matrices above that)
        radii = rollout_radii(topo, sysd, ConsensusGains(), scaling="normalised")
        assert max(radii.values()) < 1.0


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 50), directed=st.booleans())
def test_property_normalised_is_stable_on_random_graphs(seed, n, directed):
    rng = np.random.default_rng(seed)
    sysd = discretize(horizontal(), DT)
    topo = graph("random_directed" if directed else "random", n, rng)
    assert _stable_by_eigenvalues(topo, sysd, "normalised") < 1.0
    if n <= 8:
        radii = rollout_radii(topo, sysd, ConsensusGains(), scaling="normalised")
        assert max(radii.values()) < 1.0


def test_whole_network_radius_equals_the_eigenvalue_route(sysd, rng):
    # The block-Schur argument the tests above lean on, checked on small graphs.
    for kind in ("ring", "one_way_ring", "complete", "random_directed"):
        topo = graph(kind, 6, rng)
        for scaling in ("paper", "normalised"):
            direct = spectral_radius(topo, sysd, ConsensusGains(), scaling=scaling)
            # Two routes to one largest |eigenvalue| (the whole network's matrix, the
            # Laplacian's eigenvalues one by one): measured 2e-15 apart.
            want = _stable_by_eigenvalues(topo, sysd, scaling)
            assert direct == pytest.approx(want, rel=1e-9)
