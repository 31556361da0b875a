# Two commands set everything up on a fresh machine: `make demo` and `make test`.
# `make lint` (ruff, mypy, the import layers) and `make test-fast` (the tests not marked slow)
# are the quick checks while working.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: install install-test demo lint test test-fast clean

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
	$(BIN)/workbench run scenarios/ship_tracking.toml --plot logs/demo.png --force

# The CI gate on control performance runs first (pytest's summary stays the last line).
CHECKED := scenarios/paper_validation.toml scenarios/static_station.toml \
           scenarios/ship_tracking.toml scenarios/land_vehicle.toml scenarios/zenith_pass.toml \
           scenarios/estimator_bench.toml scenarios/sensor_faults.toml scenarios/ship_rf_tracking.toml \
           scenarios/cable_wrap.toml

# The tests on two worker processes (pytest-xdist; CI has two cores), a test file to a worker:
# the files that share a module fixture or an output path keep it to themselves.
PYTEST_WORKERS ?= 2
PYTEST := $(BIN)/python -m pytest -n $(PYTEST_WORKERS) --dist loadfile

test: install-test
	$(BIN)/workbench check $(CHECKED) --baseline scenarios/baseline.json --junit logs/check.xml
	$(PYTEST)

# The configuration of each tool is in pyproject.toml ([tool.ruff], [tool.mypy], [tool.importlinter]).
lint: install-test
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/lint-imports

# Under a minute (~45 s warm here): the tests marked slow (see the marker in pyproject.toml) are
# left to `make test`.
test-fast: install-test
	$(PYTEST) -m "not slow"

clean:
	rm -rf $(VENV) build *.egg-info
