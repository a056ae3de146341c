"""``formctl solvers``: list the installed QP backends."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_parser", "run"]


def run(_: argparse.Namespace) -> int:
    """``formctl solvers``: list the installed QP backends.

    Parameters
    ----------
    _ : argparse.Namespace
        The parsed command line (unused).

    Returns
    -------
    int
        0.
    """
    import solvers

    print("\n".join(solvers.available()))
    return 0


def add_parser(sub: Any) -> None:
    """Add the ``solvers`` subcommand.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``formctl`` parser's subcommands (``add_subparsers()``).
    """
    sub.add_parser("solvers", help="list the installed QP backends").set_defaults(func=run)
