"""A sweep's results on disk: ``runs.jsonl``, the append log (one JSON line per finished run, written as each
run ends, so an interrupted sweep loses nothing it finished), and ``runs.parquet`` written from it."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import IO, Any

__all__ = ["LOG_NAME", "PARQUET_NAME", "append_row", "read_log", "write_parquet"]

LOG_NAME = "runs.jsonl"
PARQUET_NAME = "runs.parquet"


def read_log(path: Path) -> dict[str, dict[str, Any]]:
    """The rows of the log at ``path`` by run key (the last row of a key wins); a line cut short by an
    interruption is ignored. An absent log is empty."""
    rows: dict[str, dict[str, Any]] = {}
    if not path.is_file():
        return rows
    with path.open(encoding="utf-8") as fh:
        for line in fh:
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue  # the line being written when the sweep stopped
            if isinstance(row, dict) and isinstance(row.get("key"), str):
                rows[row["key"]] = row
    return rows


def append_row(fh: IO[str], row: Mapping[str, Any]) -> None:
    """Append ``row`` to the open log as one line, on disk before the next run is counted."""
    fh.write(json.dumps(row) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


def write_parquet(rows: Iterable[Mapping[str, Any]], path: Path) -> None:
    """Write ``rows`` (flat dicts; a key absent from a row is null there) as a Parquet table. A column whose
    values have no common Arrow type (a metric that is a number in one run and text in another) is stored as
    their JSON text."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = list(rows)
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    arrays = {}
    for name in columns:
        values = [row.get(name) for row in rows]
        try:
            arrays[name] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            arrays[name] = pa.array([None if v is None else json.dumps(v) for v in values], type=pa.string())
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(pa.table(arrays) if arrays else pa.table({"run": pa.array([], pa.int64())}), tmp)
    os.replace(tmp, path)
