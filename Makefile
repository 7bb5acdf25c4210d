# pegexplore workbook. The README's two commands: `make test` and `make figures`.
# Both create the virtual environment first when it is missing or out of date.
SHELL := /bin/bash
.DELETE_ON_ERROR:
.SECONDARY:

PYTHON_BOOT ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
KERNEL := pegexplore
PROFILE ?= default
export MPLBACKEND := Agg
# One BLAS/torch thread per process unless asked otherwise; sweeps parallelise over processes.
export OMP_NUM_THREADS ?= 1

.PHONY: setup test test-all figures lab bench bench-ddpg lint clean help

help:
	@echo "make test      - set up .venv if needed, run the fast tests (incl. the smoke figures)"
	@echo "make figures   - set up .venv if needed, reproduce every figure (PROFILE=$(PROFILE))"
	@echo "make test-all  - every test, including the slow ones"
	@echo "make bench     - simulator / network / exploration benchmarks (JSON in data/bench.json)"
	@echo "make bench-ddpg- our DDPG vs the reference implementation on a standard task"
	@echo "make lab       - JupyterLab on the workbook's kernel"
	@echo "make lint      - ruff"
	@echo "make clean     - remove build outputs (keeps .venv and committed results)"

# The venv is rebuilt only when environment.txt or pyproject.toml change.
$(STAMP): environment.txt pyproject.toml
	@test -n "$(PYTHON_BOOT)" || { echo "error: python3.11 not found" >&2; exit 1; }
	$(PYTHON_BOOT) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r environment.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m ipykernel install --sys-prefix --name $(KERNEL) --display-name "pegexplore" >/dev/null
	touch $@

setup: $(STAMP)

test: $(STAMP)
	$(PY) -m ruff check lib tests
	$(PY) -m pytest -m "not slow" -q

test-all: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(VENV)/bin/pegexplore bench --json-out data/bench.json

bench-ddpg: $(STAMP)
	$(PY) -m pip install --quiet -e ".[reference]"
	$(VENV)/bin/pegexplore bench --set suite=ddpg --json-out data/bench_ddpg.json

lab: $(STAMP)
	$(VENV)/bin/jupyter lab --notebook-dir=notebooks

lint: $(STAMP)
	$(PY) -m ruff check lib tests

clean:
	rm -rf build .pytest_cache .ruff_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
