# The one command surface of hydrus_pivot. `make help` lists the targets.
#
# The virtual environment (.venv) and the Rust build directory (target/) are reused between
# runs: `make test` re-installs the package in editable mode, which only recompiles what changed.
# Every tool resolves to a pinned version: pip installs with -c constraints.txt (moved forward on
# purpose with `make constraints`) and cargo builds from the committed Cargo.lock (--locked).

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
CARGO ?= cargo
PIP := $(PY) -m pip install --quiet -c constraints.txt

.PHONY: help venv install install-dev test test-rust test-python lint fmt bench profile golden constraints clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/'

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) pip

venv: $(PY)  ## create the virtual environment

install: $(PY)  ## install the package (editable, release build) with its test extras
	$(PIP) maturin
	$(PIP) --no-build-isolation -e '.[test]'

install-dev: install  ## the same environment (the lint tools are in the test extras)

test: install lint test-rust test-python  ## lint, then the full test suite (Rust crates, then pytest)

test-rust:  ## cargo tests of the pure crates (no Python needed)
	$(CARGO) test --locked --release --workspace --exclude hydrus_py

test-python:  ## pytest against the installed package, on every core (a test file stays in one worker)
	$(PY) -m pytest -n auto --dist loadfile

lint: install  ## rustfmt, clippy, ruff (check + format), mypy strict, no import cycle, stubtest
	$(CARGO) fmt --all --check
	$(CARGO) clippy --locked --release --workspace --all-targets -- -D warnings
	$(VENV)/bin/ruff check python tests benchmarks examples
	$(VENV)/bin/ruff format --check python tests benchmarks examples
	$(VENV)/bin/mypy
	$(VENV)/bin/lint-imports --no-cache
	$(PY) -m mypy.stubtest hydrus_pivot._core --allowlist tests/stubtest_allowlist.txt

fmt: install  ## format Rust and Python sources
	$(CARGO) fmt --all
	$(VENV)/bin/ruff check --fix python tests benchmarks examples
	$(VENV)/bin/ruff format python tests benchmarks examples

bench: install  ## side-by-side benchmarks against the peers (numpy, SciPy, cvxpy, MuJoCo, ...)
	$(PIP) --no-build-isolation -e '.[test,bench]'
	$(PY) benchmarks/run_all.py --write benchmarks/results.md

profile:  ## instructions per physics step by stage (callgrind; load-independent)
	$(PY) benchmarks/profile_step.py

golden: install  ## re-take the golden digests (tests/golden/digests.json) on purpose
	$(PY) tests/test_golden.py --write

constraints:  ## move the pins forward: resolve [test,bench] afresh and freeze into constraints.txt
	rm -rf .venv-resolve
	$(PYTHON) -m venv .venv-resolve
	.venv-resolve/bin/python -m pip install --quiet --upgrade pip maturin
	.venv-resolve/bin/python -m pip install --quiet --no-build-isolation '.[test,bench]'
	{ sed -n '/^#/p' constraints.txt; .venv-resolve/bin/python -m pip freeze --all \
	    --exclude hydrus-pivot; } > constraints.txt.new
	mv constraints.txt.new constraints.txt
	rm -rf .venv-resolve
	@echo "constraints.txt moved forward: run make test and commit both"

clean:  ## remove build outputs (keeps .venv)
	$(CARGO) clean
	rm -rf dist python/hydrus_pivot/_core*.so
