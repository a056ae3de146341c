"""Cost of one run against the size of the formation (run by hand, not a test).

    python benchmarks/bench_scale.py [--followers 3 10 30 100 300] [--duration 20]
                                     [--loss 0.2] [--delay 0.2]
                                     [--out docs/figures/scale.png]

A V formation of ``N`` followers (``followers.pattern = "v"``, spacing 5 m)
behind a leader on a gentle route (two 120 m legs at 3 m/s with a 30 deg
turn), every follower hearing only the leader (``topology.kind = "star"``),
the default controllers (the analytic MPC of eq. 29, offset-free on).  For
each ``N``: the build time, the loop's wall time, the real-time factor
(simulated time / loop wall time), and the loop's wall time per flown second
and per follower-step (loop wall / (steps x N)).  The loop runs once after a
warm-up of 1 s simulated (imports, caches).  The table is printed and a
log-log plot of the wall per flown second against N written to ``--out``.
``--loss`` and ``--delay`` fly the same formations on a faulty network
(``[network] loss``, ``delay``: every message lost with that probability,
the rest late by that many seconds), which the followers fly batched too.

The targets of issue 22: 100 followers >= 150x real time on the paper's
network, >= 60x with 20 % loss and 0.2 s delay.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the CLI does

import argparse
import time
from pathlib import Path

from sims.runner import build, run
from sims.scenario import Scenario


def scenario(n: int, duration: float, loss: float = 0.0, delay: float = 0.0) -> Scenario:
    """The V of ``n`` followers on the gentle route, flown for ``duration`` s."""
    return Scenario.from_dict(
        {
            "name": f"scale-{n}",
            "duration": duration,
            "hold_time": 0.0,
            "leader": {"cruise_speed": 3.0, "altitude": 10.0},
            "followers": {"pattern": "v", "count": n, "spacing": 5.0},
            "topology": {"kind": "star"},
            "network": {"loss": loss, "delay": delay},
            "waypoints": [
                {"label": "a", "x": 120.0, "y": 0.0},
                {"label": "b", "x": 224.0, "y": 60.0},
            ],
        },
        source="bench_scale",
    )


def measure(n: int, duration: float, loss: float = 0.0, delay: float = 0.0) -> dict[str, float]:
    run(build(scenario(n, 1.0, loss, delay)))  # warm-up: imports and caches
    sc = scenario(n, duration, loss, delay)
    t0 = time.perf_counter()
    vehicles = build(sc)
    t_build = time.perf_counter() - t0
    log = run(vehicles)
    flown = float(len(log.t) * log.control_period)
    steps = len(log.t)
    return {
        "followers": n,
        "build_s": t_build,
        "loop_s": log.wall_time_s,
        "flown_s": flown,
        "rtf": flown / log.wall_time_s,
        "wall_per_flown_s": log.wall_time_s / flown,
        "us_per_follower_step": 1e6 * log.wall_time_s / (steps * n),
        "status": log.exit_status.value,
    }


def plot(rows: list[dict[str, float]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [r["followers"] for r in rows]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    ax1.loglog(n, [r["wall_per_flown_s"] for r in rows], "o-", label="loop wall per flown second")
    ax1.axhline(1 / 30, color="k", ls="--", lw=0.8, label="30x real time")
    ax1.set_ylabel("wall time per flown second [s]")
    ax2.loglog(n, [r["us_per_follower_step"] for r in rows], "o-", color="C1")
    ax2.set_ylabel("loop wall per follower-step [us]")
    for ax in (ax1, ax2):
        ax.set_xlabel("followers N")
        ax.grid(True, which="both", alpha=0.3)
    ax1.legend()
    fig.suptitle("Cost of a run against the formation's size (V pattern, star topology)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--followers", type=int, nargs="+", default=[3, 10, 30, 100, 300])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    parser.add_argument("--loss", type=float, default=0.0, help="message loss probability")
    parser.add_argument("--delay", type=float, default=0.0, help="message latency [s]")
    parser.add_argument("--out", type=Path, default=None, help="log-log plot (PNG)")
    args = parser.parse_args()
    print(f"network: loss {args.loss:g}, delay {args.delay:g} s")
    print(
        f"{'N':>5}{'build s':>9}{'loop s':>9}{'flown s':>9}{'RTF':>8}"
        f"{'wall/flown s':>14}{'us/follower-step':>18}  status"
    )
    rows = []
    for n in args.followers:
        r = measure(n, args.duration, args.loss, args.delay)
        rows.append(r)
        print(
            f"{n:>5}{r['build_s']:>9.2f}{r['loop_s']:>9.2f}{r['flown_s']:>9.1f}{r['rtf']:>8.1f}"
            f"{r['wall_per_flown_s']:>14.4f}{r['us_per_follower_step']:>18.0f}  {r['status']}",
            flush=True,
        )
    if args.out is not None:
        plot(rows, args.out)
        print(f"plot: {args.out}")


if __name__ == "__main__":
    main()
