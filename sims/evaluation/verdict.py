"""The verdict of a run: which limits it broke, and the exit code that says so.

A run that ended on its own (``ExitStatus.COMPLETED``) is not yet a good run:
:func:`violations` checks its metrics against :class:`Limits` after every run
and lists what was broken, each as ``{kind, vehicle, value, limit, t}``:

``tilt``
    A vehicle's ``|roll|`` or ``|pitch|`` above ``max_tilt_deg`` (the
    controller's ``tilt_limit_deg`` unless the scenario's ``[limits]`` gives
    another).
``separation``
    Two vehicles closer than ``min_separation_m``.
``fallback``
    More than ``max_fallback_share`` of the QP solves fell back.
``altitude_tracking``, ``track``
    The leader's RMS error against its *own* commanded reference, vertical
    and horizontal, above ``max_altitude_rms_m`` / ``max_track_rms_m`` (a
    formation that follows a leader who does not do what it was told looks
    fine against the leader alone).
``incomplete``
    The run reached its duration before the leader finished its mission:
    reached its last waypoint and came within ``altitude_tolerance_m`` of its
    last altitude target (the runner starts the hold only then).

:func:`exit_code` turns the exit status and the violations into the one
contract of the command line (README, ``formctl --help``), and
:func:`exit_code_of` an error that stopped a run or a command (with
:func:`one_line`, its message as one line): the command line and the
campaign's workers share them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from solvers.exceptions import FormctlError, SolverError
from solvers.validation import as_positive_scalar

from ..log import ExitStatus

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_EARLY",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_VIOLATIONS",
    "Limits",
    "describe",
    "exit_code",
    "exit_code_of",
    "one_line",
    "violations",
]

#: The run completed its mission and broke no limit.
EXIT_OK = 0
#: The run ended early: a runaway, a non-finite state, a solver failure.
EXIT_EARLY = 1
#: Bad usage, scenario or output folder, decided before anything flew.
EXIT_BAD_INPUT = 2
#: The run went to its end, but incomplete or with violations.
EXIT_VIOLATIONS = 3
#: Interrupted by the user (128 + SIGINT).
EXIT_INTERRUPTED = 130


@dataclass(frozen=True)
class Limits:
    """What a run must hold to be a good run (``[limits]`` of a scenario).

    Parameters
    ----------
    max_tilt_deg : float, optional
        Largest ``|roll|``, ``|pitch|`` of any vehicle [deg], in (0, 90); unset:
        the controller's ``tilt_limit_deg``, or no check without one.
    min_separation_m : float, default 1.0
        Smallest 3D distance between two vehicles [m], >= 0.
    max_fallback_share : float, default 0.05
        Largest share of QP solves whose controls came from a fallback, in [0, 1].
    max_altitude_rms_m : float, default 1.0
        Largest RMS of the leader's altitude minus its commanded altitude
        reference [m], > 0.  Nominal runs: 0.3 m at most (60 random missions,
        the comprehensive maneuver; the paper's deceleration rule puts the
        reference on the target up to one second of climb early); a plant
        20 % heavier than the model: 1.8 m on a level leg, tens of metres
        in a climb.
    max_track_rms_m : float, default 2.0
        Largest RMS horizontal distance of the leader from its commanded
        position (the carrot) [m], > 0; nominal runs: 0.1-0.4 m.
    altitude_tolerance_m : float, default 1.0
        The leader's mission is finished (its hold starts) only within this
        of its last altitude target [m], > 0; a run that ends farther away
        is ``incomplete``.

    Examples
    --------
    >>> Limits(max_tilt_deg=25.0).min_separation_m
    1.0
    """

    max_tilt_deg: float | None = None
    min_separation_m: float = 1.0
    max_fallback_share: float = 0.05
    max_altitude_rms_m: float = 1.0
    max_track_rms_m: float = 2.0
    altitude_tolerance_m: float = 1.0

    def __post_init__(self) -> None:
        if self.max_tilt_deg is not None:
            tilt = as_positive_scalar("max_tilt_deg", self.max_tilt_deg)
            if tilt >= 90.0:
                raise ValueError(f"max_tilt_deg must be < 90 deg, got {tilt}")
            object.__setattr__(self, "max_tilt_deg", tilt)
        sep = as_positive_scalar("min_separation_m", self.min_separation_m, allow_zero=True)
        share = as_positive_scalar("max_fallback_share", self.max_fallback_share, allow_zero=True)
        if share > 1.0:
            raise ValueError(f"max_fallback_share must be a share in [0, 1], got {share}")
        object.__setattr__(self, "min_separation_m", sep)
        object.__setattr__(self, "max_fallback_share", share)
        for name in ("max_altitude_rms_m", "max_track_rms_m", "altitude_tolerance_m"):
            object.__setattr__(self, name, as_positive_scalar(name, getattr(self, name)))


def _violation(
    kind: str, vehicle: str | None, value: float | None, limit: float, t: float | None
) -> dict[str, Any]:
    return {"kind": kind, "vehicle": vehicle, "value": value, "limit": limit, "t": t}


def violations(metrics: dict[str, Any], limits: Limits) -> list[dict[str, Any]]:
    """The limits a run broke, from its metrics (:func:`sims.evaluation.metrics.compute_metrics`).

    Parameters
    ----------
    metrics : dict
        A run's metrics.
    limits : Limits
        What it must hold; ``max_tilt_deg`` already resolved by the caller
        (:meth:`sims.scenario.Scenario.verdict_limits`).

    Returns
    -------
    list of dict
        ``{kind, vehicle, value, limit, t}`` per broken limit (``t`` [s] where
        it was worst, ``None`` for whole-run numbers), in the order of the
        module docstring.
    """
    if not isinstance(limits, Limits):
        raise TypeError(f"limits must be a Limits, got {type(limits).__name__}")
    out: list[dict[str, Any]] = []
    vehicles = metrics.get("vehicles") or {}
    if limits.max_tilt_deg is not None:
        for name, v in vehicles.items():
            tilt = max(v["max_abs_roll_deg"] or 0.0, v["max_abs_pitch_deg"] or 0.0)
            if tilt > limits.max_tilt_deg:
                out.append(
                    _violation("tilt", name, tilt, limits.max_tilt_deg, v.get("t_max_tilt_s"))
                )
    sep = metrics.get("min_separation_m")
    if sep is not None and sep < limits.min_separation_m:
        at = metrics.get("min_separation_at") or {}
        pair = "/".join(at.get("vehicles", [])) or None
        out.append(_violation("separation", pair, sep, limits.min_separation_m, at.get("t_s")))
    stats = metrics.get("solver_stats") or {}
    share = stats.get("fallback_share")
    if share is not None and share > limits.max_fallback_share:
        out.append(_violation("fallback", None, share, limits.max_fallback_share, None))
    track = (vehicles.get("leader") or {}).get("tracking_error_m") or {}
    for kind, key, limit in (
        ("altitude_tracking", "altitude", limits.max_altitude_rms_m),
        ("track", "horizontal", limits.max_track_rms_m),
    ):
        entry = track.get(key) or {}
        rms = entry.get("rms")
        if rms is not None and rms > limit:
            out.append(_violation(kind, "leader", rms, limit, entry.get("t_max_s")))
    mission = metrics.get("mission") or {}
    status = metrics.get("exit_status")
    if status == ExitStatus.COMPLETED.value and not mission.get("done", True):
        # One violation: the waypoint if the route was not flown, else the altitude.
        gap = mission.get("altitude_target_gap_m")
        end = metrics.get("sim_time_s")
        if mission.get("route_done") and gap is not None:
            out.append(_violation("incomplete", "leader", gap, limits.altitude_tolerance_m, end))
        else:
            far = mission.get("last_waypoint_distance_m")
            out.append(_violation("incomplete", "leader", far, 0.0, end))
    return out


def describe(violation: dict[str, Any]) -> str:
    """One violation in words.

    Parameters
    ----------
    violation : dict
        An entry of ``metrics.json``'s ``violations``: ``kind``, ``vehicle``,
        ``value``, ``limit`` and ``t`` [s] (``None``: not at one time).

    Returns
    -------
    str
        A sentence without a full stop.

    Examples
    --------
    >>> describe({"kind": "tilt", "vehicle": "follower2", "value": 42.2, "limit": 25.0, "t": 12.3})
    'follower2 tilted to 42.2 deg, above the limit of 25 deg (at 12.3 s)'
    """
    v = violation
    at = "" if v.get("t") is None else f" (at {v['t']:.1f} s)"
    kind, who, value, limit = v["kind"], v.get("vehicle"), v["value"], v["limit"]
    if kind == "tilt":
        return f"{who} tilted to {value:.1f} deg, above the limit of {limit:g} deg{at}"
    if kind == "separation":
        pair = " and ".join(str(who).split("/")) if who else "two vehicles"
        return (
            f"{pair} came within {value:.3g} m of each other, below the limit of {limit:g} m{at}"
        )
    if kind == "fallback":
        return (
            f"{value * 100:.1f} % of the QP solves fell back, above the limit of {limit * 100:g} %"
        )
    if kind in ("altitude_tracking", "track"):
        what = "altitude" if kind == "altitude_tracking" else "position"
        worst = "" if v.get("t") is None else f" (worst at {v['t']:.1f} s)"
        return (
            f"the leader missed its commanded {what} by {value:.2f} m RMS, above the "
            f"limit of {limit:g} m{worst}"
        )
    if kind == "incomplete":
        if limit == 0.0:
            far = "" if value is None or not math.isfinite(value) else f", {value:.3g} m short"
            end = "" if v.get("t") is None else f" at {v['t']:.1f} s"
            return (
                f"the mission was not finished: the run ended{end} before the leader "
                f"reached its last waypoint{far}"
            )
        end = "" if v.get("t") is None else f" at {v['t']:.1f} s"
        return (
            f"the mission was not finished: the run ended{end} with the leader {value:.3g} m "
            f"from its altitude target (tolerance {limit:g} m)"
        )
    return f"{kind}: {who} {value} (limit {limit}){at}"


def exit_code(status: ExitStatus | str, found: list[dict[str, Any]]) -> int:
    """The command line's exit code for a run that flew.

    Parameters
    ----------
    status : ExitStatus or str
        How the run ended (or its value, ``"runaway"``).
    found : list of dict
        The run's violations (:func:`violations`).

    Returns
    -------
    int
        :data:`EXIT_OK`, :data:`EXIT_VIOLATIONS` with a violation,
        :data:`EXIT_EARLY` for a run that ended early, or
        :data:`EXIT_INTERRUPTED`.

    Examples
    --------
    >>> exit_code(ExitStatus.COMPLETED, []), exit_code("runaway", [])
    (0, 1)
    >>> exit_code(ExitStatus.COMPLETED, [{"kind": "tilt"}])
    3
    """
    status = ExitStatus(status)
    if status is ExitStatus.INTERRUPTED:
        return EXIT_INTERRUPTED
    if status is not ExitStatus.COMPLETED:
        return EXIT_EARLY
    return EXIT_VIOLATIONS if found else EXIT_OK


def one_line(exc: BaseException) -> str:
    """An error as one line of text: its message, or its type when it has none.

    An :class:`OSError` with a reason reads ``"<reason>: <file>"``; any
    whitespace (the newlines of a multi-line message) becomes one space.

    Parameters
    ----------
    exc : BaseException
        The error.

    Returns
    -------
    str

    Examples
    --------
    >>> one_line(ValueError("horizon must be\\n  >= 1"))
    'horizon must be >= 1'
    >>> one_line(FileNotFoundError(2, "No such file or directory", "a.toml"))
    'No such file or directory: a.toml'
    >>> one_line(KeyError())
    'KeyError'
    """
    if isinstance(exc, OSError) and exc.strerror:
        where = f": {exc.filename}" if exc.filename else ""
        text = f"{exc.strerror}{where}"
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def exit_code_of(exc: BaseException) -> tuple[int, str]:
    """The exit code of the contract for an error that stopped a command, and its line.

    A solver failure is :data:`EXIT_EARLY`; bad input (a
    :class:`~solvers.exceptions.FormctlError` such as a scenario error, an
    :class:`OSError`, :class:`ValueError`, :class:`TypeError`,
    :class:`ImportError`) is :data:`EXIT_BAD_INPUT`; running out of memory
    and anything else (an internal error) is :data:`EXIT_EARLY`.

    Parameters
    ----------
    exc : BaseException
        The error that stopped the command.

    Returns
    -------
    code : int
        The exit code.
    line : str
        What the command line prints, ``"formctl: error: ..."``.

    Examples
    --------
    >>> exit_code_of(ValueError("horizon must be >= 1"))
    (2, 'formctl: error: horizon must be >= 1')
    >>> exit_code_of(MemoryError())[0]
    1
    """
    text = one_line(exc)
    if isinstance(exc, SolverError):
        return EXIT_EARLY, f"formctl: error: solver failure: {text}"
    if isinstance(exc, (FormctlError, OSError, ValueError, TypeError, ImportError)):
        return EXIT_BAD_INPUT, f"formctl: error: {text}"
    if isinstance(exc, MemoryError):
        return EXIT_EARLY, "formctl: error: out of memory (see the work estimate, --force)"
    return EXIT_EARLY, (
        f"formctl: internal error: {type(exc).__name__}: {text} "
        "(run with --debug for the traceback, and please report it)"
    )
