"""Per-solve time of every installed QP backend in a 100-step closed loop (run by hand).

    python benchmarks/bench_solvers.py [--steps 100] [--formulation condensed|sparse]
    python benchmarks/bench_solvers.py --scaling [--horizons 10 20 40 80]
    python benchmarks/bench_solvers.py --overhead [--steps 100] [--repeats 5]

The follower's horizontal MPC of eq. (48) at horizon 20 (40 decision
variables), from rest toward a point 50 m away, in closed loop on its own
ZOH model, once unconstrained and once with the tilt box of
``formctl.constraints.tilt_limit()`` active.  Every backend warm-starts from
its previous solution shifted one step.  Reported per backend: median / p90 /
max of ``backend.solve`` (``QPSolution.solve_time``: validation, solver,
residual and active-set check), the median of the whole
``CondensedMPC.solve`` (plus the transcription's data, the controller's own
verification and the plan), the largest deviation of the first control from
an exact active-set solution (quadprog's Goldfarb-Idnani method on the same
QP, independent of DAQP), relative to ``max(1, |u0|)``, and the status counts.

Next to them:

- raw OSQP: the same QP, settings and warm start (primal: the shifted
  solution, dual: the previous one), set up with the first step's data as the
  backend does, driven through OSQP's public API with no wrapper.  Wrapper
  and raw solver are run interleaved on the same data, step by step, and the
  loop is repeated; the overhead is the median per-step difference over the
  median raw time (each the smallest of the repeats, the least disturbed by
  other load);
- plain NumPy matrix-vector products ``M @ v`` of the sizes the analytic paths
  compute, timed the same way, interleaved with them: the MPC's gain
  ``(m N) x (n + q N)`` (the paper's closed form inside ``CondensedMPC``) and
  ``-H^-1``, ``(m N) x (m N)`` (``AnalyticBackend.solve``).

Targets: the wrapper adds at most 30% over raw OSQP; ``CondensedMPC.solve``
on the closed form within 2x of the product of its gain (issue 13); the
fastest exact constrained backend (first control within 1e-6 of the exact
one) takes at most 100 us median per solve.

``--scaling`` prints, with the tilt box active, the median ``backend.solve``
time of OSQP on the condensed and the sparse formulation (and DAQP on the
condensed one) for several horizons, to show where sparse starts to win.

``--overhead`` times our whole per-step path against the solver's own timer,
its Python API on given ``q, l, u`` (raw) and, for the qpsolvers backends,
issue 13's baseline: a user's own loop of hand condensing plus
``qpsolvers.solve_qp`` (direct; target: ours within 1.2x of it).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from collections import Counter
from collections.abc import Iterator
from typing import Any

import numpy as np
import scipy.sparse as sp

import solvers
from formctl import CondensedMPC, MPCSettings, discretize, paper
from formctl.constraints import tilt_limit
from formctl.models import horizontal
from formctl.transcription import CondensedTranscription
from solvers import QP
from solvers.analytic_ import AnalyticBackend

HORIZON = 20
TARGET = np.array([50.0, 0, 0, 0, 0, 0, 0, 0])
EXACT = "qpsolvers:quadprog"
#: Repeats of the interleaved wrapper-vs-raw OSQP loop.
OSQP_REPEATS = 5


@contextlib.contextmanager
def quiet_c_stdout() -> Iterator[None]:
    """Send file descriptor 1 to the null device (OSQP 1.x prints "Polishing not
    needed" from C on every solve without an active set, verbosity off or not)."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def model():
    sysd = discretize(horizontal(), paper.SAMPLE_TIME)
    Q, R = paper.follower_horizontal_weights()
    return sysd, Q, R


def reference(horizon: int) -> np.ndarray:
    return np.tile(TARGET, (horizon + 1, 1))


def closed_loop(mpc: CondensedMPC, steps: int, exact: CondensedMPC | None):
    """Run the loop; backend.solve times, whole-solve times [s], du0 error, statuses."""
    x = np.zeros(8)
    ref = reference(mpc.horizon)
    solve_t, whole_t, errors, statuses = [], [], [], Counter()
    for _ in range(steps):
        t0 = time.perf_counter()
        plan = mpc.solve(x, ref)
        whole_t.append(time.perf_counter() - t0)
        sol = plan.solution
        solve_t.append(sol.solve_time if sol is not None else whole_t[-1])
        statuses[plan.status.value if plan.fallback is None else f"fallback:{plan.fallback}"] += 1
        if exact is not None:
            u_exact = exact.solve(x, ref).first
            scale = max(1.0, float(np.linalg.norm(u_exact)))
            errors.append(float(np.linalg.norm(plan.first - u_exact)) / scale)
        x = mpc.A @ x + mpc.B @ plan.first
    return np.array(solve_t), np.array(whole_t), (max(errors) if errors else np.nan), statuses


class RawOsqp:
    """OSQP through its public Python API, set up on the first call, then updated and warm
    started (primal: the given start, dual: the previous solution), as the backend does."""

    def __init__(self, qp: QP, settings: dict) -> None:
        self.qp, self.settings, self.solver, self.y = qp, settings, None, None
        blocks = [sp.csc_matrix(qp.A)] + ([sp.identity(qp.n, format="csc")] if qp.has_box else [])
        self.A = sp.vstack(blocks, format="csc")
        self.P = sp.triu(sp.csc_matrix(qp.H), format="csc")
        self.result = None  # the latest osqp result

    def __call__(self, q, l, u, warm):
        """Time [s] of one solve, OSQP's own solve time [s] and the solution."""
        import osqp

        qp = self.qp
        lo, hi = (np.concatenate([l, qp.lb]), np.concatenate([u, qp.ub])) if qp.has_box else (l, u)
        t0 = time.perf_counter()
        if self.solver is None:
            self.solver = osqp.OSQP()
            self.solver.setup(self.P, q, self.A, lo, hi, **self.settings)
        elif self.A.shape[0]:
            self.solver.update(q=q, l=lo, u=hi)
        else:
            self.solver.update(q=q)
        if warm is not None:
            self.solver.warm_start(x=warm, y=self.y)
        res = self.solver.solve(raise_error=False)
        dt = time.perf_counter() - t0
        self.y, self.result = res.y, res
        return dt, res.info.solve_time, res.x


def osqp_overhead(make_mpc, steps: int) -> tuple[float, float, float]:
    """Wrapper vs raw OSQP, interleaved on the same data [s].

    Returns the medians of ``backend.solve`` and of the raw solve, and the
    median of their per-step difference (the same QP with the same number of
    iterations each step: pairing removes the spread of the iteration counts
    over the loop), each the smallest over the repeats.
    """
    best_w, best_r, best_d = np.inf, np.inf, np.inf
    for _ in range(OSQP_REPEATS):
        mpc = make_mpc()
        backend, tx = mpc.backend, mpc.transcription
        raw = RawOsqp(tx.qp, {k: v for k, v in backend.settings.items() if v is not None})
        z_raw, z_w = None, None
        x, ref, u_prev = np.zeros(8), reference(mpc.horizon), np.zeros(2)
        t_w, t_r = [], []
        for _ in range(steps):
            q, l, u = tx.data(x, ref, u_prev)
            dt, _, z_raw = raw(q, l, u, None if z_raw is None else tx.shifted(z_raw))
            t_r.append(dt)
            sol = backend.solve(q, l, u, warm_start=None if z_w is None else tx.shifted(z_w))
            t_w.append(sol.solve_time)
            if sol.iterations != raw.result.info.iter:
                raise RuntimeError("wrapper and raw OSQP diverged: not the same solve")
            z_w = sol.z
            u_prev = z_w[:2]
            x = mpc.A @ x + mpc.B @ u_prev
        best_w, best_r = min(best_w, np.median(t_w)), min(best_r, np.median(t_r))
        best_d = min(best_d, np.median(np.subtract(t_w, t_r)))
    return best_w, best_r, best_d


def analytic_against_products(mpc: CondensedMPC, steps: int) -> dict[str, float]:
    """Median times [s] of the analytic paths and of plain products of their sizes.

    Interleaved step by step on the closed loop's data and repeated, the
    smallest median of the repeats kept (as for OSQP): ``closed_form`` is the
    whole ``CondensedMPC.solve`` (the paper's Eq. (29) gain path), ``gain`` a
    product ``G @ v`` of its size; ``backend`` is ``AnalyticBackend.solve(q)``
    on the condensed Hessian, ``inverse`` a product of its ``-H^-1``.
    """
    rng = np.random.default_rng(0)
    G = rng.standard_normal(mpc._G.shape)
    Hinv = rng.standard_normal(mpc.H.shape)
    backend = AnalyticBackend(QP(mpc.H))
    best = dict.fromkeys(("closed_form", "gain", "backend", "inverse"), np.inf)
    for _ in range(OSQP_REPEATS):
        times = {key: [] for key in best}
        x, ref = np.zeros(8), reference(mpc.horizon)
        for _ in range(steps):
            xr = np.concatenate([x, ref.ravel()])[: G.shape[1]]
            t0 = time.perf_counter()
            plan = mpc.solve(x, ref)
            t1 = time.perf_counter()
            G @ xr
            t2 = time.perf_counter()
            q = mpc.gradient(x, ref)
            t3 = time.perf_counter()
            backend.solve(q=q)
            t4 = time.perf_counter()
            Hinv @ q
            t5 = time.perf_counter()
            for key, dt in zip(best, (t1 - t0, t2 - t1, t4 - t3, t5 - t4), strict=True):
                times[key].append(dt)
            x = mpc.A @ x + mpc.B @ plan.first
        for key in best:
            best[key] = min(best[key], float(np.median(times[key])))
    return best


def us(t: float) -> str:
    return f"{t * 1e6:9.1f}"


def benchmark(steps: int, formulation: str) -> None:
    sysd, Q, R = model()
    print(
        f"follower horizontal MPC, horizon {HORIZON} ({2 * HORIZON} variables), "
        f"{steps}-step closed loop, formulation {formulation}; exact reference: {EXACT}\n"
    )
    for label, constraints in (("unconstrained", None), ("tilt box active", [tilt_limit()])):
        exact = CondensedMPC(
            sysd, Q, R, HORIZON, constraints=constraints, settings=MPCSettings(solver=EXACT)
        )
        lines = [
            f"== {label} ==",
            f"{'backend':<22}{'median us':>10}{'p90 us':>10}{'max us':>10}"
            f"{'mpc.solve':>10}{'max du0':>10}  statuses",
        ]
        for name in solvers.available():
            if name == "analytic" and constraints is not None:
                lines.append(f"{name:<22}  (cannot honour constraints)")
                continue
            if name == "analytic" and formulation == "sparse":
                lines.append(f"{name:<22}  (closed form: condensed only)")
                continue
            # IPOPT takes milliseconds per solve: a shorter loop is enough.
            n_steps = min(steps, 20) if name == "casadi:opti" else steps

            def make(name=name, constraints=constraints):
                return CondensedMPC(
                    sysd,
                    Q,
                    R,
                    HORIZON,
                    constraints=constraints,
                    settings=MPCSettings(
                        solver=name, formulation=formulation, fallback="analytic"
                    ),
                )

            try:
                mpc = make()
            except (ValueError, solvers.BackendNotAvailableError) as exc:
                lines.append(f"{name:<22}  skipped: {exc}")
                continue
            t, whole, err, st = closed_loop(mpc, n_steps, exact)
            lines.append(
                f"{name:<22}{us(np.median(t))}{us(np.percentile(t, 90))}{us(t.max())}"
                f"{us(np.median(whole)):>10}{err:10.1e}  {dict(st)}"
            )
            if name == "analytic":
                t_a = analytic_against_products(mpc, n_steps)
                lines.append(
                    f"{'  interleaved:':<22}CondensedMPC.solve {t_a['closed_form'] * 1e6:.2f} us "
                    f"= {t_a['closed_form'] / t_a['gain']:.2f}x the product G @ v of its gain "
                    f"{mpc._G.shape[0]}x{mpc._G.shape[1]} ({t_a['gain'] * 1e6:.2f} us; "
                    "target <= 2)"
                )
                lines.append(
                    f"{'':<22}AnalyticBackend.solve {t_a['backend'] * 1e6:.2f} us = "
                    f"{t_a['backend'] / t_a['inverse']:.1f}x its -H^-1 product "
                    f"{mpc.H.shape[0]}x{mpc.H.shape[0]} ({t_a['inverse'] * 1e6:.2f} us): "
                    "validation, objective, QPSolution"
                )
            if name == "osqp":
                with quiet_c_stdout():  # raw OSQP, outside the backend, prints
                    wrapped, raw, extra = osqp_overhead(make, n_steps)
                lines.append(
                    f"{'  interleaved: wrapper':<22}{us(wrapped)}   raw OSQP "
                    f"{us(raw).strip()} us (ratio {(wrapped / raw - 1) * 100:+.0f}%); paired per "
                    f"step the wrapper adds {extra * 1e6:.1f} us = {extra / raw * 100:+.0f}% of "
                    "raw (target <= +30%)"
                )
        print("\n".join(lines) + "\n", flush=True)


def scaling(horizons: list[int], steps: int) -> None:
    """OSQP condensed vs sparse (and DAQP condensed) against the horizon, tilt box active."""
    sysd, Q, R = model()
    print(
        f"tilt box active, {steps}-step closed loop; setup = construction + first solve; "
        "medians over the loop"
    )
    print(
        f"{'horizon':>7}{'variables':>10}  {'backend':<16}{'setup ms':>10}"
        f"{'solve us':>10}{'mpc.solve us':>14}{'iterations':>12}"
    )
    cases = (("osqp", "condensed"), ("osqp", "sparse"), ("daqp", "condensed"))
    for N in horizons:
        for name, formulation in cases:
            x, ref, times, whole, iters = np.zeros(8), reference(N), [], [], []
            t0 = time.perf_counter()
            mpc = CondensedMPC(
                sysd,
                Q,
                R,
                N,
                constraints=[tilt_limit()],
                settings=MPCSettings(solver=name, formulation=formulation, fallback="analytic"),
            )
            for k in range(steps):
                t1 = time.perf_counter()
                plan = mpc.solve(x, ref)
                whole.append(time.perf_counter() - t1)
                if k == 0:
                    setup = time.perf_counter() - t0
                times.append(plan.solution.solve_time)
                iters.append(plan.solution.iterations)
                x = mpc.A @ x + mpc.B @ plan.first
            nz = mpc.qp.n
            print(
                f"{N:>7}{nz:>10}  {name + ' ' + formulation[:4]:<16}{setup * 1e3:>10.1f}"
                f"{np.median(times) * 1e6:>10.0f}{np.median(whole) * 1e6:>14.0f}"
                f"{np.median(iters):>12.0f}",
                flush=True,
            )


# --------------------------------------------------------------------------- overhead

#: Backends of the overhead table, each with the raw call it is compared with.
OVERHEAD_BACKENDS = ("daqp", "osqp", "qpsolvers:daqp", "qpsolvers:quadprog")


class RawDaqp:
    """DAQP through its Python API, set up once, hot started: what the backend wraps."""

    def __init__(self, qp: QP) -> None:
        import daqp

        n, m = qp.n, qp.m
        self.n, self.lb, self.ub = n, qp.lb, qp.ub
        self.bu, self.bl = np.full(n + m, np.inf), np.full(n + m, -np.inf)
        self.model = daqp.Model()
        self.model.setup(
            np.ascontiguousarray(qp.H),
            np.zeros(n),
            np.ascontiguousarray(qp.A),
            self.bu,
            self.bl,
            np.zeros(n + m, dtype=np.intc),
        )

    def __call__(self, q, l, u, warm):
        n, bu, bl = self.n, self.bu, self.bl
        bu[:n], bu[n:], bl[:n], bl[n:] = self.ub, u, self.lb, l
        t0 = time.perf_counter()
        self.model.update(f=q, bupper=bu, blower=bl)
        x, _, _flag, info = self.model.solve()
        return time.perf_counter() - t0, info["solve_time"], x


class RawQpsolvers:
    """``qpsolvers.solve_qp`` called directly, rows as ``G z <= h`` built once."""

    def __init__(self, qp: QP, solver: str, kwargs: dict) -> None:
        self.qp, self.solver, self.kwargs = qp, solver, kwargs
        self.iu, self.il = np.isfinite(qp.u), np.isfinite(qp.l)
        self.G = np.vstack([qp.A[self.iu], -qp.A[self.il]])

    def __call__(self, q, l, u, warm):
        import qpsolvers

        qp = self.qp
        h = np.concatenate([u[self.iu], -l[self.il]])
        t0 = time.perf_counter()
        x = qpsolvers.solve_qp(
            qp.H,
            q,
            self.G,
            h,
            lb=qp.lb,
            ub=qp.ub,
            solver=self.solver,
            initvals=warm,
            **self.kwargs,
        )
        dt = time.perf_counter() - t0
        return dt, dt, x


class DirectQpsolvers:
    """A user's own per-step loop through qpsolvers, as issue 13 states its baseline.

    Everything constant is precomputed once from the controller's condensed
    QP (``H``, the rows as ``G z <= h``, the constant gradient matrix on
    ``[x0; r]`` and the matrix the state rows move by).  Per step, timed:
    stack ``[x0; r]``, ``q`` by one product (the slacks' constant linear
    penalties after it), the moving row bounds by one product and two
    subtractions (and the rate rows' ``u_prev`` shift), ``h`` gathered, the
    warm start shifted by hand, then ``qpsolvers.solve_qp``.  No validation of
    ``x0`` or the reference, no check of the answer: a user's loop skips them.
    """

    def __init__(self, mpc: CondensedMPC, solver: str, kwargs: dict) -> None:
        tx = mpc.transcription
        if not isinstance(tx, CondensedTranscription):
            raise TypeError("the direct loop hand-condenses: formulation must be 'condensed'")
        qp = tx.qp
        self.solver, self.kwargs = solver, kwargs
        self.H, self.lb, self.ub = qp.H, qp.lb, qp.ub
        self.n, self.n_in, self.nu = tx.n, tx.m, tx.n_controls
        self.F_full, self.F_const = tx._F_full, tx._F_const
        self.q_slack = qp.q[self.nu :].copy()
        self.l0, self.u0 = qp.l.copy(), qp.u.copy()
        # The matrix the rows move by, zero on the rows that do not move.
        self.Mx = np.zeros((qp.m, tx.n))
        if tx._moving is not None and tx._Mx is not None:
            self.Mx[tx._moving] = tx._Mx
        self.rate = tx.rate is not None
        self.iu, self.il = np.flatnonzero(np.isfinite(qp.u)), np.flatnonzero(np.isfinite(qp.l))
        self.G = np.vstack([qp.A[self.iu], -qp.A[self.il]]) if qp.m else None
        self.z: np.ndarray | None = None

    def __call__(self, x0: np.ndarray, ref: np.ndarray, u_prev: np.ndarray) -> tuple[float, Any]:
        """One step from ``x0``: (wall time [s], ``z`` or ``None``)."""
        import qpsolvers

        t0 = time.perf_counter()
        full = ref.ndim == 2
        xr = np.concatenate([x0, ref.ravel() if full else ref])
        q = (self.F_full if full else self.F_const) @ xr
        if self.q_slack.size:
            q = np.concatenate([q, self.q_slack])
        h = None
        if self.G is not None:
            s = self.Mx @ x0
            l, u = self.l0 - s, self.u0 - s
            if self.rate:
                k = self.n_in
                l[:k] += u_prev
                u[:k] += u_prev
            h = np.concatenate([u[self.iu], -l[self.il]])
        warm = None
        if self.z is not None:
            z, k, nu = self.z, self.n_in, self.nu
            warm = np.concatenate([z[k:nu], z[nu - k : nu], z[nu:]])
        z = qpsolvers.solve_qp(
            self.H,
            q,
            self.G,
            h,
            lb=self.lb,
            ub=self.ub,
            solver=self.solver,
            initvals=warm,
            **self.kwargs,
        )
        dt = time.perf_counter() - t0
        self.z = z
        return dt, z


def _raw_for(name: str, mpc: CondensedMPC):
    qp, settings = mpc.qp, mpc.backend.settings
    if name == "daqp":
        return RawDaqp(qp)
    if name == "osqp":
        return RawOsqp(qp, {k: v for k, v in settings.items() if v is not None})
    variant = name.split(":", 1)[1]
    return RawQpsolvers(qp, variant, dict(mpc.backend._kwargs.items()))


def overhead_cases():
    """(label, factory(solver) -> CondensedMPC, x0, reference, plant step)."""
    from sims.qpbench.problem_file import load_problem

    sysd, Q, R = model()

    def follower(solver):
        return CondensedMPC(
            sysd, Q, R, HORIZON, constraints=[tilt_limit()], settings=MPCSettings(solver=solver)
        )

    yield "follower QP (eq. 48, tilt box)", follower, np.zeros(8), reference(HORIZON)
    path = os.path.join(os.path.dirname(__file__), "..", "examples", "cartpole.toml")
    cart = load_problem(path)

    def cartpole(solver):
        return cart.mpc(horizon=HORIZON, solver=solver)

    yield (
        "cart-pole (examples/cartpole.toml)",
        cartpole,
        np.asarray(cart.x0, float),
        (cart.reference_rows(HORIZON)),
    )


def numpy_floor(
    mpc: CondensedMPC, states: list[np.ndarray], ref: np.ndarray, z: np.ndarray
) -> float:
    """Median time [s] of the least Python/NumPy work one checked MPC step needs.

    Without any solver call: validate ``x0`` and the reference
    (``LinearPlanner._stacked``: shapes, one finiteness product), write ``q``
    and the bounds that move with ``x0`` (the transcription's ``step_data``:
    one product for ``q``, one for the state rows, two subtractions), and
    test an answer ``z`` against the rows and the box (one product, four
    subtractions and maxima).  Every wrapper, ours or another, does at
    least this per step unless it skips validating its input or checking
    its output; the solver's own timer and its Python API come on top.
    """
    tx = mpc.transcription
    qp = tx.qp
    A, lb, ub = qp.A, qp.lb, qp.ub
    box = bool(np.isfinite(lb).any() or np.isfinite(ub).any())
    v = np.empty(qp.m)
    times = []
    for _ in range(OSQP_REPEATS):
        for x in states:
            t0 = time.perf_counter()
            xr, full = mpc._stacked(x, ref)
            _q, lo, hi = tx.step_data(xr, full, mpc._u_prev)
            np.dot(A, z, out=v)
            worst = max((v - hi).max(), (lo - v).max())
            if box:
                worst = max(worst, (z - ub).max(), (lb - z).max())
            times.append(time.perf_counter() - t0)
    return float(np.median(times))


def overhead(steps: int, repeats: int) -> None:
    """Our whole per-step path against the raw solver call, interleaved on the same data.

    Per step: ``CondensedMPC.solve`` (total), the solver's own timer (DAQP's
    and OSQP's ``solve_time``; qpsolvers has none, so the native call) and the
    raw call of the solver's Python API on the same ``q, l, u`` with its own
    warm/hot start.  For the qpsolvers backends also issue 13's baseline, a
    user's direct loop (:class:`DirectQpsolvers`: hand condensing from ``x0``
    and ``r``, then ``solve_qp``), on the same state.  Medians over the loop,
    the smallest of ``repeats``; ``|dz|`` is the largest difference between
    the direct loop's ``z`` and ours over the loop (the same QP: round-off).
    """
    out = sys.stdout
    # Raw OSQP prints "Polishing not needed" through Python's stdout on every
    # solve; the loops run with stdout discarded and the table goes to `out`.
    sink = open(os.devnull, "w")  # noqa: SIM115  (closed at the end)
    print(
        f"per-step overhead at horizon {HORIZON}, {steps}-step closed loops, best of {repeats} "
        "medians [us]\n"
        "total = CondensedMPC.solve; own = the solver's own timer; raw = the solver's Python "
        "API called directly (q, l, u given);\ndirect = a user's own loop: hand condensing "
        "from x0 and r, then qpsolvers.solve_qp (issue 13's baseline)\n",
        file=out,
    )
    header = (
        f"{'backend':<20}{'total':>8}{'own':>8}{'raw':>8}{'direct':>8}{'total-own':>11}"
        f"{'raw-own':>9}{'total-raw':>11}{'total/raw':>11}{'total/direct':>14}{'|dz|':>9}"
    )
    for label, factory, x0, ref in overhead_cases():
        print(f"== {label} ==", file=out)
        mpc = factory("daqp" if "daqp" in solvers.available() else "osqp")
        states, x = [], x0.copy()
        for _ in range(steps):
            states.append(x)
            plan = mpc.solve(x, ref)
            x = mpc.A @ x + mpc.B @ plan.first
        floor = numpy_floor(mpc, states, ref, plan.solution.z)
        print(
            f"numpy floor of a checked step (validate x0 and r, q and the moving bounds, "
            f"check rows and box; no solver call): {floor * 1e6:.1f} us\n{header}",
            file=out,
        )
        for name in OVERHEAD_BACKENDS:
            if name not in solvers.available():
                print(f"{name:<20}  not installed", file=out)
                continue
            qps = name.startswith("qpsolvers:")
            best = dict.fromkeys(("total", "own", "raw", "direct"), np.inf)
            best_d = dict.fromkeys(("total-own", "raw-own", "total-raw"), np.inf)
            dz = 0.0
            for _ in range(repeats):
                mpc = factory(name)
                raw = _raw_for(name, mpc)
                direct = (
                    DirectQpsolvers(mpc, name.split(":", 1)[1], mpc.backend._kwargs)
                    if qps
                    else None
                )
                sys.stdout = sink
                x, z_raw = x0.copy(), None
                t = {key: [] for key in best}
                for _ in range(steps):
                    q, l, u = mpc.transcription.data(x, ref, mpc._u_prev)
                    dt_raw, _own_raw, z = raw(
                        q, l, u, None if z_raw is None else mpc.transcription.shifted(z_raw)
                    )
                    z_raw = z
                    dt_direct, z_direct = np.nan, None
                    if direct is not None:
                        dt_direct, z_direct = direct(x, ref, mpc._u_prev)
                    t0 = time.perf_counter()
                    plan = mpc.solve(x, ref)
                    t["total"].append(time.perf_counter() - t0)
                    t["own"].append(plan.solution.solver_time)
                    t["raw"].append(dt_raw)
                    t["direct"].append(dt_direct)
                    if z_direct is not None and plan.solution.found:
                        dz = max(dz, float(np.abs(z_direct - plan.solution.z).max()))
                    x = mpc.A @ x + mpc.B @ plan.first
                sys.stdout = out
                for key in best:
                    best[key] = min(best[key], float(np.median(t[key])))
                tot, own, rw = (np.array(t[k]) for k in ("total", "own", "raw"))
                for key, d in (
                    ("total-own", tot - own),
                    ("raw-own", rw - own),
                    ("total-raw", tot - rw),
                ):
                    best_d[key] = min(best_d[key], float(np.median(d)))
            direct_cols = (
                f"{best['total'] / best['direct']:14.2f}{dz:9.1e}" if qps else f"{'-':>14}{'-':>9}"
            )
            print(
                f"{name:<20}{best['total'] * 1e6:8.1f}{best['own'] * 1e6:8.1f}"
                f"{best['raw'] * 1e6:8.1f}"
                + (f"{best['direct'] * 1e6:8.1f}" if qps else f"{'-':>8}")
                + f"{best_d['total-own'] * 1e6:11.1f}"
                f"{best_d['raw-own'] * 1e6:9.1f}{best_d['total-raw'] * 1e6:11.1f}"
                f"{best['total'] / best['raw']:11.2f}" + direct_cols,
                file=out,
                flush=True,
            )
        print(file=out)
    sink.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--formulation", default="condensed", choices=("condensed", "sparse"))
    parser.add_argument("--scaling", action="store_true", help="time vs horizon table")
    parser.add_argument("--horizons", type=int, nargs="+", default=[10, 20, 40, 80])
    parser.add_argument(
        "--overhead", action="store_true", help="our per-step path against the raw solver calls"
    )
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    if args.overhead:
        overhead(args.steps, args.repeats)
    elif args.scaling:
        scaling(args.horizons, args.steps)
    else:
        benchmark(args.steps, args.formulation)


if __name__ == "__main__":
    main()
