"""Wall time of a whole closed-loop run, phase by phase (run by hand, not a test).

    python benchmarks/bench_sim.py                 # comprehensive, 3 repeats
    python benchmarks/bench_sim.py --profile       # + where the loop's time goes
    python benchmarks/bench_sim.py --repeat 1 --no-osqp --scenario turn

Two configurations of the scenario (default: the comprehensive maneuver of
Section 7.2, ~337 s simulated, 4 vehicles, 3370 control steps):

``analytic``
    The defaults: the closed form of Eq. (29) for every horizontal MPC.
``osqp + tilt box``
    OSQP with the hard tilt limit ``|phi|, |theta| <= 25 deg`` on the
    predicted states (``controller.tilt_limit_deg = 25``), a constrained QP
    at every step for every vehicle.

Each is timed in four phases: ``build`` (:func:`sims.runner.build`: the MPCs'
condensed matrices, DARE terminal weights, the plant's CasADi function),
``loop`` (:func:`sims.runner.run`), ``metrics``
(:func:`sims.evaluation.metrics.compute_metrics`) and ``outputs``
(:meth:`sims.runner.SimulationResult.write`: JSON, CSV, 11 PNGs, summary).
The real-time factor is simulated time over loop wall time.  The target:
the analytic run within 3 s of wall time on the project's 2-core machine.

With ``--profile`` one extra loop of the analytic configuration (or of
``--profile-config``) runs under :mod:`cProfile`; the report lists the top
functions by cumulative and by own time, then the loop's time split by
block of the diagram (leader; followers: FDM, consensus, MPC, LQT, yaw;
network; plant; logging), each block's time taken from the profile's
caller-callee edges so that, e.g., the MPC time of the leader and of the
followers is told apart.  cProfile adds a roughly constant cost per Python
call, so the profiled loop is slower than the timed one and the split
overstates Python-heavy blocks a little; read it as proportions.
"""

from __future__ import annotations

import os

# As the CLI does (sims.cli.main): the matrices are small, so BLAS threads only
# contend for the 2 cores (the analytic loop takes ~40 % longer threaded).  Set
# before numpy is imported; an explicit setting by the caller wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import cProfile
import io
import pstats
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import solvers
from sims.evaluation.metrics import compute_metrics
from sims.runner import SimulationResult, build, run
from sims.scenario import Scenario, load_scenario

#: The analytic comprehensive run (build + loop) within this wall time [s].
TARGET_S = 3.0
#: Configurations: name -> ``[controller]`` overrides.
CONFIGS: dict[str, dict[str, Any]] = {
    "analytic": {},
    "osqp + tilt box": {"solver": "osqp", "tilt_limit_deg": 25.0},
}
_REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Timing:
    """Wall time [s] of each phase of one run."""

    build: float
    loop: float
    loop_cpu: float
    metrics: float
    outputs: float
    sim_time: float
    exit_status: str

    @property
    def total(self) -> float:
        return self.build + self.loop + self.metrics + self.outputs


def configured(scenario: Scenario, overrides: dict[str, Any]) -> Scenario:
    return scenario.with_overrides(controller=overrides) if overrides else scenario


def time_once(scenario: Scenario, out_dir: Path) -> Timing:
    """Build, fly, measure and write one run, timing each phase."""
    t0 = time.perf_counter()
    vehicles = build(scenario)
    t1, c1 = time.perf_counter(), time.process_time()
    log = run(vehicles)
    t2, c2 = time.perf_counter(), time.process_time()
    metrics = compute_metrics(log, initial_heading=scenario.leader.psi)
    t3 = time.perf_counter()
    SimulationResult(log, metrics).write(out_dir)
    t4 = time.perf_counter()
    return Timing(
        t1 - t0, t2 - t1, c2 - c1, t3 - t2, t4 - t3, log.sim_time_s, log.exit_status.value
    )


def summary_timing(runs: Sequence[Timing], stat: Any = min) -> Timing:
    """Phase-wise ``stat`` over the runs (each phase on its own)."""
    out = {k: stat([getattr(r, k) for r in runs]) for k in Timing.__annotations__}
    out["exit_status"] = "/".join(sorted({r.exit_status for r in runs}))
    return Timing(**out)


