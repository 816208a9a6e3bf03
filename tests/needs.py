"""What the suite needs from the machine, checked in one place.

`make test` sets DUALFLOW_TESTS=require: there a missing tool fails the test that needs it,
with what to install (the Makefile installs them all through apt first). A developer who
runs pytest directly on a machine without, say, Chromium gets a skip with the same message
instead; docs/testing.md lists these skips.
"""

from __future__ import annotations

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
