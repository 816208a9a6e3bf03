"""Code generation in child processes, so that a storm of generate requests does not hold
the server's interpreter lock while reads are answered (docs/performance.md, "API under
load"; docs/api.md "Bounds").

    pool = GeneratePool(workers, database)   # app.state.generate_pool (None: in process)
    pool.generate(name, revision, language=…, mapping=…, overrides=…) -> Generated
    pool.close()

Each child (started with `spawn` on first use, kept for the next requests) opens the
database itself and reads the program and its libraries as the server would
(`load_program`, `library_loader`), checks it and generates its code
(`compile_or_refuse`); it answers the generated files and the tables the API answers, or
the refusal the server would have answered (an `ApiError`, a `NotFound`), rebuilt here.
The CPU pool (server/pool.py) still bounds how many such requests run and wait; the
children run at a lower priority (`CHILD_NICE`), so that on a busy machine the server's
own threads, which answer the reads, get the processor first; a child whose server
was killed outright ends itself within a second.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

from .errors import ApiError
from .storage import NotFound, Storage, open_storage


@dataclass(frozen=True)
class Generated:
    """What a generate request answers from: the revision and the generated files, task
    table, processor loads and pass timings (picklable, unlike `codegen.Compiled`)."""

    revision: int
    files: dict[str, str]
    tasks: list[dict[str, Any]]
    processors: list[dict[str, Any]]
    timings: list[tuple[str, float]]


def generate_here(
    storage: Storage,
    name: str,
    revision: int | None,
    *,
    language: str,
    mapping: str,
    overrides: dict[str, str],
) -> Generated:
    """Generate in this process (what a child runs, and the server without a pool)."""
    from codegen.ir.map import load_table, task_table

    from .routers.codegen import compile_or_refuse, load_program
    from .routers.deps import library_loader

    doc, number = load_program(storage, name, revision)
    compiled = compile_or_refuse(
        doc,
        language=language,
        mapping=mapping,
        overrides=overrides,
        loader=library_loader(storage),
    )
    return Generated(
        revision=number,
        files=dict(compiled.files),
        tasks=task_table(compiled.mapped),
        processors=load_table(compiled.mapped),
        timings=list(compiled.timings),
    )


_child_storage: Storage | None = None


CHILD_NICE = 5  # below the server's own threads: its reads get the CPU first


def _orphaned(parent: int) -> None:
    # A server killed outright (SIGKILL) leaves its children waiting for work that never
    # comes: each one ends itself once it is no longer the server's child.
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(0)


def _start_child(database: str, parent: int) -> None:
    global _child_storage
    os.nice(CHILD_NICE)
    threading.Thread(target=_orphaned, args=(parent,), daemon=True).start()
    _child_storage = open_storage(database)


def _in_child(name: str, revision: int | None, kw: dict[str, Any]) -> tuple[str, Any]:
    assert _child_storage is not None
    try:
        return "ok", generate_here(_child_storage, name, revision, **kw)
    except ApiError as exc:
        info = exc.info
        details = [(d.location, d.message) for d in info.details]
        return "api", (exc.status, info.code, info.message, info.element, info.rule, details)
    except NotFound as exc:
        return "not_found", (exc.kind, exc.name, exc.revision)


class GeneratePool:
    def __init__(self, workers: int, database: str) -> None:
        self._pool = ProcessPoolExecutor(
            workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_start_child,
            initargs=(database, os.getpid()),
        )

    def generate(
        self,
        name: str,
        revision: int | None,
        *,
        language: str,
        mapping: str,
        overrides: dict[str, str],
    ) -> Generated:
        kw = {"language": language, "mapping": mapping, "overrides": overrides}
        tag, value = self._pool.submit(_in_child, name, revision, kw).result()
        if tag == "api":
            status, code, message, element, rule, details = value
            raise ApiError(status, code, message, element=element, rule=rule, details=details)
        if tag == "not_found":
            raise NotFound(*value)
        assert isinstance(value, Generated)
        return value

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
