"""Runs every ``bench_*.py`` in this folder and prints their side-by-side tables (markdown)."""

from __future__ import annotations

import importlib
import os
import platform
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    sys.path.insert(0, str(HERE))
    only = sys.argv[1:]
    print(
        f"# hydrus_pivot benchmarks ({platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()})\n"
    )
    for path in sorted(HERE.glob("bench_*.py")):
        if only and path.stem not in only and path.stem.removeprefix("bench_") not in only:
            continue
        module = importlib.import_module(path.stem)
        print(module.main())
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
