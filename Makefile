# Two commands set everything up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: install install-test demo test clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Stamp files: reinstall only when pyproject.toml changes.
$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(VENV)/.installed $@

install: $(VENV)/.installed

install-test: $(VENV)/.installed-test

demo: install
	$(BIN)/workbench run scenarios/ship_tracking.toml

# The CI gate on control performance runs first (pytest's summary stays the last line).
CHECKED := scenarios/paper_validation.toml scenarios/static_station.toml \
           scenarios/ship_tracking.toml scenarios/land_vehicle.toml scenarios/zenith_pass.toml \
           scenarios/estimator_bench.toml scenarios/sensor_faults.toml

test: install-test
	$(BIN)/workbench check $(CHECKED) --baseline scenarios/baseline.json --junit logs/check.xml
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) build *.egg-info
