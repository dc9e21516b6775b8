# hrcplan's front door: the README's commands are these targets.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
CHROMIUM ?= /usr/bin/chromium

.DEFAULT_GOAL := help
.PHONY: help install demo test lint check bench bench-goals browser docs wheel-check clean

help: ## Show the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-11s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	$(COMPILE)
	touch $@

# hrcplan's bytecode, compiled here because an editable install has none and an environment
# with PYTHONDONTWRITEBYTECODE set never writes it: each start would compile some forty
# modules (about 50 ms). checked-hash: Python checks each file's hash of its source before
# using it, so an edited module is compiled afresh, never read stale (a time stamp, kept to
# the second, misses an edit of the same size in the same second; -f replaces such files).
COMPILE = $(BIN)/python -m compileall -q -f --invalidation-mode checked-hash hrcplan

install: $(STAMP) ## Create .venv and install hrcplan, its planners and VAL
	@$(COMPILE)

demo: $(STAMP) ## The paper's example (Fig. 4) simulated with the model, then without it
	$(BIN)/hrcplan simulate problems/paper.yaml --timeline problems/timelines/paper-distracted.yaml --seed 1
	@echo
	@echo "=== the same run without the agent-state model (the baseline) ==="
	$(BIN)/hrcplan simulate problems/paper.yaml --timeline problems/timelines/paper-distracted.yaml --seed 1 --no-model

lint: $(STAMP) ## ruff and mypy (strict)
	$(BIN)/ruff check hrcplan tests bench examples
	$(BIN)/mypy

browser: ## Debian's chromium for the console's browser test (apt-get, if it is missing)
	@if [ ! -x "$(CHROMIUM)" ]; then \
	  echo "installing Debian's chromium (the console's browser test drives it)"; \
	  sudo=; [ "$$(id -u)" -eq 0 ] || sudo=sudo; \
	  $$sudo apt-get update && DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y chromium; \
	fi

docs: $(STAMP) ## Build the manual (docs/) into site/, strictly: a broken link or anchor fails
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

test: lint browser docs ## Lint, build the docs, then run the whole test suite with the real planners
	$(BIN)/python -m pytest -n auto; status=$$?; \
	if [ $$status -eq 5 ]; then echo "pytest collected no tests: that is a failure here"; exit 1; fi; \
	exit $$status

# The commit the speed goals are measured against (default: the scripts', bench/compare.py's
# BEFORE); e.g. make bench-goals BEFORE=0507b3f.
BEFORE ?=
GOALS_BEFORE = $(if $(BEFORE),--before $(BEFORE))

bench-goals: $(STAMP) ## The speed goals alone, each with before/after and whether it holds
	$(BIN)/python bench/compare.py $(GOALS_BEFORE)
	$(BIN)/python bench/live_replan.py $(GOALS_BEFORE)
	$(BIN)/python bench/console_session.py $(GOALS_BEFORE)

bench: $(STAMP) ## Benchmarks (bench/): plan quality, the speed goals before/after, overheads, sweeps
	$(BIN)/python bench/planner_quality.py
	cd bench && ../$(BIN)/python planner_quality.py --team
	$(MAKE) --no-print-directory bench-goals
	$(BIN)/python bench/plan_overhead.py
	$(BIN)/python bench/simulator_overhead.py
	$(BIN)/python bench/sweep_bench.py

wheel-check: ## Build the wheel, install it in a fresh venv, run the examples by name elsewhere
	PYTHON=$(PYTHON) tools/wheel_check.sh

clean: ## Remove the virtual environment and caches
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache site
