"""The ablation table of docs/paper-notes.md: the comprehensive maneuver, one decision undone.

    python benchmarks/ablation.py            # prints the Markdown table

Each row is ``sims.runner.simulate`` on ``load_scenario("comprehensive")``
with the scenario keys named in the row (worst follower where a column is per
follower).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from concurrent.futures import ProcessPoolExecutor
from typing import Any

#: (label, overrides of load_scenario("comprehensive").with_overrides)
VARIANTS: list[tuple[str, dict[str, Any]]] = [
    ("improved (default)", {}),
    ("improved, sharp corners (`turn_radius = 0`)", {"leader": {"turn_radius": 0.0}}),
    (
        "improved, carrot at the legs' speeds at once (`acceleration = 0`)",
        {"leader": {"acceleration": 0.0}},
    ),
    (
        "improved, formation heading turned at any rate (`formation_turn_accel = 1000`)",
        {"leader": {"formation_turn_accel": 1000.0}},
    ),
    (
        "paper heading with 15 m arcs",
        {"controller": {"formation_mode": "paper"}, "leader": {"turn_radius": 15.0}},
    ),
    ("paper mode (paper heading, sharp corners)", {"controller": {"formation_mode": "paper"}}),
    (
        "paper mode, body velocities, no tilt compensation",
        {
            "controller": {
                "formation_mode": "paper",
                "velocity": "body",
                "tilt_compensation": False,
            }
        },
    ),
    ("improved, body velocities", {"controller": {"velocity": "body"}}),
    ("improved, no tilt compensation", {"controller": {"tilt_compensation": False}}),
]


def row(variant: tuple[str, dict[str, Any]]) -> str:
    from sims.runner import simulate
    from sims.scenario import load_scenario

    label, overrides = variant
    m = simulate(load_scenario("comprehensive").with_overrides(**overrides)).metrics
    vehicles = m["vehicles"].values()
    followers = [v for v in vehicles if v["role"] == "follower"]
    tilt = max(max(v["max_abs_roll_deg"], v["max_abs_pitch_deg"]) for v in vehicles)
    yaw = max(v["max_abs_yaw_deg"] for v in vehicles)
    f = [v["formation_error_m"] for v in followers]
    straight = max(x["rms_straight"] for x in f), max(x["max_straight"] for x in f)
    turn = max(x["max_turn"] for x in f)
    alt = max(abs(v["altitude_error_m"]["rms"]) for v in followers)
    status = "" if m["exit_status"] == "completed" else f" ({m['exit_status']})"
    return (
        f"| {label}{status} | {tilt:.1f} | {yaw:.2f} | {straight[0]:.2f} / {straight[1]:.2f} "
        f"| {turn:.2f} | {alt:.3f} |"
    )


def main() -> None:
    print(
        "| variant | max tilt [deg] | max yaw [deg] | straight RMS / max [m] | turn max [m] "
        "| altitude RMS [m] |"
    )
    print("|---|---|---|---|---|---|")
    with ProcessPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        for line in pool.map(row, VARIANTS):
            print(line)


if __name__ == "__main__":
    main()
