"""``formctl check``: recompute the paper's reproducible numbers."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_parser", "run"]


def run(_: argparse.Namespace) -> int:
    """``formctl check``: recompute the paper's reproducible numbers.

    Parameters
    ----------
    _ : argparse.Namespace
        The parsed command line (unused).

    Returns
    -------
    int
        0 when every check holds, 1 otherwise.
    """
    from ..evaluation.paper_check import run_checks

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


def add_parser(sub: Any) -> None:
    """Add the ``check`` subcommand.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``formctl`` parser's subcommands (``add_subparsers()``).
    """
    check = sub.add_parser("check", help="recompute the paper's reproducible numbers")
    check.set_defaults(func=run)
