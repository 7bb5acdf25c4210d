# pegexplore workbook. The README's two commands: `make test` and `make figures`.
# Both create the virtual environment first when it is missing or out of date.
SHELL := /bin/bash
.DEFAULT_GOAL := help
.DELETE_ON_ERROR:
.SECONDARY:

PYTHON_BOOT ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
PEGEXPLORE := $(VENV)/bin/pegexplore
STAMP := $(VENV)/.installed
KERNEL := pegexplore
PROFILE ?= default
# Headless targets draw with Agg; `make lab` removes it from its environment (its kernel shows
# figures inline).
export MPLBACKEND := Agg
# One BLAS/torch thread per process; sweeps parallelise over processes instead.
export OMP_NUM_THREADS ?= 1

.PHONY: help setup git-filter test test-all test-browser figures lab bench bench-ddpg lint clean mutation

help:
	@echo "make test       set up .venv if needed, run the fast tests and the smoke figures"
	@echo "make figures    set up .venv if needed, reproduce every figure (PROFILE=default;"
	@echo "                also smoke, quick, paper; RAY_ADDRESS=... for a Ray cluster)"
	@echo "make test-all   every test, including the slow ones"
	@echo "make bench      simulator / network / exploration / sweep benchmarks (data/bench.json)"
	@echo "make bench-ddpg our DDPG against the reference implementation (minutes)"
	@echo "make lab        JupyterLab on the workbook's kernel (LAB_PORT=8888, LAB_IP=localhost;"
	@echo "                LAB_IP=0.0.0.0 inside a container); prints the URL to open"
	@echo "make test-browser  Run All in every notebook in headless Chromium (build/browser/)"
	@echo "make lint       ruff and mypy (the type checker, on lib/)"
	@echo "make mutation   mutation score of the core modules (MUTATE=\"stats report\" for some; hours)"
	@echo "make clean      remove build outputs (keeps .venv, data/runs and committed results)"

# ---- set-up: the venv is rebuilt only when environment.txt or pyproject.toml change ---------
$(STAMP): environment.txt pyproject.toml
	@test -n "$(PYTHON_BOOT)" || { echo "error: python3.11 not found" >&2; exit 1; }
	$(PYTHON_BOOT) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r environment.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m ipykernel install --sys-prefix --name $(KERNEL) --display-name "pegexplore" >/dev/null
	touch $@

setup: $(STAMP)
	@$(MAKE) --no-print-directory git-filter

# Notebooks are committed without outputs. `make lab` saves them stripped (a pre-save hook), and
# a git filter (nbstripout, .gitattributes) strips any notebook git reads, whatever saved it.
# Cell ids and the kernel's language_info are kept (JupyterLab marks a notebook without it
# unsaved on opening); papermill's metadata is dropped too (pegexplore.workbook.notebook.STRIP_KEYS).
git-filter:
	@if git rev-parse --git-dir >/dev/null 2>&1; then \
	  keys=$$($(PY) -c 'from pegexplore.workbook.notebook import STRIP_KEYS; print(*STRIP_KEYS)') && \
	  git config filter.nbstripout.clean '"$(abspath $(PY))" -m nbstripout --keep-id' && \
	  git config filter.nbstripout.smudge cat && \
	  git config filter.nbstripout.required true && \
	  git config filter.nbstripout.extrakeys "$$keys" && \
	  git config diff.ipynb.textconv '"$(abspath $(PY))" -m nbstripout --keep-id -t' && \
	  echo "git filter nbstripout installed (see .gitattributes)"; \
	else echo "not a git checkout: no nbstripout filter installed"; fi

# ---- tests ----------------------------------------------------------------------------------
# The fast tests on TEST_WORKERS processes (pytest-xdist; a file's tests stay in one process;
# default: the machine's cores, at least 2), then the smoke figures with that many notebooks
# side by side (each running its runs in-process).
TEST_WORKERS ?= $(shell n=$$(nproc 2>/dev/null || echo 2); [ "$$n" -lt 2 ] && n=2; echo $$n)
test: $(STAMP)
	$(PY) -m ruff check lib tests
	$(PY) -m mypy
	$(PY) -m pytest -m "not slow" -q -n $(TEST_WORKERS) --dist loadfile
	$(MAKE) --no-print-directory -j$(TEST_WORKERS) figures PROFILE=smoke WORKERS=1

