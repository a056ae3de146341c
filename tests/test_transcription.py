"""QP transcriptions of the constrained MPC against what they encode.

The references are independent of :mod:`formctl.transcription`: the cost of
Eq. (17) evaluated by simulating ``x_{k+1} = A x_k + B u_k`` step by step, the
simulated states themselves, ``E x_k`` and ``u_k - u_{k-1}`` computed from
them, and the layout documented in the module docstring (input-rate rows,
then per state constraint its rows for ``k = 1..N`` -- hard: one set; soft: an
upper and a lower set -- then, sparse only, the dynamics rows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tolerances import TOL

from formctl.constraints import (
    InputBox,
    InputRateBox,
    StateConstraint,
    speed_limit,
    tilt_limit,
)
from formctl.mpc import CondensedMPC, MPCSettings
from formctl.params import QuadrotorParams

FORMULATIONS = ("condensed", "sparse")
DT = 0.1


# --------------------------------------------------------------------------- random problems


@dataclass(frozen=True)
class Case:
    """A random valid constrained tracking problem with one step's data."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    P: np.ndarray
    N: int
    constraints: tuple
    x0: np.ndarray
    reference: np.ndarray
    u_prev: np.ndarray | None

    def mpc(self, formulation: str) -> CondensedMPC:
        sysd = ct.ss(self.A, self.B, self.C, np.zeros((self.C.shape[0], self.B.shape[1])), dt=DT)
        # OSQP accepts the semidefinite Hessians drawn here; only the
        # transcription is under test, nothing is solved.
        return CondensedMPC(
            sysd,
            self.Q,
            self.R,
            self.N,
            P=self.P,
            C=self.C,
            constraints=self.constraints,
            settings=MPCSettings(solver="osqp", formulation=formulation),
        )


