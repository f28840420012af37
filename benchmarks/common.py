"""Shared helpers of the benchmarks: robust timing and a side-by-side table."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass
class Timing:
    """Median and spread of repeated calls, seconds per call."""

    name: str
    median_s: float
    best_s: float
    repeats: int


def timeit(name: str, fn: Callable[[], object], *, repeats: int = 30, warmup: int = 3) -> Timing:
    """Calls ``fn`` ``warmup`` times untimed, then ``repeats`` times; median and best."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return Timing(name, statistics.median(samples), min(samples), repeats)


def table(
    title: str, rows: list[Timing], *, unit: str = "us", per: int = 1, per_name: str = ""
) -> str:
    """A markdown table: median, best, per-item cost and the ratio to the first row."""
    scale = {"us": 1e6, "ms": 1e3, "ns": 1e9}[unit]
    ref = rows[0].median_s
    lines = [f"### {title}", ""]
    head = f"| implementation | median [{unit}] | best [{unit}] |"
    sep = "|---|---:|---:|"
    if per > 1:
        head += f" per {per_name} [{unit}] |"
        sep += "---:|"
    head += " time / ours |"
    sep += "---:|"
    lines += [head, sep]
    for r in rows:
        line = f"| {r.name} | {r.median_s * scale:.1f} | {r.best_s * scale:.1f} |"
        if per > 1:
            line += f" {r.median_s * scale / per:.2f} |"
        line += f" {r.median_s / ref:.3g}x |"
        lines.append(line)
    return "\n".join(lines)
