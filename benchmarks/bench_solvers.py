"""Per-solve time of every installed QP backend in a 100-step closed loop (run by hand).

    python benchmarks/bench_solvers.py [--steps 100] [--formulation condensed|sparse]

The follower's horizontal MPC of eq. (48) at horizon 20 (40 decision
variables), from rest toward a point 50 m away, in closed loop on its own
ZOH model, once unconstrained and once with the tilt box of
``formctl.constraints.tilt_limit()`` active.  Every backend warm-starts from
its previous solution shifted one step.  Reported per backend: median / p90 /
max of the wrapper's solve time (``QPSolution.solve_time``), the largest
deviation of the first control from an exact active-set solution (DAQP on
the same QP), and the status counts.  Next to them: raw OSQP (the same QP,
settings and warm start, no wrapper) and a plain NumPy matrix-vector product
of the gain's size.

Targets (issue 3): the wrapper adds at most 30% over raw OSQP; the analytic
backend is within 3x of the plain product; the fastest exact constrained
backend (first control within 1e-6 of the exact one) takes at most 100 us
median per solve.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np
import scipy.sparse as sp

import solvers
from formctl import CondensedMPC, discretize, paper
from formctl.constraints import tilt_limit
from formctl.models import horizontal

HORIZON = 20
TARGET = np.array([50.0, 0, 0, 0, 0, 0, 0, 0])


def closed_loop(mpc: CondensedMPC, steps: int, exact: CondensedMPC | None):
    """Run the loop; return solve times [s], first-control errors, status counts."""
    x = np.zeros(8)
    ref = np.tile(TARGET, (HORIZON + 1, 1))
    times, errors, statuses = [], [], Counter()
    for _ in range(steps):
        t0 = time.perf_counter()
        plan = mpc.solve(x, ref)
        elapsed = time.perf_counter() - t0
        sol = plan.solution
        times.append(sol.solve_time if sol is not None else elapsed)
        statuses[plan.status.value if plan.fallback is None else f"fallback:{plan.fallback}"] += 1
        if exact is not None:
            u_exact = exact.solve(x, ref).first
            errors.append(float(np.abs(plan.first - u_exact).max()))
        x = mpc.A @ x + mpc.B @ plan.first
    return np.array(times), (max(errors) if errors else float("nan")), statuses


def raw_osqp(mpc: CondensedMPC, steps: int, settings: dict) -> np.ndarray:
    """The same QP solved by OSQP directly: the wrapper's reference cost."""
    import osqp

    tx = mpc.transcription
    qp = tx.qp
    blocks = [sp.csc_matrix(qp.A)]
    if qp.has_box:
        blocks.append(sp.identity(qp.n, format="csc"))
    A = sp.vstack(blocks, format="csc")

    def bounds(l, u):
        return (np.concatenate([l, qp.lb]), np.concatenate([u, qp.ub])) if qp.has_box else (l, u)

    solver = osqp.OSQP()
    l0, u0 = bounds(qp.l, qp.u)
    solver.setup(sp.triu(sp.csc_matrix(qp.H), format="csc"), qp.q, A, l0, u0, **settings)
    x = np.zeros(8)
    ref = np.tile(TARGET, (HORIZON + 1, 1))
    times, warm = [], None
    for _ in range(steps):
        q, l, u = tx.data(x, ref, np.zeros(2))
        lo, hi = bounds(l, u)
        t0 = time.perf_counter()
        solver.update(q=q, l=lo, u=hi)
        if warm is not None:
            solver.warm_start(x=warm)
        res = solver.solve()
        times.append(time.perf_counter() - t0)
        warm = tx.shifted(res.x)
        x = mpc.A @ x + mpc.B @ res.x[:2]
    return np.array(times)


def plain_product(mpc: CondensedMPC, repeats: int = 20000) -> float:
    G = np.array(mpc._G)
    v = np.random.default_rng(0).standard_normal(G.shape[1])
    t0 = time.perf_counter()
    for _ in range(repeats):
        G @ v
    return (time.perf_counter() - t0) / repeats


def us(t: float) -> str:
    return f"{t * 1e6:9.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--formulation", default="condensed", choices=("condensed", "sparse"))
    args = parser.parse_args()
    sysd = discretize(horizontal(), paper.SAMPLE_TIME)
    Q, R = paper.follower_horizontal_weights()
    base = CondensedMPC(sysd, Q, R, HORIZON)
    product = plain_product(base)
    print(
        f"follower horizontal MPC, horizon {HORIZON} ({2 * HORIZON} variables), "
        f"{args.steps}-step closed loop, formulation {args.formulation}"
    )
    print(f"plain numpy product {base._G.shape[0]}x{base._G.shape[1]}: {product * 1e6:.2f} us\n")
    for label, constraints in (("unconstrained", None), ("tilt box active", [tilt_limit()])):
        exact = CondensedMPC(sysd, Q, R, HORIZON, solver="daqp", constraints=constraints)
        print(f"== {label} ==")
        print(
            f"{'backend':<22}{'median us':>10}{'p90 us':>10}{'max us':>10}"
            f"{'max|du0|':>11}  statuses"
        )
        for name in solvers.available():
            if name == "analytic" and constraints is not None:
                print(f"{name:<22}  (cannot honour constraints)")
                continue
            # IPOPT takes milliseconds per solve: a shorter loop is enough.
            steps = min(args.steps, 20) if name == "casadi:opti" else args.steps
            try:
                mpc = CondensedMPC(
                    sysd,
                    Q,
                    R,
                    HORIZON,
                    solver=name,
                    constraints=constraints,
                    formulation=args.formulation,
                    fallback="analytic",
                )
            except (ValueError, solvers.BackendNotAvailableError) as exc:
                print(f"{name:<22}  skipped: {exc}")
                continue
            t, err, st = closed_loop(mpc, steps, exact)
            print(
                f"{name:<22}{us(np.median(t))}{us(np.percentile(t, 90))}{us(t.max())}"
                f"{err:11.2e}  {dict(st)}"
            )
            if name == "analytic":
                ratio = np.median(t) / product
                print(f"{'':<22}analytic / plain product = {ratio:.2f} (target <= 3)")
            if name == "osqp":
                settings = {k: v for k, v in mpc.backend.settings.items() if v is not None}
                raw = raw_osqp(mpc, steps, settings)
                over = np.median(t) / np.median(raw) - 1
                print(
                    f"{'raw OSQP (no wrapper)':<22}{us(np.median(raw))}"
                    f"{us(np.percentile(raw, 90))}{us(raw.max())}   wrapper overhead "
                    f"{over * 100:+.0f}% (target <= +30%)"
                )
        print()


if __name__ == "__main__":
    main()
