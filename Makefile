# Set-up is implicit: every target below creates .venv and installs the project when absent.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?=

.PHONY: study test bench-core bench-marionette bench-puppet bench-sweep clean-results venv sweep registry

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

# The main study (the puppet imitates the dancer) once it exists; until then the core studies.
study: $(STAMP)
	@if [ -f studies/puppet.py ]; then \
		$(PY) -m studies.puppet --out results/puppet; \
	else \
		for s in ex21 ex22 ex23 ex24; do $(PY) -m studies.$$s --out results/$$s || exit 1; done; \
	fi

test: $(STAMP)
	$(PY) -m pytest -q

bench-%: $(STAMP)
	$(PY) -m benchmarks.$(subst -,_,$*) $(if $(OUT),--out $(OUT),)

# Modules under studies/ that are not studies: a sweep needs its spec.
sweep registry:
	@echo "'$@' is not a study; run a sweep with: $(PY) -m studies.sweep SPEC.yaml --out DIR [--scheduler ADDRESS]" >&2; exit 2

# `make NAME` runs the study studies/NAME.py into results/NAME/.
%: studies/%.py $(STAMP)
	$(PY) -m studies.$* --out results/$*

clean-results:
	rm -rf results
