"""Strict JSON output: what every ``metrics.json``, ``plan.json`` and ``--json`` report is
written with (RFC 8259: no NaN or infinity; numpy values as plain numbers and lists)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["json_safe", "write_json"]


def json_safe(data: Any) -> Any:
    """``data`` with every non-finite float (NaN, ±inf) replaced by None, numpy scalars and
    arrays as Python numbers and lists: what strict JSON (RFC 8259) can hold.

    Where a metric can be non-finite, its documentation says what ``null`` means.
    """
    if isinstance(data, dict):
        return {k: json_safe(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [json_safe(v) for v in data]
    if isinstance(data, np.ndarray):
        return json_safe(data.tolist())
    if isinstance(data, (bool, np.bool_)):
        return bool(data)
    if isinstance(data, (int, np.integer)):
        return int(data)
    if isinstance(data, (float, np.floating)):
        return float(data) if math.isfinite(data) else None
    return data


def write_json(path: Path, data: Any) -> None:
    """``data`` as strict, indented JSON with a final newline (non-finite numbers as null)."""
    path.write_text(json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n")
