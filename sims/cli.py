"""The ``formctl`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

__all__ = ["main"]


def _check(_: argparse.Namespace) -> int:
    from .paper_check import run_checks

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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="formctl", description="Quadrotor formation control: consensus + MPC."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    check = sub.add_parser("check", help="recompute the paper's reproducible numbers")
    check.set_defaults(func=_check)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``formctl`` command."""
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
