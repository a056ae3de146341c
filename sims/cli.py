"""The ``formctl`` command line.

formctl simulate [--scenario NAME|FILE] [--solver NAME] [--horizon N]
                 [--formation-mode paper|improved] [--out DIR] [--no-figures]
formctl compare [--scenario NAME|FILE] [--solvers a,b,c] [--out DIR]
                [--margin DEG] [--soft] [--quiet]
formctl scenarios          # list the shipped scenarios
formctl solvers            # list the installed QP backends
formctl check              # recompute the paper's reproducible numbers
"""

from __future__ import annotations

import os

# Small matrices everywhere: BLAS threads only contend for the cores.  Set
# before numpy is imported; a user's explicit setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["main"]


def _check(_: argparse.Namespace) -> int:
    from .paper_check import run_checks

    results = run_checks()
    width = max(len(r.name) for r in results)
    print(f"{'check':<{width}}  {'source':<12} {'value':>10} {'limit':>9}  result")
    for r in results:
        flag = "ok" if r.ok else "FAIL"
        print(f"{r.name:<{width}}  {r.source:<12} {r.value:>10.3g} {r.limit:>9.1e}  {flag}")
        if r.detail:
            print(f"{'':<{width}}  {r.detail}")
    failed = [r for r in results if not r.ok]
    print(f"\n{len(results) - len(failed)} of {len(results)} paper checks hold.")
    return 1 if failed else 0


class ProgressBar:
    """A one-line text progress bar on a stream (no dependency)."""

    def __init__(self, stream: Any = None, width: int = 30) -> None:
        self.stream = stream or sys.stderr
        self.width = width
        self.t0 = time.perf_counter()
        self.interactive = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1

    def __call__(self, k: int, k_max: int) -> None:
        frac = min(k / k_max, 1.0) if k_max else 1.0
        if not self.interactive:  # a log file: one line per 10 %, no carriage returns
            decile = int(frac * 10)
            if decile <= self._last_decile:
                return
            self._last_decile = decile
            self.stream.write(f"{frac * 100:5.1f}%  step {k}/{k_max}\n")
            self.stream.flush()
            return
        filled = round(frac * self.width)
        bar = "#" * filled + "-" * (self.width - filled)
        elapsed = time.perf_counter() - self.t0
        self.stream.write(f"\r[{bar}] {frac * 100:5.1f}%  step {k}/{k_max}  {elapsed:5.1f} s")
        self.stream.flush()

    def close(self) -> None:
        if self.interactive:
            self.stream.write("\n")
            self.stream.flush()


