"""The campaign's per-run rows as a Parquet table (pyarrow), for analysis in pandas, polars, DuckDB or Spark.

Why a table beside runs.jsonl: JSON lines are the stream (append-only, one line per finished run, safe to resume);
a columnar file is what 10,000 runs are read back with. Every field of a row becomes a column — the columns are the
union of the rows' keys, nothing is listed here, so a field added to the per-run result (`RunResult.metrics`)
appears without a change to this file. Numbers, strings and booleans keep their type (missing → null); nested
values (per-pair lists, per-cause counters) are stored as JSON text, one column each.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def _is_scalar(v: Any) -> bool:
    return v is None or isinstance(v, (bool, int, float, str))


def columns(rows: Sequence[dict[str, Any]]) -> dict[str, list]:
    """Column name -> values, in first-seen key order; a key whose values are ever nested is JSON text."""
    names: dict[str, None] = {}
    for r in rows:
        names.update(dict.fromkeys(r))
    out = {}
    for name in names:
        values = [r.get(name) for r in rows]
        if all(_is_scalar(v) for v in values):
            kinds = {type(v) for v in values if v is not None}
            if kinds <= {int, float} and float in kinds:   # 3 and 3.5 in one column: a float column
                values = [None if v is None else float(v) for v in values]
            elif len(kinds) > 1:
                values = [None if v is None else json.dumps(v) for v in values]
            out[name] = values
        else:
            out[name] = [None if v is None else json.dumps(v, sort_keys=True) for v in values]
    return out


def write_parquet(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Write `rows` to `path` (Parquet), atomically (a reader never sees half a file)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table(columns(rows)) if rows else pa.table({})
    tmp = path.with_suffix(path.suffix + ".tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)
    return path
