"""Campaign throughput: a 40-run pivot campaign (no recordings) on every backend.

Side by side on the same 40 rows (box mass × μ × seeds, the default mission):

- a plain serial loop of ``pivot.run`` in this process (the reference);
- threads: the same calls on a ``ThreadPoolExecutor`` with 2 threads (the Rust run loop
  releases the GIL; measured to choose between threads and processes);
- the local backend on 1 and on 2 worker processes (``run_campaign``, ``keep_runs="none"``);
- the Ray backend, Ray started locally with 2 CPUs (start-up excluded: it is paid once).

The issue's goals: local on 2 cores ≥ 1.8× the serial loop's throughput; Ray within 15 % of
local; the campaign machinery's overhead per run ≤ 5 % of the run itself, measured as the
1-worker campaign's wall time over the serial loop's, minus one (and, closer to the machinery
alone, over the sum of the runs' own wall times as the workers measured them).
"""

from __future__ import annotations

import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from hydrus_pivot.campaign import CampaignSpec, build_kwargs, run_campaign
from hydrus_pivot.experiments import pivot

from common import Timing, table

#: 5 masses x 4 μ x 2 replicates = 40 runs.
SPEC = CampaignSpec(
    name="bench",
    grid={"box.mass": [0.7, 0.85, 1.0, 1.15, 1.3], "box.mu": [0.4, 0.6, 0.8, 1.0]},
    replicates=2,
)


def _serial(rows: list[Any]) -> float:
    t0 = time.perf_counter()
    for row in rows:
        values = {k: v for k, v in row.factors.items() if k != "replicate"}
        try:
            pivot.run(**build_kwargs("pivot", values), seed=row.run_seed)
        except Exception:  # an infeasible row costs what it costs in the campaign too
            pass
    return time.perf_counter() - t0


def _threads(rows: list[Any], n: int) -> float:
    def one(row: Any) -> None:
        values = {k: v for k, v in row.factors.items() if k != "replicate"}
        try:
            pivot.run(**build_kwargs("pivot", values), seed=row.run_seed)
        except Exception:
            pass

    t0 = time.perf_counter()
    with ThreadPoolExecutor(n) as pool:
        list(pool.map(one, rows))
    return time.perf_counter() - t0


def _campaign(backend: str, workers: int, root: Path) -> tuple[float, float]:
    """Wall time of the campaign, and the sum of its runs' own wall times (``wall_s``), s."""
    out = root / f"{backend}-{workers}"
    t0 = time.perf_counter()
    result = run_campaign(
        SPEC, out, workers=workers, backend=backend, keep_runs="none", report=False
    )
    wall = time.perf_counter() - t0
    return wall, sum(float(r["wall_s"]) for r in result.rows)


def main() -> str:
    rows = SPEC.rows()
    n = len(rows)
    pivot.run()  # warm-up: imports, first-call costs
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        serial = _serial(rows)
        threads = _threads(rows, 2)
        local1, runs1 = _campaign("local", 1, root)
        local2, _ = _campaign("local", 2, root)
        lines = []
        ray_s = None
        try:
            import ray

            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
            try:
                _campaign("ray", 2, root / "warm")  # workers started and the package imported
                ray_s, _ = _campaign("ray", 2, root)
            finally:
                ray.shutdown()
        except ImportError:
            lines.append("(Ray not installed: pip install 'hydrus-pivot[cluster]')")
    timings = [
        Timing("serial loop of pivot.run", serial, serial, 1),
        Timing("2 threads (ThreadPoolExecutor)", threads, threads, 1),
        Timing("local backend, 1 worker", local1, local1, 1),
        Timing("local backend, 2 workers", local2, local2, 1),
    ]
    if ray_s is not None:
        timings.append(Timing("Ray backend, local, 2 CPUs", ray_s, ray_s, 1))
    out = table(
        f"Campaign of {n} pivot runs (no recordings)", timings, unit="ms", per=n, per_name="run"
    )
    speedup = serial / local2
    overhead = local1 / serial - 1
    machinery = local1 / runs1 - 1
    lines += [
        "",
        f"- local (2 workers) over the serial loop: {speedup:.2f}x the throughput (goal >= 1.8x)",
        f"- 2 threads over the serial loop: {serial / threads:.2f}x",
        f"- campaign overhead per run (1 worker vs the serial loop): {overhead:+.1%} (goal <= 5 %)",
        f"- campaign machinery per run (1-worker wall over the sum of the runs' own wall "
        f"times): {machinery:+.1%}",
    ]
    if ray_s is not None:
        lines.append(
            f"- Ray (local, 2 CPUs) against local (2 workers): {ray_s / local2 - 1:+.1%} wall "
            "(goal within 15 %)"
        )
    return out + "\n" + "\n".join(lines)


if __name__ == "__main__":
    print(main())
