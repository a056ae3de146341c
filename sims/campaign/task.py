"""One run of a campaign, as a worker flies it: a resolved scenario in, one outcome out.

:func:`fly` is the function the workers execute (locally or on a cluster).
It never raises for a run that fails: a scenario the controllers cannot be
built from, a solver that is not installed, a run that crashes, each gives an
outcome with its exit code (the command line's mapping,
:func:`sims.evaluation.verdict.exit_code_of`: 2 for a scenario or build error, 1 for a run
failure) and its one-line error, and the campaign goes on.  It raises only
when it must not run at all: a worker whose code differs from the campaign's
(:class:`CodeVersionError`), so that no result of other code is ever stored.

The outcome holds no timing or host that a result could depend on: a run
depends only on its scenario (every random draw comes from its seed,
:meth:`~sims.scenario.Scenario.rng`), so any worker gives the same numbers.
"""

from __future__ import annotations

import logging
import math
import socket
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from solvers.exceptions import FormctlError

from .version import code_version

__all__ = ["SKIPPED_METRICS", "CodeVersionError", "RunTask", "flatten", "fly"]

#: Metric groups left out of the table: settings echoed back, not outcomes.
SKIPPED_METRICS = ("meta.", "limits.", "segments.rule.")


class CodeVersionError(FormctlError, RuntimeError):
    """A worker runs other code than the campaign (results would mix code versions)."""


@dataclass(frozen=True)
class RunTask:
    """What a worker needs to fly one run.

    Parameters
    ----------
    run_id : str
        The run's id (:func:`~sims.campaign.runs.run_id`).
    code_version : str
        The campaign's (:func:`sims.campaign.version.code_version`); the worker checks its own.
    scenario : dict
        The resolved scenario (``Scenario.to_dict()``).
    """

    run_id: str
    code_version: str
    scenario: dict[str, Any]


def flatten(metrics: Mapping[str, Any], prefix: str = "metrics.") -> dict[str, Any]:
    """The scalar leaves of a metrics tree as ``{dotted name: value}`` (numbers, bools, None).

    Strings and lists (violations, corners, labels) are left out, and so are
    :data:`SKIPPED_METRICS`.

    Parameters
    ----------
    metrics : mapping
        A run's :func:`~sims.evaluation.metrics.compute_metrics` (or a subtree).
    prefix : str, default "metrics."
        Prefixed to every name.

    Returns
    -------
    dict

    Examples
    --------
    >>> flatten({"a": 1, "b": {"c": 2.5, "d": [1], "e": "x"}, "meta": {"seed": 0}})
    {'metrics.a': 1, 'metrics.b.c': 2.5}
    """
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        inner = name.removeprefix("metrics.")
        if any((inner + ".").startswith(s) for s in SKIPPED_METRICS):
            continue
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        elif value is None or isinstance(value, (bool, int, float)):
            out[name] = value
    return out


def headline(metrics: Mapping[str, Any]) -> dict[str, float | None]:
    """The campaign's summary numbers of one run (``docs/campaign.md``).

    ``formation_rms_m``: RMS over the followers of their formation-error RMS
    [m]; ``formation_max_m``: the largest formation error of any follower [m];
    ``max_tilt_deg``: the largest ``|roll|`` or ``|pitch|`` of any vehicle [deg].
    """
    vehicles = metrics.get("vehicles") or {}
    rms, peak, tilt = [], [], []
    for v in vehicles.values():
        f = v.get("formation_error_m") or {}
        if f.get("rms") is not None:
            rms.append(f["rms"])
        if f.get("max") is not None:
            peak.append(f["max"])
        angles = [
            a for a in (v.get("max_abs_roll_deg"), v.get("max_abs_pitch_deg")) if a is not None
        ]
        tilt += angles
    return {
        "formation_rms_m": math.sqrt(sum(r * r for r in rms) / len(rms)) if rms else None,
        "formation_max_m": max(peak) if peak else None,
        "max_tilt_deg": max(tilt) if tilt else None,
    }


@contextmanager
def _quiet() -> Iterator[None]:
    """The run's log messages (violations, info) held back: the outcome carries them."""
    log = logging.getLogger("formctl")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)


def fly(task: RunTask) -> dict[str, Any]:
    """Fly one run (on a worker).

    Parameters
    ----------
    task : RunTask
        The run.

    Returns
    -------
    dict
        The outcome, flat: :data:`sims.campaign.results.OUTCOME`, the headline
        numbers, the metrics (:func:`flatten`), ``wall_time_s`` and ``host``.
        A run that raised is an outcome too (its exit code and error).

    Raises
    ------
    CodeVersionError
        This worker's code is not the campaign's.
    """
    mine = code_version()
    if mine != task.code_version:
        raise CodeVersionError(
            f"worker {socket.gethostname()} runs formctl {mine}, the campaign "
            f"{task.code_version}; install the same code on every worker"
        )
    from ..evaluation.verdict import exit_code, exit_code_of, one_line
    from ..runner import simulate
    from ..scenario import Scenario

    t0 = time.perf_counter()
    outcome: dict[str, Any] = {"host": socket.gethostname()}
    try:
        with _quiet():
            scenario = Scenario.from_dict(task.scenario, source=f"run {task.run_id}")
            result = simulate(scenario)
    except Exception as exc:  # a failed run is data: recorded, and the campaign goes on
        code, _ = exit_code_of(exc)
        outcome.update(
            exit_code=code,
            status="error",
            violations=0,
            violation_kinds="",
            error=f"{type(exc).__name__}: {one_line(exc)}",
        )
    else:
        m = result.metrics
        found = m.get("violations") or []
        outcome.update(
            exit_code=exit_code(result.log.exit_status, found),
            status=result.log.exit_status.value,
            violations=len(found),
            violation_kinds=",".join(sorted({v["kind"] for v in found})),
            error="" if result.log.exit_status.value == "completed" else result.log.exit_message,
            **headline(m),
            **flatten(m),
        )
    outcome["wall_time_s"] = time.perf_counter() - t0
    return outcome
