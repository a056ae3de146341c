"""Plant mismatch, wind, turbulence, sensor noise and rotor limits: the issue's acceptance table.

Runs each case on a shipped scenario and prints the leader's altitude and
track error against its own reference, the altitude plateaus, the worst
follower's straight-leg formation error and the largest tilt.

    python benchmarks/bench_disturbances.py [--quick] [--cases NAME ...]
"""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

import numpy as np

from sims.evaluation.metrics import compute_metrics
from sims.runner import simulate
from sims.scenario import load_scenario

_NOISE = {
    "position_noise": 0.02,
    "velocity_noise": 0.02,
    "attitude_noise_deg": 0.5,
    "rate_noise_deg_s": 1.0,
}
_DRAG = [0.1, 0.1, 0.2]


def _wind(direction_deg: float, speed: float = 5.0) -> dict[str, Any]:
    a = math.radians(direction_deg)
    return {"mean": [speed * math.cos(a), speed * math.sin(a), 0.0]}


def cases() -> dict[str, tuple[str, dict[str, Any]]]:
    out: dict[str, tuple[str, dict[str, Any]]] = {}
    for name in ("turn", "comprehensive"):
        out[f"{name} nominal"] = (name, {})
        out[f"{name} nominal, paper controller"] = (name, {"controller": {"offset_free": False}})
    for scale in (0.8, 1.2):
        for of in (True, False):
            tag = "" if of else ", offset_free=false"
            out[f"comprehensive mass x{scale}{tag}"] = (
                "comprehensive",
                {"plant": {"mass_scale": scale}, "controller": {"offset_free": of}},
            )
    for name in ("turn", "comprehensive"):
        for d in range(0, 360, 45):
            out[f"{name} wind 5 m/s toward {d} deg"] = (
                name,
                {"plant": {"drag": _DRAG}, "wind": _wind(d)},
            )
    out["comprehensive Dryden moderate + 4 m/s gust, daqp 25 deg"] = (
        "comprehensive",
        {
            "plant": {"drag": _DRAG},
            "wind": {
                "turbulence": "moderate",
                "gusts": [{"start": 60.0, "duration": 3.0, "amplitude": [0.0, 4.0, 0.0]}],
            },
            "controller": {"solver": "daqp", "tilt_limit_deg": 25.0},
        },
    )
    out["comprehensive sensor noise"] = ("comprehensive", {"sensors": _NOISE})
    out["comprehensive sensor noise, offset_free=false"] = (
        "comprehensive",
        {"sensors": _NOISE, "controller": {"offset_free": False}},
    )
    out["comprehensive rotors 0-7 N, lag 0.03 s, input_limit rotor (daqp)"] = (
        "comprehensive",
        {
            "plant": {"rotor_limits": [0.0, 7.0], "motor_time_constant": 0.03},
            "controller": {"solver": "daqp", "input_limit": "rotor"},
        },
    )
    return out


def _plateaus(log: Any) -> list[str]:
    """Largest |h - target| over each plateau: where the target is held, after 5 s of settling."""
    h = -log.states[:, 0, 2]
    target = log.altitude_target
    out = []
    if target is None:
        return out
    k = 0
    n = len(h)
    while k < n:
        if not np.isfinite(target[k]):
            k += 1
            continue
        j = k
        while j < n and target[j] == target[k]:
            j += 1
        seg = slice(k, j)
        near = np.flatnonzero(np.abs(h[seg] - target[k]) < 0.5)
        if near.size:
            start = k + int(near[0]) + 50  # 5 s after first reaching it
            if start < j:
                out.append(f"{target[k]:g} m: {np.max(np.abs(h[start:j] - target[k])):.2f}")
        else:
            out.append(f"{target[k]:g} m: never within 0.5 m")
        k = j
    return out


def row(label: str, scenario: str, overrides: dict[str, Any]) -> dict[str, Any]:
    s = load_scenario(scenario).with_overrides(**overrides)
    t0 = time.perf_counter()
    result = simulate(s)
    log = result.log if hasattr(result, "log") else result
    wall = time.perf_counter() - t0
    m = compute_metrics(log, limits=s.verdict_limits())
    v = m["vehicles"]
    lead = v["leader"]["tracking_error_m"]
    follow = [x for x in v.values() if x["role"] == "follower"]
    straight = max(f["formation_error_m"]["rms_straight"] for f in follow)
    tilt = max(max(x["max_abs_roll_deg"], x["max_abs_pitch_deg"]) for x in v.values())
    return {
        "case": label,
        "status": m["exit_status"],
        "violations": [x["kind"] for x in m["violations"]],
        "alt_rms": lead["altitude"]["rms"],
        "track_rms": lead["horizontal"]["rms"],
        "straight_rms": straight,
        "tilt": tilt,
        "plateaus": _plateaus(log),
        "wall": wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cases", nargs="*", help="substrings of the case names to run")
    args = ap.parse_args()
    print(
        f"{'case':<66} {'status':<10} {'alt RMS':>7} {'track':>6} {'form.':>6} {'tilt':>5}"
        "  plateaus (max |h - target| after settling)  violations"
    )
    for label, (scenario, ov) in cases().items():
        if args.cases and not any(c in label for c in args.cases):
            continue
        r = row(label, scenario, ov)
        print(
            f"{r['case']:<66} {r['status']:<10} {r['alt_rms']:7.3f} {r['track_rms']:6.3f} "
            f"{r['straight_rms']:6.3f} {r['tilt']:5.1f}  {'; '.join(r['plateaus'])}  "
            f"{','.join(r['violations'])}  ({r['wall']:.1f} s)",
            flush=True,
        )


if __name__ == "__main__":
    main()