def report_timings(results: dict[str, list[Timing]]) -> None:
    header = (
        f"{'configuration':<16} {'stat':<6} {'build':>6} {'loop':>6} {'loop cpu':>8} "
        f"{'metrics':>7} {'outputs':>7} {'total':>6} {'sim':>6} {'RTF loop':>8} "
        f"{'RTF total':>9}  exit"
    )
    print(header)
    print("-" * len(header))
    for name, runs in results.items():
        for label, stat in (("best", min), ("median", statistics.median)):
            t = summary_timing(runs, stat)
            print(
                f"{name if label == 'best' else '':<16} {label:<6} {t.build:6.3f} {t.loop:6.3f} "
                f"{t.loop_cpu:8.3f} {t.metrics:7.3f} {t.outputs:7.3f} {t.total:6.3f} "
                f"{t.sim_time:6.1f} {t.sim_time / t.loop:8.0f} {t.sim_time / t.total:9.0f}  "
                f"{t.exit_status}"
            )
        if len(runs) > 1:
            loops = ", ".join(f"{r.loop:.3f}" for r in runs)
            print(f"{'':<16} loop of each run: {loops} s")
    print(
        "\nwall times in s over the runs; 'loop cpu' is the process's CPU time in the loop;"
        "\nRTF = simulated time / wall time.  Other processes only ever add time, so the"
        "\nbest run is the estimate of the code's cost (as timeit recommends); a median far"
        "\nabove it, or a wall time far above the CPU time, means the machine was busy."
    )
    if "analytic" in results:
        t = summary_timing(results["analytic"])
        run_s = t.build + t.loop
        verdict = "met" if run_s <= TARGET_S else "NOT met"
        print(
            f"analytic run (build + loop, best): {run_s:.2f} s; target <= "
            f"{TARGET_S:g} s: {verdict}"
        )


# --------------------------------------------------------------------------- profile
Func = tuple[str, int, str]
#: (file suffix, function name) of a profiled function.
Key = tuple[str, str]

_RUN: Key = ("sims/runner.py", "run")
_LEADER: Key = ("formctl/leader.py", "step")
#: Every follower of the formation, one FollowerFleet stepped on stacked arrays.
_FOLLOWERS: Key = ("formctl/follower.py", "step")
#: Blocks under a strategy's step method: label -> callees (edges from the step).
_STRATEGY_BLOCKS: dict[str, tuple[Key, ...]] = {
    # The fleet differences every trajectory message once and gathers each
    # follower's known nodes from it (FollowerFleet._desired).
    "FDM of the messages, Eq. (40), gathered": (
        ("formctl/fdm.py", "horizontal_desired_states"),
        ("formctl/fdm.py", "vertical_desired_states"),
        ("formctl/follower.py", "_desired"),
    ),
    "aged trajectories shifted (formctl.stale)": (("formctl/stale.py", "desired"),),
    "neighbour states aged, or on their slots": (("formctl/follower.py", "_neighbour_states"),),
    "consensus flight paths, Eq. (15)": (("formctl/rollout.py", "flight_paths"),),
    "waypoint reference": (("formctl/waypoints.py", "step"),),
    "altitude reference": (("formctl/references.py", "reference"),),
    "desired altitude aged, Eq. (40), LQT rows": (("formctl/follower.py", "_vertical"),),
    "formation, Eqs. (30)-(36)": (
        ("formctl/formation.py", "desired_positions"),
        ("formctl/dynamics.py", "inertial_velocity"),
        ("formctl/horizontal_mpc.py", "inertial_states"),
    ),
    "formation heading (bounded rate)": (("formctl/heading.py", "step"),),
    "MPC in the yaw frame, Eq. (29)": (("formctl/horizontal_mpc.py", "solve_horizontal"),),
    # The leader's LQT.solve is inherited from formctl/plan.py, as is the fleet's
    # batched first_controls; the MPC's own calls of them are made inside
    # solve_horizontal and counted there, because only edges from the step are summed.
    "LQT, Eq. (19)": (("formctl/plan.py", "solve"), ("formctl/plan.py", "first_controls")),
    "yaw PI and reference": (("formctl/yaw.py", "step"), ("formctl/yaw.py", "step_many")),
    "offset-free observers and corrections": (
        ("formctl/offset_free.py", "estimate"),
        ("formctl/offset_free.py", "reference"),
        ("formctl/offset_free.py", "predicted"),
        ("formctl/offset_free.py", "thrust"),
        ("formctl/offset_free.py", "applied"),
    ),
    "measurement, Eq. (43)": (("formctl/strategy.py", "measure"),),
    "thrust and moments": (
        ("formctl/strategy.py", "tilt_factor"),
        ("formctl/strategy.py", "thrust"),
        ("formctl/strategy.py", "applied_dT"),
        ("formctl/strategy.py", "yaw_moment"),
        ("formctl/models.py", "physical_moments"),
    ),
    "what was received checked": (("formctl/follower.py", "_check"),),
}
#: Blocks called by the runner's loop, other than the strategies.
_LOOP_BLOCKS: dict[str, tuple[Key, ...]] = {
    "network": (
        ("sims/network/network.py", "publish_states"),
        ("sims/network/network.py", "send_trajectories"),
        ("sims/network/network.py", "received"),
    ),
    # FollowerFleet.observe: measure, estimate, and what each follower publishes.
    "measure, estimate, publish (followers)": (
        ("formctl/follower.py", "observe"),
        ("formctl/follower.py", "estimates"),
    ),
    "sensors": (("sims/environment/sensors.py", "measure"),),
    "plant (RK4, checks)": (("sims/plants/plant.py", "step"), ("sims/plants/plant.py", "check")),
    "logging (solver stats, disturbance estimates)": (
        ("sims/runner.py", "_record"),
        ("formctl/follower.py", "disturbances"),
        ("formctl/offset_free.py", "disturbances"),
        ("formctl/follower.py", "plans"),
        ("formctl/follower.py", "solve_time"),
        ("formctl/follower.py", "moments"),
        ("formctl/follower.py", "analytic"),
        ("formctl/plan.py", "first"),
    ),
}


