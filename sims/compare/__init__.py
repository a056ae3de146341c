"""Solver comparison: one closed loop per QP backend, and a report of what the constraint buys.

:func:`compare` flies the same scenario (same seed, horizon, weights, plant)
once per backend:

* ``"analytic"`` without constraints: the paper's closed form, eq. (29);
* every other backend with the hard tilt limit
  ``|theta|, |phi| <= tilt_limit_deg - margin_deg`` on the predicted states of
  the linear model (eq. 44, :func:`formctl.constraints.tilt_limit`), soft on
  request.

Along each backend's own closed loop the runner also records, for every
vehicle and step, the closed-form first control at the *same* state and
reference (``record_analytic``), so the report says how far each constrained
backend's first control is from the paper's, when, for whom, and whether a
constraint was active there.  Every run's folder
(``<out>/runs/<backend>/metrics.json``, ``timeseries.csv``, ``summary.md``) is
written, and ``report.md`` (PNGs beside it) and a self-contained
``report.html`` (the same content, figures as base64 data URIs) are rendered
from one :class:`sims.output.report.Document`, so the two never disagree.
``docs/compare.md`` describes the report and how the margin was chosen.

One module per job:

* :mod:`~sims.compare.run`: flying the backends (:func:`compare`);
* :mod:`~sims.compare.tilt`: how tilt is measured, the margin, the allowance;
* :mod:`~sims.compare.numbers`: what is measured on one run;
* :mod:`~sims.compare.results`: the result types;
* :mod:`~sims.compare.figures`: the comparison figures;
* :mod:`~sims.compare.outcome`: the outcome paragraph;
* :mod:`~sims.compare.document`: the report's layout and its two files.

Examples
--------
>>> import tempfile
>>> from sims.scenario import load_scenario
>>> short = load_scenario("aggressive").with_overrides(duration=2.0)
>>> with tempfile.TemporaryDirectory() as out:
...     report = compare(short, ["analytic", "daqp", "nosuch"], out_dir=out)
>>> [r.backend for r in report.runs], [s.backend for s in report.skipped]
(['analytic', 'daqp'], ['nosuch'])
"""

from ..output.report import to_html, to_markdown
from .document import report_document, write_report
from .figures import (
    FIGURES,
    formation_error_figure,
    input_difference_figure,
    solve_time_figure,
    tilt_figure,
    top_view_figure,
)
from .numbers import InputDifference, backend_numbers, input_difference
from .outcome import outcome_text
from .results import BackendRun, ComparisonReport, SkippedBackend
from .run import DEFAULT_BACKENDS, DEFAULT_SCENARIO, compare
from .tilt import DEFAULT_MARGIN_DEG, LINEARISATION_ALLOWANCE_DEG, tilt_series

__all__ = [
    "DEFAULT_BACKENDS",
    "DEFAULT_MARGIN_DEG",
    "DEFAULT_SCENARIO",
    "FIGURES",
    "LINEARISATION_ALLOWANCE_DEG",
    "BackendRun",
    "ComparisonReport",
    "InputDifference",
    "SkippedBackend",
    "backend_numbers",
    "compare",
    "formation_error_figure",
    "input_difference",
    "input_difference_figure",
    "outcome_text",
    "report_document",
    "solve_time_figure",
    "tilt_figure",
    "tilt_series",
    "to_html",
    "to_markdown",
    "top_view_figure",
    "write_report",
]
