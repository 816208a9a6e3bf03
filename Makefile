# Two commands for a new user: `make run` and `make test` (see README).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python

.PHONY: run test test-fast tools docs-images check-example example browser editor

$(VENV)/stamp: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	@# PYTHONWARNINGS: setuptools' notice box about editable installs, shown on every install
	PYTHONWARNINGS=ignore $(PY) -m pip install --quiet -e '.[dev]'
	touch $@

# The browser editor (web/, docs/editor.md): npm packages from the lock file, then the
# built single-page app in web/dist, rebuilt when a source changes.
WEB_SOURCES := $(shell find web/src web/public -type f ! -name '*.gen.ts' 2>/dev/null) \
	web/index.html web/vite.config.ts web/tsconfig.json web/openapi.json web/package.json

web/node_modules/stamp: web/package-lock.json
	npm --prefix web ci --no-audit --no-fund
	touch $@

web/dist/index.html: web/node_modules/stamp $(WEB_SOURCES)
	npm --prefix web run build

editor: web/dist/index.html

# What the tests need from the machine, from Debian's packages when missing: a C compiler
# and make for the C back end, Chromium for the browser tests (Debian's, never a
# downloaded one: Playwright drives /usr/bin/chromium), PostgreSQL's server programs for
# the tests on PostgreSQL (a throwaway cluster, tests/pglib.py). tests/needs.py fails a
# test that still finds one missing, saying what to install.
APT_NEEDS := $(if $(shell command -v gcc),,gcc) $(if $(shell command -v make),,make) \
	$(if $(wildcard /usr/bin/chromium),,chromium) \
	$(if $(wildcard /usr/lib/postgresql/*/bin/initdb),,postgresql)
tools:
	@if [ -n "$(strip $(APT_NEEDS))" ]; then \
		echo "installing with apt-get: $(strip $(APT_NEEDS))"; \
		apt-get update && apt-get install -y $(strip $(APT_NEEDS)); \
	fi
browser: tools

# Starts the server on a fresh SQLite database (var/dualflow.db) seeded with examples/.
HOST ?= 127.0.0.1
PORT ?= 8000
DB   ?= var/dualflow.db
run: $(VENV)/stamp web/dist/index.html
	$(VENV)/bin/dualflow serve --host $(HOST) --port $(PORT) --db $(DB)

# The whole suite in parallel (pytest-xdist; tests/conftest.py prints a line per finished
# file); `make test-fast` leaves out the tests marked slow (docs/testing.md). Outputs go
# under var/, so the tree stays clean.
# Bytecode under var/pycache even where the environment says PYTHONDONTWRITEBYTECODE (some
# container images do): the suite starts hundreds of Python processes (servers, `dualflow`
# commands, generated programs), and each would otherwise compile the project's sources anew.
# Two workers on the two cores (three were slower: 819 s against 690 s of pytest, the
# work is CPU-bound). --no-loadscope-reorder keeps tests/conftest.py's order (longest
# modules first) instead of xdist's by number of tests.
JOBS ?= 2
PYTEST = PYTHONDONTWRITEBYTECODE= PYTHONPYCACHEPREFIX=$(CURDIR)/var/pycache \
	DUALFLOW_TESTS=require $(PY) -m pytest -n $(JOBS) --dist loadscope --no-loadscope-reorder
test: $(VENV)/stamp web/dist/index.html tools
	$(VENV)/bin/ruff check .
	npm --prefix web test
	$(PYTEST)

test-fast: $(VENV)/stamp web/dist/index.html tools
	$(VENV)/bin/ruff check .
	$(PYTEST) -m "not slow"

# Refresh the pictures in docs/ (README, docs/*.md): the tests that take them write fresh
# ones under var/pictures, which are then copied over the committed ones.
docs-images: $(VENV)/stamp web/dist/index.html tools
	rm -rf var/pictures
	DUALFLOW_TESTS=require DUALFLOW_PICTURES=write $(PY) -m pytest -m pictures
	cp var/pictures/*.png docs/

# Rebuild the reference program from its build script (editing operations only).
example: $(VENV)/stamp
	$(PY) tools/build_pick_and_place.py examples/pick_and_place.json