test-all: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(PY) -m ruff check lib tests
	$(PY) -m mypy

# ---- mutation testing (not in CI: hours on 2 cores) -------------------------------------------
# One mutmut run per module against its own test files, MUTATION_JOBS workers (default 1: the
# machine is shared); scores in data/mutation.json and its table data/mutation.md
# (tools/mutation.py; equivalent mutants: tests/mutation_equivalents.md).
MUTATE ?=
MUTATION_JOBS ?= 1
mutation: $(STAMP)
	$(PY) tools/mutation.py --jobs $(MUTATION_JOBS) $(MUTATE)

# ---- benchmarks -----------------------------------------------------------------------------
bench: $(STAMP)
	$(PEGEXPLORE) bench --json-out data/bench.json

bench-ddpg: $(STAMP)
	$(PY) -m pip install --quiet --no-build-isolation -e ".[reference]"
	$(PEGEXPLORE) bench --set suite=ddpg --json-out data/bench_ddpg.json

# ---- figures --------------------------------------------------------------------------------
# Each notebook runs headless through `pegexplore notebook` (papermill, kernel `pegexplore`,
# cwd notebooks/, executed copy in build/<profile>/notebooks/). A notebook reruns only when
# it, the library, its inputs or environment.txt change; a failed run deletes its outputs.
# The executed copy is also exported as HTML to build/<profile>/html/ (browse without Jupyter).
PROFILES := smoke quick default paper
ifeq ($(filter $(PROFILE),$(PROFILES)),)
$(error unknown PROFILE=$(PROFILE); valid profiles: $(PROFILES))
endif
# Where each profile writes (as lib/pegexplore/paths.py): default -> figures/ and data/,
# quick and paper -> figures/<profile>/ and data/<profile>/, smoke -> build/smoke/.
ifeq ($(PROFILE),default)
FIG := figures
DAT := data
else ifeq ($(PROFILE),smoke)
FIG := build/smoke/figures
DAT := build/smoke/data
else
FIG := figures/$(PROFILE)
DAT := data/$(PROFILE)
endif
# The figures the profile also runs on the calibrated v1 tasks (its `v1_figures` line): a
# v1 output is a target only where the profile lists its figure, so a profile without v1
# runs does not rerun a notebook for outputs it never writes.
PROFILE_TOML := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))/lib/pegexplore/workbook/profiles/$(PROFILE).toml
V1_FIGURES := $(shell sed -n 's/^v1_figures *= *//p' $(PROFILE_TOML) 2>/dev/null)
# $(call v1,FIGURE,OUTPUTS): OUTPUTS when the profile's v1_figures lists FIGURE
v1 = $(if $(findstring "$(1)",$(V1_FIGURES)),$(2))
RAY_ADDRESS ?=
WORKERS ?= 2
LIB_SRC := $(shell find lib -name '*.py' -o -name '*.toml' 2>/dev/null)
DEPS := $(LIB_SRC) environment.txt $(STAMP)
# $(call notebook,OUTPUTS): run the rule's first prerequisite; on failure remove OUTPUTS.
notebook = $(PEGEXPLORE) notebook $< --set profile=$(PROFILE) --set workers=$(WORKERS) \
	--set ray_address='"$(RAY_ADDRESS)"' || { rm -f $(1); exit 1; }

