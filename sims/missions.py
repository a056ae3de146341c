"""Random missions: valid scenarios nobody tuned the controllers on.

:func:`random_mission` draws a whole :class:`~sims.scenario.Scenario` from a
:class:`numpy.random.Generator`: a route of 3-8 waypoints whose first leg
points in any direction, turns of up to 150 deg, cruise speeds of 2-6 m/s,
altitude events (Table 3 cases II and IV), 1-8 followers in every formation
pattern (custom slots too) and a star, chain, ring or random topology.  The
same generator and the same arguments give the same scenario, so a campaign
is reproducible from its seeds (``benchmarks/bench_missions.py``).

Every drawn scenario is *valid*: it loads, its consensus rollouts are stable
(where eq. (47)'s gains with ``gain_scaling = "paper"`` are not stable on the
drawn topology, the mission asks for ``"normalised"``, which is stable on
every topology in which each follower hears the leader, see
:mod:`formctl.consensus`) and its duration covers the planned flight.

Examples
--------
>>> import numpy as np
>>> s = random_mission(np.random.default_rng(3))
>>> 3 <= len(s.waypoints) <= 8 and 1 <= s.n_followers <= 8
True
>>> s == random_mission(np.random.default_rng(3))
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from formctl.consensus import ConsensusGains, Topology, rollout_stable
from formctl.discretization import discretize
from formctl.models import horizontal
from solvers.validation import as_positive_int

from .scenario import Scenario

__all__ = ["MISSION_PATTERNS", "MISSION_TOPOLOGIES", "random_mission", "topology_adjacency"]

#: Patterns :func:`random_mission` draws from (``"line"`` both as a trail and abreast).
MISSION_PATTERNS = ("triangle", "diamond", "line", "abreast", "v", "custom")
#: Topology families :func:`random_mission` draws from; every follower hears the leader.
MISSION_TOPOLOGIES = ("star", "chain", "ring", "random")

#: Smallest distance [m] between two custom slots, and between a slot and the leader.
_CUSTOM_MIN_GAP = 4.0
#: Largest distance [m] of a custom slot from the leader.
_CUSTOM_RADIUS = 15.0
#: Time [s] added to the planned flight for the start, the corners and the hold.
_DURATION_MARGIN = 60.0


def topology_adjacency(kind: str, n_followers: int, rng: np.random.Generator) -> np.ndarray:
    """An adjacency of ``kind`` over ``n_followers`` followers, each hearing the leader.

    Parameters
    ----------
    kind : {"star", "chain", "ring", "random"}
        ``"chain"``: followers ``i`` and ``i + 1`` hear each other;
        ``"ring"``: the chain closed into a two-way ring (a chain below three
        followers); ``"random"``: every ordered pair of followers linked with
        a probability drawn in [0.2, 0.8], half of the graphs two-way only.
    n_followers : int
        Number of followers, >= 1.
    rng : numpy.random.Generator
        Source of the ``"random"`` draws (unused otherwise).

    Returns
    -------
    numpy.ndarray, shape (n_followers + 1, n_followers + 1)
        ``a[i, j] = 1`` when node ``i`` receives from node ``j``; the leader
        is the last node (:class:`formctl.Topology`).

    Raises
    ------
    ValueError
        If ``kind`` is unknown or ``n_followers < 1``.
    """
    n = as_positive_int("n_followers", n_followers)
    if kind not in MISSION_TOPOLOGIES:
        raise ValueError(f"kind must be one of {MISSION_TOPOLOGIES}, got {kind!r}")
    a = np.zeros((n + 1, n + 1))
    a[:n, n] = 1.0
    if kind in ("chain", "ring"):
        for i in range(n - 1):
            a[i, i + 1] = a[i + 1, i] = 1.0
        if kind == "ring" and n >= 3:
            a[0, n - 1] = a[n - 1, 0] = 1.0
    elif kind == "random":
        p = rng.uniform(0.2, 0.8)
        links = rng.random((n, n)) < p
        if rng.random() < 0.5:
            links = np.triu(links, 1)
            links = links | links.T
        np.fill_diagonal(links, False)
        a[:n, :n] = links
    return a


def random_mission(
    rng: np.random.Generator,
    *,
    name: str = "random",
    n_waypoints: tuple[int, int] = (3, 8),
    leg_length: tuple[float, float] = (40.0, 150.0),
    max_turn_deg: float = 150.0,
    cruise_speed: tuple[float, float] = (2.0, 6.0),
    n_followers: tuple[int, int] = (1, 8),
    patterns: Sequence[str] = MISSION_PATTERNS,
    topologies: Sequence[str] = MISSION_TOPOLOGIES,
    altitude_events: bool = True,
    controller: dict[str, Any] | None = None,
) -> Scenario:
    """Draw a valid scenario (see the module docstring).

    Parameters
    ----------
    rng : numpy.random.Generator
        Every random draw comes from it, in a fixed order.
    name : str, default "random"
        Scenario name.
    n_waypoints : (int, int), default (3, 8)
        Inclusive range of the number of waypoints.
    leg_length : (float, float), default (40, 150)
        Range of each leg's length [m].
    max_turn_deg : float, default 150
        Largest turn at a waypoint [deg]; each turn is uniform in
        ``[0, max_turn_deg]`` to a random side.
    cruise_speed : (float, float), default (2, 6)
        Range of the leader's cruise speed [m/s]; a third of the legs change
        it to another draw from the same range.
    n_followers : (int, int), default (1, 8)
        Inclusive range of the number of followers (triangle and diamond have
        three and are drawn only when three are).
    patterns : sequence of str, default :data:`MISSION_PATTERNS`
        Formation patterns to draw from.
    topologies : sequence of str, default :data:`MISSION_TOPOLOGIES`
        Topology families to draw from (:func:`topology_adjacency`).
    altitude_events : bool, default True
        Give each waypoint but the last an altitude event with probability
        0.4: a target in [5, 40] m, at ``leader.default_climb_rate`` or at a
        rate drawn in [0.5, 3] m/s (Table 3 cases II and IV).
    controller : dict, optional
        ``[controller]`` keys of the scenario (e.g. a solver and a tilt limit).

    Returns
    -------
    Scenario

    Raises
    ------
    TypeError
        If ``rng`` is not a :class:`numpy.random.Generator`.
    ValueError
        If a range is empty or a pattern or topology name is unknown.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    for label, options, known in (
        ("patterns", patterns, MISSION_PATTERNS),
        ("topologies", topologies, MISSION_TOPOLOGIES),
    ):
        unknown = [o for o in options if o not in known]
        if not options or unknown:
            raise ValueError(f"{label} must be a non-empty subset of {known}, got {options!r}")
    w_lo, w_hi = _int_range("n_waypoints", n_waypoints, 1)
    f_lo, f_hi = _int_range("n_followers", n_followers, 1)
    l_lo, l_hi = _float_range("leg_length", leg_length)
    v_lo, v_hi = _float_range("cruise_speed", cruise_speed)
    if not 0.0 <= max_turn_deg < 180.0:
        raise ValueError(f"max_turn_deg must be in [0, 180), got {max_turn_deg}")

    # --- the route
    count = int(rng.integers(w_lo, w_hi + 1))
    course = rng.uniform(-math.pi, math.pi)
    point = np.zeros(2)
    speed = float(rng.uniform(v_lo, v_hi))
    planned = 0.0
    leg_speed = speed
    waypoints: list[dict[str, Any]] = []
    for i in range(count):
        length = float(rng.uniform(l_lo, l_hi))
        point = point + length * np.array([math.cos(course), math.sin(course)])
        planned += length / leg_speed
        wp: dict[str, Any] = {
            "x": round(float(point[0]), 3),
            "y": round(float(point[1]), 3),
            "label": f"WP{i + 1}",
        }
        last = i == count - 1
        if not last and rng.random() < 1.0 / 3.0:
            leg_speed = float(rng.uniform(v_lo, v_hi))
            wp["speed"] = round(leg_speed, 3)
        if altitude_events and not last and rng.random() < 0.4:
            event: dict[str, Any] = {"altitude": round(float(rng.uniform(5.0, 40.0)), 2)}
            if rng.random() < 0.5:
                event["climb_rate"] = round(float(rng.uniform(0.5, 3.0)), 2)
            wp["altitude_event"] = event
            planned += 40.0 / event.get("climb_rate", 1.0)  # a climb may outlast its leg
        waypoints.append(wp)
        course += math.radians(rng.uniform(0.0, max_turn_deg)) * rng.choice((-1.0, 1.0))

    # --- the formation
    n = int(rng.integers(f_lo, f_hi + 1))
    choices = [p for p in patterns if n == 3 or p not in ("triangle", "diamond")]
    if not choices:  # only fixed-size patterns were allowed: fly them with three
        n, choices = 3, list(patterns)
    kind = str(rng.choice(choices))
    spacing = round(float(rng.uniform(4.0, 8.0)), 2)
    followers: dict[str, Any] = {}
    if kind in ("triangle", "diamond"):
        followers = {"pattern": kind, "spacing": spacing}
    elif kind in ("line", "abreast"):
        followers = {"pattern": "line", "spacing": spacing, "count": n}
        if kind == "abreast":
            followers["abreast"] = True
    elif kind == "v":
        followers = {"pattern": "v", "spacing": spacing, "count": n}
    else:
        followers = {"pattern": "custom", "offsets": _custom_slots(rng, n)}

    family = str(rng.choice(list(topologies)))
    adjacency = topology_adjacency(family, n, rng)
    followers["gain_scaling"] = _gain_scaling(adjacency)

    data: dict[str, Any] = {
        "name": name,
        "description": f"random mission: {count} waypoints, {n} followers ({kind}, {family})",
        "duration": round(planned + _DURATION_MARGIN, 1),
        "leader": {"cruise_speed": round(speed, 3), "altitude": 10.0},
        "followers": followers,
        "topology": {"adjacency": adjacency.astype(int).tolist()},
        "waypoints": waypoints,
    }
    if controller:
        data["controller"] = dict(controller)
    return Scenario.from_dict(data, source=f"{name} (random_mission)")


