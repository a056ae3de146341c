"""A campaign's results: one file per finished run, then one table of every run.

Every finished run is saved at once as ``runs/<run id>.json`` (its
parameters, outcome, code version and resolved scenario), written aside and
renamed into place, so a campaign killed at any moment keeps every run that
finished and no half-written one.  The machine that started the campaign
writes them (the workers return outcomes; they need no shared disk).  Reading
them back keys them by run id, so a run is never counted twice, however often
it was saved.

:func:`table_rows` and :func:`write_tables` turn the runs of the current
campaign into ``results.parquet`` and ``results.csv``: one row per run,
columns :func:`columns`.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .runs import Run

__all__ = [
    "OUTCOME",
    "RunStore",
    "columns",
    "is_timing",
    "record",
    "table_rows",
    "write_tables",
]

#: The outcome columns of every row, after the parameters (metrics follow).
OUTCOME = ("exit_code", "status", "violations", "violation_kinds", "error")
#: The campaign's summary numbers (:func:`sims.campaign.task.headline`), before the raw metrics.
HEADLINE = ("formation_rms_m", "formation_max_m", "max_tilt_deg")
#: Last columns: where and how long; they differ from one execution to the next.
WHERE = ("wall_time_s", "host")


def is_timing(column: str) -> bool:
    """Whether a column measures the execution (time, host) rather than the flight.

    Parameters
    ----------
    column : str
        A column of the table.

    Returns
    -------
    bool

    Examples
    --------
    >>> is_timing("metrics.solver_stats.median_us"), is_timing("formation_rms_m")
    (True, False)
    """
    return (
        column in WHERE
        or column.endswith("_us")
        or column in ("metrics.wall_time_s", "metrics.real_time_factor")
    )


def record(run: Run, outcome: Mapping[str, Any], version: str) -> dict[str, Any]:
    """What is saved of a finished run.

    Parameters
    ----------
    run : Run
        The run.
    outcome : mapping
        Its :func:`~sims.campaign.task.fly` outcome.
    version : str
        The campaign's code version.

    Returns
    -------
    dict
        ``run_id``, ``code_version``, ``params``, ``seed``, ``sample``,
        ``outcome``, ``scenario``.
    """
    return {
        "run_id": run.run_id,
        "code_version": version,
        "params": run.params,
        "seed": run.seed,
        "sample": run.sample,
        "outcome": dict(outcome),
        "scenario": run.scenario,
    }


def _json_safe(value: Any) -> Any:
    """NaN and infinities as None (JSON has neither)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


