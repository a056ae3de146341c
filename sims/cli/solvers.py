"""``formctl solvers``: list the installed QP backends."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_parser", "run"]


def run(_: argparse.Namespace) -> int:
    """``formctl solvers``: list the installed QP backends; the exit code."""
    import solvers

    print("\n".join(solvers.available()))
    return 0


def add_parser(sub: Any) -> None:
    """The ``solvers`` subcommand of ``sub``."""
    sub.add_parser("solvers", help="list the installed QP backends").set_defaults(func=run)