def _custom_slots(rng: np.random.Generator, n: int) -> list[list[float]]:
    """``n`` slots within :data:`_CUSTOM_RADIUS` of the leader, :data:`_CUSTOM_MIN_GAP` apart."""
    slots: list[np.ndarray] = []
    while len(slots) < n:
        radius = _CUSTOM_RADIUS * math.sqrt(rng.uniform(0.05, 1.0))
        angle = rng.uniform(-math.pi, math.pi)
        p = np.round(radius * np.array([math.cos(angle), math.sin(angle)]), 2)
        if np.linalg.norm(p) < _CUSTOM_MIN_GAP:
            continue
        if all(np.linalg.norm(p - q) >= _CUSTOM_MIN_GAP for q in slots):
            slots.append(p)
    return [[float(v) for v in p] for p in slots]


def _gain_scaling(adjacency: np.ndarray) -> str:
    """``"paper"`` where eq. (47)'s gains give stable rollouts on ``adjacency``."""
    sysd = discretize(horizontal(), 0.1)
    topology = Topology(adjacency)
    stable = rollout_stable(topology, sysd, ConsensusGains())
    return "paper" if stable else "normalised"


def _int_range(name: str, value: Any, minimum: int) -> tuple[int, int]:
    lo, hi = (as_positive_int(f"{name}[{k}]", v, minimum) for k, v in enumerate(value))
    if lo > hi:
        raise ValueError(f"{name} must be a range (low <= high), got {tuple(value)}")
    return lo, hi


def _float_range(name: str, value: Any) -> tuple[float, float]:
    lo, hi = (float(v) for v in value)
    if not 0.0 < lo <= hi or not math.isfinite(hi):
        raise ValueError(f"{name} must be a range 0 < low <= high, got {tuple(value)}")
    return lo, hi
