"""Running a campaign: resolve, skip what is done, fly the rest, write the table and report.

:func:`run_campaign` is what ``formctl campaign`` does.  The output folder
holds ``runs/`` (one file per finished run, :mod:`sims.campaign.results`),
``campaign.json`` (what the table was last written from), ``results.parquet``,
``results.csv``, ``report.md``, ``report.html`` and the figures.  It is
reused on purpose: a rerun skips every run whose id is already in ``runs/``
(same scenario, same code), so an interrupted campaign resumes and a grown
one (more seeds, more values) flies only the new runs.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..output.outdir import RUN_MARKERS, OutputFolderError
from .execute import Engine, execute, require_dependencies
from .report import write_report
from .results import RunStore, record, table_rows, write_tables
from .runs import Run, resolve
from .spec import CampaignSpec
from .task import RunTask

__all__ = ["CampaignOutcome", "run_campaign"]

#: Files that make a folder a campaign folder (it may be reused).
CAMPAIGN_MARKERS = frozenset({"runs", "campaign.json"})


@dataclass(frozen=True)
class CampaignOutcome:
    """What a campaign did.

    Parameters
    ----------
    total : int
        Runs of the campaign (each id once).
    skipped : int
        Runs found finished in ``runs/`` and not flown again.
    flown : int
        Runs flown now and stored.
    failed : int
        Runs in the table whose exit code is not 0 (they are data, not errors).
    lost : dict of str to str, default {}
        Run id -> reason, for runs that could not be completed (not stored).
    duplicates : int, default 0
        Combinations that coincide with another run (flown once).
    wall_time_s : float, default 0.0
        Wall time of the campaign [s].
    files : dict of str to pathlib.Path, default {}
        Name -> path of what was written.
    """

    total: int
    skipped: int
    flown: int
    failed: int
    lost: dict[str, str] = field(default_factory=dict)
    duplicates: int = 0
    wall_time_s: float = 0.0
    files: dict[str, Path] = field(default_factory=dict)


def _check_folder(out: Path) -> None:
    """Refuse a folder that is a file, or holds something that is not a campaign."""
    if out.exists() and not out.is_dir():
        raise OutputFolderError(f"output folder {str(out)!r} exists and is not a folder")
    if out.is_dir():
        entries = {p.name for p in out.iterdir()}
        if entries and not entries & CAMPAIGN_MARKERS:
            what = " (a formctl simulate/compare run)" if entries & RUN_MARKERS else ""
            raise OutputFolderError(
                f"output folder {str(out)!r} is not empty and holds no campaign{what}; "
                "choose another folder"
            )


def _digest(ids: list[str]) -> str:
    return hashlib.sha256("\n".join(ids).encode()).hexdigest()


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    engine: Engine,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> CampaignOutcome:
    """Run ``spec`` on ``engine`` into ``out_dir``; see the module docstring.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (:func:`~sims.campaign.spec.load_campaign`).
    out_dir : str or Path
        The campaign's folder, created or reused.
    engine : Engine
        Local workers or a scheduler address.
    progress : callable, optional
        ``progress(k, n)`` after each of the ``n`` runs flown now arrives.

    Returns
    -------
    CampaignOutcome

    Raises
    ------
    CampaignError
        A value the scenario refuses (before anything flies).
    OutputFolderError
        ``out_dir`` is a file, or a non-empty folder that holds no campaign.
    MissingDependencyError, SchedulerError
        Dask or pyarrow missing; the scheduler cannot be reached.
    """
    t0 = time.perf_counter()
    if not isinstance(spec, CampaignSpec):
        raise TypeError(f"spec must be a CampaignSpec, got {type(spec).__name__}")
    if not isinstance(engine, Engine):
        raise TypeError(f"engine must be an Engine, got {type(engine).__name__}")
    out = Path(out_dir)
    _check_folder(out)
    require_dependencies()
    resolved = resolve(spec)
    store = RunStore(out)
    finished = store.finished()
    todo = [r for r in resolved.runs if r.run_id not in finished]
    by_id: dict[str, Run] = {r.run_id: r for r in todo}
    lost: dict[str, str] = {}
    flown = 0

    def done(task: RunTask, outcome: dict[str, Any]) -> None:
        nonlocal flown
        store.save(record(by_id[task.run_id], outcome, resolved.code_version))
        flown += 1
        if progress is not None:
            progress(flown + len(lost), len(todo))

    def failed(task: RunTask, why: str) -> None:
        lost[task.run_id] = why
        if progress is not None:
            progress(flown + len(lost), len(todo))

    tasks = [RunTask(r.run_id, resolved.code_version, r.scenario) for r in todo]
    execute(tasks, engine, done, failed)

    records = store.load(r.run_id for r in resolved.runs)
    rows = table_rows(resolved.runs, records)
    ids = [row["run_id"] for row in rows]
    manifest_path = out / "campaign.json"
    manifest = {
        "name": spec.name,
        "source": spec.source,
        # Another campaign with the same runs (other keys, other text) needs its own table.
        "spec_digest": hashlib.sha256(repr(spec).encode()).hexdigest(),
        "code_version": resolved.code_version,
        "runs": len(resolved.runs),
        "rows": len(rows),
        "rows_digest": _digest(ids),
        "lost": lost,
    }
    files = {
        name: out / name for name in ("results.parquet", "results.csv", "report.md", "report.html")
    }
    try:
        previous = json.loads(manifest_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        previous = None
    # Nothing new: the table and report on disk are already these rows (a rerun stays fast).
    if previous != manifest or not all(p.exists() for p in files.values()):
        axes = spec.axes
        write_tables(rows, axes, out)
        write_report(spec, rows, out, lost=lost, engine=engine.describe())
        manifest_path.write_text(json.dumps(manifest, indent=1), encoding="utf-8")
    return CampaignOutcome(
        total=len(resolved.runs),
        skipped=len(resolved.runs) - len(todo),
        flown=flown,
        failed=sum(1 for row in rows if row["exit_code"] != 0),
        lost=lost,
        duplicates=resolved.duplicates,
        wall_time_s=time.perf_counter() - t0,
        files=files,
    )
