# Set-up is implicit: every target below creates .venv and installs the project when absent.
#   make study            the main study (the puppet imitates the dancer) into results/puppet/
#   make NAME             the study studies/NAME.py into results/NAME/
#   make lint             ruff, the import-linter layer contracts and mypy (also run by .ci/run)
#   make bench-NAME       the benchmark benchmarks/NAME.py into results/bench-NAME/
#   QUICK=1               the test-sized settings of any of these (--quick)
#   OUT=DIR               another results folder
#   ARGS="--seed 3 ..."  further options of the study or benchmark (see python -m studies.NAME --help)
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?=
QUICK ?=
QUICK_FLAG := $(if $(QUICK),--quick,)
ARGS ?=
BENCHMARKS := bench-core bench-marionette bench-puppet bench-sweep bench-compare

.PHONY: study test lint venv sweep registry $(BENCHMARKS)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $(STAMP)

venv: $(STAMP)

study: $(STAMP)
	$(PY) -m studies.puppet --out $(or $(OUT),results/puppet) $(QUICK_FLAG) $(ARGS)

# Two workers, one test file each (a file's module fixtures are built once): 9 min 14 s against 14 min 22 s
# serially, the same clone on this 2-core machine (2026-12-21). Plain `pytest` stays serial.
test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadfile

# The team's own checks: lint and format (ruff), the layer contracts (import-linter), types (mypy).
lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(dir $(PY))lint-imports --no-cache
	$(PY) -m mypy

# A static pattern rule: make never applies an implicit (%) rule to a phony target, which once made
# every benchmark target a silent no-op.
$(BENCHMARKS): bench-%: $(STAMP)
	$(PY) -m benchmarks.$(subst -,_,$*) --out $(or $(OUT),results/$@) $(QUICK_FLAG) $(ARGS)

# Modules under studies/ that are not studies: a sweep needs its spec.
sweep registry:
	@echo "'$@' is not a study; run a sweep with: $(PY) -m studies.sweep SPEC.yaml --out DIR [--scheduler ADDRESS]" >&2; exit 2

# `make NAME` runs the study studies/NAME.py into results/NAME/.
%: studies/%.py $(STAMP)
	$(PY) -m studies.$* --out $(or $(OUT),results/$*) $(QUICK_FLAG) $(ARGS)
