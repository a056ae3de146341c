"""``run.log`` and the console: the ``formctl`` logger's handlers, set up by the CLI.

The library logs through :mod:`logging` under the ``formctl`` logger
(``formctl.sims.runner``, ...) and never configures it: an application that
imports formctl decides where its messages go.  The command line attaches
two handlers for the length of one command (:func:`attach`):

- the console (standard error): warnings and errors by default, info with
  ``-v``, debug with ``-vv``, errors only with ``--quiet``;
- ``run.log`` in the output folder: everything from info up, with times,
  starting with the versions of Python and every dependency and the
  settings of the run (:func:`log_header`).

Python warnings (``warnings.warn``) are routed to the same handlers.
"""

from __future__ import annotations

import logging
import platform
import sys
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["LOGGER", "attach", "console_level", "log_header", "versions"]

#: The root of the project's loggers.
LOGGER = "formctl"
#: Distributions whose versions head every ``run.log``.
_DISTRIBUTIONS = (
    "formctl",
    "numpy",
    "scipy",
    "control",
    "osqp",
    "daqp",
    "qpsolvers",
    "casadi",
    "matplotlib",
)


def console_level(verbose: int = 0, quiet: bool = False) -> int:
    """The console's level for ``-v`` given ``verbose`` times, or ``--quiet``.

    Parameters
    ----------
    verbose : int, default 0
        How many times ``-v`` was given.
    quiet : bool, default False
        ``--quiet``: errors only.

    Returns
    -------
    int
        A :mod:`logging` level.

    Examples
    --------
    >>> console_level(), console_level(1), console_level(2), console_level(quiet=True)
    (30, 20, 10, 40)
    """
    if quiet:
        return logging.ERROR
    return {0: logging.WARNING, 1: logging.INFO}.get(verbose, logging.DEBUG)


def versions() -> dict[str, str]:
    """Python's version and each dependency's.

    Returns
    -------
    dict of str to str
        ``python``, ``platform``, then each distribution's version
        (``"not installed"`` if absent).
    """
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for name in _DISTRIBUTIONS:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def log_header(command: Sequence[str], settings: Mapping[str, Any] | None = None) -> None:
    """Log the command line, the versions and the run's settings (as TOML).

    Parameters
    ----------
    command : sequence of str
        The command line's arguments after ``formctl``.
    settings : mapping, optional
        The run's settings (a scenario's :meth:`~sims.scenario.Scenario.to_dict`).
    """
    log = logging.getLogger(LOGGER)
    log.info("command: formctl %s", " ".join(command))
    log.info("versions: %s", ", ".join(f"{k} {v}" for k, v in versions().items()))
    if settings is not None:
        from ..scenario.files import dumps

        log.info("settings of the run:\n%s", dumps(_plain(settings)).rstrip())


def _plain(value: Any) -> Any:
    """``to_dict`` output with ``None`` (no TOML form) dropped."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value if v is not None]
    return value


class _Console(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        level = "" if record.levelno < logging.WARNING else f"{record.levelname.lower()}: "
        return f"formctl: {level}{record.getMessage()}"


@contextmanager
def attach(
    level: int = logging.WARNING, file: Path | None = None, stream: Any = None
) -> Iterator[logging.Logger]:
    """The ``formctl`` logger with a console handler (and ``run.log``), for one command.

    Parameters
    ----------
    level : int
        The console's level (:func:`console_level`).
    file : Path, optional
        ``run.log``: opened now, written from info up, closed on exit.
    stream : file-like, optional
        The console (default ``sys.stderr``, looked up when called).
    """
    log = logging.getLogger(LOGGER)
    warnings_log = logging.getLogger("py.warnings")
    handlers: list[logging.Handler] = []
    console = logging.StreamHandler(stream if stream is not None else sys.stderr)
    console.setLevel(level)
    console.setFormatter(_Console())
    handlers.append(console)
    if file is not None:
        to_file = logging.FileHandler(file, encoding="utf-8")
        to_file.setLevel(logging.INFO)
        to_file.setFormatter(
            logging.Formatter("%(asctime)s %(levelname)-7s %(name)s: %(message)s")
        )
        handlers.append(to_file)
    saved = log.level, log.propagate, warnings_log.propagate
    log.setLevel(min(level, logging.INFO if file is not None else level))
    log.propagate = False
    warnings_log.propagate = False
    logging.captureWarnings(True)
    for h in handlers:
        log.addHandler(h)
        warnings_log.addHandler(h)
    try:
        yield log
    finally:
        for h in handlers:
            log.removeHandler(h)
            warnings_log.removeHandler(h)
            h.close()
        logging.captureWarnings(False)
        log.level, log.propagate, warnings_log.propagate = saved
