"""Where rows run: local worker processes (the default) or a Ray cluster.

Both are generators of ``(task, result)`` in completion order, keeping at most a few tasks in
flight, so that stopping early (Ctrl-C) loses only the rows that were running.

- :func:`run_local` — a :class:`concurrent.futures.ProcessPoolExecutor` on the ``forkserver``
  start method (workers fork from a clean server process that has imported the package once).
  Processes, not threads: a worker that dies (a crash, ``kill -9``) breaks only the pool, which
  is rebuilt; the rows that were running are retried once, at most one such retry at a time,
  then recorded as ``crashed``.
- :func:`run_ray` — one Ray task per row (``num_cpus=1``), Ray's own retry of a task whose
  worker died (``max_retries=1``), then ``crashed``.

A row's result does not depend on where it ran: the run is seeded by the row alone.
"""

from __future__ import annotations

import multiprocessing
import os
from collections import deque
from collections.abc import Generator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from ..errors import InvalidParamsError
from .factors import EXPERIMENTS
from .worker import Task, execute, init_worker

__all__ = [
    "BACKENDS",
    "Rows",
    "crashed",
    "default_workers",
    "init_local_ray",
    "run_local",
    "run_ray",
]

#: What a backend yields: each task with its result, in completion order.
Rows = Generator[tuple[Task, dict[str, Any]], None, None]

#: The backends of ``hydrus-pivot sweep --backend``.
BACKENDS = ("local", "ray")


def default_workers() -> int:
    """The cores this process may use (its CPU affinity where the OS reports one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def crashed(attempts: int, detail: str) -> dict[str, Any]:
    """The result of a row whose worker died on every attempt."""
    return {
        "status": "crashed",
        "failure_reason": "worker died",
        "error": f"the worker process died running this row ({attempts} attempts): {detail}",
        "attempts": attempts,
        "wall_s": None,
    }


def _pool(workers: int) -> ProcessPoolExecutor:
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(
        ["hydrus_pivot.campaign.worker", *(f"hydrus_pivot.experiments.{e}" for e in EXPERIMENTS)]
    )
    return ProcessPoolExecutor(workers, mp_context=context, initializer=init_worker)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Stops the pool now: queued rows are cancelled, running workers terminated."""
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        if p.is_alive():
            p.terminate()
    for p in processes:
        p.join(5)


def run_local(tasks: Sequence[Task], workers: int) -> Rows:
    """Runs ``tasks`` on ``workers`` local processes; yields each with its result.

    At most ``workers`` rows are in flight, so a broken pool fails exactly the rows that were
    running. Those are retried once; while a retried row is in flight no other retry starts, so
    a row that kills its worker every time cannot take an innocent row down with it twice.
    """
    pending: deque[Task] = deque(tasks)
    retry: deque[Task] = deque()
    attempts: dict[int, int] = {}
    pool = _pool(workers)
    running: dict[Future[dict[str, Any]], Task] = {}
    try:
        while pending or retry or running:
            retrying = sum(attempts.get(t["row"], 1) > 1 for t in running.values())
            while len(running) < workers and (pending or (retry and not retrying)):
                if retry and not retrying:
                    task = retry.popleft()
                    retrying += 1
                else:
                    task = pending.popleft()
                attempts.setdefault(task["row"], 1)
                running[pool.submit(execute, task)] = task
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            broken = False
            for future in done:
                task = running.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool:
                    broken = True
                    running[future] = task  # handled with the others below
                    continue
                except Exception as e:  # the worker itself failed (e.g. writing a run folder)
                    result = {
                        "status": "error",
                        "failure_reason": "error",
                        "error": f"{type(e).__name__}: {e}",
                        "wall_s": None,
                    }
                yield task, {**result, "attempts": attempts[task["row"]]}
            if broken:
                # Every row in flight died with the pool.
                victims = list(running.values())
                running.clear()
                _stop(pool)
                for task in victims:
                    n = attempts[task["row"]]
                    if n >= 2:
                        yield task, crashed(n, "a worker process was terminated abruptly")
                    else:
                        attempts[task["row"]] = n + 1
                        retry.append(task)
                pool = _pool(workers)
    finally:
        _stop(pool)


def init_local_ray(ray: Any, cpus: int | None) -> None:
    """Starts a Ray instance of this process's own with ``cpus`` CPUs (default: all): never one
    it finds on the machine (``address="local"``), every server bound to the loopback address
    and the dashboard off, so that nothing listens on the machine's network address (Ray's job
    API has no authentication).

    Ray turns a loopback ``_node_ip_address`` into the machine's address unless it runs in its
    single-machine mode (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, read when Ray is imported);
    the mode is switched on for this start only, which then binds its GCS, raylet, workers and
    agents to 127.0.0.1."""
    constants = ray._private.ray_constants
    before = constants.ENABLE_RAY_CLUSTER
    constants.ENABLE_RAY_CLUSTER = False
    try:
        ray.init(
            address="local",
            num_cpus=cpus,
            include_dashboard=False,
            log_to_driver=False,
            _node_ip_address="127.0.0.1",
        )
    finally:
        constants.ENABLE_RAY_CLUSTER = before


def run_ray(tasks: Sequence[Task], workers: int | None, address: str | None) -> Rows:
    """Runs ``tasks`` as Ray tasks; yields each with its result.

    ``ray.init(address=address)`` joins an existing cluster (``"auto"``, ``"ray://host:10001"``);
    with no address a Ray instance of its own starts (:func:`init_local_ray`). A Ray already
    initialised in this process is used as it is, and left running.
    """
    try:
        import ray
        from ray.exceptions import RayError
    except ImportError:
        raise InvalidParamsError(
            "invalid `backend` = 'ray': Ray is not installed (pip install 'hydrus-pivot[cluster]')"
        ) from None
    started = False
    if not ray.is_initialized():
        if address is None:
            init_local_ray(ray, workers)
        else:
            ray.init(address=address, log_to_driver=False)
        started = True
    remote = ray.remote(num_cpus=1, max_retries=1, retry_exceptions=False)(execute)
    window = 2 * int(workers or ray.cluster_resources().get("CPU", 1))
    pending: deque[Task] = deque(tasks)
    running: dict[Any, Task] = {}
    try:
        while pending or running:
            while pending and len(running) < window:
                task = pending.popleft()
                running[remote.remote(task)] = task
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                task = running.pop(ref)
                try:
                    result = {**ray.get(ref), "attempts": 1}
                except RayError as e:
                    lines = str(e).strip().splitlines()
                    result = crashed(2, lines[0] if lines else type(e).__name__)
                yield task, result
    finally:
        for ref in running:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()
