"""``formctl simulate``: fly a scenario in the 6DOF closed loop and write its output folder."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from .common import EXIT_CODES, ProgressBar, fmt, given

__all__ = [
    "QUICK_DRAG",
    "add_parser",
    "apply_environment_options",
    "apply_plant_options",
    "run",
    "summary_lines",
]


#: Drag [N s/m] that ``--wind``/``--turbulence`` give a scenario with none (wind acts through it).
QUICK_DRAG = (0.1, 0.1, 0.2)


def apply_plant_options(scenario: Any, args: argparse.Namespace) -> Any:
    """Apply ``--plant`` and ``--vehicle`` as overrides.

    Parameters
    ----------
    scenario : sims.scenario.Scenario
        The scenario.
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    sims.scenario.Scenario
        ``scenario`` with the options as overrides.

    Raises
    ------
    SystemExit
        For ``--vehicle`` with ``--plant formctl`` (a usage error).
    PlantNotAvailableError
        When RotorPy is needed and not installed (exit 2, with the install hint).
    """
    plant = given(args, "plant", "vehicle")
    if "plant" in plant:
        plant["model"] = plant.pop("plant")
    if plant.get("model") == "formctl" and "vehicle" in plant:
        raise SystemExit("formctl simulate: error: --vehicle needs --plant rotorpy")
    if "vehicle" in plant and scenario.plant.model != "rotorpy":
        plant.setdefault("model", "rotorpy")
    if plant:
        scenario = scenario.with_overrides(plant=plant)
    if scenario.plant.model == "rotorpy" or scenario.wind.source == "rotorpy":
        from ..plants.rotorpy.vehicles import require_rotorpy

        require_rotorpy()  # before any folder is made: exit 2 with the install hint
    return scenario


def apply_environment_options(scenario: Any, args: argparse.Namespace) -> Any:
    """Apply the wind options and ``--mass-scale``.

    The wind options are ``--wind``, ``--wind-direction``, ``--turbulence``
    and ``--wind-source``; a wind on a plant without drag adds the quick drag
    coefficients (:data:`QUICK_DRAG`), so that the wind acts.

    Parameters
    ----------
    scenario : sims.scenario.Scenario
        The scenario.
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    sims.scenario.Scenario
        ``scenario`` with the options as overrides.

    Raises
    ------
    SystemExit
        For ``--wind-direction`` without ``--wind`` (a usage error).
    """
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


def summary_lines(metrics: dict[str, Any], out_dir: Path | None) -> list[str]:
    """The one-screen summary printed at the end of ``formctl simulate``.

    Parameters
    ----------
    metrics : dict
        The run's :func:`~sims.evaluation.metrics.compute_metrics`.
    out_dir : pathlib.Path or None
        The run's folder (``None``: no line about the outputs).

    Returns
    -------
    list of str
        The lines.
    """
    from ..evaluation.verdict import describe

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
        f"(real-time factor {rtf:.0f})  min separation {fmt(m['min_separation_m'])} m",
        "",
        f"{'vehicle':<11}{'roll':>7}{'pitch':>7}{'yaw':>8}   formation error [m]"
        f"{'':<18}altitude error [m]",
        f"{'':<11}{'[deg]':>7}{'[deg]':>7}{'[deg]':>8}   rms  max  straight rms/max  turn max"
        "   rms    max",
    ]
    for name, v in m["vehicles"].items():
        row = (
            f"{name:<11}{fmt(v['max_abs_roll_deg'], 1):>7}{fmt(v['max_abs_pitch_deg'], 1):>7}"
            f"{fmt(v['max_abs_yaw_deg']):>8}"
        )
        f = v.get("formation_error_m")
        if f:
            a = v["altitude_error_m"]
            row += (
                f"   {fmt(f['rms'])} {fmt(f['max'])}   {fmt(f['rms_straight'])}/"
                f"{fmt(f['max_straight'])}      {fmt(f['max_turn'])}"
                f"    {fmt(a['rms'], 3)}  {fmt(a['max'], 3)}"
            )
        lines.append(row)
    net = m.get("network")
    if net and not (net["ideal"] and not net["outages"] and not net["switches"]):
        from ..output.outputs import network_lines

        lines += ["", *(f"network: {line}" for line in network_lines(net))]
    st = m["solver_stats"]
    fb = st["fallbacks"]
    fallbacks = fb["count"] if isinstance(fb, dict) else fb
    lines += [
        "",
        f"horizontal QP solves: {st.get('n_solves', '?')}, median {fmt(st['median_us'], 1)} us, "
        f"p90 {fmt(st['p90_us'], 1)} us, max {fmt(st['max_us'], 1)} us, "
        f"fallbacks {fallbacks}",
    ]
    if out_dir is not None:
        lines.append(f"outputs in {out_dir}/ (metrics.json, timeseries.csv, summary.md, figures)")
    return lines


def run(args: argparse.Namespace) -> int:
    """``formctl simulate``: fly a scenario, write its folder, print the summary.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit code (:data:`sims.cli.EXIT_CODES`).
    """
    from ..evaluation.verdict import exit_code
    from ..output.outdir import OutputFolder, default_folder
    from ..output.runlog import attach, console_level, log_header
    from ..runner import simulate
    from ..scenario import load_scenario
    from ..scenario.work import check_work

    scenario = load_scenario(args.scenario)
    overrides = given(args, "solver", "horizon", "formation_mode", "tilt_limit_deg")
    if overrides:
        scenario = scenario.with_overrides(controller=overrides)
    network = given(args, "loss", "delay", "jitter", "compensation")
    if network:
        scenario = scenario.with_overrides(network=network)
    scenario = apply_environment_options(apply_plant_options(scenario, args), args)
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


def add_parser(
    sub: Any, common: argparse.ArgumentParser, outputs: argparse.ArgumentParser
) -> None:
    """Add the ``simulate`` subcommand (its choices are the schema's own names).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``formctl`` parser's subcommands (``add_subparsers()``).
    common : argparse.ArgumentParser
        The shared options (:func:`~sims.cli.common.common_options`).
    outputs : argparse.ArgumentParser
        ``--overwrite`` (:func:`~sims.cli.common.output_options`).
    """
    from formctl.leader import FORMATION_MODES

    from ..environment.wind import TURBULENCE_LEVELS, WIND_SOURCES
    from ..plants.airframe import PLANT_MODELS
    from ..plants.rotorpy.vehicles import VEHICLES

    formatter = argparse.RawDescriptionHelpFormatter
    sim = sub.add_parser(
        "simulate",
        parents=[common, outputs],
        help="run a scenario in the 6DOF closed loop",
        description="Fly a scenario in the 6DOF closed loop; write metrics, time series, "
        "figures, summary.md and run.log to the output folder.",
        epilog=EXIT_CODES,
        formatter_class=formatter,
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
    sim.set_defaults(func=run)
