"""Figures of a run, the kinds of the paper's Figs. 13-22, plus the formation error.

Every function takes a :class:`sims.log.SimulationLog` and returns a
:class:`matplotlib.figure.Figure` built without :mod:`matplotlib.pyplot`, so
importing or calling this module never touches pyplot's global state or the
user's backend; :meth:`~matplotlib.figure.Figure.savefig` renders with Agg.

Axes follow the paper (Section 7.2): ``x`` north, ``y`` east, altitude
``h = -z`` up.  Only rows where every state is finite are drawn (a run that
ended on a NaN shows what it logged).  Zoom windows default to windows chosen
from the log (:func:`default_windows`); the paper's windows (Figs. 19-22:
190-210 s, 0-55 s, 255-280 s, 80-100 s) belong to its unpublished waypoints.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from formctl.paper import TILT_LIMIT_DEG
from solvers.validation import as_array, as_positive_scalar

from ..evaluation.climbs import ClimbRule, climb_segments
from ..evaluation.formation import HEADING_MIN_SPEED, inertial_velocities, log_formation_errors
from ..evaluation.samples import check_log, check_rule, intervals, valid_rows
from ..evaluation.segments import Phase, SegmentRule, log_phases
from ..log import SimulationLog
from .outdir import ensure_folder

__all__ = [
    "FIGURES",
    "altitude_climb",
    "altitude_zoom",
    "attitude_zoom_end",
    "attitude_zoom_start",
    "circle_zoom",
    "default_windows",
    "formation_error",
    "make_figures",
    "pitch",
    "roll",
    "top_view",
    "trajectories_3d",
    "yaw",
]

#: Resolution of the PNG files [dots per inch]: readable, and small enough
#: that the eleven figures of a 4000-step run render in about a second.
DPI = 100
_SIZE = (9.0, 5.0)
_SIZE_TALL = (9.0, 7.0)
_LIMIT_STYLE: dict[str, Any] = {"color": "tab:red", "linestyle": ":", "linewidth": 1.0}


# --------------------------------------------------------------------------- data
class _Data:
    """The finite rows of a log, in the units the figures use."""

    def __init__(self, log: SimulationLog) -> None:
        log = check_log(log)
        ok = valid_rows(log)
        self.log = log
        self.rows = ok
        self.t = np.asarray(log.t, dtype=float)[ok]
        self.states = np.asarray(log.states, dtype=float)[ok]
        self.names = [str(n) for n in log.vehicle_names]
        self.h = -self.states[:, :, 2]

    def climb_rate(self) -> np.ndarray:
        """``h_dot = -z_dot`` (Eq. (8)) [m/s], shape (K, V)."""
        return -inertial_velocities(self.states)[..., 2]

    def deg(self, index: int) -> np.ndarray:
        """State ``index`` (an angle) in degrees, yaw wrapped to (-180, 180]."""
        a = self.states[:, :, index]
        return np.degrees(np.angle(np.exp(1j * a)) if index == 8 else a)

    def window(self, window: tuple[float, float]) -> np.ndarray:
        return (self.t >= window[0]) & (self.t <= window[1])


def _style(v: int) -> dict[str, Any]:
    # The paper's legend: a dashed leader, solid followers.
    if v == 0:
        return {"color": "black", "linestyle": "--", "linewidth": 1.4}
    return {"color": f"C{(v - 1) % 10}", "linestyle": "-", "linewidth": 1.0}


def _lines(ax: Axes, t: np.ndarray, y: np.ndarray, names: list[str]) -> None:
    for v, name in enumerate(names):
        ax.plot(t, y[:, v], label=name, **_style(v))


def _finish(fig: Figure, axes: list[Axes], title: str, xlabel: str = "t [s]") -> Figure:
    axes[-1].set_xlabel(xlabel)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    fig.suptitle(title)
    return fig


def _check_window(name: str, window: Any) -> tuple[float, float]:
    w = as_array(name, window, shape=(2,))
    if not w[0] < w[1]:
        raise ValueError(f"{name} must be (start_s, end_s) with start_s < end_s, got {w.tolist()}")
    return float(w[0]), float(w[1])


def _xlim(ax: Axes, window: tuple[float, float]) -> None:
    ax.set_xlim(*window)


# --------------------------------------------------------------------------- windows
def default_windows(
    log: SimulationLog,
    rule: SegmentRule | None = None,
    *,
    width_s: float = 20.0,
) -> dict[str, tuple[float, float]]:
    """Zoom windows chosen from the log, one per zoom figure.

    * ``altitude_zoom`` (Fig. 19): ``width_s`` centred on the middle of the
      leader's longest climb or descent (the circle climb in the comprehensive
      maneuver), where the coupling oscillation shows; else mid-run.
    * ``attitude_zoom_start`` (Fig. 20): the start to 55 s, as the paper.
    * ``attitude_zoom_end`` (Fig. 21): 5 s before to 20 s after the start of
      the last turn (the last 90 deg turn), 25 s as the paper; else the last 25 s.
    * ``circle_zoom`` (Fig. 22): ``width_s`` centred on the middle of the
      longest turn interval (the circle); else mid-run.

    Every window is shifted into the logged time span (clipped if longer).

    Parameters
    ----------
    log : SimulationLog
        The run.
    rule : SegmentRule, optional
        Straight/turn rule used to find the turns (default ``SegmentRule()``).
    width_s : float, default 20.0
        Width [s] of the centred windows, > 0.

    Returns
    -------
    dict
        Name -> ``(start_s, end_s)``.

    Raises
    ------
    TypeError, DimensionError, ValueError
        If ``log``, ``rule`` or ``width_s`` is invalid.
    """
    rule = check_rule(rule, SegmentRule, "rule")
    width = as_positive_scalar("width_s", width_s)
    d = _Data(log)
    t0, t1 = (float(d.t[0]), float(d.t[-1])) if d.t.size else (0.0, 0.0)
    mid = 0.5 * (t0 + t1)

    def fit(a: float, b: float) -> tuple[float, float]:
        # Shift into the logged span, keeping the width; clip only if longer.
        shift = min(0.0, t1 - b) or max(0.0, t0 - a)
        a, b = max(a + shift, t0), min(b + shift, t1)
        return (a, b) if b > a else (t0, t0 + max(width, log.control_period))

    turns = _turns(d, rule)
    climbs = climb_segments(d.t, d.states[:, 0]) if d.t.size else []
    if climbs:
        longest = max(climbs, key=lambda c: c["end_s"] - c["start_s"])
        c_mid = 0.5 * (longest["start_s"] + longest["end_s"])
    else:
        c_mid = mid
    if turns:
        circle = max(turns, key=lambda p: p[1] - p[0])
        turn_mid = 0.5 * (circle[0] + circle[1])
        last = turns[-1][0]
    else:
        turn_mid, last = mid, t1 - 20.0
    return {
        "altitude_zoom": fit(c_mid - width / 2, c_mid + width / 2),
        "attitude_zoom_start": fit(t0, t0 + 55.0),
        "attitude_zoom_end": fit(last - 5.0, last + 20.0),
        "circle_zoom": fit(turn_mid - width / 2, turn_mid + width / 2),
    }


def _turns(d: _Data, rule: SegmentRule) -> list[tuple[float, float]]:
    if not d.t.size:
        return []
    labels = log_phases(d.log, d.rows, rule)
    return intervals(d.t, labels == Phase.TURN)


def _window(log: SimulationLog, name: str, window: Any) -> tuple[float, float]:
    if window is None:
        return default_windows(log)[name]
    return _check_window("window", window)


# --------------------------------------------------------------------------- figures
def trajectories_3d(log: SimulationLog) -> Figure:
    """Fig. 13: the vehicles' 3D trajectories (x north, y east, altitude up).

    Parameters
    ----------
    log : SimulationLog
        The run.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    TypeError, DimensionError
        If ``log`` is not a consistent :class:`~sims.log.SimulationLog`.
    """
    d = _Data(log)
    fig = Figure(figsize=(8.0, 6.5))
    ax = fig.add_subplot(projection="3d")
    for v, name in enumerate(d.names):
        s = d.states[:, v]
        ax.plot(s[:, 0], s[:, 1], -s[:, 2], label=name, **_style(v))
    wp = np.asarray(log.waypoints, dtype=float)
    if wp.size:
        ax.scatter(wp[:, 0], wp[:, 1], np.zeros(len(wp)), marker="x", s=12, c="grey")
    ax.set_xlabel("x (north) [m]")
    ax.set_ylabel("y (east) [m]")
    ax.set_zlabel("altitude h [m]")
    ax.legend(loc="upper left", fontsize="small")
    fig.suptitle(f"Trajectories ({log.scenario}), cf. Fig. 13")
    return fig


def top_view(log: SimulationLog, *, every_s: float = 10.0) -> Figure:
    """Fig. 14: top view with the formation drawn every ``every_s`` seconds.

    As in the paper, ``x`` (north) is the horizontal axis and ``y`` (east)
    the vertical one.  Grey lines join the leader to each follower at the
    snapshot times; waypoints are grey crosses.

    Parameters
    ----------
    log : SimulationLog
        The run.
    every_s : float, default 10.0
        Time [s] between formation snapshots, > 0.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    TypeError, DimensionError, ValueError
        If ``log`` or ``every_s`` is invalid.
    """
    every = as_positive_scalar("every_s", every_s)
    d = _Data(log)
    fig = Figure(figsize=(8.0, 7.0))
    ax = fig.add_subplot()
    wp = np.asarray(log.waypoints, dtype=float)
    if wp.size:
        ax.plot(wp[:, 0], wp[:, 1], "x", color="grey", markersize=4, label="waypoints")
    if d.t.size:
        step = max(1, round(every / log.control_period))
        snap = d.states[::step, :, :2]  # (S, V, 2)
        leader = np.broadcast_to(snap[:, :1], snap[:, 1:].shape)
        # One NaN-separated polyline for all snapshots: one artist, fast to draw.
        segs = np.stack([leader, snap[:, 1:], np.full_like(leader, np.nan)], axis=2)
        segs = segs.reshape(-1, 2)
        ax.plot(segs[:, 0], segs[:, 1], color="grey", linewidth=0.6, alpha=0.8)
        for v in range(len(d.names)):
            ax.plot(snap[:, v, 0], snap[:, v, 1], "o", markersize=2.5, color=_style(v)["color"])
    for v, name in enumerate(d.names):
        ax.plot(d.states[:, v, 0], d.states[:, v, 1], label=name, **_style(v))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_ylabel("y (east) [m]")
    return _finish(
        fig, [ax], f"Top view, formation every {every:g} s, cf. Fig. 14", "x (north) [m]"
    )


def _altitude_axes(
    d: _Data, fig: Figure, mask: np.ndarray | None = None, shade: bool = True
) -> list[Axes]:
    ax_h, ax_r = fig.subplots(2, 1, sharex=True)
    m = slice(None) if mask is None else mask
    t = d.t[m]
    _lines(ax_h, t, d.h[m], d.names)
    _lines(ax_r, t, d.climb_rate()[m], d.names)
    if shade and d.t.size:
        for c in climb_segments(d.t, d.states[:, 0], ClimbRule()):
            for ax in (ax_h, ax_r):
                ax.axvspan(c["start_s"], c["end_s"], color="tab:olive", alpha=0.12, lw=0)
    ax_h.set_ylabel("altitude h [m]")
    ax_r.set_ylabel("climb rate [m/s]")
    return [ax_h, ax_r]


def altitude_climb(log: SimulationLog) -> Figure:
    """Fig. 15: altitude and climb rate ``h_dot = -z_dot`` (Eq. (8)) of every vehicle.

    The leader's detected climbs and descents (:func:`sims.evaluation.metrics.climb_segments`)
    are shaded.

    Parameters
    ----------
    log : SimulationLog
        The run.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    TypeError, DimensionError
        If ``log`` is not a consistent :class:`~sims.log.SimulationLog`.
    """
    d = _Data(log)
    fig = Figure(figsize=_SIZE_TALL)
    axes = _altitude_axes(d, fig)
    return _finish(fig, axes, "Altitude and climb rate, cf. Fig. 15")


def _angle(log: SimulationLog, index: int, label: str, title: str, limit: bool) -> Figure:
    d = _Data(log)
    fig = Figure(figsize=_SIZE)
    ax = fig.add_subplot()
    _lines(ax, d.t, d.deg(index), d.names)
    if limit:
        _limit_lines(ax)
    ax.set_ylabel(f"{label} [deg]")
    return _finish(fig, [ax], title)


def _limit_lines(ax: Axes) -> None:
    ax.axhline(TILT_LIMIT_DEG, label=f"±{TILT_LIMIT_DEG:g} deg (Section 8)", **_LIMIT_STYLE)
    ax.axhline(-TILT_LIMIT_DEG, **_LIMIT_STYLE)


def roll(log: SimulationLog) -> Figure:
    """Fig. 16: roll angle ``phi`` of every vehicle, with the ±25 deg limit lines.

    Parameters
    ----------
    log : SimulationLog
        The run.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    TypeError, DimensionError
        If ``log`` is not a consistent :class:`~sims.log.SimulationLog`.
    """
    return _angle(log, 6, "roll phi", "Roll angle, cf. Fig. 16", limit=True)


def pitch(log: SimulationLog) -> Figure:
    """Fig. 17: pitch angle ``theta`` of every vehicle, with the ±25 deg limit lines.

    Parameters
    ----------
    log : SimulationLog
        The run.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    TypeError, DimensionError
        If ``log`` is not a consistent :class:`~sims.log.SimulationLog`.
    """
    return _angle(log, 7, "pitch theta", "Pitch angle, cf. Fig. 17", limit=True)


def yaw(log: SimulationLog) -> Figure:
    """Fig. 18: yaw angle ``psi`` of every vehicle (wrapped to (-180, 180] deg).

    Parameters
    ----------
    log : SimulationLog
        The run.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    TypeError, DimensionError
        If ``log`` is not a consistent :class:`~sims.log.SimulationLog`.
    """
    return _angle(log, 8, "yaw psi", "Yaw angle, cf. Fig. 18", limit=False)


def altitude_zoom(log: SimulationLog, window: Any = None) -> Figure:
    """Fig. 19: altitude and climb rate in a window (the paper: 190-210 s).

    Parameters
    ----------
    log : SimulationLog
        The run.
    window : (start_s, end_s), optional
        Time window [s]; default ``default_windows(log)["altitude_zoom"]``.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    TypeError, DimensionError, ValueError
        If ``log`` is invalid or ``window`` is not an increasing pair of times.
    """
    w = _window(log, "altitude_zoom", window)
    d = _Data(log)
    fig = Figure(figsize=_SIZE_TALL)
    axes = _altitude_axes(d, fig, d.window(w), shade=False)
    _xlim(axes[-1], w)
    return _finish(fig, axes, f"Altitude and climb rate, {w[0]:.0f}-{w[1]:.0f} s, cf. Fig. 19")


def _attitude_zoom(
    log: SimulationLog, w: tuple[float, float], indices: tuple[int, ...], title: str
) -> Figure:
    labels = {6: "roll phi", 7: "pitch theta", 8: "yaw psi"}
    d = _Data(log)
    m = d.window(w)
    fig = Figure(figsize=(9.0, 2.6 * len(indices) + 0.8))
    axes = list(fig.subplots(len(indices), 1, sharex=True))
    for ax, index in zip(axes, indices, strict=True):
        _lines(ax, d.t[m], d.deg(index)[m], d.names)
        if index != 8:
            _limit_lines(ax)
        ax.set_ylabel(f"{labels[index]} [deg]")
    _xlim(axes[-1], w)
    return _finish(fig, axes, f"{title}, {w[0]:.0f}-{w[1]:.0f} s")


def attitude_zoom_start(log: SimulationLog, window: Any = None) -> Figure:
    """Fig. 20: pitch and roll from the start (the paper: 0-55 s).

    Parameters
    ----------
    log : SimulationLog
        The run.
    window : (start_s, end_s), optional
        Time window [s]; default ``default_windows(log)["attitude_zoom_start"]``.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    TypeError, DimensionError, ValueError
        If ``log`` is invalid or ``window`` is not an increasing pair of times.
    """
    w = _window(log, "attitude_zoom_start", window)
    return _attitude_zoom(log, w, (7, 6), "Pitch and roll, cf. Fig. 20")


def attitude_zoom_end(log: SimulationLog, window: Any = None) -> Figure:
    """Fig. 21: pitch and roll around the last turn (the paper: 255-280 s).

    Parameters
    ----------
    log : SimulationLog
        The run.
    window : (start_s, end_s), optional
        Time window [s]; default ``default_windows(log)["attitude_zoom_end"]``.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    TypeError, DimensionError, ValueError
        If ``log`` is invalid or ``window`` is not an increasing pair of times.
    """
    w = _window(log, "attitude_zoom_end", window)
    return _attitude_zoom(log, w, (7, 6), "Pitch and roll, cf. Fig. 21")


def circle_zoom(log: SimulationLog, window: Any = None) -> Figure:
    """Fig. 22: roll, pitch and yaw during the circle (the paper: 80-100 s).

    The paper's caption says "altitude", its text (Section 8) describes the
    attitude (pitch, roll and yaw); this figure shows the attitude.

    Parameters
    ----------
    log : SimulationLog
        The run.
    window : (start_s, end_s), optional
        Time window [s]; default ``default_windows(log)["circle_zoom"]``.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    TypeError, DimensionError, ValueError
        If ``log`` is invalid or ``window`` is not an increasing pair of times.
    """
    w = _window(log, "circle_zoom", window)
    return _attitude_zoom(log, w, (6, 7, 8), "Attitude during the circle, cf. Fig. 22")


def formation_error(
    log: SimulationLog,
    *,
    rule: SegmentRule | None = None,
    heading_min_speed: float = HEADING_MIN_SPEED,
) -> Figure:
    """Each follower's formation error over time, turns, the transient and outages shaded.

    The error is that of :func:`sims.evaluation.metrics.formation_errors` (distance to the
    slot laid out from the leader's actual state, Eqs. (30)-(36)); the shading
    is the classification of :func:`sims.evaluation.metrics.phases`.

    Parameters
    ----------
    log : SimulationLog
        The run.
    rule : SegmentRule, optional
        Straight / turn / transient rule (default ``SegmentRule()``).
    heading_min_speed : float, default :data:`sims.evaluation.metrics.HEADING_MIN_SPEED`
        Leader speed [m/s] below which the heading is held.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    TypeError, DimensionError, ValueError
        If an argument is invalid.
    """
    rule = check_rule(rule, SegmentRule, "rule")
    d = _Data(log)
    fig = Figure(figsize=_SIZE)
    ax = fig.add_subplot()
    if d.t.size and len(d.names) > 1:
        labels = log_phases(log, d.rows, rule, min_speed=heading_min_speed)
        err = log_formation_errors(log, d.rows, min_speed=heading_min_speed)
        for phase, color, text in (
            (Phase.TURN, "tab:orange", "turn"),
            (Phase.TRANSIENT, "grey", "transient"),
        ):
            for n, (a, b) in enumerate(intervals(d.t, labels == phase)):
                ax.axvspan(a, b, color=color, alpha=0.15, lw=0, label=text if n == 0 else None)
        outages = (log.network or {}).get("outages", [])
        for n, o in enumerate(outages):
            ax.axvspan(
                o["start_s"],
                o["end_s"],
                facecolor="none",
                edgecolor="tab:red",
                hatch="//",
                lw=0.0,
                label="link outage" if n == 0 else None,
            )
        for n, sw in enumerate((log.network or {}).get("switches", [])):
            ax.axvline(
                sw["t_s"], color="tab:purple", ls=":", lw=1.2,
                label="topology switch" if n == 0 else None,
            )  # fmt: skip
        for v in range(1, len(d.names)):
            ax.plot(d.t, err[:, v - 1], label=d.names[v], **_style(v))
    ax.set_ylabel("formation error [m]")
    ax.set_ylim(bottom=0.0)
    return _finish(fig, [ax], "Formation error (distance to the slot from the leader's state)")


#: File stem -> figure function, in the paper's order.
FIGURES: dict[str, Callable[[SimulationLog], Figure]] = {
    "fig13_trajectories_3d": trajectories_3d,
    "fig14_top_view": top_view,
    "fig15_altitude_climb_rate": altitude_climb,
    "fig16_roll": roll,
    "fig17_pitch": pitch,
    "fig18_yaw": yaw,
    "fig19_altitude_zoom": altitude_zoom,
    "fig20_attitude_zoom_start": attitude_zoom_start,
    "fig21_attitude_zoom_end": attitude_zoom_end,
    "fig22_circle_zoom": circle_zoom,
    "formation_error": formation_error,
}


def make_figures(log: SimulationLog, out_dir: str | Path) -> list[Path]:
    """Write every figure of :data:`FIGURES` as ``<out_dir>/<stem>.png``.

    Parameters
    ----------
    log : SimulationLog
        The run.
    out_dir : str or pathlib.Path
        Folder, created if missing.

    Returns
    -------
    list of pathlib.Path
        The written files, in the order of :data:`FIGURES`.

    Raises
    ------
    TypeError, DimensionError
        If ``log`` is not a consistent :class:`~sims.log.SimulationLog` or
        ``out_dir`` is not a path.
    NotADirectoryError
        If ``out_dir`` exists and is not a folder.
    """
    check_log(log)
    out = ensure_folder(out_dir)
    paths = []
    for stem, func in FIGURES.items():
        path = out / f"{stem}.png"
        func(log).savefig(path, dpi=DPI)
        paths.append(path)
    return paths
