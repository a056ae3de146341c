"""``formctl campaign``: every run of a study, on Dask, resumable (:mod:`sims.campaign`)."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from .common import ProgressBar

__all__ = ["add_parser", "run"]


def run(args: argparse.Namespace) -> int:
    """``formctl campaign FILE --out DIR``: every run of a study, resumable (:mod:`sims.campaign`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit code (:data:`sims.cli.EXIT_CODES`).
    """
    from ..campaign import Engine, load_campaign, run_campaign
    from ..campaign.execute import require_dependencies
    from ..evaluation.verdict import EXIT_INTERRUPTED, EXIT_OK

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


def add_parser(sub: Any) -> None:
    """Add the ``campaign`` subcommand (its own options: no ``-v``, no ``--overwrite``).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``formctl`` parser's subcommands (``add_subparsers()``).
    """
    formatter = argparse.RawDescriptionHelpFormatter
    camp = sub.add_parser(
        "campaign",
        help="fly every run of a study (grid x random samples x seeds) on Dask, resumable",
        description="Fly every run of a campaign file (docs/campaign.md) on a local process "
        "cluster or an existing Dask cluster; write results.parquet, results.csv and "
        "report.md/report.html to the output folder.  Runs already in DIR/runs/ (same "
        "scenario, same code) are not flown again.  Exit 0 when the campaign ran, even if "
        "some runs failed (they are rows of the table); 2 on a bad campaign file.",
        formatter_class=formatter,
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
    camp.set_defaults(func=run)
