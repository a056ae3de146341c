"""``formctl scenarios``: list the shipped scenarios."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_parser", "run"]


def run(_: argparse.Namespace) -> int:
    """``formctl scenarios``: list the shipped scenarios; the exit code."""
    from ..scenario import available_scenarios, load_scenario

    for name in available_scenarios():
        print(f"{name:<16}{load_scenario(name).description.splitlines()[0]}")
    return 0


def add_parser(sub: Any) -> None:
    """The ``scenarios`` subcommand of ``sub``."""
    sub.add_parser("scenarios", help="list the shipped scenarios").set_defaults(func=run)
