"""Which server process this is, and which one owns a run (docs/deploy.md, "Runs").

    ProcessInfo.current(url)    this process: a random id, pid, host, the URL it serves
    record_run(storage, run, p) store that run `run` belongs to process `p`
    owner_of_run(storage, run)  the process a run belongs to, when another one started it

A run is a child process of the server process that started it (server/jobs.py): its
state, events, trace and 3D view live there. Several server processes on one database
share the documents but not the runs, so each run's owner is written to the database
(the `meta` table, key `run:<id>`); another process asked for the run answers 421 with
the owner's address instead of a bare 404.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import uuid
from dataclasses import asdict, dataclass
from datetime import UTC, datetime

from .errors import ApiError
from .storage import Storage, StorageError
from .wire import ErrorBody


@dataclass(frozen=True)
class ProcessInfo:
    id: str
    pid: int
    host: str
    url: str
    started_at: str

    @classmethod
    def current(cls, url: str) -> ProcessInfo:
        return cls(
            id=uuid.uuid4().hex[:12],
            pid=os.getpid(),
            host=socket.gethostname(),
            url=url,
            started_at=datetime.now(UTC).isoformat(timespec="seconds"),
        )

    def describe(self) -> str:
        return f"process {self.pid} on {self.host} serving {self.url} (id {self.id})"


def record_run(storage: Storage, run_id: str, owner: ProcessInfo) -> None:
    storage.set_meta(f"run:{run_id}", json.dumps(asdict(owner)))


def owner_of_run(storage: Storage, run_id: str) -> ProcessInfo | None:
    """The process that started the run, if the database knows it."""
    stored = storage.get_meta(f"run:{run_id}")
    if stored is None:
        return None
    try:
        return ProcessInfo(**json.loads(stored))
    except (ValueError, TypeError):
        return None


RUN_ELSEWHERE = {
    "model": ErrorBody,
    "description": "The run belongs to another server process on this database",
}


def unknown_run(storage: Storage, me: ProcessInfo, run_id: str) -> ApiError:
    """The refusal of a run this process does not have: 421 naming the owner when another
    process on the database started it, else 404."""
    owner = None
    with contextlib.suppress(StorageError, ValueError):
        owner = owner_of_run(storage, run_id[:64])
    if owner is not None and owner.id != me.id:
        return ApiError(
            421,
            "run_elsewhere",
            f"run {run_id[:64]!r} belongs to the server process that started it, "
            f"{owner.describe()}: its state, events, trace and 3D view are answered there "
            'only (docs/deploy.md, "Runs"); send this request to that process',
            element="run_id",
            rule="run_owner",
        )
    return ApiError(404, "not_found", f"no run {run_id[:64]!r}", element="run_id", rule="run")
