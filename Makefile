# Two commands for a new user: `make run` and `make test` (see README).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python

.PHONY: run test lint check-example example

$(VENV)/stamp: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@

# Until the server exists, `make run` checks the reference program.
run: $(VENV)/stamp
	$(VENV)/bin/dualflow check examples/pick_and_place.json && echo "examples/pick_and_place.json: no diagnostics"

test: $(VENV)/stamp
	$(VENV)/bin/ruff check .
	$(PY) -m pytest

# Rebuild the reference program from its build script (editing operations only).
example: $(VENV)/stamp
	$(PY) tools/build_pick_and_place.py examples/pick_and_place.json
