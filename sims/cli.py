"""The ``formctl`` command line.

formctl simulate [--scenario NAME|FILE] [--solver NAME] [--horizon N]
                 [--formation-mode paper|improved] [--out DIR] [--overwrite]
                 [--no-figures] [--force] [-v|--quiet] [--debug]
formctl compare [--scenario NAME|FILE] [--solvers a,b,c] [--out DIR] [--overwrite]
                [--margin DEG] [--soft] [-v|--quiet] [--debug]
formctl campaign FILE --out DIR [--workers N | --scheduler ADDRESS] [--quiet]
formctl scenarios          # list the shipped scenarios
formctl solvers            # list the installed QP backends
formctl check              # recompute the paper's reproducible numbers

Every command follows one exit-code contract (:data:`EXIT_CODES`, README):
``0`` mission completed with no violation, ``1`` the run ended early, ``2``
bad usage, scenario or output folder (decided before anything flies), ``3``
the run went to its end but was incomplete or broke a limit, ``130``
interrupted.  Every error is one line (``formctl: error: ...``);
``--debug`` shows the traceback instead.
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

__all__ = ["EXIT_CODES", "main"]

#: The exit codes of every command (the numbers are sims.evaluation.verdict's EXIT_*).
EXIT_CODES = """\
exit codes:
  0    mission completed, no violation of the scenario's [limits]
  1    the run ended early (runaway, non-finite state, solver failure)
  2    bad usage, scenario or output folder, decided before anything flies
       (compare: no backend could run)
  3    the run went to its end but the mission was incomplete or a limit
       was broken (metrics.json: violations)
  130  interrupted (Ctrl-C); a previous output folder is left as it was