def _bounds(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Random ``lower < upper`` of length ``k``, about a quarter of them infinite."""
    centre = rng.standard_normal(k)
    lower = centre - rng.uniform(0.1, 2.0, k)
    upper = centre + rng.uniform(0.1, 2.0, k)
    lower[rng.random(k) < 0.25] = -np.inf
    upper[rng.random(k) < 0.25] = np.inf
    return lower, upper


@st.composite
def cases(draw) -> Case:
    n, m, N = draw(st.integers(1, 5)), draw(st.integers(1, 3)), draw(st.integers(1, 6))
    q = draw(st.integers(1, n))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    M = rng.standard_normal((n, n))
    A = M / np.linalg.norm(M, 2) * rng.uniform(0.3, 1.2)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((q, n))
    L = rng.standard_normal((q, q))
    Q = L @ L.T
    P = np.diag(rng.uniform(0.0, 2.0, q))
    R = np.diag(rng.uniform(0.2, 2.0, m))
    constraints: list = []
    if draw(st.booleans()):
        constraints.append(InputBox(*_bounds(rng, m)))
    if draw(st.booleans()):
        constraints.append(InputRateBox(*_bounds(rng, m)))
    for _ in range(draw(st.integers(0, 2))):
        p = int(rng.integers(1, 4))
        constraints.append(
            StateConstraint(
                rng.standard_normal((p, n)),
                *_bounds(rng, p),
                soft=draw(st.booleans()),
                penalty=float(rng.uniform(0.1, 10.0)),
                linear_penalty=float(rng.uniform(0.0, 10.0)),
            )
        )
    rng.shuffle(constraints)
    u_prev = rng.standard_normal(m) if draw(st.booleans()) else None
    return Case(
        A,
        B,
        C,
        Q,
        R,
        P,
        N,
        tuple(constraints),
        rng.standard_normal(n),
        rng.standard_normal((N + 1, q)),
        u_prev,
    )


# --------------------------------------------------------------------------- references


def simulate(case: Case, u: np.ndarray) -> tuple[float, np.ndarray]:
    """Cost of Eq. (17) and states ``x_0..x_N`` by stepping Eq. (16)."""
    x, J, states = case.x0, 0.0, [case.x0]
    for k in range(case.N):
        e = case.C @ x - case.reference[k]
        J += 0.5 * (e @ case.Q @ e + u[k] @ case.R @ u[k])
        x = case.A @ x + case.B @ u[k]
        states.append(x)
    e = case.C @ x - case.reference[case.N]
    return J + 0.5 * e @ case.P @ e, np.array(states)


def sparse_constant(case: Case) -> float:
    """The part of Eq. (24) that involves neither ``u~`` nor ``x_1..x_N``."""
    e0 = case.C @ case.x0 - case.reference[0]
    r = case.reference
    stage = sum(r[k] @ case.Q @ r[k] for k in range(1, case.N))
    return 0.5 * (e0 @ case.Q @ e0 + stage + r[case.N] @ case.P @ r[case.N])


def soft(case: Case) -> list[StateConstraint]:
    return [c for c in case.constraints if isinstance(c, StateConstraint) and c.soft]


def slack_penalty(case: Case, s: np.ndarray) -> float:
    """``sum penalty/2 s^2 + linear_penalty s``, slacks in constraint order, k-major."""
    total, i = 0.0, 0
    for c in soft(case):
        block = s[i : i + c.rows * case.N]
        total += c.penalty / 2 * block @ block + c.linear_penalty * block.sum()
        i += block.size
    return total


def layout(case: Case, formulation: str) -> dict:
    """Row slices in the documented order."""
    m, N, n = case.B.shape[1], case.N, case.A.shape[0]
    rows, r = {"states": []}, 0
    if any(isinstance(c, InputRateBox) for c in case.constraints):
        rows["rate"] = slice(0, m * N)
        r = m * N
    for c in case.constraints:
        if isinstance(c, StateConstraint):
            p = c.rows * N
            if c.soft:
                rows["states"].append((c, slice(r, r + p), slice(r + p, r + 2 * p)))
                r += 2 * p
            else:
                rows["states"].append((c, slice(r, r + p), None))
                r += p
    if formulation == "sparse":
        rows["dynamics"] = slice(r, r + n * N)
        r += n * N
    rows["total"] = r
    return rows


def draw_point(case: Case, formulation: str, rng: np.random.Generator):
    """Random controls and slacks, the simulated states, and the QP variable ``z``."""
    m, N = case.B.shape[1], case.N
    u = rng.standard_normal((N, m)) * 2.0
    s = rng.uniform(0.0, 1.0, sum(c.rows * N for c in soft(case)))
    J, X = simulate(case, u)
    parts = [u.ravel(), X[1:].ravel(), s] if formulation == "sparse" else [u.ravel(), s]
    return u, s, J, X, np.concatenate(parts)


def assert_close(a, b, scale, tol):
    a, b = np.asarray(a, float), np.asarray(b, float)
    err = np.max(np.abs(a - b), initial=0.0)
    assert err <= tol * scale, (err, scale)


# --------------------------------------------------------------------------- cost


@pytest.mark.parametrize("formulation", FORMULATIONS)
@settings(max_examples=40, deadline=None, derandomize=True)
@given(case=cases(), seed=st.integers(0, 2**32 - 1))
def test_objective_is_the_cost_of_eq17_minus_its_constant(formulation, case, seed):
    """``1/2 z'Hz + q'z = J(u) - const + slack penalty`` at every ``z(u, s)``."""
    tx = case.mpc(formulation).transcription
    q, _, _ = tx.data(case.x0, case.reference, case.u_prev)
    qp = tx.qp
    rng = np.random.default_rng(seed)
    J0, _ = simulate(case, np.zeros((case.N, case.B.shape[1])))
    # Condensed: the QP objective vanishes at u = 0, so the constant is the
    # cost of the free response; sparse: the terms of Eq. (24) in x_0 and r only.
    const = J0 if formulation == "condensed" else sparse_constant(case)
    for _ in range(2):
        _, s, J, _, z = draw_point(case, formulation, rng)
        pen = slack_penalty(case, s)
        objective = 0.5 * z @ qp.H @ z + q @ z
        scale = abs(J) + abs(const) + pen + 1.0
        assert_close(objective, J - const + pen, scale, TOL["transcription_rel"])


@settings(max_examples=20, deadline=None, derandomize=True)
@given(case=cases(), seed=st.integers(0, 2**32 - 1))
def test_both_formulations_encode_the_same_cost(case, seed):
    """Condensed and sparse objectives differ by the constant ``J(0) - const_sparse``."""
    cond, sparse = case.mpc("condensed").transcription, case.mpc("sparse").transcription
    qc, _, _ = cond.data(case.x0, case.reference, case.u_prev)
    qs, _, _ = sparse.data(case.x0, case.reference, case.u_prev)
    u, s, _, _, zs = draw_point(case, "sparse", np.random.default_rng(seed))
    zc = np.concatenate([u.ravel(), s])
    J0, _ = simulate(case, np.zeros_like(u))
    fc = 0.5 * zc @ cond.qp.H @ zc + qc @ zc
    fs = 0.5 * zs @ sparse.qp.H @ zs + qs @ zs
    scale = abs(fc) + abs(fs) + abs(J0) + 1.0
    assert_close(fs - fc, J0 - sparse_constant(case), scale, TOL["transcription_rel"])


# --------------------------------------------------------------------------- rows and bounds


@pytest.mark.parametrize("formulation", FORMULATIONS)
@settings(max_examples=40, deadline=None, derandomize=True)
@given(case=cases(), seed=st.integers(0, 2**32 - 1))
def test_rows_encode_the_constraints(formulation, case, seed):
    """Row by row, ``Az - l`` and ``u - Az`` are the constraint's own slacks."""
    tx = case.mpc(formulation).transcription
    qp = tx.qp
    _, l, u = tx.data(case.x0, case.reference, case.u_prev)
    rows = layout(case, formulation)
    assert qp.m == rows["total"]
    assert l.shape == u.shape == (qp.m,)
    ctrl, s, _, X, z = draw_point(case, formulation, np.random.default_rng(seed))
    Az = qp.A @ z
    tol = TOL["transcription_rel"]

    def check(value, lower, upper, sl_up, sl_lo, s_block):
        """``lower - s <= value <= upper + s`` encoded on rows ``sl_up`` / ``sl_lo``."""
        scale = np.max(np.abs(value), initial=0.0) + np.max(np.abs(s_block), initial=0.0) + 1.0
        up, lo = np.isfinite(upper), np.isfinite(lower)
        assert_close((u[sl_up] - Az[sl_up])[up], (upper - value + s_block)[up], scale + 1, tol)
        assert_close((Az[sl_lo] - l[sl_lo])[lo], (value + s_block - lower)[lo], scale + 1, tol)
        assert np.all(np.isposinf(u[sl_up][~up]))
        assert np.all(np.isneginf(l[sl_lo][~lo]))

    N = case.N
    rate = next((c for c in case.constraints if isinstance(c, InputRateBox)), None)
    if rate is not None:
        previous = np.zeros(case.B.shape[1]) if case.u_prev is None else case.u_prev
        du = np.diff(np.vstack([previous, ctrl]), axis=0).ravel()
        lo, hi = np.tile(rate.lower, N), np.tile(rate.upper, N)
        check(du, lo, hi, rows["rate"], rows["rate"], np.zeros(du.size))
    i = 0
    for c, sl_a, sl_b in rows["states"]:
        Ex = (X[1:] @ c.matrix.T).ravel()  # E x_k for k = 1..N, k-major
        lo, hi = np.tile(c.lower, N), np.tile(c.upper, N)
        if sl_b is None:
            check(Ex, lo, hi, sl_a, sl_a, np.zeros(Ex.size))
        else:
            # Soft: E x_k - s <= upper on the first set, E x_k + s >= lower on the second.
            check(Ex, lo, hi, sl_a, sl_b, s[i : i + Ex.size])
            assert np.all(np.isneginf(l[sl_a]))
            assert np.all(np.isposinf(u[sl_b]))
            i += Ex.size
    if formulation == "sparse":
        dyn = rows["dynamics"]
        # The simulated states satisfy the dynamics rows exactly (to round-off).
        assert np.array_equal(l[dyn], u[dyn])
        scale = np.max(np.abs(X)) + np.max(np.abs(ctrl)) + 1.0
        assert_close(Az[dyn], l[dyn], scale, tol)


@pytest.mark.parametrize("formulation", FORMULATIONS)
@settings(max_examples=20, deadline=None, derandomize=True)
@given(case=cases())
def test_variable_bounds_and_layout(formulation, case):
    tx = case.mpc(formulation).transcription
    qp = tx.qp
    n, m, N = case.A.shape[0], case.B.shape[1], case.N
    n_slack = sum(c.rows * N for c in soft(case))
    n_states = n * N if formulation == "sparse" else 0
    assert qp.n == m * N + n_states + n_slack
    assert tx.n_controls == m * N
    box = next((c for c in case.constraints if isinstance(c, InputBox)), None)
    lo = np.full(m * N, -np.inf) if box is None else np.tile(box.lower, N)
    hi = np.full(m * N, np.inf) if box is None else np.tile(box.upper, N)
    assert np.array_equal(qp.lb[: m * N], lo)
    assert np.array_equal(qp.ub[: m * N], hi)
    states = slice(m * N, m * N + n_states)
    assert np.all(np.isneginf(qp.lb[states]))
    assert np.all(np.isposinf(qp.ub[states]))
    assert np.all(qp.lb[m * N + n_states :] == 0.0)
    assert np.all(np.isposinf(qp.ub[m * N + n_states :]))


@pytest.mark.parametrize("formulation", FORMULATIONS)
@settings(max_examples=15, deadline=None, derandomize=True)
@given(case=cases(), seed=st.integers(0, 2**32 - 1))
def test_data_depends_on_the_step_only(formulation, case, seed):
    """``data`` keeps no state, and ``r_0`` enters nowhere (Eq. (24))."""
    tx = case.mpc(formulation).transcription
    first = tx.data(case.x0, case.reference, case.u_prev)
    rng = np.random.default_rng(seed)
    other = rng.standard_normal(case.x0.shape)
    tx.data(other, rng.standard_normal(case.reference.shape), rng.standard_normal(case.B.shape[1]))
    again = tx.data(case.x0, case.reference, case.u_prev)
    ref = case.reference.copy()
    ref[0] += 1.0
    moved = tx.data(case.x0, ref, case.u_prev)
    for a, b, c in zip(first, again, moved, strict=True):
        assert np.array_equal(a, b)
        assert np.array_equal(a, c)


@pytest.mark.parametrize("formulation", FORMULATIONS)
@settings(max_examples=10, deadline=None, derandomize=True)
@given(case=cases(), seed=st.integers(0, 2**32 - 1))
def test_warm_start_shift(formulation, case, seed):
    """``shifted`` moves the controls (and states) one step earlier, last one repeated."""
    tx = case.mpc(formulation).transcription
    m, n, N = case.B.shape[1], case.A.shape[0], case.N
    ctrl, s, _, X, z = draw_point(case, formulation, np.random.default_rng(seed))
    w = tx.shifted(z)
    assert np.array_equal(tx.controls(z), ctrl.ravel())
    assert np.array_equal(tx.controls(w), np.vstack([ctrl[1:], ctrl[-1:]]).ravel())
    if formulation == "sparse":
        states = w[m * N : m * N + n * N].reshape(N, n)
        assert np.array_equal(states, np.vstack([X[2:], X[-1:]]))
    assert np.array_equal(w[w.size - s.size :], s)


# --------------------------------------------------------------------------- constraint data


@pytest.mark.parametrize(("max_deg", "margin_deg"), [(25.0, 0.0), (25.0, 5.0), (10.0, 2.5)])
def test_tilt_limit_bounds_the_normalised_angles(max_deg, margin_deg):
    """``th~ = -g theta``, ``ph~ = g phi`` (Eq. (43)): the bound is ``g * angle``."""
    p = QuadrotorParams()
    c = tilt_limit(max_deg, p, margin_deg=margin_deg)
    bound = p.g * math.radians(max_deg - margin_deg)
    E = np.zeros((2, 8))
    E[0, 4] = E[1, 5] = 1.0  # th~, ph~ in the state order of Eq. (43)
    assert np.array_equal(c.matrix, E)
    assert np.allclose(c.upper, bound, rtol=TOL["closed_form_rel"], atol=0.0)
    assert np.array_equal(c.lower, -c.upper)
    assert not c.soft
    assert tilt_limit(soft=True).soft


@pytest.mark.parametrize("sides", [3, 4, 8, 13])
def test_speed_limit_is_an_inscribed_polygon(sides, rng):
    """Along any direction the admitted speed lies in ``[cos(pi/sides), 1] max_speed``."""
    vmax = 3.0
    c = speed_limit(vmax, sides=sides)
    assert c.matrix.shape == (sides, 8)
    assert np.all(c.matrix[:, [0, 1, 4, 5, 6, 7]] == 0.0)
    assert np.all(np.isneginf(c.lower))
    G, h = c.matrix[:, 2:4], c.upper
    for a in rng.uniform(0.0, 2 * np.pi, 200):
        d = np.array([math.cos(a), math.sin(a)])
        rate = G @ d
        reach = np.min(h[rate > 0] / rate[rate > 0])  # largest admitted speed along d
        tol = TOL["closed_form_rel"] * vmax
        assert vmax * math.cos(math.pi / sides) - tol <= reach <= vmax + tol
    # The polygon's vertices touch the circle: some direction admits vmax itself.
    vertex = np.linalg.solve(G[:2], h[:2])
    assert np.isclose(np.linalg.norm(vertex), vmax, rtol=TOL["closed_form_rel"])


def test_input_box_symmetric():
    box = InputBox.symmetric([1.0, 2.0])
    assert np.array_equal(box.lower, [-1.0, -2.0])
    assert np.array_equal(box.upper, [1.0, 2.0])
    assert not box.lower.flags.writeable


@pytest.mark.parametrize(
    ("build", "error", "match"),
    [
        (lambda: InputBox([1.0], [0.0]), ValueError, r"lower must be <= upper elementwise"),
        (lambda: InputBox([0.0, 0.0], [1.0]), ValueError, r"same shape, got \(2,\) and \(1,\)"),
        (lambda: InputBox([np.nan], [1.0]), ValueError, r"must not contain NaN"),
        (lambda: InputBox([[0.0]], [[1.0]]), ValueError, r"lower must have shape"),
        (lambda: InputBox(["a"], [1.0]), TypeError, r"lower must be a real numeric array"),
        (lambda: InputBox.symmetric([-1.0]), ValueError, r"limit must be >= 0, got \[-1.0\]"),
        (lambda: InputRateBox([2.0], [1.0]), ValueError, r"lower must be <= upper"),
        (
            lambda: StateConstraint(np.eye(2), [0.0], [1.0]),
            ValueError,
            r"lower and upper must have shape \(2,\), got \(1,\)",
        ),
        (
            lambda: StateConstraint(np.eye(1), [0.0], [1.0], soft=1),
            TypeError,
            r"soft must be a bool, got int",
        ),
        (
            lambda: StateConstraint(np.eye(1), [0.0], [1.0], penalty=0.0),
            ValueError,
            r"penalty must be > 0",
        ),
        (
            lambda: StateConstraint(np.eye(1), [0.0], [1.0], linear_penalty=-1.0),
            ValueError,
            r"linear_penalty must be >= 0",
        ),
        (
            lambda: StateConstraint(np.ones(2), [0.0], [1.0]),
            ValueError,
            r"matrix must have",
        ),
        (lambda: tilt_limit(margin_deg=25.0), ValueError, r"margin_deg must be < max_deg"),
        (lambda: tilt_limit(20.0, margin_deg=30.0), ValueError, r"margin_deg must be < max_deg"),
        (lambda: tilt_limit(0.0), ValueError, r"max_deg must be > 0"),
        (lambda: tilt_limit(margin_deg=-1.0), ValueError, r"margin_deg must be >= 0"),
        (
            lambda: tilt_limit(params={"g": 9.8}),
            TypeError,
            r"params must be a QuadrotorParams, got dict",
        ),
        (lambda: speed_limit(2.0, sides=2), ValueError, r"sides must be >= 3, got 2"),
        (lambda: speed_limit(2.0, sides=4.5), TypeError, r"sides must be an integer"),
        (lambda: speed_limit(0.0), ValueError, r"max_speed must be > 0"),
    ],
)
def test_constraint_validation(build, error, match):
    with pytest.raises(error, match=match):
        build()
