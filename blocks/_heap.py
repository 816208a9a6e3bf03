"""Large pieces of work (checking, compiling) without the cyclic garbage collector's
repeated walks (docs/performance.md, "Checker and code generator: profile").

Checking or compiling a program of thousands of instances allocates millions of
objects, most of them kept to the end (caches, each pass's output). CPython's collector
runs a collection every few hundred allocations and a full one whenever the objects kept
have grown by a quarter: each full collection walks every tracked object the process
holds (the loaded documents and libraries included), and these walks were a third of the
time of `bench/check_generate.py`, growing faster than the program.

`frozen_heap()` runs the work with the objects that exist when it starts in the
collector's permanent generation (`gc.freeze`) and automatic collection off; `settle()`,
called by the work when what it made so far is to stay (the end of a pass), collects the
garbage cycles among the objects made since the last call (one walk of those objects) and
freezes the rest. At the end the new objects are collected once more and everything goes
back to the collector (`gc.unfreeze`), collection on again as it was. Nothing is lost: a
cycle that becomes garbage among frozen objects is collected after the work. Nested and
concurrent uses share one count: the first to enter freezes, the last to leave gives back.
"""

from __future__ import annotations

import gc
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_lock = threading.Lock()
_depth = 0
_was_enabled = False


def settle() -> None:
    """Inside `frozen_heap`: collect the young objects' garbage cycles, freeze the rest."""
    with _lock:
        if _depth > 0:
            gc.collect(0)
            gc.freeze()


@contextmanager
def frozen_heap() -> Iterator[None]:
    """Run the body with the objects that exist now out of the collector's walks and
    automatic collection off (see the module's doc)."""
    global _depth, _was_enabled
    with _lock:
        _depth += 1
        if _depth == 1:
            _was_enabled = gc.isenabled()
            gc.disable()
            gc.freeze()
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                gc.collect(0)
                gc.unfreeze()
                if _was_enabled:
                    gc.enable()
