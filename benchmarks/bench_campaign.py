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
alone, over the sum of the runs' own wall times as the workers measured them). The share of the
time the 2 workers were running a row tells the campaign's part of the speed-up from the
machine's (on a machine shared with other work the runs themselves slow down).

The ways run in interleaved rounds of 10 rows, so that a change in the machine's load hits all.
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

#: 5 masses x 4 μ x 2 replicates = 40 runs, flown in 4 rounds of 10 (one μ each).
MASSES = [0.7, 0.85, 1.0, 1.15, 1.3]
MUS = [0.4, 0.6, 0.8, 1.0]
REPLICATES = 2


def _chunk(mu: float) -> CampaignSpec:
    """The rows of one μ: the same rows (and run seeds) as in the whole 40-row campaign."""
    return CampaignSpec(
        name="bench", grid={"box.mass": MASSES, "box.mu": [mu]}, replicates=REPLICATES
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


def _campaign(spec: CampaignSpec, backend: str, workers: int, out: Path) -> tuple[float, float]:
    """Wall time of the campaign, and the sum of its runs' own wall times (``wall_s``), s."""
    t0 = time.perf_counter()
    result = run_campaign(
        spec, out, workers=workers, backend=backend, keep_runs="none", report=False
    )
    wall = time.perf_counter() - t0
    return wall, sum(float(r["wall_s"]) for r in result.rows)


def main() -> str:
    pivot.run()  # warm-up: imports, first-call costs
    try:
        import ray
    except ImportError:
        ray = None
    totals = dict.fromkeys(("serial", "threads", "local1", "local2", "ray"), 0.0)
    runs1 = runs2 = 0.0
    n = 0
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        if ray is not None:
            from hydrus_pivot.campaign.backends import init_local_ray

            init_local_ray(ray, 2)
            _campaign(_chunk(MUS[0]), "ray", 2, root / "ray-warm")  # Ray's workers started
        try:
            # Round by round, every way on the same 10 rows: a machine shared with other work
            # slows every way alike.
            for k, mu in enumerate(MUS):
                spec = _chunk(mu)
                rows = spec.rows()
                n += len(rows)
                totals["serial"] += _serial(rows)
                totals["threads"] += _threads(rows, 2)
                wall, own = _campaign(spec, "local", 1, root / f"local1-{k}")
                totals["local1"] += wall
                runs1 += own
                wall, own = _campaign(spec, "local", 2, root / f"local2-{k}")
                totals["local2"] += wall
                runs2 += own
                if ray is not None:
                    totals["ray"] += _campaign(spec, "ray", 2, root / f"ray-{k}")[0]
        finally:
            if ray is not None:
                ray.shutdown()
    names = {
        "serial": "serial loop of pivot.run",
        "threads": "2 threads (ThreadPoolExecutor)",
        "local1": "local backend, 1 worker",
        "local2": "local backend, 2 workers",
        "ray": "Ray backend, local, 2 CPUs",
    }
    timings = [
        Timing(names[k], v, v, 1) for k, v in totals.items() if k != "ray" or ray is not None
    ]
    out = table(
        f"Campaign of {n} pivot runs (no recordings), in 4 interleaved rounds",
        timings,
        unit="ms",
        per=n,
        per_name="run",
    )
    serial, local1, local2 = totals["serial"], totals["local1"], totals["local2"]
    lines = [
        "",
        f"- local (2 workers) over the serial loop: {serial / local2:.2f}x the throughput "
        "(goal >= 1.8x)",
        f"- 2 threads over the serial loop: {serial / totals['threads']:.2f}x",
        f"- campaign overhead per run (1 worker vs the serial loop): {local1 / serial - 1:+.1%} "
        "(goal <= 5 %)",
        f"- campaign machinery per run (1-worker wall over the sum of the runs' own wall "
        f"times): {local1 / runs1 - 1:+.1%}",
        f"- workers kept busy (2 workers: the runs' own wall times over 2 x the campaign's "
        f"wall): {runs2 / (2 * local2):.1%}",
    ]
    if ray is not None:
        lines.append(
            f"- Ray (local, 2 CPUs) against local (2 workers): {totals['ray'] / local2 - 1:+.1%} "
            "wall (goal within 15 %)"
        )
    else:
        lines.append("- Ray not installed: pip install 'hydrus-pivot[cluster]'")
    return out + "\n" + "\n".join(lines)


if __name__ == "__main__":
    print(main())
