"""The abi3 wheel builds once and installs into a fresh virtual environment without Rust.

This is slow (a release wheel build that reuses target/, a venv and a pip install), but it is
the only proof that users without a Rust toolchain can install what `pip wheel .` produces.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from importlib.metadata import version
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_abi3_wheel_installs_without_a_rust_toolchain(tmp_path: Path) -> None:
    maturin = shutil.which("maturin", path=str(Path(sys.executable).parent))
    if maturin is None:
        pytest.fail("maturin must be installed in the test environment (make install does it)")
    dist = tmp_path / "dist"
    subprocess.run(
        [maturin, "build", "--release", "--quiet", "--out", str(dist)],
        cwd=ROOT,
        check=True,
    )
    wheels = sorted(dist.glob("*.whl"))
    assert len(wheels) == 1, wheels
    assert "-cp311-abi3-" in wheels[0].name, wheels[0].name

    venv = tmp_path / "fresh"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    # No cargo, rustc or rustup on PATH: only the interpreter's own directory and the system.
    env = {
        "PATH": f"{venv / 'bin'}:/usr/bin:/bin",
        "HOME": os.environ.get("HOME", str(tmp_path)),
        "PIP_DISABLE_PIP_VERSION_CHECK": "1",
    }
    for var in ("PIP_CERT", "PIP_FIND_LINKS", "SSL_CERT_FILE", "PIP_CONFIG_FILE"):
        if var in os.environ:
            env[var] = os.environ[var]
    assert subprocess.run(["sh", "-c", "command -v cargo rustc"], env=env).returncode != 0
    subprocess.run(
        [str(py), "-m", "pip", "install", "--quiet", "--only-binary=:all:", str(wheels[0])],
        env=env,
        check=True,
        cwd=tmp_path,
    )
    out = subprocess.run(
        [str(venv / "bin" / "hydrus-pivot"), "model", "--json"],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
    )
    assert '"feasible": true' in out.stdout


# ------------------------------------------------------------------ every tool at a pinned version


def _pins() -> dict[str, str]:
    """``constraints.txt`` as {normalised name: version}."""
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if line and not line.startswith("#"):
            name, _, version = line.partition("==")
            assert version, f"constraints.txt: {line!r} is not pinned with =="
            pins[canonicalize_name(name)] = version
    return pins


def test_every_test_and_lint_tool_is_pinned_and_installed_at_its_pin() -> None:
    # An unpinned tool (a mypy release with new checks) turned a fresh clone's make test red:
    # every requirement of the [test] and [bench] extras and of the build has a pin, and the
    # environment the tests run in holds exactly that version.
    with (ROOT / "pyproject.toml").open("rb") as f:
        project = tomllib.load(f)
    extras = project["project"]["optional-dependencies"]
    installed = [*extras["test"], *project["build-system"]["requires"]]
    pins = _pins()
    for requirement in map(Requirement, [*installed, *extras["bench"]]):
        name = canonicalize_name(requirement.name)
        assert name in pins, f"{requirement} has no pin in constraints.txt"
        assert requirement.specifier.contains(pins[name]), f"{requirement} vs {pins[name]}"
    for requirement in map(Requirement, installed):  # [bench] is installed by make bench only
        name = canonicalize_name(requirement.name)
        assert version(name) == pins[name], f"{name} {version(name)} != pin {pins[name]}"
    # Every pip install of the Makefile goes through the constraints, cargo through the lock.
    makefile = (ROOT / "Makefile").read_text()
    assert "PIP := $(PY) -m pip install --quiet -c constraints.txt" in makefile
    assert "cargo test --locked" in makefile.replace("$(CARGO)", "cargo")
    assert project["tool"]["maturin"]["locked"] is True
