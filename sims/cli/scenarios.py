"""``formctl scenarios``: list the shipped scenarios."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_parser", "run"]


def run(_: argparse.Namespace) -> int:
    """``formctl scenarios``: list the shipped scenarios.

    Parameters
    ----------
    _ : argparse.Namespace
        The parsed command line (unused).

    Returns
    -------
    int
        0.
    """
    from ..scenario import available_scenarios, load_scenario

    for name in available_scenarios():
        print(f"{name:<16}{load_scenario(name).description.splitlines()[0]}")
    return 0


def add_parser(sub: Any) -> None:
    """Add the ``scenarios`` subcommand.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``formctl`` parser's subcommands (``add_subparsers()``).
    """
    sub.add_parser("scenarios", help="list the shipped scenarios").set_defaults(func=run)
