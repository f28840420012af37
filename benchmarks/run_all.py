"""Runs every ``bench_*.py`` in this folder and prints their side-by-side tables (markdown).

``python benchmarks/run_all.py [NAME ...] [--write PATH]``: the benchmarks named (``envs`` or
``bench_envs``; all of them by default), each table printed as it is done. With ``--write``
(``make bench`` writes ``benchmarks/results.md``) the same tables also go to PATH under a header
saying where and when they were measured (date, commit, CPU, cores, memory, load, the versions
of the peers) and followed by the instructions per physics step by stage of ``make profile``
when valgrind is installed; the file is replaced only once every benchmark has finished.
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib
import importlib.metadata
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: The distributions whose versions the header lists: ours and the peers the tables compare to.
PEERS = (
    "hydrus-pivot",
    "numpy",
    "scipy",
    "clarabel",
    "cvxpy",
    "osqp",
    "mujoco",
    "pybullet",
    "gymnasium",
)


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_gb() -> str:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                return f"{int(line.split()[1]) / 2**20:.0f} GB"
    except (OSError, ValueError):
        pass
    return "unknown"


def _commit() -> str:
    def git(*args: str) -> str:
        out = subprocess.run(["git", *args], cwd=HERE, capture_output=True, text=True)
        return out.stdout.strip() if out.returncode == 0 else ""

    head = git("rev-parse", "--short", "HEAD")
    if not head:
        return "unknown (not a git checkout)"
    dirty = git("status", "--porcelain", "--untracked-files=no")
    return f"{head}{' (with uncommitted changes)' if dirty else ''}"


def _load() -> str:
    return f"{os.getloadavg()[0]:.1f}" if hasattr(os, "getloadavg") else "n/a"


def header(started: dt.datetime, load_start: str) -> str:
    """Where and when: the lines above the tables of ``results.md``."""
    versions = ", ".join(f"{d} {_version(d)}" for d in PEERS)
    return "\n".join(
        [
            "# hydrus_pivot benchmark results",
            "",
            "Written by `make bench` (`benchmarks/run_all.py --write`); every ratio below compares "
            "implementations measured in the same run. Wall-clock times on a shared machine move "
            "up to 2× between runs; `make profile`'s instruction counts do not.",
            "",
            f"- date: {started:%Y-%m-%d %H:%M} UTC",
            f"- commit: {_commit()}",
            f"- machine: {_cpu()}, {os.cpu_count()} cores, {_memory_gb()} memory, "
            f"{platform.system()} {platform.release()}",
            f"- Python {platform.python_version()}; {versions}",
            f"- load average (1 min) at the start: {load_start}, at the end: {_load()}",
        ]
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("names", nargs="*", help="benchmarks to run (default: all)")
    parser.add_argument("--write", type=Path, help="also write the tables to this markdown file")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    started, load_start = dt.datetime.now(dt.UTC), _load()
    print(
        f"# hydrus_pivot benchmarks ({platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()})\n"
    )
    sections = []
    for path in sorted(HERE.glob("bench_*.py")):
        if args.names and not {path.stem, path.stem.removeprefix("bench_")} & set(args.names):
            continue
        t0 = time.perf_counter()
        module = importlib.import_module(path.stem)
        text = module.main()
        took = time.perf_counter() - t0
        print(text, end="\n\n", flush=True)
        sections.append(f"{text}\n\n(`benchmarks/{path.name}`, {took:.0f} s)")
    if args.write is None:
        return 0
    import profile_step

    sections.append(
        profile_step.profile()
        + "\n\n(`make profile`; `benchmarks/profile.md` keeps the counts before and after each "
        "lever)"
    )
    text = header(started, load_start) + "\n\n" + "\n\n".join(sections) + "\n"
    args.write.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(
        "w", dir=args.write.parent, delete=False, suffix=".tmp", encoding="utf-8"
    ) as f:
        f.write(text)
    Path(f.name).replace(args.write)
    print(f"written: {args.write}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
