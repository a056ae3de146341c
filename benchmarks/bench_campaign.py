"""A 64-run campaign flown on 1 and on 2 local workers: the speedup of ``formctl campaign``.

    python benchmarks/bench_campaign.py                  # 64 runs, --workers 1 then 2
    python benchmarks/bench_campaign.py --workers 1,2,4 --duration 10

4 losses x 4 mass errors x 4 seeds of the straight leg (the whole leg, about
32 s simulated and 0.5-1 s of computing per run; ``--duration`` shortens it).
Each campaign starts in a fresh folder, so every run is flown; the times are
whole campaigns (cluster start, worker imports, runs, table, report), as a
user sees them.  On a shared machine another user's work takes cores from the
workers, so each line also says how many cores the rest of the machine kept
busy meanwhile (Linux: /proc/stat minus this process tree's CPU time).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import resource
import tempfile
import time
from pathlib import Path

from sims.campaign import CampaignSpec, Engine, run_campaign


def spec(duration: float | None) -> CampaignSpec:
    overrides = {} if duration is None else {"duration": duration}
    return CampaignSpec.from_dict(
        {
            "name": "bench",
            "scenario": "straight",
            "seeds": [0, 1, 2, 3],
            "overrides": overrides,
            "grid": {
                "network.loss": [0.0, 0.1, 0.2, 0.3],
                "plant.mass_scale": [0.9, 1.0, 1.1, 1.2],
            },
        }
    )


def _machine_busy_s() -> float | None:
    """CPU seconds the whole machine has been busy (all cores), or None off Linux."""
    try:
        with open("/proc/stat") as f:
            ticks = [int(v) for v in f.readline().split()[1:]]
    except OSError:
        return None
    return (sum(ticks) - ticks[3] - ticks[4]) / os.sysconf("SC_CLK_TCK")  # minus idle, iowait


def _ours_s() -> float:
    """CPU seconds of this process and its finished descendants (the workers)."""
    me, kids = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    parser.add_argument("--duration", type=float, help="simulated time per run [s]")
    args = parser.parse_args()
    counts = [int(w) for w in args.workers.split(",")]
    s = spec(args.duration)
    length = "the whole leg" if args.duration is None else f"{args.duration:g} s"
    print(f"{s.n_runs} runs of the straight leg ({length}); {os.cpu_count()} cores")
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in counts:
            busy0, ours0, t0 = _machine_busy_s(), _ours_s(), time.perf_counter()
            out = run_campaign(s, Path(tmp) / f"w{n}", Engine(workers=n))
            times[n] = wall = time.perf_counter() - t0
            busy1, ours = _machine_busy_s(), _ours_s() - ours0
            others = "" if busy0 is None or busy1 is None else (
                f", others kept {max(busy1 - busy0 - ours, 0.0) / wall:.2f} cores busy"
            )  # fmt: skip
            print(
                f"--workers {n}: {wall:6.1f} s ({out.flown} runs flown, {out.failed} failed); "
                f"the campaign used {ours / wall:.2f} cores{others}"
            )
    base = times[counts[0]]
    for n in counts[1:]:
        print(f"speedup {counts[0]} -> {n} workers: {base / times[n]:.2f}x")


if __name__ == "__main__":
    main()
