"""The repository's layout stays what docs/architecture.md says: every path it names exists,
and the Rust sources stay small (no file above 800 lines, no function above 150 but the one
numerical port that says so)."""

from __future__ import annotations

import ast
import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests"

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


# ----------------------------------------------------------------------- every test can fail

#: Calls that check something: a name that asserts, raises or fails, in any namespace
#: (``np.testing.assert_allclose``, ``pytest.raises``, ``pytest.fail``, ``check_...``).
_CHECKING_CALL = re.compile(r"(^|_)(assert|raises|fail|check|refused|expect)", re.IGNORECASE)


def _called_names(node: ast.AST) -> set[str]:
    """The last name of every function called inside ``node`` (``a.b.c()`` gives ``c``)."""
    names = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Call):
            f = n.func
            while isinstance(f, ast.Call):
                f = f.func
            if isinstance(f, ast.Attribute):
                names.add(f.attr)
            elif isinstance(f, ast.Name):
                names.add(f.id)
    return names


def _checks_directly(node: ast.AST) -> bool:
    """An ``assert``, or a call whose name says it checks."""
    return any(isinstance(n, ast.Assert) for n in ast.walk(node)) or any(
        _CHECKING_CALL.search(name) for name in _called_names(node)
    )


#: Helpers that assert only on some paths, so that calling them checks nothing by itself.
_NOT_A_CHECK = frozenset({"call"})


def _tests_that_check_nothing(sources: dict[str, str]) -> list[str]:
    """``file::test`` of every test function that neither asserts nor calls (transitively,
    through the functions and fixtures of ``sources``) something that does."""
    trees = {name: ast.parse(text) for name, text in sources.items()}
    functions: dict[str, ast.AST] = {}
    for tree in trees.values():
        for n in ast.walk(tree):
            if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef):
                functions.setdefault(n.name, n)
    # test_properties' `call` asserts only about an error it catches: passing through it is not
    # a check (a call that is accepted would pass whatever it returned).
    checks = {n for n, f in functions.items() if _checks_directly(f) and n not in _NOT_A_CHECK}
    changed = True
    while changed:  # a helper that calls a helper that asserts checks too
        changed = False
        for name, f in functions.items():
            if name not in checks and _called_names(f) & checks:
                if name not in _NOT_A_CHECK:
                    checks.add(name)
                    changed = True
    found = []
    for file, tree in trees.items():
        for n in tree.body:
            if isinstance(n, ast.FunctionDef) and n.name.startswith("test_"):
                fixtures = {a.arg for a in n.args.args}
                if n.name not in checks and not fixtures & checks:
                    found.append(f"{file}::{n.name}")
    return found


def test_every_test_function_checks_something() -> None:
    sources = {p.name: p.read_text() for p in sorted(TESTS.glob("*.py"))}
    assert _tests_that_check_nothing(sources) == []


def test_the_check_finds_a_test_that_asserts_nothing() -> None:
    source = (
        "def helper(x):\n    assert x\n"
        "def test_a():\n    helper(1)\n"
        "def test_b():\n    call(1)\n"
        "def test_c():\n    pytest.raises(ValueError, int, 'x')\n"
        "def test_d(fixture_that_checks):\n    pass\n"
        "def fixture_that_checks():\n    helper(2)\n"
    )
    assert _tests_that_check_nothing({"t.py": source}) == ["t.py::test_b"]
