"""The leader's route: ``[[waypoints]]``, each with an optional altitude event.

A :class:`Waypoint` is a point of the route with the cruise speed of the
legs from it on; an :class:`AltitudeEvent` is what the leader does
vertically from that waypoint on (Table 3, cases II-IV).
"""

from __future__ import annotations

from dataclasses import dataclass

from formctl.references import AltitudeCommand

from .schema import (
    ScenarioError,
    build_from_table,
    check_number,
    check_optional_positive,
    check_string,
    located,
    set_frozen,
)

__all__ = ["AltitudeEvent", "Waypoint"]


@dataclass(frozen=True, kw_only=True)
class AltitudeEvent:
    """What the leader does vertically from a waypoint on: Table 3, cases II-IV.

    At least one of the two must be given (case I, hold, is what the leader
    does without any event).

    Parameters
    ----------
    altitude : float, optional
        Target altitude [m], up positive.
    climb_rate : float, optional
        Climb rate [m/s], up positive, nonzero.  With ``altitude`` (case IV)
        only its magnitude matters: the leader moves toward the target.

    Raises
    ------
    ScenarioError
        If neither is given or a value is bad, located at its key.
    """

    altitude: float | None = None
    climb_rate: float | None = None

    def __post_init__(self) -> None:
        if self.altitude is None and self.climb_rate is None:
            raise ScenarioError(
                "must give altitude and/or climb_rate (Table 3 cases II-IV), got neither"
            )
        altitude = None if self.altitude is None else check_number("altitude", self.altitude)
        rate = None if self.climb_rate is None else check_number("climb_rate", self.climb_rate)
        if rate == 0.0:
            raise ScenarioError(
                "must be nonzero (give only altitude to climb at leader.default_climb_rate), "
                "got 0.0",
                "climb_rate",
            )
        set_frozen(self, altitude=altitude, climb_rate=rate)

    @property
    def command(self) -> AltitudeCommand:
        """The event as a :class:`formctl.AltitudeCommand`."""
        return AltitudeCommand(target=self.altitude, rate=self.climb_rate)


@dataclass(frozen=True)
class Waypoint:
    """``[[waypoints]]``: one waypoint of the leader's route.

    Parameters
    ----------
    x, y : float
        Position [m], NED north and east.
    speed : float, optional
        Cruise speed [m/s] > 0 of the leg that starts here and of the legs
        after it, until a later waypoint sets another.  Not on the last
        waypoint (no leg starts there).
    altitude_event : AltitudeEvent, optional
        Vertical command taking effect when the leader passes this waypoint.
    label : str, default ""
        A name for plots and reports (e.g. ``"WP5"``).

    Raises
    ------
    ScenarioError
        On a bad value, located at its key.

    Examples
    --------
    >>> Waypoint(10.0, 0.0, speed=3.0).speed
    3.0
    """

    x: float
    y: float
    speed: float | None = None
    altitude_event: AltitudeEvent | None = None
    label: str = ""

    def __post_init__(self) -> None:
        event = self.altitude_event
        if event is not None:
            with located("altitude_event"):
                event = build_from_table(AltitudeEvent, event)
        set_frozen(
            self,
            x=check_number("x", self.x),
            y=check_number("y", self.y),
            speed=check_optional_positive("speed", self.speed),
            altitude_event=event,
            label=check_string("label", self.label),
        )
