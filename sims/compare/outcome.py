"""The report's outcome paragraph: what the constraint bought and what it cost, in words.

Every sentence is generated from the measured numbers of the runs
(:attr:`BackendRun.numbers <sims.compare.results.BackendRun.numbers>`), so
the prose cannot drift from the tables.
"""

from __future__ import annotations

import math

from ..output.report import fixed
from .results import BackendRun, ComparisonReport
from .tilt import LINEARISATION_ALLOWANCE_DEG

__all__ = ["outcome_text"]


def _range(values: list[float], digits: int, unit: str) -> str:
    lo, hi = min(values), max(values)
    if f"{lo:.{digits}f}" == f"{hi:.{digits}f}":
        return f"{lo:.{digits}f} {unit}"
    return f"{lo:.{digits}f}-{hi:.{digits}f} {unit}"


def outcome_text(report: ComparisonReport) -> str:
    """The report's outcome paragraph, in words, from the measured numbers.

    States the analytic run's largest tilt and its time above the limit;
    whether every constrained backend that completed its run stayed within
    ``limit +`` :data:`LINEARISATION_ALLOWANCE_DEG`, and what that cost in
    worst-follower formation error and median solve time (against the
    analytic run when it completed); then the runs that ended early and the
    skipped backends.

    Parameters
    ----------
    report : ComparisonReport
        The comparison, its runs flown.

    Returns
    -------
    str
        One paragraph.
    """
    a = report.analytic
    done = [r for r in report.constrained if r.completed]
    out = [_analytic_sentence(a, report.tilt_limit_deg)]
    if done:
        base = a if a is not None and a.completed else None
        costs = _costs(done, base)
        held = _held(done, len(report.constrained), report.tilt_limit_deg)
        out.append(held + (", at a cost of " + " and ".join(costs) if costs else "") + ".")
    else:
        out.append("No constrained backend completed its run.")
    for r in report.runs:
        if not r.completed:
            n = r.numbers
            out.append(
                f"The {r.backend} run ended early ({n['exit_status']}): {n['exit_message']}."
            )
    if report.skipped:
        names = ", ".join(s.backend for s in report.skipped)
        out.append(f"Skipped ({len(report.skipped)}): {names}; the reasons are listed below.")
    return " ".join(out)


def _analytic_sentence(a: BackendRun | None, limit: float) -> str:
    if a is None:
        return "The analytic MPC was not run, so there is no unconstrained reference run."
    n = a.numbers
    above = n["time_above_limit_s"]
    where = (
        f"above the {limit:g} deg limit for {above:.1f} s of {n['sim_time_s']:.1f} s"
        if above > 0
        else f"within the {limit:g} deg limit, so the constraint had nothing to correct"
    )
    return (
        f"The analytic MPC (unconstrained, eq. (29)) reached {fixed(n['max_tilt_deg'])} deg "
        f"of tilt ({n['max_tilt_vehicle']}), {where}."
    )


def _held(done: list[BackendRun], n_constrained: int, limit: float) -> str:
    top = limit + LINEARISATION_ALLOWANCE_DEG
    which = (
        f"Every constrained backend ({len(done)})"
        if len(done) == n_constrained
        else f"Every constrained backend that completed its run ({len(done)} of {n_constrained})"
    )
    over = [r for r in done if (r.numbers["max_tilt_deg"] or 0.0) > top]
    if over:
        names = ", ".join(f"{r.backend} ({fixed(r.numbers['max_tilt_deg'])} deg)" for r in over)
        return (
            f"{len(done) - len(over)} of {len(done)} constrained backends that completed their "
            f"run stayed within {top:g} deg; {names} did not"
        )
    worst = max(r.numbers["max_tilt_deg"] or 0.0 for r in done)
    where = (
        f"under the {limit:g} deg limit"
        if worst <= limit
        else f"within the {LINEARISATION_ALLOWANCE_DEG:g} deg allowance over the "
        f"{limit:g} deg limit"
    )
    return f"{which} held the limit: at most {fixed(worst)} deg of tilt, {where}"


def _costs(done: list[BackendRun], base: BackendRun | None) -> list[str]:
    costs = []
    fe = [r.numbers["formation_max_m"] for r in done if r.numbers["formation_max_m"] is not None]
    if base is not None and fe and base.numbers["formation_max_m"] is not None:
        fa = base.numbers["formation_max_m"]
        # Rounded first, then + 0.0: a difference of round-off reads "+0.00", not "-0.00".
        change = round(max(fe) - fa, 2) + 0.0
        costs.append(
            f"{change:+.2f} m of worst formation error ({fa:.2f} m analytic, "
            f"{_range(fe, 2, 'm')} constrained)"
        )
    med = [r.numbers["median_us"] for r in done if r.numbers["median_us"] is not None]
    if med:
        fastest = min(done, key=lambda r: r.numbers["median_us"] or math.inf).backend
        text = f"a median solve time of {_range(med, 1, 'us')} (fastest {fastest})"
        if base is not None and base.numbers["median_us"] is not None:
            text += f" instead of {base.numbers['median_us']:.1f} us"
        costs.append(text)
    return costs
