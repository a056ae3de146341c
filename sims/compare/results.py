"""What a comparison produced: a `BackendRun` per flown backend, gathered in a report."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..log import SimulationLog
from ..scenario import Scenario
from .numbers import InputDifference

__all__ = ["BackendRun", "ComparisonReport", "SkippedBackend"]


@dataclass(frozen=True)
class BackendRun:
    """One backend's closed loop.

    Parameters
    ----------
    backend : str
        Registry name.
    constrained : bool
        False for ``"analytic"`` (the paper's unconstrained solution).
    log : SimulationLog
        The run, with ``moments``, ``analytic_moments`` and ``active_constraints``.
    metrics : dict
        :func:`sims.evaluation.metrics.compute_metrics` of the run, as in its ``metrics.json``.
    folder : pathlib.Path
        The run's output folder.
    numbers : dict
        What the report prints for it (:func:`~sims.compare.numbers.backend_numbers`).
    difference : InputDifference
        Per-step differences against the closed form.
    """

    backend: str
    constrained: bool
    log: SimulationLog
    metrics: dict[str, Any]
    folder: Path
    numbers: dict[str, Any]
    difference: InputDifference

    @property
    def completed(self) -> bool:
        """True when the run ended normally (not on a runaway, NaN or solver failure)."""
        return self.log.exit_status.ok


@dataclass(frozen=True)
class SkippedBackend:
    """A requested backend that did not fly: not installed, failed to build or to run.

    Parameters
    ----------
    backend : str
        Registry name.
    reason : str
        Why, in one line.
    """

    backend: str
    reason: str


@dataclass
class ComparisonReport:
    """What :func:`~sims.compare.run.compare` produced.

    Parameters
    ----------
    scenario : Scenario
        The scenario as flown by every backend (before the per-backend
        controller overrides).
    tilt_limit_deg : float
        The tilt limit [deg].
    margin_deg : float
        The margin [deg] taken off it in the linear model.
    soft : bool
        Whether the tilt constraint was slack-penalised.
    runs : list of BackendRun
        In the order requested.
    skipped : list of SkippedBackend
        With the reason.
    outcome : str, default ""
        The outcome paragraph of the report (:func:`~sims.compare.outcome.outcome_text`).
    out_dir : pathlib.Path, default Path(".")
        The report folder.
    files : dict of str to pathlib.Path, default {}
        ``"report_md"``, ``"report_html"`` and one entry per figure -> path.
    """

    scenario: Scenario
    tilt_limit_deg: float
    margin_deg: float
    soft: bool
    runs: list[BackendRun]
    skipped: list[SkippedBackend]
    outcome: str = ""
    out_dir: Path = Path(".")
    files: dict[str, Path] = field(default_factory=dict)

    def run(self, backend: str) -> BackendRun:
        """The run of ``backend``.

        Parameters
        ----------
        backend : str
            Registry name.

        Returns
        -------
        BackendRun

        Raises
        ------
        KeyError
            If ``backend`` did not fly (it is then in :attr:`skipped`).
        """
        for r in self.runs:
            if r.backend == backend:
                return r
        flown = ", ".join(r.backend for r in self.runs) or "none"
        raise KeyError(f"backend {backend!r} has no run in this report; flown: {flown}")

    @property
    def analytic(self) -> BackendRun | None:
        """The unconstrained analytic run, if it flew."""
        return next((r for r in self.runs if not r.constrained), None)

    @property
    def constrained(self) -> list[BackendRun]:
        """The runs with the tilt constraint."""
        return [r for r in self.runs if r.constrained]

    def relocate(self, out_dir: str | Path) -> None:
        """Point :attr:`out_dir`, :attr:`files` and the runs' folders at ``out_dir``.

        For a report written in one folder and moved whole to another (the
        command line writes into a temporary sibling and renames it).

        Parameters
        ----------
        out_dir : str or pathlib.Path
            The folder the report now is in.
        """
        new, old = Path(out_dir), self.out_dir

        def moved(path: Path) -> Path:
            try:
                return new / Path(path).relative_to(old)
            except ValueError:
                return Path(path)

        self.files = {k: moved(p) for k, p in self.files.items()}
        self.runs[:] = [dataclasses.replace(r, folder=moved(r.folder)) for r in self.runs]
        self.out_dir = new

    def add(self, item: BackendRun | SkippedBackend) -> None:
        """Append a flown run to :attr:`runs`, a skipped backend to :attr:`skipped`.

        Parameters
        ----------
        item : BackendRun or SkippedBackend
            The backend's outcome.
        """
        if isinstance(item, BackendRun):
            self.runs.append(item)
        else:
            self.skipped.append(item)
