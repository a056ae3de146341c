"""The ``formctl`` command line.

Usage::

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

One module per command (:mod:`~sims.cli.simulate`, :mod:`~sims.cli.compare`,
:mod:`~sims.cli.campaign`, :mod:`~sims.cli.scenarios`,
:mod:`~sims.cli.solvers`, :mod:`~sims.cli.check`), each with its
``add_parser`` and ``run``; :mod:`~sims.cli.common` holds what they share.
Importing the package imports no NumPy: :func:`main` sets
``OPENBLAS_NUM_THREADS`` first, before a command imports the library (an
application that imports the library sets its own environment).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from . import campaign, check, compare, scenarios, simulate, solvers
from .common import EXIT_CODES, common_options, output_options, report_error

__all__ = ["EXIT_CODES", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The ``formctl`` argument parser, one subcommand per module (exit codes in its epilog).

    Returns
    -------
    argparse.ArgumentParser
    """
    common, outputs = common_options(), output_options()
    parser = argparse.ArgumentParser(
        prog="formctl",
        description="Quadrotor formation control: consensus + MPC.",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    simulate.add_parser(sub, common, outputs)
    compare.add_parser(sub, common, outputs)
    campaign.add_parser(sub)
    scenarios.add_parser(sub)
    solvers.add_parser(sub)
    check.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``formctl`` command.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after ``formctl`` (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code (:data:`EXIT_CODES`).
    """
    # Small matrices everywhere: BLAS threads only contend for the cores.  Set
    # before the command imports numpy; a user's explicit setting wins.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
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
        return report_error(exc)