def _fmt(value: Any, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def summary_lines(metrics: dict[str, Any], out_dir: Path | None) -> list[str]:
    """The one-screen summary printed at the end of ``formctl simulate``."""
    m = metrics
    rtf = m["sim_time_s"] / m["wall_time_s"] if m.get("wall_time_s") else float("nan")
    lines = [
        f"scenario {m['scenario']}  solver {m['solver']}  exit {m['exit_status']}",
        f"simulated {m['sim_time_s']:.1f} s in {m['wall_time_s']:.2f} s wall "
        f"(real-time factor {rtf:.0f})  min separation {_fmt(m['min_separation_m'])} m",
        "",
        f"{'vehicle':<11}{'roll':>7}{'pitch':>7}{'yaw':>6}   formation error [m]"
        f"{'':<18}altitude error [m]",
        f"{'':<11}{'[deg]':>7}{'[deg]':>7}{'[deg]':>6}   rms  max  straight rms/max  turn max"
        "   rms    max",
    ]
    for name, v in m["vehicles"].items():
        row = (
            f"{name:<11}{v['max_abs_roll_deg']:>7.1f}{v['max_abs_pitch_deg']:>7.1f}"
            f"{v['max_abs_yaw_deg']:>6.2f}"
        )
        f = v.get("formation_error_m")
        if f:
            a = v["altitude_error_m"]
            row += (
                f"   {_fmt(f['rms'])} {_fmt(f['max'])}   {_fmt(f['rms_straight'])}/"
                f"{_fmt(f['max_straight'])}      {_fmt(f['max_turn'])}"
                f"    {_fmt(a['rms'], 3)}  {_fmt(a['max'], 3)}"
            )
        lines.append(row)
    st = m["solver_stats"]
    fb = st["fallbacks"]
    fallbacks = fb["count"] if isinstance(fb, dict) else fb
    lines += [
        "",
        f"horizontal QP solves: {st.get('n_solves', '?')}, median {_fmt(st['median_us'], 1)} us, "
        f"p90 {_fmt(st['p90_us'], 1)} us, max {_fmt(st['max_us'], 1)} us, "
        f"fallbacks {fallbacks}",
    ]
    if out_dir is not None:
        lines.append(f"outputs in {out_dir}/ (metrics.json, timeseries.csv, summary.md, figures)")
    return lines


def _simulate(args: argparse.Namespace) -> int:
    from .log import ExitStatus
    from .runner import simulate

    bar = ProgressBar() if not args.quiet else None
    try:
        result = simulate(
            args.scenario,
            solver=args.solver,
            horizon=args.horizon,
            formation_mode=args.formation_mode,
            progress=bar,
        )
    finally:
        if bar is not None:
            bar.close()
    out = Path(args.out) if args.out else Path("runs") / result.log.scenario
    result.write(out, figures=not args.no_figures)
    print("\n".join(summary_lines(result.metrics, out)))
    if result.log.exit_status is not ExitStatus.COMPLETED:
        print(f"\nrun ended early: {result.log.exit_message}", file=sys.stderr)
        return 1
    return 0


def compare_summary_lines(report: Any) -> list[str]:
    """The one-screen summary printed at the end of ``formctl compare``."""
    lines = [
        f"scenario {report.scenario.name}  tilt limit {report.tilt_limit_deg:g} deg "
        f"(MPC bound {report.tilt_limit_deg - report.margin_deg:g} deg"
        f"{', soft' if report.soft else ''})",
        "",
        f"{'backend':<22}{'exit':<15}{'max tilt':>9}{'form. max':>10}{'median':>10}"
        f"{'p90':>10}{'max':>10}{'max |du|':>10}",
        f"{'':<22}{'':<15}{'[deg]':>9}{'[m]':>10}{'[us]':>10}{'[us]':>10}{'[us]':>10}"
        f"{'[m/s^4]':>10}",
    ]
    for r in report.runs:
        n = r.numbers
        lines.append(
            f"{r.backend:<22}{n['exit_status']:<15}{_fmt(n['max_tilt_deg']):>9}"
            f"{_fmt(n['formation_max_m']):>10}{_fmt(n['median_us'], 1):>10}"
            f"{_fmt(n['p90_us'], 1):>10}{_fmt(n['max_us'], 1):>10}"
            f"{r.difference.max_abs:>10.3g}"
        )
    for s in report.skipped:
        lines.append(f"{s.backend:<22}skipped: {s.reason}")
    lines += ["", report.outcome, "", f"report: {report.files['report_html']}"]
    lines.append(f"        {report.files['report_md']} (runs in {report.out_dir / 'runs'}/)")
    return lines


def _compare(args: argparse.Namespace) -> int:
    from .compare import DEFAULT_BACKENDS, compare

    backends = DEFAULT_BACKENDS
    if args.solvers is not None:
        backends = tuple(b.strip() for b in args.solvers.split(",") if b.strip())
    out = Path(args.out) if args.out else Path("runs") / f"compare-{Path(args.scenario).stem}"

    def progress(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    margin = {} if args.margin is None else {"margin_deg": args.margin}
    report = compare(
        args.scenario,
        list(backends),
        out_dir=out,
        soft=args.soft,
        progress=None if args.quiet else progress,
        **margin,
    )
    print("\n".join(compare_summary_lines(report)))
    return 0 if all(r.completed for r in report.runs) else 1


def _scenarios(_: argparse.Namespace) -> int:
    from .scenario import available_scenarios, load_scenario

    for name in available_scenarios():
        print(f"{name:<16}{load_scenario(name).description.splitlines()[0]}")
    return 0


def _solvers(_: argparse.Namespace) -> int:
    import solvers

    print("\n".join(solvers.available()))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="formctl", description="Quadrotor formation control: consensus + MPC."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="run a scenario in the 6DOF closed loop")
    sim.add_argument(
        "--scenario", default="comprehensive", help="shipped scenario name or TOML file path"
    )
    sim.add_argument("--solver", help="QP backend (see `formctl solvers`)")
    sim.add_argument("--horizon", type=int, help="MPC horizon [steps]")
    sim.add_argument("--formation-mode", choices=("paper", "improved"))
    sim.add_argument("--out", help="output folder (default: runs/<scenario>)")
    sim.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(func=_simulate)
    comp = sub.add_parser(
        "compare", help="fly one scenario once per QP backend and write a comparison report"
    )
    comp.add_argument(
        "--scenario", default="aggressive", help="shipped scenario name or TOML file path"
    )
    comp.add_argument(
        "--solvers",
        help="comma-separated backends (default: analytic,osqp,daqp,qpsolvers:quadprog,"
        "casadi:qpoases; see `formctl solvers`)",
    )
    comp.add_argument("--out", help="report folder (default: runs/compare-<scenario>)")
    comp.add_argument(
        "--margin",
        type=float,
        default=None,
        help="tilt margin [deg] taken off the 25 deg limit in the MPC (default 1.0)",
    )
    comp.add_argument("--soft", action="store_true", help="slack-penalised tilt constraint")
    comp.add_argument("--quiet", action="store_true", help="no progress lines")
    comp.set_defaults(func=_compare)
    scen = sub.add_parser("scenarios", help="list the shipped scenarios")
    scen.set_defaults(func=_scenarios)
    solv = sub.add_parser("solvers", help="list the installed QP backends")
    solv.set_defaults(func=_solvers)
    check = sub.add_parser("check", help="recompute the paper's reproducible numbers")
    check.set_defaults(func=_check)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``formctl`` command."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, ImportError) as exc:
        # Bad scenario files, unknown names, missing backends: a message, not a traceback.
        print(f"formctl: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
