"""Diff every shipped scenario's metrics.json between this tree and another commit.

    python benchmarks/metrics_diff.py --base HEAD~3          # refactor check: nothing moved
    python benchmarks/metrics_diff.py --base 855594a --rtol 0  # bit for bit

Each shipped scenario (``sims.scenario.available_scenarios`` of *this* tree)
is flown by both trees with their defaults; every number of the two
``compute_metrics`` results is compared (wall-clock fields left out), and the
largest difference per scenario is printed, relative to the value (absolute
below 1).  The other tree is a
``git worktree`` in a temporary folder, run with this environment's
packages (``PYTHONPATH`` puts it first).  Exit status 1 when a difference is
above ``--rtol`` or a key exists on one side only.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: Fields that measure the machine, not the closed loop.
SKIP = {"wall_time_s", "real_time_factor", "median_us", "p90_us", "max_us", "mean_us"}

#: Flown in each tree, so it imports only what every layout of sims/ has:
#: ``sims.runner.simulate`` (the flat layout and the one of sims/plants/,
#: sims/evaluation/, ... alike; the names come from the command line).
_FLY = """
import json, sys
from sims.runner import simulate
out = {}
for name in sys.argv[1:]:
    out[name] = simulate(name).metrics
print(json.dumps(out))
"""


def fly(tree: Path, names: list[str]) -> dict[str, Any]:
    """The metrics of ``names`` flown by the code in ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1")
    done = subprocess.run(
        [sys.executable, "-c", _FLY, *names],
        cwd=tree,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(done.stdout.splitlines()[-1])


def differences(
    a: Any, b: Any, path: str = "", *, common: bool = False
) -> list[tuple[str, float]]:
    """``(path, relative difference)`` of every number; inf where the structure differs.

    ``common``: keys on one side only (new metrics) are left out, not differences.
    """
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[tuple[str, float]] = []
        for key in sorted(set(a) | set(b)):
            if key in SKIP:
                continue
            if key not in a or key not in b:
                if not common:
                    out.append((f"{path}{key}", math.inf))
            else:
                out += differences(a[key], b[key], f"{path}{key}.", common=common)
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [(path, math.inf)]
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in differences(x, y, f"{path}{i}.", common=common)
        ]
    if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, (int, float)):
        return [] if a == b else [(path, math.inf)]
    if not isinstance(b, (int, float)):
        return [(path, math.inf)]
    if a == b:
        return []
    # Relative to the value, or absolute below 1: a relative difference of two
    # numbers near zero (an error of 1 mm) says nothing.
    return [(path, abs(a - b) / max(abs(a), abs(b), 1.0))]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="commit to compare with")
    parser.add_argument(
        "--rtol",
        type=float,
        default=1e-9,
        help="largest difference allowed (relative, absolute below 1)",
    )
    parser.add_argument(
        "--common",
        action="store_true",
        help="compare only the keys both trees write (leave new metrics out)",
    )
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from sims.scenario import available_scenarios

    names = available_scenarios()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        subprocess.run(
            ["git", "worktree", "add", "--detach", str(base), args.base],
            cwd=ROOT,
            check=True,
            capture_output=True,
        )
        try:
            before = fly(base, names)
        finally:
            subprocess.run(
                ["git", "worktree", "remove", "--force", str(base)], cwd=ROOT, check=False
            )
    after = fly(ROOT, names)
    bad = False
    for name in names:
        diffs = differences(before[name], after[name], common=args.common)
        worst = max((d for _, d in diffs), default=0.0)
        where = max(diffs, key=lambda d: d[1])[0] if diffs else "-"
        flag = "ok" if worst <= args.rtol else "DIFFERENT"
        bad |= worst > args.rtol
        print(f"{name:<15} {len(diffs):>4} numbers differ, largest {worst:.3g}", end="")
        print(f" ({where}) {flag}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