def _matches(func: Func, key: Key) -> bool:
    return func[0].replace("\\", "/").endswith(key[0]) and func[2] == key[1]


def _edge_time(stats: dict, callees: Sequence[Key], caller: Key) -> float:
    """Cumulative time [s] of ``callees`` when called directly from ``caller``."""
    total = 0.0
    for func, (*_, callers) in stats.items():
        if any(_matches(func, k) for k in callees):
            total += sum(edge[3] for c, edge in callers.items() if _matches(c, caller))
    return total


def _own_time(stats: dict, key: Key) -> float:
    return sum(v[2] for f, v in stats.items() if _matches(f, key))


def _cumulative(stats: dict, key: Key) -> float:
    return sum(v[3] for f, v in stats.items() if _matches(f, key))


def _rows(stats: dict, callers: Sequence[Key], blocks: dict[str, tuple[Key, ...]]) -> list[tuple]:
    rows = [
        (label, sum(_edge_time(stats, keys, caller) for caller in callers))
        for label, keys in blocks.items()
    ]
    return [(label, t) for label, t in rows if t > 0.0]


def profile_split(stats: dict) -> list[tuple[int, str, float]]:
    """``(indent, label, seconds)`` rows of the loop's time by block of the diagram."""
    loop = _cumulative(stats, _RUN)
    out: list[tuple[int, str, float]] = [(0, "loop (sims.runner.run)", loop)]
    strategies = (("leader (Fig. 3)", (_LEADER,)), ("followers (Fig. 5)", (_FOLLOWERS,)))
    for label, keys in strategies:
        total = _edge_time(stats, keys, _RUN)
        out.append((1, label, total))
        parts = _rows(stats, keys, _STRATEGY_BLOCKS)
        out += [(2, part, t) for part, t in parts]
        out.append((2, "rest of step (own time, outputs)", total - sum(t for _, t in parts)))
    loop_parts = _rows(stats, (_RUN,), _LOOP_BLOCKS)
    out += [(1, label, t) for label, t in loop_parts]
    blocks = sum(t for indent, _, t in out if indent == 1)
    own = _own_time(stats, _RUN)
    out.append((1, "logging (runner's own time: loop, log arrays)", own))
    out.append((1, "rest", loop - blocks - own))
    return out


def short_path(name: str) -> str:
    try:
        return str(Path(name).resolve().relative_to(_REPO))
    except ValueError:
        return name.replace(str(Path(sys.prefix)), "<venv>")


def run_profile(scenario: Scenario, top: int) -> None:
    vehicles = build(scenario)
    profiler = cProfile.Profile()
    t0 = time.perf_counter()
    profiler.enable()
    run(vehicles)
    profiler.disable()
    wall = time.perf_counter() - t0
    stats = pstats.Stats(profiler)
    raw = stats.stats  # type: ignore[attr-defined]
    print(f"\nprofiled loop: {wall:.2f} s wall under cProfile (see the module docstring)\n")
    for order, title in (("cumulative", "cumulative"), ("tottime", "own (self)")):
        buffer = io.StringIO()
        pstats.Stats(profiler, stream=buffer).sort_stats(order).print_stats(top)
        lines = buffer.getvalue().splitlines()
        start = next(i for i, line in enumerate(lines) if line.lstrip().startswith("ncalls"))
        print(f"top {top} functions by {title} time:")
        for line in lines[start:]:
            if line.strip():
                head, _, where = line.rpartition(" ")
                path, colon, rest = where.partition(":")
                print(f"{head} {short_path(path) + colon + rest if colon else where}")
        print()
    loop = _cumulative(raw, _RUN)
    print("the loop by block of the diagram (cumulative time, share of the loop):")
    for indent, label, seconds in profile_split(raw):
        share = 100.0 * seconds / loop if loop else float("nan")
        print(f"{'  ' * indent}{label:<{52 - 2 * indent}} {seconds:7.3f} s {share:6.1f} %")