# Learner health and the screening study: the screening's table is made once by
# `pegexplore screen` (cached runs; for the default profile it also writes the selected
# presets, lib/pegexplore/selected.toml); the notebook only reads it. Profiles without a
# [screening] section (paper) skip it.
SCREENING_PROFILES := smoke quick default
# The screening on the v1 tasks runs by hand on its trigger (docs/learner-health.md,
# "Screening on v1": `pegexplore screen --env-version v1 --set profile=...`); once its table
# is here, 06 also draws its figures and writes its report.
SCREENING_V1 := $(wildcard $(DAT)/screening_v1_runs.csv)
HEALTH_V1 := $(FIG)/learner_health_v1.png $(FIG)/learner_health_v1.pdf $(FIG)/screening_v1.png \
	$(FIG)/screening_v1.pdf $(DAT)/screening_v1_selection.csv $(DAT)/screening_v1.md
HEALTH := $(FIG)/learner_health.png $(FIG)/learner_health.pdf $(FIG)/screening.png \
	$(FIG)/screening.pdf $(DAT)/screening_selection.csv $(DAT)/screening.md \
	$(if $(SCREENING_V1),$(HEALTH_V1))
# the health figures of a profile that has a screening (the report's index lists them)
PROFILE_HEALTH := $(if $(filter $(PROFILE),$(SCREENING_PROFILES)),$(HEALTH))
figures: $(PROFILE_HEALTH)
$(DAT)/screening_runs.csv:
	$(PEGEXPLORE) screen --set profile=$(PROFILE) --set workers=$(WORKERS)
# 06 ends with C1's verdicts, which read Fig. 3's table: after 01 (make -j)
$(HEALTH) &: notebooks/06_learner_health.ipynb $(DAT)/screening_runs.csv $(SCREENING_V1) \
		$(DAT)/fig3_runs.csv $(DEPS)
	$(call notebook,$(HEALTH))

TOUR := $(FIG)/tour_tasks.png $(FIG)/tour_rollout.gif $(DAT)/tour_rollout.csv \
	$(DAT)/tour_episodes.csv
FIG3 := $(FIG)/fig3_ablation.png $(FIG)/fig3_ablation.pdf $(DAT)/fig3_runs.csv \
	$(call v1,fig3,$(FIG)/fig3_ablation_v1.png $(FIG)/fig3_ablation_v1.pdf $(DAT)/fig3_v1_runs.csv) \
	$(FIG)/ucb_landscape.png $(FIG)/ucb_landscape.pdf $(DAT)/landscape_ours.npz \
	$(DAT)/landscape_qnet.npz $(DAT)/landscape_grids.npz
FIG4 := $(FIG)/fig4_steering.png $(FIG)/fig4_steering.pdf $(DAT)/fig4_runs.csv \
	$(call v1,fig4,$(FIG)/fig4_steering_v1.png $(FIG)/fig4_steering_v1.pdf $(DAT)/fig4_v1_runs.csv)
FIG5 := $(FIG)/fig5_policy_learning.png $(FIG)/fig5_policy_learning.pdf $(DAT)/fig5_runs.csv \
	$(call v1,fig5,$(FIG)/fig5_policy_learning_v1.png $(FIG)/fig5_policy_learning_v1.pdf \
	$(DAT)/fig5_v1_runs.csv $(DAT)/fig5_demos_v1.csv)
ROBOT := $(FIG)/robot_log.png $(FIG)/robot_log.pdf $(DAT)/robot_log_emulated.csv \
	$(DAT)/robot_log_summary.json $(FIG)/robot_abort_sensitivity.png \
	$(FIG)/robot_abort_sensitivity.pdf $(DAT)/robot_abort_runs.csv \
	$(call v1,robot,$(FIG)/robot_log_v1.png $(FIG)/robot_log_v1.pdf \
	$(DAT)/robot_log_emulated_v1.csv $(DAT)/robot_log_summary_v1.json \
	$(FIG)/robot_abort_sensitivity_v1.png $(FIG)/robot_abort_sensitivity_v1.pdf \
	$(DAT)/robot_abort_runs_v1.csv)
# The report notebook also writes the figure index (README.md), so it follows every figure,
# and, for the default profile, RESULTS.md (the results section and the claims table).
RESULTS_MD := $(if $(filter default,$(PROFILE)),RESULTS.md)
REPORT := $(FIG)/replication_report.md $(FIG)/README.md $(RESULTS_MD)

