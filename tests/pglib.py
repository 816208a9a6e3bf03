"""A throwaway PostgreSQL cluster for the tests, and cheap databases in it.

    Cluster.start(dir)      `initdb` + `pg_ctl start` in a temporary directory, on a free
                            127.0.0.1 port (and a Unix socket in the directory); `stop()`
    cluster.new_database()  a fresh database with the schema, copied from a template
                            database that was migrated once (CREATE DATABASE … TEMPLATE),
                            so a test pays a few milliseconds, not a migration

PostgreSQL's programs come from tests/needs.py (`need_postgres`: a failure naming the
package when they are missing; `make tools` installs it).

The tests' cluster trades durability for speed (`fsync=off`): the tests kill server
processes, never PostgreSQL itself (bench/write_storm_db.py starts a durable one). As
root (a container), the cluster runs as the `postgres` user, since PostgreSQL refuses to
run as root. tests/conftest.py starts one per test session
(one per xdist worker) on first use and stops it at the end.
"""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
import time
from pathlib import Path

import psycopg
from needs import need_postgres
from serverlib import free_port


class Cluster:
    TEMPLATE = "dualflow_template"

    def __init__(self, root: Path, port: int, pg_ctl: str, owner: str | None) -> None:
        self.root = root
        self.data = root / "data"
        self.port = port
        self._pg_ctl = pg_ctl
        self._owner = owner
        self._names = itertools.count(1)
        self.admin_url = f"postgresql://postgres@127.0.0.1:{port}/postgres"

    def url(self, database: str) -> str:
        return f"postgresql://postgres@127.0.0.1:{self.port}/{database}"

    @classmethod
    def start(cls, root: Path, *, durable: bool = False) -> Cluster:
        """A new cluster; `durable` keeps PostgreSQL's defaults (fsync, synchronous
        commit) as a benchmark against SQLite's synchronous=FULL needs."""
        initdb, pg_ctl = need_postgres()
        owner = "postgres" if os.geteuid() == 0 else None
        root.mkdir(parents=True, exist_ok=True)
        if owner is not None:
            shutil.chown(root, owner, owner)
        cluster = cls(root, free_port(), pg_ctl, owner)
        cluster._run(
            [
                initdb,
                "-D",
                str(cluster.data),
                "-U",
                "postgres",
                "--auth=trust",
                "-E",
                "UTF8",
                "--locale=C.UTF-8",
                "--no-sync",
            ]
        )
        options = f"-p {cluster.port} -k {root} -c listen_addresses=127.0.0.1"
        options += " -c max_connections=200"
        if not durable:
            options += " -c fsync=off -c synchronous_commit=off -c full_page_writes=off"
        cluster._run(
            [
                pg_ctl,
                "-D",
                str(cluster.data),
                "-l",
                str(root / "server.log"),
                "-o",
                options,
                "-w",
                "-t",
                "60",
                "start",
            ]
        )
        cluster._make_template()
        return cluster

    def _run(self, args: list[str]) -> None:
        if self._owner is not None:
            args = ["runuser", "-u", self._owner, "--", *args]
        done = subprocess.run(args, capture_output=True, text=True, cwd="/")
        if done.returncode != 0:
            log = self.root / "server.log"
            raise RuntimeError(
                f"{args} failed ({done.returncode}): {done.stdout}{done.stderr}"
                + (log.read_text(errors="replace") if log.exists() else "")
            )

    def _make_template(self) -> None:
        from server.storage_pg import PostgresStorage

        with psycopg.connect(self.admin_url, autocommit=True) as con:
            con.execute(f"CREATE DATABASE {self.TEMPLATE}")
        PostgresStorage(self.url(self.TEMPLATE), pool_size=1).close()  # migrated once

    def new_database(self) -> str:
        """The URL of a fresh, migrated database of its own."""
        name = f"t{os.getpid()}_{next(self._names)}"
        with psycopg.connect(self.admin_url, autocommit=True) as con:
            for attempt in range(50):  # the template must have no session open
                try:
                    con.execute(
                        f"CREATE DATABASE {name} TEMPLATE {self.TEMPLATE} STRATEGY FILE_COPY"
                    )
                    break
                except psycopg.errors.ObjectInUse:
                    time.sleep(0.05 * (attempt + 1))
        return self.url(name)

    def drop_database(self, url: str) -> None:
        name = url.rsplit("/", 1)[1]
        with psycopg.connect(self.admin_url, autocommit=True) as con:
            con.execute(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)")

    def stop(self) -> None:
        self._run([self._pg_ctl, "-D", str(self.data), "-m", "immediate", "stop"])
        shutil.rmtree(self.root, ignore_errors=True)
