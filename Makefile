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

# Starts the server on a fresh SQLite database (var/dualflow.db) seeded with examples/.
HOST ?= 127.0.0.1
PORT ?= 8000
DB   ?= var/dualflow.db
run: $(VENV)/stamp
	$(VENV)/bin/dualflow serve --host $(HOST) --port $(PORT) --db $(DB)

test: $(VENV)/stamp
	$(VENV)/bin/ruff check .
	$(PY) -m pytest

# Rebuild the reference program from its build script (editing operations only).
example: $(VENV)/stamp
	$(PY) tools/build_pick_and_place.py examples/pick_and_place.json