"""


def _given(args: argparse.Namespace, *names: str) -> dict[str, Any]:
    """The options among ``names`` that were given on the command line."""
    return {n: getattr(args, n) for n in names if getattr(args, n) is not None}


#: Drag [N s/m] that ``--wind``/``--turbulence`` give a scenario with none (wind acts through it).
QUICK_DRAG = (0.1, 0.1, 0.2)


def _plant_model(scenario: Any, args: argparse.Namespace) -> Any:
    """``--plant`` and ``--vehicle`` as overrides; RotorPy missing is a usage error (exit 2)."""
    plant = _given(args, "plant", "vehicle")
    if "plant" in plant:
        plant["model"] = plant.pop("plant")
    if plant.get("model") == "formctl" and "vehicle" in plant:
        raise SystemExit("formctl simulate: error: --vehicle needs --plant rotorpy")
    if "vehicle" in plant and scenario.plant.model != "rotorpy":
        plant.setdefault("model", "rotorpy")
    if plant:
        scenario = scenario.with_overrides(plant=plant)
    if scenario.plant.model == "rotorpy" or scenario.wind.source == "rotorpy":
        from .plants.rotorpy.vehicles import require_rotorpy

        require_rotorpy()  # before any folder is made: exit 2 with the install hint
    return scenario


def _environment(scenario: Any, args: argparse.Namespace) -> Any:
    """``--wind``, ``--wind-direction``, ``--turbulence``, ``--wind-source``, ``--mass-scale``."""
    import math

    wind: dict[str, Any] = {}
    if args.wind_source is not None:
        wind["source"] = args.wind_source
    if args.wind is not None:
        heading = math.radians(args.wind_direction or 0.0)
        wind["mean"] = [args.wind * math.cos(heading), args.wind * math.sin(heading), 0.0]
    elif args.wind_direction is not None:
        raise SystemExit("formctl simulate: error: --wind-direction needs --wind")
    if args.turbulence is not None:
        wind["turbulence"] = args.turbulence
    if wind:
        # RotorPy's vehicles feel the wind through their own aerodynamics.
        has_drag = any(scenario.plant.drag) or scenario.plant.model == "rotorpy"
        plant = {} if has_drag else {"plant": {"drag": list(QUICK_DRAG)}}
        scenario = scenario.with_overrides(wind=wind, **plant)
    if args.mass_scale is not None:
        scenario = scenario.with_overrides(plant={"mass_scale": args.mass_scale})
    return scenario


def _check(_: argparse.Namespace) -> int:
    from .evaluation.paper_check import run_checks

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
    """A one-line text progress bar on a stream (no dependency).

    ``unit`` names what is counted (``"step"``, ``"run"``); with ``eta`` the
    line also says how long the rest should take, from the pace since the
    first report (a campaign's first run also pays for starting the workers).
    """

    def __init__(
        self, stream: Any = None, width: int = 30, *, unit: str = "step", eta: bool = False
    ) -> None:
        self.stream = stream or sys.stderr
        self.width = width
        self.unit = unit
        self.eta = eta
        self.t0 = time.perf_counter()
        self.interactive = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1
        self._first: tuple[int, float] | None = None

    def _eta(self, k: int, k_max: int, elapsed: float) -> str:
        if not self.eta:
            return ""
        if self._first is None:
            self._first = (k, elapsed)
        k0, t0 = self._first
        if k <= k0:
            return "  ETA -"
        return f"  ETA {(elapsed - t0) / (k - k0) * max(k_max - k, 0):5.0f} s"

    def __call__(self, k: int, k_max: int) -> None:
        frac = min(k / k_max, 1.0) if k_max else 1.0
        elapsed = time.perf_counter() - self.t0
        if not self.interactive:  # a log file: one line per 10 %, no carriage returns
            decile = int(frac * 10)
            if decile <= self._last_decile:
                self._eta(k, k_max, elapsed)  # the pace starts at the first report, shown or not
                return
            self._last_decile = decile
            eta = self._eta(k, k_max, elapsed)
            self.stream.write(f"{frac * 100:5.1f}%  {self.unit} {k}/{k_max}{eta}\n")
            self.stream.flush()
            return
        filled = round(frac * self.width)
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(
            f"\r[{bar}] {frac * 100:5.1f}%  {self.unit} {k}/{k_max}  {elapsed:5.1f} s"
            f"{self._eta(k, k_max, elapsed)}"
        )
        self.stream.flush()

    def close(self) -> None:
        if self.interactive:
            self.stream.write("\n")
            self.stream.flush()


def _fmt(value: Any, digits: int = 2) -> str:
    """A number with ``digits`` decimals, ``-`` for a missing one.

    Examples
    --------
    >>> _fmt(1.234), _fmt(None), _fmt(float("nan"), 1)
    ('1.23', '-', 'nan')
    """
    return "-" if value is None else f"{value:.{digits}f}"


def summary_lines(metrics: dict[str, Any], out_dir: Path | None) -> list[str]:
    """The one-screen summary printed at the end of ``formctl simulate``."""
    from .evaluation.verdict import describe

    m = metrics
    rtf = m["sim_time_s"] / m["wall_time_s"] if m.get("wall_time_s") else float("nan")
    found = m.get("violations") or []
    lines = []
    if found:
        lines.append(f"NOT A GOOD RUN: {len(found)} limit{'s' if len(found) > 1 else ''} broken")
        lines += [f"  - {describe(v)}" for v in found]
        lines.append("")
    lines += [
        f"scenario {m['scenario']}  solver {m['solver']}  exit {m['exit_status']}",
        f"simulated {m['sim_time_s']:.1f} s in {m['wall_time_s']:.2f} s wall "
        f"(real-time factor {rtf:.0f})  min separation {_fmt(m['min_separation_m'])} m",
        "",
        f"{'vehicle':<11}{'roll':>7}{'pitch':>7}{'yaw':>8}   formation error [m]"
        f"{'':<18}altitude error [m]",
        f"{'':<11}{'[deg]':>7}{'[deg]':>7}{'[deg]':>8}   rms  max  straight rms/max  turn max"
        "   rms    max",
    ]
    for name, v in m["vehicles"].items():
        row = (
            f"{name:<11}{_fmt(v['max_abs_roll_deg'], 1):>7}{_fmt(v['max_abs_pitch_deg'], 1):>7}"
            f"{_fmt(v['max_abs_yaw_deg']):>8}"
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
    net = m.get("network")
    if net and not (net["ideal"] and not net["outages"] and not net["switches"]):
        from .output.outputs import network_lines

        lines += ["", *(f"network: {line}" for line in network_lines(net))]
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
    from .evaluation.verdict import exit_code
    from .output.outdir import OutputFolder, default_folder
    from .output.runlog import attach, console_level, log_header
    from .runner import check_work, simulate
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario)
    overrides = _given(args, "solver", "horizon", "formation_mode", "tilt_limit_deg")
    if overrides:
        scenario = scenario.with_overrides(controller=overrides)
    network = _given(args, "loss", "delay", "jitter", "compensation")
    if network:
        scenario = scenario.with_overrides(network=network)
    scenario = _environment(_plant_model(scenario, args), args)
    check_work(scenario, force=args.force)
    out = OutputFolder(args.out or default_folder(scenario.name), overwrite=args.overwrite)
    level = console_level(args.verbose, args.quiet)
    with out:
        with attach(level, out.staging / "run.log") as logger:
            log_header(args.argv, scenario.to_dict())
            bar = None if args.quiet else ProgressBar()
            try:
                result = simulate(scenario, progress=bar, force=args.force)
            finally:
                if bar is not None:
                    bar.close()
            t0 = time.perf_counter()
            result.write(out.staging, figures=not args.no_figures)
            logger.info("outputs written in %.2f s", time.perf_counter() - t0)
        out.commit()
    print("\n".join(summary_lines(result.metrics, out.path)))
    status = result.log.exit_status
    code = exit_code(status, result.metrics["violations"])
    if code == 1:
        print(f"\nformctl: run ended early: {result.log.exit_message}", file=sys.stderr)
    elif code == 130:
        print(
            f"\nformctl: {result.log.exit_message}; the partial run is in {out.path}/",
            file=sys.stderr,
        )
    return code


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
    import solvers

    from .compare import DEFAULT_BACKENDS, compare
    from .evaluation.verdict import EXIT_BAD_INPUT, EXIT_EARLY, EXIT_OK
    from .output.outdir import OutputFolder, safe_name
    from .output.runlog import attach, console_level, log_header
    from .scenario import load_scenario

    if args.problem is not None:
        return _compare_problem(args)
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

    def progress(line: str) -> None:
        if not args.quiet:
            print(line, file=sys.stderr, flush=True)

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


def _compare_problem(args: argparse.Namespace) -> int:
    """``formctl compare --problem FILE``: every backend on a linear MPC problem."""
    import solvers

    from .evaluation.verdict import EXIT_BAD_INPUT, EXIT_OK
    from .output.outdir import OutputFolder, safe_name
    from .qpbench.problem_file import load_problem
    from .qpbench.report import write_benchmark
    from .qpbench.run import BenchmarkSettings, run_benchmark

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

    def progress(line: str) -> None:
        if not args.quiet:
            print(line, file=sys.stderr, flush=True)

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


def _campaign(args: argparse.Namespace) -> int:
    """``formctl campaign FILE --out DIR``: every run of a study, resumable (sims.campaign)."""
    from .campaign import Engine, load_campaign, run_campaign
    from .campaign.execute import require_dependencies
    from .evaluation.verdict import EXIT_INTERRUPTED, EXIT_OK

    spec = load_campaign(args.file)
    require_dependencies()
    if args.scheduler is not None:
        engine = Engine(scheduler=args.scheduler)
    else:
        workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
        if workers < 1:
            print(f"formctl: error: --workers must be >= 1, got {workers}", file=sys.stderr)
            return 2
        engine = Engine(workers=workers)
    bar = None if args.quiet else ProgressBar(unit="run", eta=True)
    try:
        outcome = run_campaign(spec, args.out, engine, progress=bar)
    except KeyboardInterrupt:
        print(
            f"\nformctl: campaign interrupted; the finished runs are kept in {args.out}/runs/, "
            "run the same command again to resume",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    finally:
        if bar is not None:
            bar.close()
    o = outcome
    print(
        f"campaign {spec.name}: {o.total} runs: {o.skipped} already done, {o.flown} flown now "
        f"on {engine.describe()} in {o.wall_time_s:.1f} s; {o.failed} of the table's runs "
        "failed (exit code != 0; see the report)"
    )
    if o.duplicates:
        print(f"  {o.duplicates} combinations coincide with another run and were flown once")
    for rid, why in o.lost.items():
        print(f"  not finished: run {rid}: {why} (rerun the campaign to try again)")
    print(f"results in {o.files['results.parquet']} and {o.files['results.csv']}; "
          f"report {o.files['report.html']}")  # fmt: skip
    return EXIT_OK


def _scenarios(_: argparse.Namespace) -> int:
    from .scenario import available_scenarios, load_scenario

    for name in available_scenarios():
        print(f"{name:<16}{load_scenario(name).description.splitlines()[0]}")
    return 0


def _solvers(_: argparse.Namespace) -> int:
    import solvers

    print("\n".join(solvers.available()))
    return 0


def _common() -> argparse.ArgumentParser:
    """Options every command that runs something takes."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="more messages on the console (-v info, -vv debug)",
    )
    common.add_argument(
        "--quiet", action="store_true", help="no progress, only errors on the console"
    )
    common.add_argument(
        "--debug", action="store_true", help="show the traceback of an error instead of one line"
    )
    return common


