"""The abi3 wheel builds once and installs into a fresh virtual environment without Rust.

This is slow (a release wheel build that reuses target/, a venv and a pip install), but it is
the only proof that users without a Rust toolchain can install what `pip wheel .` produces.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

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
