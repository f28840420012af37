"""Run folders: checked before a run, never looking complete unless they are, never losing data.

A run writes its files into a hidden temporary sibling of the run folder and moves them in only
once every file is written, so an interrupted or failed run leaves nothing that looks complete.
An existing folder that holds anything is refused (:class:`~hydrus_pivot.errors.OutputError`,
naming it) unless ``overwrite`` is given; even then only the files the run writes are replaced,
every other file in the folder is kept.
"""

from __future__ import annotations

import glob
import os
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import OutputError

__all__ = [
    "atomic_file",
    "check_out_dir",
    "default_run_dir",
    "remove_stale",
    "run_dir",
    "script_out_dir",
]


@contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write one file to; renamed over ``path`` when the
    block ends without an error, removed when it raises. ``path`` is never half-written."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def default_run_dir(command: str) -> Path:
    """``runs/<command>-YYYYmmdd-HHMMSS-uuuuuu-<pid>`` in the current directory.

    The microseconds and the process id make it unique, also for runs started in the same
    second by several processes.
    """
    now = time.time()
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now))
    micros = int((now % 1) * 1e6)
    return Path("runs") / f"{command}-{stamp}-{micros:06d}-{os.getpid()}"


def _unusable(out: Path) -> str | None:
    """Why ``out`` can never be a run folder (the current folder or one above it, a file)."""
    if out.name in ("", ".", ".."):
        return "not a new folder: name a folder to write the run into, e.g. runs/my-run"
    resolved = out.resolve()
    cwd = Path.cwd().resolve()
    if resolved == cwd or resolved in cwd.parents:
        return "the current folder or one that contains it cannot be a run folder"
    if out.exists() and not out.is_dir():
        return "exists and is not a folder"
    return None


def _nonempty(out: Path) -> bool:
    return out.is_dir() and any(out.iterdir())


def _existing_ancestor(out: Path) -> Path:
    """The nearest folder above ``out`` that exists (``out``'s parent when it exists)."""
    for parent in out.parents:
        if parent.exists():
            return parent
    return Path(".")


def _error(out: Path, why: str) -> OutputError:
    return OutputError(f"cannot write the run folder {out}: {why}")


def check_out_dir(out: str | Path, *, overwrite: bool = False) -> None:
    """Checks that a run can be written to ``out``, before the run; leaves nothing behind.

    Creates and removes the temporary folder the run would write into (in the nearest existing
    folder above ``out``), so that a folder that cannot be created or written fails now, naming
    ``out``. Missing parent folders are only created when the run has completed.

    Raises:
        OutputError: If ``out`` is the current folder (or one above it) or a file, holds files
            and ``overwrite`` is false, or cannot be created or written.
    """
    out = Path(out)
    why = _unusable(out)
    if why is not None:
        raise _error(out, why)
    if _nonempty(out) and not overwrite:
        raise _error(
            out, "it exists and is not empty (pass --overwrite to replace the files a run writes)"
        )
    base = _existing_ancestor(out)
    if not base.is_dir():
        raise _error(out, f"{base} is not a folder")
    try:
        probe = _temporary(out)
        probe.mkdir()
        probe.rmdir()
        if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
            raise PermissionError(13, "Permission denied")
    except OSError as e:
        raise _error(out, e.strerror or str(e)) from None


def _temporary(out: Path) -> Path:
    """A hidden, unique folder beside ``out`` (or beside its nearest existing ancestor)."""
    unique = f"{os.getpid()}-{time.monotonic_ns()}"
    return _existing_ancestor(out) / f".{out.name}.partial-{unique}"


def _alive(pid: int) -> bool:
    """Whether a process with id ``pid`` exists (one of another user's counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(out: str | Path) -> list[Path]:
    """Removes the temporary folders of ``out`` (``.<name>.partial-<pid>-…``) whose process is
    gone: what a run killed outright (``kill -9``, a power cut) left behind. A folder of a
    process still running is kept. Returns what was removed."""
    out = Path(out)
    base = _existing_ancestor(out)
    removed = []
    for path in base.glob(f".{glob.escape(out.name)}.partial-*"):
        pid = path.name.rsplit(".partial-", 1)[1].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


@contextmanager
def run_dir(out: str | Path, *, overwrite: bool = False) -> Iterator[Path]:
    """Yields a temporary folder next to ``out``; moves its files into ``out`` on success.

    ``out`` is created when it does not exist (with its parents, once the run has completed).
    On an exception (also KeyboardInterrupt, and SIGTERM in the command line) the temporary
    folder is removed and ``out`` and its parents are left as they were; the temporary folders
    of earlier runs into ``out`` whose process is gone are removed first
    (:func:`remove_stale`).

    Args:
        out: The run folder.
        overwrite: Write into an existing folder that holds files: the files of the run
            replace those of the same name, every other file stays.

    Raises:
        OutputError: As :func:`check_out_dir` (checked again here, before anything is written).
    """
    out = Path(out)
    check_out_dir(out, overwrite=overwrite)
    remove_stale(out)
    tmp = _temporary(out)
    tmp.mkdir()
    try:
        yield tmp
        if not out.exists() or not _nonempty(out):
            # A new (or empty) folder: one rename, so the run appears complete or not at all.
            try:
                out.parent.mkdir(parents=True, exist_ok=True)
                tmp.rename(out)
            except OSError as e:
                raise _error(out, e.strerror or str(e)) from None
            return
        if not overwrite:
            raise _error(out, "it was filled by someone else during the run")
        for path in sorted(tmp.iterdir()):
            target = out / path.name
            if target.is_dir() and not target.is_symlink():
                raise _error(out, f"{target.name} is a folder, not a file this run writes")
        for path in sorted(tmp.iterdir()):
            os.replace(path, out / path.name)
        tmp.rmdir()
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def script_out_dir(doc: str, argv: list[str] | None = None) -> Path:
    """The output folder of a script run as ``python script.py [OUT_DIR]`` (the examples):
    ``OUT_DIR``, or a new temporary folder. ``doc`` is the script's docstring (its first line
    is the ``--help`` description)."""
    import argparse
    import tempfile

    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("out", nargs="?", help="output folder (default: a new temp dir)")
    args = parser.parse_args(argv)
    return Path(args.out or tempfile.mkdtemp(prefix="hydrus_pivot_"))
