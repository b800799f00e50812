"""A sweep's output folder: the plan, the journal of finished runs, the tables and the figure.

Every finished run is appended to ``runs.jsonl`` (one JSON object per line, flushed and
synced) as soon as it arrives, in whatever order the workers finish; the tables
``results.csv`` and ``results.parquet`` are rewritten from the journal, sorted by run
index, at the end of the sweep and when it is interrupted. ``--resume`` reads the journal
and runs only what is missing. Floats are written with ``repr`` (CSV) and as float64
(Parquet), so a table read back gives the same bits.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

from taskdsl.errors import Location, SpecError
from taskdsl.sweep.plan import Plan

PLAN = "plan.json"
JOURNAL = "runs.jsonl"
CSV = "results.csv"
PARQUET = "results.parquet"
FIGURE = "summary.png"
#: Columns written first, in this order; then the keys, then the metrics.
LEAD_COLUMNS = ("run", "seed", "variant", "status", "error")


def atomic_write(path: Path, write) -> None:
    """``write(tmp)`` to a temporary name beside ``path``, then renamed over it: never a half-written file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_plan(out: Path, plan: Plan) -> None:
    data = {"digest": plan.digest, **plan.to_dict()}
    atomic_write(out / PLAN, lambda p: p.write_text(json.dumps(data, indent=1) + "\n"))


def check_resume(out: Path, plan: Plan, resume: bool) -> list[dict[str, Any]]:
    """The rows already finished in ``out`` (for ``--resume``), after checking the plan is the same.

    Raises:
        SpecError: ``--resume`` without an earlier sweep, or of another plan; an earlier sweep
            in ``out`` without ``--resume`` (its results are not overwritten).
    """
    if not resume:
        if read_journal(out):  # a plan without a finished run holds nothing to keep
            raise SpecError(
                f"{out} holds an earlier sweep; give --resume to continue it, or another --out folder",
                Location("--out"),
            )
        return []
    if not (out / PLAN).exists():
        raise SpecError(f"{out} holds no sweep to resume (no {PLAN})", Location("--resume"))
    try:
        earlier = json.loads((out / PLAN).read_text()).get("digest")
    except (OSError, ValueError) as exc:
        raise SpecError(
            f"{out / PLAN} cannot be read ({exc}); give another --out folder", Location("--resume")
        ) from None
    if earlier != plan.digest:
        raise SpecError(
            f"{out} holds a sweep of another plan (other spec, keys, values, seeds or duration); "
            "--resume continues only the same command line",
            Location("--resume"),
        )
    return read_journal(out)


def read_journal(out: Path) -> list[dict[str, Any]]:
    """The journal's rows; a last line cut short by a kill is ignored (that run is run again)."""
    rows: dict[int, dict[str, Any]] = {}
    path = out / JOURNAL
    if not path.exists():
        return []
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        rows[int(row["run"])] = row
    return [rows[i] for i in sorted(rows)]


class Journal:
    """Appends finished rows to ``runs.jsonl``, one synced line each."""

    def __init__(self, out: Path) -> None:
        self._file = open(out / JOURNAL, "a", encoding="utf-8")  # noqa: SIM115  (closed by close())

    def append(self, row: dict[str, Any]) -> None:
        self._file.write(json.dumps(row, allow_nan=True) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def columns_of(rows: list[dict[str, Any]], keys: list[str], lead: tuple[str, ...] = ()) -> list[str]:
    columns = list(lead) + list(LEAD_COLUMNS) + [k for k in keys if k not in lead]
    for row in rows:
        columns += [c for c in row if c not in columns]
    return columns


def write_tables(
    out: Path, rows: list[dict[str, Any]], keys: list[str], stem: str = "results", lead: tuple[str, ...] = ()
) -> list[Path]:
    """``<stem>.csv`` and ``<stem>.parquet``: one row per run, sorted by run index; ``lead``:
    columns before the usual ones (a study's trial, objective and feasibility)."""
    rows = sorted(rows, key=lambda r: int(r["run"]))
    columns = columns_of(rows, keys, lead)

    def cell(value: Any) -> str:
        if value is None:
            return ""
        if isinstance(value, float):
            return "nan" if math.isnan(value) else repr(value)
        return str(value)

    def write_csv(path: Path) -> None:
        with open(path, "w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            writer.writerow(columns)
            for row in rows:
                writer.writerow([cell(row.get(c)) for c in columns])

    csv_path, parquet_path = out / f"{stem}.csv", out / f"{stem}.parquet"
    atomic_write(csv_path, write_csv)
    atomic_write(parquet_path, lambda p: _write_parquet(p, rows, columns))
    return [csv_path, parquet_path]


def _write_parquet(path: Path, rows: list[dict[str, Any]], columns: list[str]) -> None:
    import pyarrow as pa  # type: ignore[import-untyped]
    import pyarrow.parquet as pq  # type: ignore[import-untyped]

    arrays = {}
    for column in columns:
        values = [row.get(column) for row in rows]
        present = [v for v in values if v is not None]
        if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
            arrays[column] = pa.array(values, type=pa.int64())
        elif present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
            arrays[column] = pa.array([None if v is None else float(v) for v in values], type=pa.float64())
        else:
            arrays[column] = pa.array([None if v is None else str(v) for v in values], type=pa.string())
    pq.write_table(pa.table(arrays), path)


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))
