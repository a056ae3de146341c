"""Where a campaign's runs fly: Dask, on a local process cluster or an existing one.

There is one code path: every run is a ``dask.distributed`` task
(:func:`sims.campaign.task.fly`).  Without a scheduler address, a
``LocalCluster`` of ``workers`` processes with one thread each is started
for the campaign and stopped after it (one process per core: a run is
single-threaded numpy, and processes do not share the interpreter lock);
with one, the tasks go to that cluster (``dask scheduler`` and ``dask
worker``, README), whose workers need the same formctl installed.

Each task is keyed by its run id (``formctl-run-<id>``), so the scheduler
holds each run once, and is submitted with ``retries``: a task that raised
(e.g. an import error on a worker) is tried again elsewhere.  A worker that
dies takes its running task with it; the scheduler then gives the task to
another worker (up to ``distributed.scheduler.allowed-failures`` deaths per
task, 3 by default), and its one result comes back once.  A task that still
fails is reported to ``on_lost`` and not stored, so a rerun tries it again.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from solvers.exceptions import FormctlError

from ..evaluation.verdict import one_line
from .task import RunTask, fly

__all__ = ["DEFAULT_RETRIES", "Engine", "MissingDependencyError", "SchedulerError", "execute"]

#: Retries of a task that raised (a failed *run* does not raise; it is an outcome).
DEFAULT_RETRIES = 2
#: How long to wait for a scheduler to answer [s].
CONNECT_TIMEOUT_S = 10

INSTALL_HINT = "pip install 'formctl[campaign]' (dask[distributed], pyarrow)"


class MissingDependencyError(FormctlError, ImportError):
    """Dask or pyarrow is not installed; the message says how to install them."""


class SchedulerError(FormctlError, OSError):
    """The scheduler given cannot be reached."""


def require_dependencies() -> None:
    """Raise :class:`MissingDependencyError` unless dask.distributed and pyarrow import."""
    for module in ("distributed", "pyarrow"):
        try:
            __import__(module)
        except ImportError as exc:
            raise MissingDependencyError(
                f"formctl campaign needs {module}, which is not installed ({exc}); {INSTALL_HINT}"
            ) from None


@dataclass(frozen=True)
class Engine:
    """Where the runs fly.

    Parameters
    ----------
    workers : int, optional
        Processes of a local cluster, >= 1.
    scheduler : str, optional
        Address of an existing ``dask.distributed`` scheduler (``tcp://host:8786``).
        Exactly one of ``workers`` and ``scheduler``.
    retries : int, default :data:`DEFAULT_RETRIES`
        Retries of a task that raised, >= 0.

    Raises
    ------
    ValueError
        If not exactly one of ``workers`` and ``scheduler`` is given, or a
        value is out of range.
    """

    workers: int | None = None
    scheduler: str | None = None
    retries: int = DEFAULT_RETRIES

    def __post_init__(self) -> None:
        if (self.workers is None) == (self.scheduler is None):
            raise ValueError("give exactly one of workers and scheduler")
        if self.workers is not None and (
            isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1
        ):
            raise ValueError(f"workers must be an integer >= 1, got {self.workers!r}")
        if self.scheduler is not None and (
            not isinstance(self.scheduler, str) or not self.scheduler.strip()
        ):
            raise ValueError(f"scheduler must be an address such as tcp://host:8786, got "
                             f"{self.scheduler!r}")  # fmt: skip
        if isinstance(self.retries, bool) or not isinstance(self.retries, int) or self.retries < 0:
            raise ValueError(f"retries must be an integer >= 0, got {self.retries!r}")

    def describe(self) -> str:
        """Where, in words (for the summary).

        Returns
        -------
        str
            ``"4 local worker processes"`` or ``"the cluster at <address>"``.
        """
        if self.scheduler is not None:
            return f"the cluster at {self.scheduler}"
        return f"{self.workers} local worker process{'es' if self.workers != 1 else ''}"


@contextmanager
def client(engine: Engine) -> Iterator[Any]:
    """A ``distributed.Client`` for ``engine``, closed (and a local cluster stopped) after."""
    require_dependencies()
    from distributed import Client, LocalCluster

    if engine.scheduler is not None:
        try:
            c = Client(engine.scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError) as exc:
            raise SchedulerError(
                f"cannot reach the scheduler at {engine.scheduler} within "
                f"{CONNECT_TIMEOUT_S} s ({exc}); is `dask scheduler` running there?"
            ) from None
        with c:
            yield c
        return
    with (
        LocalCluster(
            n_workers=engine.workers,
            threads_per_worker=1,
            processes=True,
            # Any free port: the scheduler's HTTP routes bind it even without a dashboard,
            # and 8787 may be another cluster's (Dask then warns and moves).
            dashboard_address="127.0.0.1:0",
            # Every failure that matters comes back through the futures (on_lost); what
            # is left are shutdown races (a heartbeat to a scheduler that just closed,
            # results forgotten on Ctrl-C) logged as errors with tracebacks.
            silence_logs=logging.CRITICAL,
        ) as cluster,
        Client(cluster) as c,
    ):
        yield c


def _lost_reason(exc: BaseException | None) -> str:
    return "unknown error" if exc is None else f"{type(exc).__name__}: {one_line(exc)}"


def execute(
    tasks: Sequence[RunTask],
    engine: Engine,
    on_done: Callable[[RunTask, dict[str, Any]], None],
    on_lost: Callable[[RunTask, str], None],
) -> None:
    """Fly ``tasks`` on ``engine``; each outcome to ``on_done`` as it arrives, in any order.

    A task that could not be completed (it raised past its retries, its
    workers kept dying, the scheduler went away) goes to ``on_lost`` with a
    one-line reason.  ``on_done`` runs on this machine, so it may write files.

    Parameters
    ----------
    tasks : sequence of RunTask
        The runs to fly.
    engine : Engine
        Where.
    on_done : callable
        ``on_done(task, outcome)`` with the task's
        :func:`~sims.campaign.task.fly` outcome.
    on_lost : callable
        ``on_lost(task, reason)`` for a task that could not be completed.
    """
    if not tasks:
        return
    from distributed import as_completed

    with client(engine) as c:
        futures = {
            c.submit(fly, t, key=f"formctl-run-{t.run_id}", retries=engine.retries): t
            for t in tasks
        }
        for future in as_completed(list(futures)):
            task = futures[future]
            if future.status == "finished":
                on_done(task, future.result())
            elif future.status == "cancelled":
                on_lost(task, "cancelled (the scheduler or the connection to it was lost)")
            else:
                on_lost(task, _lost_reason(future.exception()))
            future.release()