# --------------------------------------------------------------------------- main
# --------------------------------------------------------------------------- side by side
#: Build and loop of one analytic run, printed as JSON; run in a child process
#: whose import path starts with another checkout (``--against``).
_CHILD = """
import json, os, sys, time
sys.path.insert(0, sys.argv[1])
import control  # imported before the clock starts in both trees: a checkout that
# imports it lazily (inside build) would otherwise pay for the import in "build"
from sims.runner import build, run
from sims.scenario import load_scenario
sc = load_scenario(sys.argv[2])
t0 = time.perf_counter()
vehicles = build(sc)
t1 = time.perf_counter()
log = run(vehicles)
t2 = time.perf_counter()
print(json.dumps({"build": t1 - t0, "loop": t2 - t1, "flown": len(log.t) * log.control_period,
                  "exit": log.exit_status.value}))
"""


def _child_run(tree: Path, scenario: str) -> dict[str, Any]:
    import json
    import subprocess

    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(tree), scenario],
        capture_output=True,
        text=True,
        env=env,
        check=True,
        cwd=tree,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def side_by_side(other: Path, scenario: str, repeat: int) -> None:
    """This checkout against ``other``, the analytic run, alternating, each in a fresh process.

    Per run: build + loop per flown second; the best of ``repeat`` of each is
    compared (other processes only ever add time).
    """
    trees = {"this checkout": _REPO, f"{other}": other}
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name in trees}
    for _ in range(repeat):
        for name, tree in trees.items():
            runs[name].append(_child_run(tree, scenario))
    print(f"\nside by side, {scenario!r}, analytic, {repeat} alternating run(s) each:")
    print(f"{'checkout':<34}{'build s':>9}{'loop s':>9}{'flown s':>9}{'(build+loop)/flown':>20}")
    best = {}
    for name, rs in runs.items():
        r = min(rs, key=lambda r: (r["build"] + r["loop"]) / r["flown"])
        best[name] = (r["build"] + r["loop"]) / r["flown"]
        print(
            f"{name:<34}{r['build']:9.3f}{r['loop']:9.3f}{r['flown']:9.1f}"
            f"{1e3 * best[name]:17.2f} ms  {r['exit']}"
        )
    ours, theirs = best["this checkout"], best[f"{other}"]
    print(f"speed-up per flown second: {theirs / ours:.2f}x, best against best (target >= 3)")
    # The pairs ran back to back, so their ratios share the machine's state.
    cost = {name: [(r["build"] + r["loop"]) / r["flown"] for r in rs] for name, rs in runs.items()}
    pairs = [b / a for a, b in zip(cost["this checkout"], cost[f"{other}"], strict=True)]
    print(
        f"median per flown second: {1e3 * statistics.median(cost['this checkout']):.2f} against "
        f"{1e3 * statistics.median(cost[f'{other}']):.2f} ms; pair ratios "
        f"{', '.join(f'{p:.2f}' for p in pairs)} (median {statistics.median(pairs):.2f}x)"
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="comprehensive", help="name or TOML path")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per configuration")
    parser.add_argument("--no-osqp", action="store_true", help="only the analytic backend")
    parser.add_argument("--profile", action="store_true", help="profile one analytic loop")
    parser.add_argument(
        "--profile-config", choices=tuple(CONFIGS), default="analytic", help="what to profile"
    )
    parser.add_argument("--top", type=int, default=25, help="functions listed per profile")
    parser.add_argument(
        "--against",
        type=Path,
        default=None,
        help="another checkout (e.g. a git worktree of an older commit): time both side by side",
    )
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat must be >= 1, got {args.repeat}")

    if args.against is not None:
        side_by_side(args.against.resolve(), args.scenario, args.repeat)
        return 0
    base = load_scenario(args.scenario)
    names = [n for n in CONFIGS if not (args.no_osqp and n != "analytic")]
    missing = [n for n in names if CONFIGS[n].get("solver", "analytic") not in solvers.available()]
    for name in missing:
        print(f"skipping {name!r}: backend not installed")
    names = [n for n in names if n not in missing]
    print(
        f"scenario {base.name!r}, {args.repeat} run(s) per configuration, "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}, "
        f"{os.cpu_count()} CPUs\n"
    )
    results: dict[str, list[Timing]] = {}
    with tempfile.TemporaryDirectory(prefix="bench_sim_") as tmp:
        for name in names:
            scenario = configured(base, CONFIGS[name])
            results[name] = [time_once(scenario, Path(tmp) / name) for _ in range(args.repeat)]
    report_timings(results)
    if args.profile:
        run_profile(configured(base, CONFIGS[args.profile_config]), args.top)
    return 0


if __name__ == "__main__":
    sys.exit(main())
