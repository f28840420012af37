"""The repository's layout stays what docs/architecture.md says: every path it names exists,
and the Rust sources stay small (no file above 800 lines, no function above 150 but the one
numerical port that says so)."""

from __future__ import annotations

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: A file name with one of the project's source or document extensions, in backticks.
CITED = re.compile(r"`([\w./-]+\.(?:rs|py|md|toml|json|pyi))`")

#: Files a run writes into its run folder (named by the document, not in the repository).
RUN_FILES = {"metrics.json", "grasp.json", "summary.json", "spec.toml"}

#: The one function allowed above the limit: a line-by-line port that says so.
LONG_FUNCTION_ALLOWED = {"hqr"}

MAX_FILE_LINES = 800
MAX_FUNCTION_LINES = 150


def cited_paths(text: str) -> list[str]:
    """Every path-like token of ``text`` with a directory or a project extension."""
    return sorted(set(CITED.findall(text)))


def repository_files() -> list[str]:
    """Every file of the working tree (build outputs and the virtual environment aside)."""
    skip = {".git", "target", ".venv", "__pycache__", "runs", ".hypothesis", ".mypy_cache"}
    out = []
    for top, dirs, names in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in skip and not d.startswith(".venv")]
        rel = Path(top).relative_to(ROOT)
        out += [(rel / n).as_posix() for n in names]
    return out


def exists(path: str, files: list[str] | None = None) -> bool:
    """Whether ``path`` names a file of the repository: its path, or the end of one (the
    document names files relative to their crate, package or directory, as the code does), or
    a file a run writes."""
    files = repository_files() if files is None else files
    return path in RUN_FILES or any(f == path or f.endswith("/" + path) for f in files)


def test_every_path_the_architecture_names_exists() -> None:
    text = (ROOT / "docs" / "architecture.md").read_text()
    paths = cited_paths(text)
    assert len(paths) > 40, paths  # the document names the layout
    files = repository_files()
    missing = [p for p in paths if not exists(p, files)]
    assert not missing, f"docs/architecture.md names paths that do not exist: {missing}"


def test_the_path_check_sees_a_missing_path() -> None:
    assert exists("planning/qp.rs") and exists("world/rig.rs") and exists("jsonio.py")
    assert not exists("planning/grasp_config/grid.rs") and not exists("world/multi.rs")
    assert not exists("qp.rs/x.rs") and not exists("ig.rs")
    assert cited_paths("see `world/multi.rs` and `a.py`") == ["a.py", "world/multi.rs"]


def rust_functions(text: str) -> list[tuple[str, int]]:
    """(name, lines) of every function with a body in Rust source ``text``: from its ``fn``
    line to its closing brace (string and character literals and comments ignored)."""
    lines = text.split("\n")
    out = []
    i = 0
    head = re.compile(r"\s*(pub(\([\w:]+\))?\s+)?(const\s+)?(unsafe\s+)?fn\s+(\w+)")
    while i < len(lines):
        m = head.match(lines[i])
        if not m or lines[i].rstrip().endswith(";"):
            i += 1
            continue
        depth, started, j = 0, False, i
        while j < len(lines):
            code = re.sub(r'"([^"\\]|\\.)*"', '""', lines[j])
            code = re.sub(r"//.*", "", re.sub(r"'(\\.|[^'\\])'", "''", code))
            for ch in code:
                if ch == "{":
                    depth, started = depth + 1, True
                elif ch == "}":
                    depth -= 1
            if (started and depth == 0) or (not started and code.rstrip().endswith(";")):
                break
            j += 1
        if started:
            out.append((m.group(5), j - i + 1))
        i = j + 1
    return out


def rust_sources() -> list[Path]:
    return sorted((ROOT / "crates").glob("*/src/**/*.rs"))


def test_no_rust_source_file_is_above_800_lines() -> None:
    sizes = {p: len(p.read_text().split("\n")) - 1 for p in rust_sources()}
    assert len(sizes) > 50
    big = {str(p.relative_to(ROOT)): n for p, n in sizes.items() if n > MAX_FILE_LINES}
    assert not big, big


def test_no_rust_function_is_above_150_lines_but_the_port() -> None:
    long = {}
    seen = 0
    for p in rust_sources():
        text = p.read_text()
        for name, n in rust_functions(text):
            seen += 1
            if n > MAX_FUNCTION_LINES and name not in LONG_FUNCTION_ALLOWED:
                long[f"{p.relative_to(ROOT)}::{name}"] = n
    assert seen > 500
    assert not long, long
    hqr = (ROOT / "crates/hydrus_core/src/linalg/schur.rs").read_text()
    assert "line-by-line port" in hqr, "the allowed long function must say it is a port"


def test_the_function_measure_counts_a_body() -> None:
    src = 'fn a() {\n    let s = "}";\n    if x { y }\n}\nfn b();\n'
    src += "pub(crate) fn c(\n) -> u8 {\n 1\n}\n"
    assert rust_functions(src) == [("a", 4), ("c", 4)]
