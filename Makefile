# Two commands for a new user: `make run` and `make test` (see README).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python

.PHONY: run test lint check-example example browser editor

$(VENV)/stamp: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@

# The browser editor (web/, docs/editor.md): npm packages from the lock file, then the
# built single-page app in web/dist, rebuilt when a source changes.
WEB_SOURCES := $(shell find web/src -type f ! -name '*.gen.ts' 2>/dev/null) \
	web/index.html web/vite.config.ts web/tsconfig.json web/openapi.json web/package.json

web/node_modules/stamp: web/package-lock.json
	npm --prefix web ci --no-audit --no-fund
	touch $@

web/dist/index.html: web/node_modules/stamp $(WEB_SOURCES)
	npm --prefix web run build

editor: web/dist/index.html

# The browser tests drive Debian's Chromium (never a downloaded one) through Playwright.
# (playwright and pytest-playwright are installed here until pyproject's dev extra lists them.)
browser: $(VENV)/stamp
	@test -x /usr/bin/chromium || (apt-get update && apt-get install -y chromium)
	@$(PY) -c "import playwright, pytest_playwright" 2>/dev/null || \
		$(PY) -m pip install --quiet 'playwright==1.64.1' 'pytest-playwright>=0.7'

# Starts the server on a fresh SQLite database (var/dualflow.db) seeded with examples/.
HOST ?= 127.0.0.1
PORT ?= 8000
DB   ?= var/dualflow.db
run: $(VENV)/stamp web/dist/index.html
	$(VENV)/bin/dualflow serve --host $(HOST) --port $(PORT) --db $(DB)

test: $(VENV)/stamp web/dist/index.html browser
	$(VENV)/bin/ruff check .
	npm --prefix web test
	DUALFLOW_WEB_TESTS=require $(PY) -m pytest

# Rebuild the reference program from its build script (editing operations only).
example: $(VENV)/stamp
	$(PY) tools/build_pick_and_place.py examples/pick_and_place.json