figures: $(TOUR) $(FIG3) $(FIG4) $(FIG5) $(ROBOT) $(REPORT)
	@echo "figures ($(PROFILE)) are up to date in $(FIG)/"

$(TOUR) &: notebooks/00_tour.ipynb $(DEPS)
	$(call notebook,$(TOUR))
$(FIG3) &: notebooks/01_ablation.ipynb $(DEPS)
	$(call notebook,$(FIG3))
$(FIG4) &: notebooks/02_steering_robustness.ipynb $(DAT)/fig3_runs.csv $(DEPS)
	$(call notebook,$(FIG4))
$(FIG5) &: notebooks/03_policy_learning.ipynb $(DAT)/fig3_runs.csv $(DEPS)
	$(call notebook,$(FIG5))
$(ROBOT) &: notebooks/04_robot_log.ipynb $(DAT)/fig3_runs.csv $(DEPS)
	$(call notebook,$(ROBOT))
$(REPORT) &: notebooks/05_replication_report.ipynb $(DAT)/fig3_runs.csv $(DAT)/fig4_runs.csv \
		$(DAT)/fig5_runs.csv $(DAT)/robot_log_summary.json $(DAT)/robot_abort_runs.csv $(DEPS) \
		$(TOUR) $(FIG3) $(FIG4) $(FIG5) $(ROBOT) $(PROFILE_HEALTH)
	$(call notebook,$(REPORT))

# JupyterLab without MPLBACKEND=Agg (figures display inline), --allow-root for root (the usual
# user in a container), a fixed port (no silent move to another one) and a token made here, so
# the URL printed first is the one to open; notebooks are saved without outputs.
LAB_PORT ?= 8888
LAB_IP ?= localhost
LAB_ARGS ?=
ALLOW_ROOT := $(if $(filter 0,$(shell id -u)),--allow-root)
# JupyterLab's defaults for the workbook (lab/settings/overrides.json: no news pop-up, no update
# check); a user's own settings still win over them
LAB_SETTINGS := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))/lab/settings
lab: $(STAMP)
	@token=$${JUPYTER_TOKEN:-$$($(PY) -c 'import secrets; print(secrets.token_hex(24))')}; \
	host=$(if $(filter 0.0.0.0,$(LAB_IP)),localhost,$(LAB_IP)); \
	echo "JupyterLab (kernel $(KERNEL), notebooks/): open http://$$host:$(LAB_PORT)/lab?token=$$token"; \
	JUPYTER_TOKEN=$$token exec env -u MPLBACKEND $(VENV)/bin/jupyter lab --notebook-dir=notebooks \
	  --ip=$(LAB_IP) --port=$(LAB_PORT) --ServerApp.port_retries=0 $(ALLOW_ROOT) \
	  --FileContentsManager.pre_save_hook=pegexplore.workbook.notebook.strip_before_save \
	  --LabApp.app_settings_dir="$(LAB_SETTINGS)" $(LAB_ARGS)

# A real browser on the interactive path (not in .ci/run: docs/notebooks.md says why): Debian's
# chromium and chromium-driver (installed with apt-get when missing and run as root), Selenium
# from environment.txt; `make lab` on a free port, Run All through the menu in every notebook,
# the checks of tests/browser_check.py, one screenshot per notebook in build/browser/.
BROWSER_OUT ?= build/browser
test-browser: $(STAMP)
	@command -v chromium >/dev/null && command -v chromedriver >/dev/null || \
	  { if [ "$$(id -u)" = 0 ]; then apt-get install -y -q chromium chromium-driver; \
	    else echo "error: install chromium and chromium-driver (apt-get)" >&2; exit 1; fi; }
	BROWSER_OUT=$(abspath $(BROWSER_OUT)) $(PY) -m pytest tests/browser_check.py -p no:randomly -n 0 -q -s

clean:
	rm -rf build .pytest_cache .ruff_cache .mypy_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
