"""Progress bars for long runs: drawn on a terminal, silent when the output is piped.

The compiled calls that can run long (``Sim.run_flight``, ``Sim.run_mission``,
``Sim.run_open_loop``, ``_core.optimize_grasp``) take ``progress=callback``; the Rust side calls
``callback(done, total)`` about ten times a second from the waiting thread, which is also where
Ctrl-C is noticed. :func:`progress_bar` makes such a callback that drives a ``tqdm`` bar.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["ProgressCallback", "progress_bar"]

ProgressCallback = Callable[[int, int], None]
"""``callback(done, total)``: work units done and expected so far (e.g. physics steps)."""

#: Seconds a computation runs before its bar appears (short ones never show one).
DELAY_S = 2.0


def _enabled() -> bool:
    if os.environ.get("HYDRUS_PIVOT_PROGRESS", "").lower() in {"0", "off", "no", "false"}:
        return False
    return sys.stderr.isatty()


@contextmanager
def progress_bar(desc: str, unit: str = "step") -> Iterator[ProgressCallback | None]:
    """A progress callback drawing a bar on stderr, or ``None`` when stderr is not a terminal.

    The bar appears only after :data:`DELAY_S` s and is removed when the block ends. Set the
    environment variable ``HYDRUS_PIVOT_PROGRESS=0`` to silence it on a terminal too.

    Args:
        desc: What is running (the bar's label).
        unit: The work unit counted (``"step"``: a 1 ms physics step; ``"candidate"``, ...).
    """
    if not _enabled():
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(desc=desc, unit=unit, unit_scale=True, leave=False, delay=DELAY_S, file=sys.stderr)

    def update(done: int, total: int) -> None:
        if total and bar.total != total:
            bar.total = total
        bar.n = done
        bar.refresh()

    try:
        yield update
    finally:
        bar.close()
