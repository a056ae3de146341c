"""The size of a scenario's run, known before anything is built: the guard against a
run beyond reason (:func:`check_work`, ``formctl simulate --force``).

Nothing here builds or flies: the counts follow from the scenario's duration,
timing and formation.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

from solvers.exceptions import FormctlError

from .document import Scenario

__all__ = [
    "MAX_INTEGRATION_STEPS",
    "MAX_LOG_BYTES",
    "MAX_VEHICLE_STEPS",
    "SECONDS_PER_VEHICLE_STEP",
    "SECONDS_PER_VEHICLE_STEP_ROTORPY",
    "Work",
    "WorkTooLargeError",
    "check_work",
    "estimate_work",
]

logger = logging.getLogger("formctl.sims.scenario.work")

#: The largest run :func:`simulate` starts without ``force``: vehicle control
#: steps (one MPC pair each; about 0.5 ms here, so about 3 h), vehicle
#: integration steps (RK4) and bytes of the in-memory log.
MAX_VEHICLE_STEPS = 2e7
MAX_INTEGRATION_STEPS = 2e9
MAX_LOG_BYTES = 4 * 2**30
#: Rough cost of one vehicle control step [s] for the estimate's wall time
#: (measured on the comprehensive maneuver, analytic MPC; machines differ).
SECONDS_PER_VEHICLE_STEP = 5e-4
#: The same on RotorPy's plant (``plant.model = "rotorpy"``: its ``solve_ivp``
#: per vehicle and period): 137 s for the comprehensive maneuver's 13 840.
SECONDS_PER_VEHICLE_STEP_ROTORPY = 1e-2


class WorkTooLargeError(FormctlError, ValueError):
    """A run whose size (vehicles x steps, log memory) is beyond reason; ``force`` to insist."""


@dataclass(frozen=True)
class Work:
    """The size of a run, known before it starts (:func:`estimate_work`).

    Parameters
    ----------
    control_steps : int
        Control periods to the duration.
    vehicles : int
        Leader and followers.
    integration_steps : int
        RK4 steps of one vehicle to the duration.
    log_bytes : int
        Memory of the run's log arrays [bytes].
    seconds : float
        A rough wall time [s] (:data:`SECONDS_PER_VEHICLE_STEP`, or
        :data:`SECONDS_PER_VEHICLE_STEP_ROTORPY` on RotorPy's plant).
    """

    control_steps: int
    vehicles: int
    integration_steps: int
    log_bytes: int
    seconds: float

    @property
    def too_large(self) -> str | None:
        """Why the run is refused without ``force``, or None."""
        vehicle_steps = self.control_steps * self.vehicles
        if vehicle_steps > MAX_VEHICLE_STEPS:
            return (
                f"{self.control_steps:.3g} control steps x {self.vehicles} vehicles = "
                f"{vehicle_steps:.3g} vehicle steps (limit {MAX_VEHICLE_STEPS:.0e}), about "
                f"{_duration_text(self.seconds)} of computing"
            )
        if self.integration_steps * self.vehicles > MAX_INTEGRATION_STEPS:
            return (
                f"{self.integration_steps:.3g} integration steps x {self.vehicles} vehicles "
                f"(limit {MAX_INTEGRATION_STEPS:.0e})"
            )
        if self.log_bytes > MAX_LOG_BYTES:
            return (
                f"a log of {self.log_bytes / 2**30:.3g} GiB (limit {MAX_LOG_BYTES / 2**30:g} GiB)"
            )
        return None


def _duration_text(seconds: float) -> str:
    for unit, size in (("years", 3.15e7), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def estimate_work(scenario: Scenario) -> Work:
    """The size of ``scenario``'s run, from its timing and formation, before allocating.

    Nothing is built: the counts follow from ``duration``, the control period,
    the integration step and the number of followers.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (:func:`~sims.scenario.files.load_scenario`).

    Returns
    -------
    Work
        Its control and integration steps, vehicles, log memory and a rough
        wall time.

    Examples
    --------
    >>> from sims.scenario import load_scenario
    >>> w = estimate_work(load_scenario("hover"))
    >>> w.control_steps, w.vehicles, w.too_large is None
    (100, 4, True)
    """
    timing = scenario.timing
    steps = math.ceil(scenario.duration / timing.control_period)
    vehicles = scenario.n_followers + 1
    integration = math.ceil(scenario.duration / timing.integration_step)
    # The per-step arrays of run(): states, controls, desired, and a few per step.
    per_step = vehicles * (12 + 4 + 2 + 2 + 1) + scenario.n_followers * 3 + 8
    return Work(
        control_steps=steps,
        vehicles=vehicles,
        integration_steps=integration,
        log_bytes=8 * per_step * steps,
        seconds=steps
        * vehicles
        * (
            SECONDS_PER_VEHICLE_STEP_ROTORPY
            if scenario.plant.model == "rotorpy"
            else SECONDS_PER_VEHICLE_STEP
        ),
    )


def check_work(scenario: Scenario, *, force: bool = False) -> Work:
    """:func:`estimate_work`, refusing a run beyond reason unless ``force``.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario.
    force : bool, default False
        Log a warning instead of refusing a run beyond reason.

    Returns
    -------
    Work
        The run's size (also logged).

    Raises
    ------
    TypeError
        If ``force`` is not a bool.
    WorkTooLargeError
        If :attr:`Work.too_large` gives a reason and ``force`` is false.
    """
    if not isinstance(force, bool):
        raise TypeError(f"force must be a bool, got {type(force).__name__}")
    work = estimate_work(scenario)
    why = work.too_large
    if why is not None:
        if not force:
            raise WorkTooLargeError(
                f"scenario {scenario.name!r} is too large to run: {why}; check duration, "
                "timing.control_period and timing.integration_step, or pass --force "
                "(force=True) to run it anyway"
            )
        logger.warning("running a very large scenario (forced): %s", why)
    logger.info(
        "work: %d control steps x %d vehicles, %d integration steps, log %.1f MiB",
        work.control_steps,
        work.vehicles,
        work.integration_steps,
        work.log_bytes / 2**20,
    )
    return work
