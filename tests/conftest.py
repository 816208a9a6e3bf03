"""What every test module shares: the tool fixtures (tests/needs.py says what the suite
needs) and the suite's progress, one line per finished test file, so that a run on a busy
machine shows signs of life (docs/testing.md)."""

from __future__ import annotations

import os
import tempfile
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest
from needs import need_cc, need_make

if TYPE_CHECKING:
    from pglib import Cluster

ROOT = Path(__file__).resolve().parent.parent

# Builds of generated C looked up by content hash (codegen/backends/c/_build.py): many tests, in
# every worker and in the processes they start, build the same program. Under var/ (ignored).
os.environ.setdefault("DUALFLOW_C_CACHE", str(ROOT / "var" / "cache" / "c"))


@pytest.fixture(scope="session")
def c_toolchain() -> None:
    """gcc and make, as the C back end's tests need them."""
    need_cc()
    need_make()


# --------------------------------------------------------------------------------------
# The two databases (docs/testing.md, "Both databases"): one throwaway PostgreSQL cluster
# per session (per xdist worker), started on first use; a fresh database in it per test.


@pytest.fixture(scope="session")
def pg_cluster() -> Iterator[Cluster]:
    from pglib import Cluster

    # Not under pytest's tmp_path: its directories are private to root, and the cluster
    # runs as the `postgres` user there (tests/pglib.py).
    cluster = Cluster.start(Path(tempfile.mkdtemp(prefix="dualflow-pg-")))
    yield cluster
    cluster.stop()


@pytest.fixture
def pg_url(pg_cluster: Cluster) -> Iterator[str]:
    """A fresh, migrated PostgreSQL database of this test's own, dropped after the test
    with whatever connections an app that was never shut down still holds."""
    url = pg_cluster.new_database()
    yield url
    pg_cluster.drop_database(url)


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """The URL of a fresh database of each kind: a SQLite file, a PostgreSQL database."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'db' / 'dualflow.db'}"
    return str(request.getfixturevalue("pg_url"))


@pytest.fixture
def both_databases(database_url: str) -> Iterator[str]:
    """Runs a test on both databases: tests/serverlib.py's apps, storages and server
    processes use this test's database (`pytestmark = pytest.mark.usefixtures(...)`)."""
    import serverlib

    serverlib.DATABASE_URL = database_url
    try:
        yield database_url
    finally:
        serverlib.DATABASE_URL = None


@pytest.fixture(autouse=True)
def _names_not_ids(request: pytest.FixtureRequest) -> Any:
    """A browser test's page, at its end, shows no bare element id (tests/weblib.py)."""
    if "page" not in request.fixturenames:
        yield
        return
    page = request.getfixturevalue("page")  # set up first, so torn down after this check
    yield
    from weblib import bare_ids

    found = bare_ids(page)
    assert not found, f"element ids shown to the user: {found[:5]}"


# --------------------------------------------------------------------------------------
# Progress: a line per test file when its last test has finished. Works alone and under
# pytest-xdist (there the controller hears every worker's reports).


class FileProgress:
    def __init__(self, config: pytest.Config) -> None:
        self.config = config
        self.expected: Counter[str] = Counter()
        self.finished: Counter[str] = Counter()
        self.outcomes: dict[str, Counter[str]] = {}
        self.seconds: Counter[str] = Counter()
        self.files_done = 0
        self.start = time.monotonic()

    def _write(self, line: str) -> None:
        tr = self.config.pluginmanager.get_plugin("terminalreporter")
        if tr is not None:
            tr.ensure_newline()
            tr.write_line(line)

    def expect(self, nodeids: list[str]) -> None:
        if not self.expected:  # every xdist worker collects the same items
            self.expected.update(n.split("::", 1)[0] for n in nodeids)
            self._write(
                f"{sum(self.expected.values())} tests in {len(self.expected)} files, "
                f"collected after {time.monotonic() - self.start:.0f} s"
            )

    @pytest.hookimpl(optionalhook=True)  # pytest-xdist's hook, absent without it
    def pytest_xdist_node_collection_finished(self, node: Any, ids: list[str]) -> None:
        self.expect(ids)

    @pytest.hookimpl
    def pytest_collection_finish(self, session: pytest.Session) -> None:
        if session.items:
            self.expect([item.nodeid for item in session.items])

    @pytest.hookimpl
    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        path = report.nodeid.split("::", 1)[0]
        outcomes = self.outcomes.setdefault(path, Counter())
        self.seconds[path] += report.duration
        if report.when == "call" or (report.when == "setup" and not report.passed):
            outcomes[report.outcome] += 1
        elif report.when == "teardown" and report.failed:
            outcomes["error"] += 1
        if report.when != "teardown":
            return
        self.finished[path] += 1
        if self.finished[path] != self.expected.get(path):
            return
        self.files_done += 1
        counts = ", ".join(f"{n} {what}" for what, n in sorted(outcomes.items()))
        self._write(
            f"[{self.files_done:>2}/{len(self.expected)}] {path}: {counts} "
            f"({self.seconds[path]:.1f} s of tests, {time.monotonic() - self.start:.0f} s in)"
        )


def pytest_configure(config: pytest.Config) -> None:
    if not hasattr(config, "workerinput"):  # the controller (or a run without xdist)
        config.pluginmanager.register(FileProgress(config), "dualflow-file-progress")


def pytest_report_teststatus(report: pytest.TestReport, config: pytest.Config) -> Any:
    """No dot per passed test: the per-file lines are the progress (failures still show)."""
    if report.when == "call" and report.passed:
        return "passed", "", "PASSED"
    return None


# --------------------------------------------------------------------------------------
# Order: the longest modules first (LONGEST), then the other modules with long tests
# (slow-marked, or driving a browser), so that on two workers the short ones fill in at
# the end instead of one long module finishing alone. A stable sort by module keeps each
# module's tests together (--dist loadscope).


def _long(item: pytest.Item) -> bool:
    browser = {"page", "browser"} & set(getattr(item, "fixturenames", ()))
    return item.get_closest_marker("slow") is not None or bool(browser)


# The longest modules by their measured seconds (a clean clone's `make test`, 2026-12-17),
# longest first (the Makefile's --no-loadscope-reorder keeps this order):
# a worker that takes one of these late would finish alone (longest-first scheduling).
LONGEST = (
    "tests/test_codegen_c_runs.py",
    "tests/test_run_pick_and_place.py",
    "tests/test_api_concurrency.py",
    "tests/test_codegen_c.py",
    "tests/test_web_collab.py",
    "tests/test_api_bounds.py",
    "tests/test_programs.py",
    "tests/test_web_view3d.py",
    "tests/test_api_schemathesis.py",
    "tests/test_security.py",
    "tests/test_bench_smoke.py",
    "tests/test_fmu.py",
    "tests/test_web_rebuild.py",
    "tests/test_ops_properties.py",
    "tests/test_api.py",
    "tests/test_api_events.py",
    "tests/test_codegen_names.py",
    "tests/test_view3d_browser.py",
    "tests/test_plant_c.py",
    "tests/test_cli.py",
    "tests/test_web_habits.py",
    "tests/test_api_crash.py",
    "tests/test_api_storm.py",
    "tests/test_sweeps.py",
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    long_modules = {item.nodeid.split("::", 1)[0] for item in items if _long(item)}

    def rank(item: pytest.Item) -> tuple[int, int]:
        module = item.nodeid.split("::", 1)[0]
        if module in LONGEST:
            return (0, LONGEST.index(module))
        return (1 if module in long_modules else 2, 0)

    items.sort(key=rank)
