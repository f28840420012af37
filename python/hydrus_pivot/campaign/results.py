"""``results.parquet``: one row per run, written atomically; ``summary.json``.

Columns, in order: ``row`` (index), ``row_id``, every factor (grid, draws, ``replicate``; the
factor names as column names, ``box.mass``), ``run_seed``, ``status``, ``failure_reason``,
``error``, ``attempts`` (1, or 2 after a worker died), ``wall_s`` (the run's wall time, s), then
every scalar metric of the experiment (``success``, ``max_force_error_n``, ...; a metric that
is a dict of scalars flattens to ``name.key``). A metric a row does not have is null. The
resolved spec's TOML is in the file's metadata under ``hydrus_pivot.spec``.

The file is rewritten whole (to a temporary sibling, then renamed over the old one), so it is
always a complete, valid Parquet file, also when a campaign is interrupted.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ..rundir import atomic_file

__all__ = [
    "RESULTS",
    "SPEC",
    "SUMMARY",
    "TIMING_COLUMNS",
    "read_rows",
    "summarize",
    "write_rows",
]

#: File names in a campaign folder.
RESULTS, SPEC, SUMMARY = "results.parquet", "spec.toml", "summary.json"
#: The columns that differ between two runs of the same row (wall-clock timing).
TIMING_COLUMNS = ("wall_s", "wall_time_s", "real_time_factor")
_HEAD = ("row", "row_id")
_TAIL = ("run_seed", "status", "failure_reason", "error", "attempts", "wall_s")


def _columns(rows: Sequence[dict[str, Any]], factors: Sequence[str]) -> list[str]:
    names = [*_HEAD, *factors, *_TAIL]
    seen = set(names)
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                names.append(k)
    return names


def write_rows(
    path: Path, rows: Iterable[dict[str, Any]], factors: Sequence[str], spec_toml: str
) -> None:
    """Writes ``rows`` (sorted by ``row``) as Parquet at ``path``, atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    ordered = sorted(rows, key=lambda r: int(r["row"]))
    names = _columns(ordered, factors)
    arrays = {}
    for name in names:
        values = [r.get(name) for r in ordered]
        if all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in values if v is not None
        ):
            if any(isinstance(v, float) for v in values) and name not in ("row", "attempts"):
                values = [None if v is None else float(v) for v in values]
        arrays[name] = pa.array(values)
    table = pa.table(arrays).replace_schema_metadata({"hydrus_pivot.spec": spec_toml})
    with atomic_file(path) as tmp:
        pq.write_table(table, tmp)


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``results.parquet`` as dicts (NaN kept as NaN, nulls as None)."""
    import pyarrow.parquet as pq

    rows: list[dict[str, Any]] = pq.read_table(path).to_pylist()
    return rows


def summarize(rows: Sequence[dict[str, Any]], total: int, **extra: Any) -> dict[str, Any]:
    """The campaign's ``summary.json``: rows done of ``total``, the count per status and per
    failure reason, the success rate (of the rows done) and the mean run wall time."""
    status = Counter(str(r["status"]) for r in rows)
    reasons = Counter(str(r["failure_reason"]) for r in rows if r.get("failure_reason"))
    walls = [float(r["wall_s"]) for r in rows if r.get("wall_s") is not None]
    done = len(rows)
    return {
        **extra,
        "rows": total,
        "done": done,
        "complete": done == total,
        "success_rate": status["success"] / done if done else math.nan,
        "status": dict(sorted(status.items())),
        "failure_reasons": dict(reasons.most_common()),
        "mean_run_wall_s": sum(walls) / len(walls) if walls else math.nan,
    }
