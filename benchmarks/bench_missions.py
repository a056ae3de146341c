"""Random missions: how the default controllers fly routes nobody tuned them on.

Flies ``--count`` missions drawn by :func:`sims.missions.random_mission` (3-8
waypoints, first leg in any direction, turns up to 150 deg, 2-6 m/s, altitude
events, 1-8 followers in every pattern, star / chain / ring / random
topologies) in one or more configurations, on all cores, and prints the
distributions of the outcome: completion, max tilt, straight-leg formation
RMS, the formation error after each corner and its recovery time, minimum
separation.

    python benchmarks/bench_missions.py                  # 200 missions, defaults and daqp + 25 deg
    python benchmarks/bench_missions.py --count 20 --configs defaults --workers 2
    python benchmarks/bench_missions.py --json runs/missions.json   # every run's numbers

Mission ``i`` is drawn from ``numpy.random.default_rng([seed, i])``, so any
mission can be flown again alone: ``--only 17``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

#: Configurations: ``[controller]`` keys on top of each mission's own.
CONFIGS: dict[str, dict[str, Any]] = {
    "defaults": {},
    "daqp-25deg": {"solver": "daqp", "tilt_limit_deg": 25.0, "tilt_margin_deg": 1.0},
}

#: The acceptance of the random-mission campaign (docs/paper-notes.md).
ACCEPTANCE = {
    "tilt_limit_deg": 25.5,  # with the tilt limit, every run
    "straight_rms_m": 1.5,  # straight-leg formation RMS, per follower
    "straight_share": 0.95,  # ... on this share of the followers
    "recovery_s": 10.0,  # after a corner of <= 90 deg, back under 1 m within this
    "corner_deg": 90.0,
    "min_separation_m": 2.0,  # on this share of the runs
    "separation_share": 0.99,
}


def mission(seed: int, index: int, controller: dict[str, Any]) -> Any:
    """Mission ``index`` of the campaign ``seed``, with ``controller`` keys."""
    from sims.missions import random_mission

    rng = np.random.default_rng([seed, index])
    return random_mission(rng, name=f"mission-{index}", controller=controller or None)


def fly(task: tuple[int, int, str]) -> dict[str, Any]:
    """One run's numbers (a worker's job)."""
    from sims.runner import simulate

    seed, index, config = task
    scenario = mission(seed, index, CONFIGS[config])
    t0 = time.perf_counter()
    try:
        result = simulate(scenario)
    except Exception as exc:  # recorded, the campaign goes on
        return {"index": index, "config": config, "error": f"{type(exc).__name__}: {exc}"}
    m = result.metrics
    vehicles = m["vehicles"]
    tilt = max(max(v["max_abs_roll_deg"], v["max_abs_pitch_deg"]) for v in vehicles.values())
    straight = [
        v["formation_error_m"]["rms_straight"]
        for v in vehicles.values()
        if v["role"] == "follower"
    ]
    corners = [c for c in m["corners"] if c["waypoint"] is not None or c["angle_deg"] > 1.0]
    return {
        "index": index,
        "config": config,
        "description": scenario.description,
        "exit_status": m["exit_status"],
        "exit_message": m["exit_message"],
        "max_tilt_deg": tilt,
        "straight_rms_m": straight,
        "corners": [
            {k: c[k] for k in ("label", "angle_deg", "max_error_m", "recovery_s")} for c in corners
        ],
        "min_separation_m": m["min_separation_m"],
        "leader_altitude_rms_m": m["vehicles"]["leader"]["tracking_error_m"]["altitude"]["rms"],
        "leader_track_rms_m": m["vehicles"]["leader"]["tracking_error_m"]["horizontal"]["rms"],
        "violations": [v["kind"] for v in m["violations"]],
        "wall_s": time.perf_counter() - t0,
    }


def _pct(values: list[float], qs: tuple[float, ...] = (0, 50, 90, 99, 100)) -> str:
    if not values:
        return "-"
    p = np.percentile(values, qs)
    return "  ".join(f"p{q:g} {v:7.2f}" for q, v in zip(qs, p, strict=True))


def _present(runs: list[dict[str, Any]], key: str) -> list[float]:
    return [r[key] for r in runs if r.get(key) is not None]


def report(config: str, runs: list[dict[str, Any]]) -> tuple[list[str], bool]:
    """The distribution lines of one configuration and whether it meets the acceptance."""
    a = ACCEPTANCE
    errors = [r for r in runs if "error" in r]
    flown = [r for r in runs if "error" not in r]
    done = [r for r in flown if r["exit_status"] == "completed"]
    tilt = [r["max_tilt_deg"] for r in flown]
    straight = [x for r in flown for x in r["straight_rms_m"] if x is not None]
    small = [c for r in flown for c in r["corners"] if c["angle_deg"] <= a["corner_deg"]]
    recovery = [c["recovery_s"] for c in small]
    unrecovered = [c for c in small if c["recovery_s"] is None]
    late = [c for c in small if c["recovery_s"] is not None and c["recovery_s"] > a["recovery_s"]]
    sep = [r["min_separation_m"] for r in flown if r["min_separation_m"] is not None]
    lines = [
        f"== {config}: {len(runs)} missions",
        f"completed        {len(done)} / {len(runs)}"
        + (f"  ({len(errors)} refused or raised)" if errors else ""),
        f"max tilt [deg]   {_pct(tilt)}",
        f"straight RMS [m] {_pct(straight)}  (per follower, {len(straight)} followers)",
        f"corners <= 90 deg: {len(small)}; max error [m] "
        f"{_pct([c['max_error_m'] for c in small if c['max_error_m'] is not None])}",
        f"  recovery [s]   {_pct([x for x in recovery if x is not None])}; "
        f"not recovered {len(unrecovered)}, later than {a['recovery_s']:g} s {len(late)}",
        f"min separation [m] {_pct(sep)}",
        f"leader altitude RMS vs reference [m] {_pct(_present(flown, 'leader_altitude_rms_m'))}",
        f"leader track RMS vs its carrot [m] {_pct(_present(flown, 'leader_track_rms_m'))}",
        f"runs with violations ([limits] defaults): "
        f"{sum(bool(r['violations']) for r in flown)} / {len(flown)}",
    ]
    ok_straight = sum(x <= a["straight_rms_m"] for x in straight) >= a["straight_share"] * len(
        straight
    )
    ok_sep = sum(x >= a["min_separation_m"] for x in sep) >= a["separation_share"] * len(runs)
    ok = len(done) == len(runs) and ok_straight and ok_sep and not unrecovered and not late
    if "tilt_limit_deg" in CONFIGS[config]:
        ok = ok and max(tilt, default=0.0) <= a["tilt_limit_deg"]
    for r in runs:
        if "error" in r:
            lines.append(f"  mission {r['index']}: {r['error']}")
        elif r["exit_status"] != "completed":
            lines.append(f"  mission {r['index']}: {r['exit_message']} ({r['description']})")
        elif r["violations"]:
            lines.append(f"  mission {r['index']}: violations {', '.join(r['violations'])}")
    for c in unrecovered + late:
        lines.append(f"  slow recovery: {c}")
    lines.append(f"acceptance: {'met' if ok else 'NOT met'}")
    return lines, ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=200, help="missions per configuration")
    parser.add_argument("--seed", type=int, default=2026, help="campaign seed")
    parser.add_argument("--configs", default=",".join(CONFIGS), help="comma-separated")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--only", type=int, help="fly only this mission index")
    parser.add_argument("--json", help="write every run's numbers here")
    args = parser.parse_args(argv)
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    unknown = [c for c in configs if c not in CONFIGS]
    if unknown:
        parser.error(f"unknown configs {unknown}; known: {', '.join(CONFIGS)}")
    indices = [args.only] if args.only is not None else list(range(args.count))
    tasks = [(args.seed, i, c) for c in configs for i in indices]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        results = list(pool.map(fly, tasks, chunksize=1))
    wall = time.perf_counter() - t0
    ok_all = True
    for config in configs:
        lines, ok = report(config, [r for r in results if r["config"] == config])
        ok_all &= ok
        print("\n".join(lines), end="\n\n")
    print(f"{len(tasks)} runs in {wall:.0f} s wall on {args.workers} workers")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(results, fh, indent=1)
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
