"""What every ``formctl`` command shares: exit codes, option groups, progress, errors.

The exit codes' text (:data:`EXIT_CODES`), the option groups
(:func:`common_options`, :func:`output_options`), the progress bar and
lines, and :func:`report_error`: an error that stopped a command as one line.

Nothing here imports NumPy (or anything that does) at the top: the command
line's entry (:func:`sims.cli.main`) sets ``OPENBLAS_NUM_THREADS`` before
the first command module imports it.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import Any

__all__ = [
    "EXIT_CODES",
    "ProgressBar",
    "common_options",
    "fmt",
    "given",
    "line_progress",
    "output_options",
    "report_error",
]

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


def given(args: argparse.Namespace, *names: str) -> dict[str, Any]:
    """The options among ``names`` that were given on the command line.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    *names : str
        Option destinations (``"solver"``, ``"horizon"``).

    Returns
    -------
    dict
        Name -> value, for the options that are not ``None``.
    """
    return {n: getattr(args, n) for n in names if getattr(args, n) is not None}


def fmt(value: Any, digits: int = 2) -> str:
    """A number with ``digits`` decimals, ``-`` for a missing one.

    Parameters
    ----------
    value : float or None
        The number.
    digits : int, default 2
        Decimals.

    Returns
    -------
    str

    Examples
    --------
    >>> fmt(1.234), fmt(None), fmt(float("nan"), 1)
    ('1.23', '-', 'nan')
    """
    return "-" if value is None else f"{value:.{digits}f}"


def line_progress(quiet: bool) -> Callable[[str], None]:
    """A progress callback printing each line on standard error, silent with ``quiet``.

    Parameters
    ----------
    quiet : bool
        Print nothing.

    Returns
    -------
    callable
        ``progress(line)``.
    """

    def progress(line: str) -> None:
        if not quiet:
            print(line, file=sys.stderr, flush=True)

    return progress


def report_error(exc: BaseException) -> int:
    """Print an error that stopped a command as one line, on standard error.

    The mapping is the verdict's (:func:`sims.evaluation.verdict.exit_code_of`),
    shared with the campaign's workers.

    Parameters
    ----------
    exc : BaseException
        The error.

    Returns
    -------
    int
        The exit code.
    """
    from ..evaluation.verdict import exit_code_of

    code, line = exit_code_of(exc)
    print(line, file=sys.stderr)
    return code


class ProgressBar:
    """A one-line text progress bar on a stream (no dependency).

    Call it as ``bar(k, k_max)`` after each of ``k_max`` items; on a stream
    that is not a terminal (a log file) it writes one line per 10 %.

    Parameters
    ----------
    stream : file-like, optional
        Where to write (default ``sys.stderr``).
    width : int, default 30
        Characters of the bar.
    unit : str, default "step"
        What is counted (``"step"``, ``"run"``).
    eta : bool, default False
        Also say how long the rest should take, from the pace since the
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
        """End the bar's line (on a terminal)."""
        if self.interactive:
            self.stream.write("\n")
            self.stream.flush()


def common_options() -> argparse.ArgumentParser:
    """Options every command that runs something takes: ``-v``, ``--quiet``, ``--debug``.

    Returns
    -------
    argparse.ArgumentParser
        A parent parser (``add_help=False``).
    """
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


def output_options() -> argparse.ArgumentParser:
    """``--overwrite``, for the commands that write a run folder.

    Returns
    -------
    argparse.ArgumentParser
        A parent parser (``add_help=False``).
    """
    outputs = argparse.ArgumentParser(add_help=False)
    outputs.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing run folder whole (otherwise refused)",
    )
    return outputs