class RunStore:
    """The ``runs/`` folder of a campaign's output folder.

    Parameters
    ----------
    out_dir : str or Path
        The campaign's output folder (created if missing).
    """

    def __init__(self, out_dir: str | Path) -> None:
        self.folder = Path(out_dir) / "runs"
        self.folder.mkdir(parents=True, exist_ok=True)

    def save(self, rec: Mapping[str, Any]) -> Path:
        """Write one run's record atomically (aside, then renamed into place).

        Parameters
        ----------
        rec : mapping
            The run's :func:`record`.

        Returns
        -------
        pathlib.Path
            ``runs/<run_id>.json``.
        """
        path = self.folder / f"{rec['run_id']}.json"
        fd, tmp = tempfile.mkstemp(prefix=f".{rec['run_id']}.", dir=self.folder)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(_json_safe(rec), f, allow_nan=False)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    def finished(self) -> set[str]:
        """The ids of the runs saved so far (without reading them).

        Returns
        -------
        set of str
        """
        return {p.stem for p in self.folder.glob("*.json")}

    def load(self, ids: Iterable[str]) -> dict[str, dict[str, Any]]:
        """The records of ``ids`` that are saved.

        Parameters
        ----------
        ids : iterable of str
            Run ids.

        Returns
        -------
        dict of str to dict
            Run id -> record, for the ids saved (a damaged file counts as not run).
        """
        out = {}
        for rid in ids:
            try:
                rec = json.loads((self.folder / f"{rid}.json").read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if rec.get("run_id") == rid:
                out[rid] = rec
        return out


def _cell(value: Any) -> Any:
    """A parameter as a table cell: arrays and tables as JSON text."""
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return value


def table_rows(runs: Sequence[Run], records: Mapping[str, Mapping[str, Any]]) -> list[dict]:
    """One flat row per run of ``runs`` that has a record, in campaign order.

    The parameters are this campaign's (``run.params``): a record found under
    the same id may come from another campaign that reached the same scenario
    by other keys; only its outcome is taken.

    Parameters
    ----------
    runs : sequence of Run
        The campaign's runs.
    records : mapping of str to mapping
        Run id -> saved record (:meth:`RunStore.load`).

    Returns
    -------
    list of dict
        One row per run with a record.
    """
    rows = []
    for run in runs:
        rec = records.get(run.run_id)
        if rec is None:
            continue
        row: dict[str, Any] = {"run_id": run.run_id}
        row.update({k: _cell(v) for k, v in run.params.items()})
        row.update(seed=run.seed, sample=run.sample)
        row.update(rec["outcome"])
        rows.append(row)
    return rows


def columns(rows: Sequence[Mapping[str, Any]], axes: Sequence[str]) -> list[str]:
    """The table's columns: id, parameters, seed, sample, outcome, summary, metrics, where.

    Parameters
    ----------
    rows : sequence of mapping
        The table's rows.
    axes : sequence of str
        The campaign's axes (dotted keys), whose columns come first, in this order.

    Returns
    -------
    list of str
    """
    seen: dict[str, None] = {}
    for row in rows:
        seen.update(dict.fromkeys(row))
    fixed = {"run_id", "seed", "sample", *OUTCOME, *HEADLINE, *WHERE}
    params = [c for c in seen if c not in fixed and not c.startswith("metrics.")]
    # Axes first in the file's order, then their extra columns (wind speed, direction).
    params.sort(
        key=lambda c: (
            next((i for i, a in enumerate(axes) if c == a or c.startswith(a + ".")), 99),
            c,
        )
    )
    metrics = sorted(c for c in seen if c.startswith("metrics."))
    return ["run_id", *params, "seed", "sample", *OUTCOME, *HEADLINE, *metrics, *WHERE]


def _column_type(pa: Any, values: list[Any]) -> Any:
    """One Arrow type per column: bools stay bools, other numbers become float64."""
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.bool_()
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.int64()
    if present and all(isinstance(v, (int, float)) for v in present):
        return pa.float64()
    if not present:
        return pa.float64()
    return pa.string()


def write_tables(
    rows: Sequence[Mapping[str, Any]], axes: Sequence[str], out_dir: str | Path
) -> dict[str, Path]:
    """Write ``results.parquet`` and ``results.csv`` (the same table) into ``out_dir``.

    Parameters
    ----------
    rows : sequence of mapping
        The table's rows.
    axes : sequence of str
        The campaign's axes (:func:`columns`).
    out_dir : str or pathlib.Path
        The campaign's folder.

    Returns
    -------
    dict of str to pathlib.Path
        ``parquet`` and ``csv``.
    """
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    out = Path(out_dir)
    names = columns(rows, axes)
    arrays = []
    for name in names:
        values = [row.get(name) for row in rows]
        kind = _column_type(pa, values)
        if kind == pa.float64():
            values = [None if v is None else float(v) for v in values]
        elif kind == pa.string():
            values = [None if v is None else str(v) for v in values]
        arrays.append(pa.array(values, type=kind))
    table = pa.table(dict(zip(names, arrays, strict=True)))
    files = {"parquet": out / "results.parquet", "csv": out / "results.csv"}
    for key, write in (("parquet", pq.write_table), ("csv", pacsv.write_csv)):
        tmp = files[key].with_name(f".{files[key].name}.partial")
        write(table, tmp)
        os.replace(tmp, files[key])
    return files
