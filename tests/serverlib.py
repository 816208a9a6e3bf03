"""Helpers for the server tests: an app on a per-test database, a real server in a
subprocess on a free 127.0.0.1 port, and small programs that pass the checker.

The database is a SQLite file in the test's tmp_path, or the test's PostgreSQL database
while `DATABASE_URL` is set (the `both_databases` fixture of tests/conftest.py does)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx

# Starlette's TestClient warns that it wants `httpx2`; the plain httpx works (docs/architecture.md).
warnings.filterwarnings("ignore", message=".*httpx2.*")

from fastapi.testclient import TestClient  # noqa: E402

from server.app import create_app  # noqa: E402
from server.settings import Settings  # noqa: E402
from server.storage import Storage, open_storage  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

# The database of the running test when it is not its SQLite file (tests/conftest.py)
DATABASE_URL: str | None = None


def database(tmp_path: Path) -> str:
    """The running test's database: its URL, or its SQLite file in tmp_path."""
    return DATABASE_URL or str(tmp_path / "dualflow.db")


def settings(tmp_path: Path, **overrides: Any) -> Settings:
    # allowed_hosts: TestClient sends `Host: testserver` (server/guard.py refuses others)
    values: dict[str, Any] = {
        "database": database(tmp_path),
        "examples_dir": None,
        "allowed_hosts": ["testserver"],
    }
    values.update(overrides)
    return Settings(**values)


def client(tmp_path: Path, **overrides: Any) -> TestClient:
    return TestClient(create_app(settings(tmp_path, **overrides)))


def storage(tmp_path: Path) -> Storage:
    return open_storage(database(tmp_path))


def error_of(response: httpx.Response) -> dict[str, Any]:
    """The structured error body, asserting its shape."""
    body = response.json()
    assert set(body) == {"error"}, body
    err = body["error"]
    assert isinstance(err["code"], str) and err["code"]
    assert isinstance(err["message"], str) and err["message"]
    assert "Traceback" not in response.text
    for key in ("element", "rule", "details", "current_revision"):
        assert key in err
    return dict(err)


def make_valid_program(http: httpx.Client | TestClient, name: str = "P") -> dict[str, Any]:
    """Create an empty program and close its control flow (start → terminal `done`): it
    checks clean.
    Returns the last write result."""
    r = http.post("/api/programs", json={"name": name})
    assert r.status_code == 201, r.text
    ops = [{"op": "add_flow_node", "view": "cf2", "node": {"kind": "terminal", "event": "done"}}]
    r = http.post(f"/api/programs/{name}/operations", json={"base_revision": 1, "operations": ops})
    assert r.status_code == 200, r.text
    end = r.json()["created"][0]
    ops = [
        {
            "op": "connect_flow",
            "view": "cf2",
            "source": {"node": "s3", "port": "out"},
            "target": end,
        }
    ]
    r = http.post(f"/api/programs/{name}/operations", json={"base_revision": 2, "operations": ops})
    assert r.status_code == 200, r.text
    result: dict[str, Any] = r.json()
    assert result["diagnostics"] == [], result["diagnostics"]
    return result


def get_answers(api: TestClient, kinds: dict[str, list[str]]) -> dict[str, Any]:
    """Every GET answer about every stored document, keyed by its path."""
    out: dict[str, Any] = {}
    for kind, names in kinds.items():
        base = f"/api/{kind}"
        out[base] = api.get(base).json()
        for name in names:
            history = api.get(f"{base}/{name}/revisions").json()
            out[f"{base}/{name}/revisions"] = history
            out[f"{base}/{name}/export"] = api.get(f"{base}/{name}/export").text
            for h in history:
                path = f"{base}/{name}?revision={h['revision']}"
                out[path] = api.get(path).json()
    return out


# --------------------------------------------------------------------------------------
# A real server


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class ServerProcess:
    """`python -m server.cli_serve serve` on a free port, as a child process, on a SQLite
    file or a database URL (its log beside the file, else in `log`)."""

    def __init__(
        self,
        db: Path | str,
        *,
        seed: bool = False,
        log: Path | None = None,
        extra: tuple[str, ...] = (),
        env: dict[str, str] | None = None,
        wait: bool = True,
    ) -> None:
        self.db = db
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        if log is None:
            assert isinstance(db, Path), "a server on a database URL needs a log file"
            log = db.with_suffix(".log")
        self.log = log
        args = [
            sys.executable,
            "-m",
            "server.cli_serve",
            "serve",
            "--port",
            str(self.port),
            "--db",
            str(db),
            "--view3d-port",
            "0",  # started with the app: any free port
        ]
        if not seed:
            args.append("--no-seed")
        args.extend(extra)  # e.g. --auth (then /api/health answers 401: the server is up)
        self._log_file = self.log.open("ab")
        environ = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        self.proc = subprocess.Popen(
            args, cwd=ROOT, stdout=self._log_file, stderr=subprocess.STDOUT, env=environ
        )
        if wait:  # else the caller calls wait_ready (several servers start side by side)
            self.wait_ready()

    def wait_ready(self, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited: {self.log.read_text(errors='replace')}")
            try:
                if httpx.get(f"{self.url}/api/health", timeout=1.0).status_code in (200, 401):
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.05)
        self.kill()
        raise RuntimeError(f"server did not start: {self.log.read_text(errors='replace')}")

    def kill(self) -> None:
        """SIGKILL: no shutdown, no flush."""
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)
        self._log_file.close()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self._log_file.close()


@contextmanager
def running_server(
    db: Path | str, *, seed: bool = False, log: Path | None = None
) -> Iterator[ServerProcess]:
    server = ServerProcess(db, seed=seed, log=log)
    try:
        yield server
    finally:
        server.stop()
