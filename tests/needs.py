"""What the suite needs from the machine, checked in one place.

`make test` sets DUALFLOW_TESTS=require: there a missing tool fails the test that needs it,
with what to install (the Makefile installs them all through apt first). A developer who
runs pytest directly on a machine without, say, Chromium gets a skip with the same message
instead; docs/testing.md lists these skips.
"""

from __future__ import annotations

import glob
import os
import shutil

import pytest

from codegen.backends.c import CC, have_cc


def required() -> bool:
    """Whether this run is `make test` (every tool must be there)."""
    return os.environ.get("DUALFLOW_TESTS") == "require"


def unavailable(reason: str) -> None:
    """Fail under `make test`, else skip, saying what is missing and how to get it."""
    if required():
        pytest.fail(f"the test suite needs {reason}", pytrace=False)
    pytest.skip(reason)  # documented in docs/testing.md: never under `make test`


def need_cc() -> None:
    if not have_cc():
        unavailable(f"a C compiler ({CC}; apt-get install gcc)")


def need_make() -> None:
    if shutil.which("make") is None:
        unavailable("make (apt-get install make)")


def postgres_bin(name: str) -> str | None:
    """A PostgreSQL server program: Debian's /usr/lib/postgresql/<version>/bin (the newest
    version), else PATH."""
    for found in sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"), reverse=True):
        return found
    return shutil.which(name)


def need_postgres() -> tuple[str, str]:
    """initdb and pg_ctl for the throwaway cluster of the tests (tests/pglib.py). Missing,
    they fail the test whoever runs it, never a skip: the storage and API tests are the
    suite's half on PostgreSQL (docs/testing.md, "Both databases")."""
    initdb, pg_ctl = postgres_bin("initdb"), postgres_bin("pg_ctl")
    if initdb is None or pg_ctl is None:
        pytest.fail(
            "the test suite needs PostgreSQL's initdb and pg_ctl (apt-get install postgresql;"
            " `make tools` does)",
            pytrace=False,
        )
    return initdb, pg_ctl
