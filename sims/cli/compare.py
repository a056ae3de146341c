"""``formctl compare``: one scenario flown once per QP backend, or a linear MPC benchmark."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .common import EXIT_CODES, fmt, line_progress

__all__ = ["add_parser", "compare_summary_lines", "run", "run_problem"]


def compare_summary_lines(report: Any) -> list[str]:
    """The one-screen summary printed at the end of ``formctl compare``.

    Parameters
    ----------
    report : sims.compare.ComparisonReport
        The comparison, written.

    Returns
    -------
    list of str
        The lines.
    """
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
            f"{r.backend:<22}{n['exit_status']:<15}{fmt(n['max_tilt_deg']):>9}"
            f"{fmt(n['formation_max_m']):>10}{fmt(n['median_us'], 1):>10}"
            f"{fmt(n['p90_us'], 1):>10}{fmt(n['max_us'], 1):>10}"
            f"{r.difference.max_abs:>10.3g}"
        )
    for s in report.skipped:
        lines.append(f"{s.backend:<22}skipped: {s.reason}")
    lines += ["", report.outcome, "", f"report: {report.files['report_html']}"]
    lines.append(f"        {report.files['report_md']} (runs in {report.out_dir / 'runs'}/)")
    return lines


def run(args: argparse.Namespace) -> int:
    """``formctl compare``: every backend on one scenario.

    With ``--problem``, every backend on a linear MPC problem instead (:func:`run_problem`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit code (:data:`sims.cli.EXIT_CODES`).
    """
    import solvers

    from ..compare import DEFAULT_BACKENDS, compare
    from ..evaluation.verdict import EXIT_BAD_INPUT, EXIT_EARLY, EXIT_OK
    from ..output.outdir import OutputFolder, safe_name
    from ..output.runlog import attach, console_level, log_header
    from ..scenario import load_scenario

    if args.problem is not None:
        return run_problem(args)
    backends = DEFAULT_BACKENDS
    if args.solvers is not None:
        backends = tuple(b.strip() for b in args.solvers.split(",") if b.strip())
    installed = set(solvers.available())
    if not any(b in installed for b in backends):
        print(
            f"formctl: error: none of the backends {', '.join(backends) or '(none)'} is "
            f"installed; installed: {', '.join(solvers.available())}",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    scenario = load_scenario(args.scenario)
    default = Path("runs") / f"compare-{safe_name(scenario.name)}"
    out = OutputFolder(args.out or default, overwrite=args.overwrite)

    progress = line_progress(args.quiet)

    margin = {} if args.margin is None else {"margin_deg": args.margin}
    with out:
        with attach(console_level(args.verbose, args.quiet), out.staging / "run.log"):
            log_header(args.argv, scenario.to_dict())
            report = compare(
                scenario,
                list(backends),
                out_dir=out.staging,
                soft=args.soft,
                progress=progress,
                **margin,
            )
        out.commit()
    report.relocate(out.path)
    print("\n".join(compare_summary_lines(report)))
    if not report.runs:
        print("formctl: error: no backend could fly the scenario (see skipped)", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK if all(r.completed for r in report.runs) else EXIT_EARLY


def run_problem(args: argparse.Namespace) -> int:
    """``formctl compare --problem FILE``: every backend on a linear MPC problem.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit code (:data:`sims.cli.EXIT_CODES`).
    """
    import solvers

    from ..evaluation.verdict import EXIT_BAD_INPUT, EXIT_OK
    from ..output.outdir import OutputFolder, safe_name
    from ..qpbench.problem_file import load_problem
    from ..qpbench.report import write_benchmark
    from ..qpbench.run import BenchmarkSettings, run_benchmark

    problem = load_problem(args.problem)
    backends = tuple(solvers.available())
    if args.solvers is not None:
        backends = tuple(b.strip() for b in args.solvers.split(",") if b.strip())
    try:
        horizons = tuple(int(h) for h in (args.horizons or "").split(",") if h.strip())
    except ValueError:
        print(
            f"formctl: error: --horizons must be integers, got {args.horizons!r}", file=sys.stderr
        )
        return EXIT_BAD_INPUT
    settings = BenchmarkSettings(
        backends=backends,
        horizons=horizons,
        repeat=args.repeat,
        formulation=args.formulation,
    )
    out = OutputFolder(
        args.out or Path("runs") / f"bench-{safe_name(problem.name)}", overwrite=args.overwrite
    )

    progress = line_progress(args.quiet)

    with out:
        result = run_benchmark(problem, settings, progress=progress)
        write_benchmark(result, out.staging)
        out.commit()
    flown = sorted({r["backend"] for r in result.rows})
    print(f"{problem.name}: {len(result.rows)} solves by {len(flown)} backends in "
          f"{result.wall_time_s:.1f} s; report in {out.path}/report.html")  # fmt: skip
    for key, why in result.skipped.items():
        print(f"  skipped {key}: {why}")
    return EXIT_OK if flown else EXIT_BAD_INPUT


def add_parser(
    sub: Any, common: argparse.ArgumentParser, outputs: argparse.ArgumentParser
) -> None:
    """Add the ``compare`` subcommand.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``formctl`` parser's subcommands (``add_subparsers()``).
    common : argparse.ArgumentParser
        The shared options (:func:`~sims.cli.common.common_options`).
    outputs : argparse.ArgumentParser
        ``--overwrite`` (:func:`~sims.cli.common.output_options`).
    """
    formatter = argparse.RawDescriptionHelpFormatter
    comp = sub.add_parser(
        "compare",
        parents=[common, outputs],
        help="fly one scenario once per QP backend and write a comparison report",
        epilog=EXIT_CODES,
        formatter_class=formatter,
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
    comp.add_argument(
        "--problem",
        help="a linear MPC problem file (examples/*.toml) instead of the quadrotor scenario: "
        "every installed backend, per-solve data in solves.csv",
    )
    comp.add_argument(
        "--horizons", help="with --problem: comma-separated horizons (default: the file's)"
    )
    comp.add_argument(
        "--repeat", type=int, default=1, help="with --problem: runs of each configuration"
    )
    comp.add_argument(
        "--formulation",
        choices=("condensed", "sparse"),
        default="condensed",
        help="with --problem: QP transcription",
    )
    comp.set_defaults(func=run)
