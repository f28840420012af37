"""Running a campaign: check the spec, run the missing rows, keep the table saved as it grows.

The campaign folder holds ``spec.toml`` (the resolved spec, written before the first run),
``results.parquet`` (rewritten atomically after finished rows, at most once a second, and at the
end), ``summary.json``, the plots of :mod:`hydrus_pivot.campaign.report` and ``runs/`` (the run
folders ``--keep-runs`` asks for). Ctrl-C stops the workers, writes the finished rows and
re-raises; ``resume=True`` on the same folder runs only the rows missing from the table.
"""

from __future__ import annotations

import ast
import contextlib
import inspect
import multiprocessing
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import Interrupted, InvalidParamsError, OutputError
from ..jsonio import write_json
from ..progress import _enabled
from ..rundir import check_out_dir
from .backends import BACKENDS, Rows, default_workers, run_local, run_ray
from .factors import experiment_name
from .report import draw_report
from .results import RESULTS, SPEC, SUMMARY, read_rows, summarize, write_rows
from .spec import CampaignSpec, Row
from .worker import Task

__all__ = ["KEEP_RUNS", "CampaignResult", "run_campaign"]

#: The choices of ``keep_runs``: which rows get a run folder under ``runs/``.
KEEP_RUNS = ("none", "failed", "all")
#: Seconds between two checkpoints of ``results.parquet`` while the campaign runs.
CHECKPOINT_S = 1.0


@dataclass
class CampaignResult:
    """What :func:`run_campaign` returns.

    Attributes:
        out: The campaign folder.
        rows: Every finished row (this run's and, with ``resume``, the earlier ones), by index.
        summary: The content of ``summary.json``.
        ran: Rows run by this call (the others were in the table already).
        plots: The PNG files drawn.
    """

    out: Path
    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    ran: int
    plots: list[Path]


def _task(spec: CampaignSpec, row: Row, keep: str, out: Path, threads: int) -> Task:
    values = {**spec.fixed, **{k: v for k, v in row.factors.items() if k != "replicate"}}
    return Task(
        experiment=spec.runnable(),
        values=values,
        seed=row.run_seed,
        row=row.index,
        row_id=row.row_id,
        keep=keep,
        runs_dir=str(out / "runs"),
        recording_id=f"{spec.name}-row{row.index:05d}-{row.row_id}",
        threads=threads,
    )


def _prepare(spec: CampaignSpec, out: Path, resume: bool) -> list[dict[str, Any]]:
    """Checks the folder; returns the rows finished earlier (``resume``)."""

    if not resume:
        if out.is_dir() and any(out.iterdir()):
            what = "a campaign" if (out / SPEC).exists() else "files"
            raise OutputError(
                f"cannot write the campaign folder {out}: it holds {what} (pass --resume to "
                "continue the campaign in it, or name a new folder)"
            )
        check_out_dir(out)
        return []
    if not (out / SPEC).is_file():
        raise OutputError(f"cannot resume the campaign in {out}: it holds no {SPEC}")
    earlier = CampaignSpec.from_toml(out / SPEC)
    if earlier.to_dict() != spec.to_dict():
        raise InvalidParamsError(
            f"cannot resume the campaign in {out}: its {SPEC} differs from the spec given "
            "(resume with the same spec, or start a new folder)"
        )
    return read_rows(out / RESULTS) if (out / RESULTS).is_file() else []


def _backend_rows(backend: str, tasks: list[Task], workers: int, address: str | None) -> Rows:
    if backend == "ray":
        return run_ray(tasks, workers, address)
    return run_local(tasks, workers)


def _bar(total: int, initial: int, desc: str) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total, initial=initial, desc=desc, unit="run", disable=not _enabled(), smoothing=0.1
    )


#: What the guard of a script that starts a campaign looks like.
MAIN_GUARD = 'if __name__ == "__main__":'


def _is_main_guard(node: ast.stmt) -> bool:
    """Whether ``node`` is ``if __name__ == "__main__":`` (either operand order)."""
    if not isinstance(node, ast.If) or not isinstance(node.test, ast.Compare):
        return False
    t = node.test
    if len(t.ops) != 1 or not isinstance(t.ops[0], ast.Eq):
        return False
    sides = [t.left, t.comparators[0]]
    names = [s.id for s in sides if isinstance(s, ast.Name)]
    consts = [s.value for s in sides if isinstance(s, ast.Constant)]
    return names == ["__name__"] and consts == ["__main__"]