def _outputs() -> argparse.ArgumentParser:
    outputs = argparse.ArgumentParser(add_help=False)
    outputs.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing run folder whole (otherwise refused)",
    )
    return outputs


def build_parser() -> argparse.ArgumentParser:
    """The ``formctl`` argument parser (exit codes in its epilog)."""
    # The choices are the schema's own names (set before numpy is imported: above).
    from formctl.leader import FORMATION_MODES

    from .environment.wind import TURBULENCE_LEVELS, WIND_SOURCES
    from .plants.airframe import PLANT_MODELS
    from .plants.rotorpy.vehicles import VEHICLES

    common, outputs = _common(), _outputs()
    fmt = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(
        prog="formctl",
        description="Quadrotor formation control: consensus + MPC.",
        epilog=EXIT_CODES,
        formatter_class=fmt,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser(
        "simulate",
        parents=[common, outputs],
        help="run a scenario in the 6DOF closed loop",
        description="Fly a scenario in the 6DOF closed loop; write metrics, time series, "
        "figures, summary.md and run.log to the output folder.",
        epilog=EXIT_CODES,
        formatter_class=fmt,
    )
    sim.add_argument(
        "--scenario", default="comprehensive", help="shipped scenario name or TOML file path"
    )
    sim.add_argument("--solver", help="QP backend (see `formctl solvers`)")
    sim.add_argument("--horizon", type=int, help="MPC horizon [steps]")
    sim.add_argument("--formation-mode", choices=FORMATION_MODES)
    sim.add_argument(
        "--tilt-limit",
        dest="tilt_limit_deg",
        type=float,
        metavar="DEG",
        help="tilt bound of the horizontal MPC [deg] (controller.tilt_limit_deg; a constrained "
        "--solver such as daqp)",
    )
    sim.add_argument("--out", help="output folder (default: runs/<scenario name, made safe>)")
    sim.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    sim.add_argument(
        "--loss",
        type=float,
        help="network: probability that a message is lost (overrides [network])",
    )
    sim.add_argument(
        "--delay", type=float, help="network: fixed latency [s], rounded up to periods"
    )
    sim.add_argument("--jitter", type=float, help="network: extra uniform latency [s]")
    sim.add_argument(
        "--compensation",
        choices=("none", "shift"),
        help="what followers do with aged messages (network.compensation)",
    )
    sim.add_argument(
        "--wind", type=float, metavar="SPEED", help="steady wind [m/s] (wind.mean, horizontal)"
    )
    sim.add_argument(
        "--wind-direction",
        type=float,
        default=None,
        metavar="DEG",
        help="where --wind blows toward, clockwise from north [deg] (default 0: north)",
    )
    sim.add_argument(
        "--turbulence",
        choices=TURBULENCE_LEVELS,
        help="Dryden turbulence (wind.turbulence); with --wind, gives a scenario without "
        "drag plant.drag = [0.1, 0.1, 0.2] N s/m, through which the wind acts",
    )
    sim.add_argument(
        "--wind-source",
        choices=WIND_SOURCES,
        help="whose wind models make --wind/--turbulence and [wind] (wind.source)",
    )
    sim.add_argument(
        "--mass-scale", type=float, metavar="RATIO", help="true / nominal mass (plant.mass_scale)"
    )
    sim.add_argument(
        "--plant",
        choices=PLANT_MODELS,
        help='whose dynamics fly (plant.model); rotorpy needs pip install "formctl[rotorpy]"; '
        "the controllers are then designed from the vehicle's parameter file",
    )
    sim.add_argument(
        "--vehicle",
        choices=tuple(VEHICLES),
        help="RotorPy vehicle (plant.vehicle; implies --plant rotorpy), default hummingbird",
    )
    sim.add_argument(
        "--force",
        action="store_true",
        help="run a scenario the work estimate refuses (hours of computing, GiB of log)",
    )
    sim.set_defaults(func=_simulate)
    comp = sub.add_parser(
        "compare",
        parents=[common, outputs],
        help="fly one scenario once per QP backend and write a comparison report",
        epilog=EXIT_CODES,
        formatter_class=fmt,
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
    comp.set_defaults(func=_compare)
    camp = sub.add_parser(
        "campaign",
        help="fly every run of a study (grid x random samples x seeds) on Dask, resumable",
        description="Fly every run of a campaign file (docs/campaign.md) on a local process "
        "cluster or an existing Dask cluster; write results.parquet, results.csv and "
        "report.md/report.html to the output folder.  Runs already in DIR/runs/ (same "
        "scenario, same code) are not flown again.  Exit 0 when the campaign ran, even if "
        "some runs failed (they are rows of the table); 2 on a bad campaign file.",
        formatter_class=fmt,
    )
    camp.add_argument("file", help="campaign TOML file")
    camp.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="campaign folder (created, or reused to resume)",
    )
    camp.add_argument("--quiet", action="store_true", help="no progress bar, only the summary")
    camp.add_argument(
        "--debug", action="store_true", help="show the traceback of an error instead of one line"
    )
    where = camp.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local worker processes (default: every core, os.cpu_count())",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="an existing dask.distributed scheduler, e.g. tcp://HOST:8786 (`dask scheduler`)",
    )
    camp.set_defaults(func=_campaign)
    scen = sub.add_parser("scenarios", help="list the shipped scenarios")
    scen.set_defaults(func=_scenarios)
    solv = sub.add_parser("solvers", help="list the installed QP backends")
    solv.set_defaults(func=_solvers)
    check = sub.add_parser("check", help="recompute the paper's reproducible numbers")
    check.set_defaults(func=_check)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``formctl`` command; returns the exit code (:data:`EXIT_CODES`)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        args = build_parser().parse_args(argv)
        args.argv = argv
        return int(args.func(args))
    except KeyboardInterrupt:
        if debug:
            raise
        print("\nformctl: interrupted; no output folder was written or changed", file=sys.stderr)
        return 130
    except SystemExit:
        raise  # argparse: --help (0) and usage errors (2), already printed
    except Exception as exc:
        if debug:
            raise
        from .evaluation.verdict import exit_code_of

        code, line = exit_code_of(exc)
        print(line, file=sys.stderr)
        return code


if __name__ == "__main__":
    sys.exit(main())
