"""The samples of a run: which logged steps count, and runs of them.

:func:`check_log` checks a log's shapes once; :func:`valid_rows` is the mask
of the steps where every vehicle's state is finite (the only steps any
metric is computed on, so a run that ended on a NaN still yields metrics);
:func:`intervals` and :func:`index_runs` turn a mask into runs of steps.
Every module of :mod:`sims.evaluation` builds on them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from formctl.exceptions import DimensionError
from solvers.validation import as_array

from ..log import SimulationLog

__all__ = ["TIME_EPS", "check_log", "check_rule", "index_runs", "intervals", "valid_rows"]

#: Time tolerance [s] when a window edge falls on a sample: far below any
#: control period, far above the round-off of ``k * dt``.
TIME_EPS = 1e-9


def check_log(log: Any) -> SimulationLog:
    """Check that ``log`` is a :class:`~sims.log.SimulationLog` of consistent shapes.

    Parameters
    ----------
    log : object
        The log to check.

    Returns
    -------
    SimulationLog
        ``log`` itself.

    Raises
    ------
    TypeError
        If ``log`` is not a :class:`~sims.log.SimulationLog`.
    DimensionError
        If an array field does not have the shape the log's docstring gives
        (``states`` (K, V, 12), ``t`` (K,), ``controls`` (K, V, 4),
        ``desired`` (K, V - 1, 3), ``offsets`` (V - 1, 2)) or ``vehicle_names``
        does not name V vehicles.
    NonFiniteError
        If ``offsets`` holds NaN or inf.
    """
    if not isinstance(log, SimulationLog):
        raise TypeError(f"log must be a SimulationLog, got {type(log).__name__}")
    states = as_array("log.states", log.states, shape=(None, None, 12), finite=False)
    k, v = states.shape[:2]
    if v < 1:
        raise DimensionError(f"log.states must hold at least the leader, got shape {states.shape}")
    as_array("log.t", log.t, shape=(k,), finite=False)
    as_array("log.controls", log.controls, shape=(k, v, 4), finite=False)
    as_array("log.desired", log.desired, shape=(k, v - 1, 3), finite=False)
    as_array("log.offsets", log.offsets, shape=(v - 1, 2))
    if len(log.vehicle_names) != v:
        raise DimensionError(
            f"log.vehicle_names must name the {v} vehicles of log.states, "
            f"got {len(log.vehicle_names)} names"
        )
    return log


def valid_rows(log: SimulationLog) -> np.ndarray:
    """The control steps where every vehicle's state is finite.

    Parameters
    ----------
    log : SimulationLog
        The run.

    Returns
    -------
    numpy.ndarray of bool, shape (K,)

    Raises
    ------
    TypeError, DimensionError
        If ``log`` is not a :class:`~sims.log.SimulationLog` with consistent shapes.
    """
    log = check_log(log)
    states = np.asarray(log.states, dtype=float)
    return np.isfinite(states).all(axis=(1, 2))


def intervals(t: Any, mask: Any) -> list[tuple[float, float]]:
    """Runs of ``True`` in ``mask`` as time intervals.

    Parameters
    ----------
    t : array_like, shape (K,)
        Sample times [s].
    mask : array_like of bool, shape (K,)
        The samples to group.

    Returns
    -------
    list of (float, float)
        ``(t_first, t_last)`` [s] of each run, in order.

    Raises
    ------
    DimensionError
        If ``mask`` does not have the shape of ``t``.

    Examples
    --------
    >>> intervals([0.0, 1.0, 2.0, 3.0], [True, False, True, True])
    [(0.0, 0.0), (2.0, 3.0)]
    """
    tt = as_array("t", t, ndim=1)
    m = np.asarray(mask, dtype=bool)
    if m.shape != tt.shape:
        raise DimensionError(f"mask must have shape {tt.shape} to match t, got {m.shape}")
    return [(float(tt[a]), float(tt[b])) for a, b in index_runs(m)]


def index_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Runs of ``True`` in a boolean array as index pairs.

    Parameters
    ----------
    mask : numpy.ndarray of bool, shape (K,)
        The samples to group.

    Returns
    -------
    list of (int, int)
        ``(first, last)`` index of each run (both included), in order.

    Examples
    --------
    >>> import numpy as np
    >>> index_runs(np.array([True, False, True, True]))
    [(0, 0), (2, 3)]
    """
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def check_rule(rule: Any, cls: type, name: str) -> Any:
    """``rule``, or a default ``cls()`` for ``None``.

    Parameters
    ----------
    rule : object or None
        The rule given.
    cls : type
        The rule's class.
    name : str
        The argument's name, for the message.

    Returns
    -------
    object
        ``rule`` or ``cls()``.

    Raises
    ------
    TypeError
        If ``rule`` is neither ``None`` nor a ``cls``, naming ``name``.

    Examples
    --------
    >>> from sims.evaluation.segments import SegmentRule
    >>> check_rule(None, SegmentRule, "rule").after_s
    8.0
    """
    if rule is None:
        return cls()
    if not isinstance(rule, cls):
        raise TypeError(f"{name} must be a {cls.__name__} or None, got {type(rule).__name__}")
    return rule
