# The one command surface of hydrus_pivot. `make help` lists the targets.
#
# The virtual environment (.venv) and the Rust build directory (target/) are reused between
# runs: `make test` re-installs the package in editable mode, which only recompiles what changed.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
CARGO ?= cargo

.PHONY: help venv install install-dev test test-rust test-python lint fmt bench golden clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/'

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

venv: $(PY)  ## create the virtual environment

install: $(PY)  ## install the package (editable, release build) with its test extras
	$(PY) -m pip install --quiet "maturin>=1.9.4,<2"
	$(PY) -m pip install --quiet --no-build-isolation -e '.[test]'

install-dev: install  ## the same environment (the lint tools are in the test extras)

test: install lint test-rust test-python  ## lint, then the full test suite (Rust crates, then pytest)

test-rust:  ## cargo tests of the pure crates (no Python needed)
	$(CARGO) test --release --workspace --exclude hydrus_py

test-python:  ## pytest against the installed package
	$(PY) -m pytest

lint: install  ## rustfmt, clippy, ruff (check + format), mypy strict, stubtest of _core.pyi
	$(CARGO) fmt --all --check
	$(CARGO) clippy --release --workspace --all-targets -- -D warnings
	$(VENV)/bin/ruff check python tests benchmarks examples
	$(VENV)/bin/ruff format --check python tests benchmarks examples
	$(VENV)/bin/mypy
	$(PY) -m mypy.stubtest hydrus_pivot._core --allowlist tests/stubtest_allowlist.txt

fmt: install  ## format Rust and Python sources
	$(CARGO) fmt --all
	$(VENV)/bin/ruff check --fix python tests benchmarks examples
	$(VENV)/bin/ruff format python tests benchmarks examples

bench: install  ## side-by-side benchmarks against the peers (numpy, SciPy, cvxpy, MuJoCo, ...)
	$(PY) -m pip install --quiet --no-build-isolation -e '.[test,bench]'
	$(PY) benchmarks/run_all.py

golden: install  ## re-take the golden digests (tests/golden/digests.json) on purpose
	$(PY) tests/test_golden.py --write

clean:  ## remove build outputs (keeps .venv)
	$(CARGO) clean
	rm -rf dist python/hydrus_pivot/_core*.so
