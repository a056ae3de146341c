"""Per-call cost of ``LQT.solve`` and ``CondensedMPC.solve`` (run by hand).

    python benchmarks/bench_core.py

Horizon 20 on the follower's horizontal problem (Eq. (48), 8 states, 2
inputs, P from the DARE) and the vertical problem (Eq. (49), 2 states,
1 input).  The reference point is one plain NumPy matrix-vector product of
the size of the gain, ``(m N) x (n + q N)``, written both as ``G @ x`` and as
``G.dot(x)`` (the latter skips the ``matmul`` ufunc machinery and is what the
solvers call).  The target is a solve within 3x of that product.
"""

from __future__ import annotations

import statistics
import timeit
from collections.abc import Callable

import numpy as np

from formctl import paper
from formctl.discretization import discretize
from formctl.lqt import LQT
from formctl.models import horizontal, vertical
from formctl.mpc import CondensedMPC
from formctl.terminal import terminal_weight

HORIZON = 20
REPEATS = 15
TARGET = 3.0


def per_call_ns(fn: Callable[[], object]) -> float:
    """Median over ``REPEATS`` timing runs of the mean time per call [ns]."""
    number, _ = timeit.Timer(fn).autorange()
    number = max(number, 2000)
    runs = timeit.repeat(fn, number=number, repeat=REPEATS)
    return statistics.median(runs) / number * 1e9


def problems(rng: np.random.Generator) -> dict[str, tuple]:
    dt = paper.SAMPLE_TIME
    h = discretize(horizontal(), dt)
    Qh, Rh = paper.follower_horizontal_weights()
    Ph = terminal_weight(h, Qh, Rh)
    v = discretize(vertical(), dt)
    Qv, Rv, Pv = paper.follower_vertical_weights()
    out = {}
    for name, sysd, Q, R, P in (("horizontal", h, Qh, Rh, Ph), ("vertical", v, Qv, Rv, Pv)):
        n, q = sysd.nstates, sysd.noutputs
        x0 = rng.standard_normal(n)
        reference = rng.standard_normal((HORIZON + 1, q))
        out[name] = (sysd, Q, R, P, x0, reference)
    return out


def main() -> None:
    rng = np.random.default_rng(0)
    rows = []
    for name, (sysd, Q, R, P, x0, reference) in problems(rng).items():
        n, m, q = sysd.nstates, sysd.ninputs, sysd.noutputs
        G = rng.standard_normal((m * HORIZON, n + q * HORIZON))
        x = rng.standard_normal(G.shape[1])
        matmul = per_call_ns(lambda G=G, x=x: G @ x)
        dot = per_call_ns(lambda G=G, x=x: G.dot(x))
        lqt = LQT(sysd, Q, R, HORIZON, P=P)
        mpc = CondensedMPC(sysd, Q, R, HORIZON, P=P)
        for label, planner in (("LQT.solve", lqt), ("CondensedMPC.solve", mpc)):
            t = per_call_ns(lambda p=planner, x0=x0, r=reference: p.solve(x0, r))
            rows.append((name, f"{G.shape[0]}x{G.shape[1]}", label, t, matmul, dot))
    header = (
        f"{'problem':<11} {'gain':>7} {'call':<19} {'solve ns':>9} {'G@x ns':>7} "
        f"{'G.dot ns':>8} {'/ G@x':>6} {'/ G.dot':>7}"
    )
    print(header)
    print("-" * len(header))
    for name, shape, label, t, matmul, dot in rows:
        print(
            f"{name:<11} {shape:>7} {label:<19} {t:9.0f} {matmul:7.0f} {dot:8.0f} "
            f"{t / matmul:6.2f} {t / dot:7.2f}"
        )
    worst = max(t / matmul for *_, t, matmul, _ in rows)
    print(f"\nworst ratio to G @ x: {worst:.2f} (target <= {TARGET})")


if __name__ == "__main__":
    main()
