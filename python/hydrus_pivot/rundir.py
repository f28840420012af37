"""Run folders that never look complete unless they are: write to a temporary sibling, rename."""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["default_run_dir", "run_dir"]


def default_run_dir(command: str) -> Path:
    """``runs/<command>-YYYYmmdd-HHMMSS`` in the current directory."""
    return Path("runs") / f"{command}-{time.strftime('%Y%m%d-%H%M%S')}"


@contextmanager
def run_dir(out: str | Path) -> Iterator[Path]:
    """Yields a temporary folder next to ``out`` and renames it to ``out`` on success.

    On an exception the temporary folder is removed and ``out`` is left as it was. An existing
    ``out`` is replaced only once the new run has completed.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.partial-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists():
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        out.rename(old)
        tmp.rename(out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        tmp.rename(out)