def unguarded_call() -> tuple[str, int] | None:
    """The script and line when the caller reached here from a script's top level outside
    ``if __name__ == "__main__":`` (a worker process of the local backend imports the script
    again and would run that line again), else None."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if main is None or not isinstance(path, str) or not path.endswith(".py"):
        return None
    line = None
    frame = inspect.currentframe()
    while frame is not None:
        if frame.f_globals is vars(main) and frame.f_code.co_name == "<module>":
            line = frame.f_lineno
        frame = frame.f_back
    if line is None:
        return None
    try:
        tree = ast.parse(Path(path).read_text(), filename=path)
    except (OSError, SyntaxError, UnicodeDecodeError):
        return None
    for node in tree.body:
        end = node.end_lineno or node.lineno
        if node.lineno <= line <= end:
            return None if _is_main_guard(node) else (path, line)
    return None


def _check_main_guard(backend: str) -> None:
    """Refuses a campaign started where its local worker processes would start it again."""
    why = (
        "the campaign's worker processes import the script that starts it, and would run "
        "that line again in every worker"
    )
    fix = f"put the call under `{MAIN_GUARD}` (see the README's campaign example)"
    if multiprocessing.parent_process() is not None and backend == "local":
        raise InvalidParamsError(f"run_campaign was called inside a campaign worker: {fix}")
    where = unguarded_call() if backend == "local" else None
    if where is not None:
        raise InvalidParamsError(
            f"run_campaign is called at the top level of {where[0]} (line {where[1]}) outside "
            f"`{MAIN_GUARD}`: {why}; {fix}"
        )


def run_campaign(
    spec: CampaignSpec,
    out: str | Path,
    *,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    resume: bool = False,
    keep_runs: str = "failed",
    report: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> CampaignResult:
    """Runs every row of ``spec`` (the missing ones with ``resume``) into the folder ``out``.

    Every row is checked before anything runs. A run that fails, raises or produces NaN is a
    row with its ``status`` and ``error``; a worker that dies is replaced and its row retried
    once. A progress bar (on a terminal) shows done/total, the ETA, the success rate and the
    failures.

    Args:
        spec: The campaign.
        out: The campaign folder: new (or empty), or one to resume.
        workers: Parallel runs (default: every core this process may use; with Ray and an
            address: the cluster's CPUs).
        backend: ``"local"`` (worker processes) or ``"ray"``.
        address: The Ray cluster to join (``ray.init(address=...)``); None starts Ray locally.
        resume: Continue the campaign in ``out``: run only the rows its table lacks.
        keep_runs: Which rows keep a run folder under ``out/runs``: ``"none"``, ``"failed"``
            (every row that did not succeed) or ``"all"``.
        report: Draw the plots (:func:`~hydrus_pivot.campaign.report.draw_report`) at the end.
        on_row: Called in this process with each finished row (as stored).

    Returns:
        The rows, the summary and the plots.

    Raises:
        InvalidParamsError: For a bad spec (naming the factor), backend, ``workers`` or
            ``keep_runs``, or a ``resume`` with a different spec; before any run.
        OutputError: If ``out`` cannot be a campaign folder (not empty without ``resume``).
        Interrupted: On Ctrl-C (a ``KeyboardInterrupt``), once the finished rows are saved; its
            message says how many rows were kept and how to run the rest.
    """

    if backend not in BACKENDS:
        raise InvalidParamsError(f'invalid `backend` = {backend!r}: must be "local" or "ray"')
    _check_main_guard(backend)
    if keep_runs not in KEEP_RUNS:
        raise InvalidParamsError(
            f'invalid `keep_runs` = {keep_runs!r}: must be "none", "failed" or "all"'
        )
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise InvalidParamsError(f"invalid `workers` = {workers!r}: must be an integer >= 1")
    out = Path(out)
    rows = spec.rows()  # every row checked before anything runs or is written
    earlier = _prepare(spec, out, resume)
    known = {r["row_id"]: r for r in earlier}
    stale = [r for r in earlier if r["row_id"] not in {row.row_id for row in rows}]
    if stale:
        raise InvalidParamsError(f"cannot resume in {out}: its table holds rows of another spec")
    todo = [row for row in rows if row.row_id not in known]
    n_workers = workers or (default_workers() if backend == "local" or address is None else 0)
    out.mkdir(parents=True, exist_ok=True)
    spec_toml = spec.to_toml()
    if not resume:
        tmp = out / f".{SPEC}.tmp"
        tmp.write_text(spec_toml)
        tmp.replace(out / SPEC)
    by_index = {row.index: row for row in rows}
    finished = list(earlier)
    # The cores shared among the local workers; a Ray task has the one CPU it asks for.
    threads = max(1, default_workers() // n_workers) if backend == "local" else 1
    tasks = [_task(spec, row, keep_runs, out, threads) for row in todo]
    factors = spec.factor_names
    t0 = time.perf_counter()
    last = 0.0

    def save(*, final: bool) -> dict[str, Any]:
        write_rows(out / RESULTS, finished, factors, spec_toml)
        summary = summarize(
            finished,
            len(rows),
            name=spec.name,
            experiment=experiment_name(spec.experiment),
            backend=backend,
            workers=n_workers or None,
            wall_s=time.perf_counter() - t0,
            interrupted=not final,
        )
        write_json(out / SUMMARY, summary)
        return summary

    successes = sum(r["status"] == "success" for r in earlier)
    failures = len(earlier) - successes
    bar = _bar(len(rows), len(earlier), spec.name)
    try:
        with contextlib.closing(_backend_rows(backend, tasks, n_workers, address)) as results:
            for task, result in results:
                row = by_index[task["row"]]
                record = {
                    "row": row.index,
                    "row_id": row.row_id,
                    **row.factors,
                    "run_seed": row.run_seed,
                    **result,
                }
                finished.append(record)
                ok = record["status"] == "success"
                successes += ok
                failures += not ok
                bar.update(1)
                bar.set_postfix_str(
                    f"success {successes / (successes + failures):.0%}, failed {failures}"
                )
                if time.perf_counter() - last > CHECKPOINT_S:
                    write_rows(out / RESULTS, finished, factors, spec_toml)
                    last = time.perf_counter()
                if on_row is not None:
                    on_row(record)
    except KeyboardInterrupt as e:
        bar.close()
        save(final=False)
        signal_name = getattr(e, "signal_name", "SIGINT")
        raise Interrupted(
            f"kept {len(finished)} of {len(rows)} rows in {out / RESULTS}; run the rest with "
            f"`hydrus-pivot sweep --resume --out {out}` (or run_campaign(..., resume=True))",
            signal_name,
        ) from None
    except BaseException:
        bar.close()
        save(final=False)
        raise
    bar.close()
    summary = save(final=True)
    plots: list[Path] = []
    if report and finished:
        plots = draw_report(out).files
    finished.sort(key=lambda r: int(r["row"]))
    return CampaignResult(out, finished, summary, len(finished) - len(earlier), plots)
