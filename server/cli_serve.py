"""The `serve` and `export` subcommands of `dualflow` (wired in by `register`).

    dualflow serve [--host H] [--port P] [--view3d-port P] [--db URL] [--no-seed]
                   [--auth] [--allow-host NAME ...]
    dualflow export NAME [--rev N] [--out FILE] [--db URL] [--library]

`export` reads the database file directly: no server needs to run. Also runnable as
`python -m server.cli_serve serve ...` (the tests start the server this way).
"""

from __future__ import annotations

import argparse
import ipaddress
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from blocks import dumps, package_libraries

from .settings import DEFAULT_DATABASE, Settings
from .storage import NotFound, StorageError, is_postgres_url, open_storage, sqlite_path


def serve(args: argparse.Namespace) -> int:
    from .app import create_app
    from .guard import allowed_hosts
    from .serving import server_for

    try:
        settings = Settings.from_env(
            host=args.host,
            port=args.port,
            database=args.db,
            view3d_port=args.view3d_port,
            view3d_at_startup=True,
            auth=True if args.auth else None,
            allowed_hosts=args.allow_host or None,
        )
        if args.no_seed:
            settings = Settings(**{**settings.model_dump(), "examples_dir": None})
        if "DUALFLOW_GENERATE_PROCESSES" not in os.environ:  # code generation off the GIL
            settings = Settings(
                **{**settings.model_dump(), "generate_processes": settings.cpu_workers}
            )
    except ValueError as exc:
        print(f"dualflow serve: invalid settings: {exc}", file=sys.stderr)
        return 2
    if not settings.auth and not loopback(settings.host):
        print(
            f"dualflow serve: refusing to serve on {settings.host}, which is not a loopback "
            "address, without authentication: anyone who reaches it could read and change "
            "every program. Add users (dualflow user add NAME) and start with --auth "
            "(or DUALFLOW_AUTH=true); docs/security.md",
            file=sys.stderr,
        )
        return 2
    # Reads stay fast beside CPU-heavy requests: a thread waiting for the interpreter
    # lock gets it after this long at most (docs/performance.md, "API under load").
    sys.setswitchinterval(settings.gil_switch_ms / 1000)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s: %(name)s: %(message)s")
    try:
        app = create_app(settings)
    except (ValueError, StorageError, OSError) as exc:
        print(
            f"dualflow serve: cannot open the database {settings.database!r}: {exc}",
            file=sys.stderr,
        )
        return 2
    if settings.auth and app.state.storage.count_users() == 0:
        print(
            "dualflow serve: authentication is on but the database has no user: add one "
            "with dualflow user add NAME (docs/security.md)",
            file=sys.stderr,
        )
        return 2
    print(f"Dualflow serving on {settings.url} (API /api, docs /docs)", flush=True)
    print(f"database: {settings.database}", flush=True)
    print(
        "answers to Host: "
        + ", ".join(sorted(allowed_hosts(settings)))
        + (" (login or API token required)" if settings.auth else ""),
        flush=True,
    )
    print(
        f"3D view: {settings.url}/viser/ (viser on 127.0.0.1, port {settings.view3d_port}"
        " or the next free one; GET /api/view3d tells)",
        flush=True,
    )
    server_for(app, host=settings.host, port=settings.port).run()
    return 0


def loopback(host: str) -> bool:
    """Whether binding `host` keeps the server on this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False  # a name: whatever it resolves to may not be


def export(args: argparse.Namespace) -> int:
    url: str = args.db or Settings.from_env().database
    kind = "library" if args.library else "program"
    text, revision_number = _stored(args, url, kind)
    if text is None:
        return revision_number
    if args.out in (None, "-"):
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        Path(args.out).write_text(text, encoding="utf-8")
        print(
            f"{kind} {args.name} revision {revision_number} written to {args.out}",
            file=sys.stderr,
        )
    return 0


def _shipped_text(kind: str, name: str, rev: int | None) -> str | None:
    """A library shipped with Dualflow (`std`), as the API serves it (revision 0)."""
    if kind != "library" or rev not in (None, 0):
        return None
    doc = package_libraries(name, "")
    return None if doc is None else dumps(doc)


def _stored(args: argparse.Namespace, url: str, kind: str) -> tuple[str | None, int]:
    """The document text and its revision, or (None, exit code) after an error line.
    Stored libraries come first, then the shipped ones, as for the API."""
    try:
        path = None if is_postgres_url(url) else sqlite_path(url)
    except ValueError as exc:
        print(f"dualflow export: {exc}", file=sys.stderr)
        return None, 2
    if path is not None and not path.is_file():
        shipped = _shipped_text(kind, args.name, args.rev)
        if shipped is not None:
            return shipped, 0
        print(f"dualflow export: no database at {path}", file=sys.stderr)
        return None, 2
    try:
        storage = open_storage(url)
    except StorageError as exc:
        print(f"dualflow export: {exc}", file=sys.stderr)
        return None, 2
    try:
        revision = storage.get_revision(kind, args.name, args.rev)
    except NotFound as exc:
        shipped = _shipped_text(kind, args.name, args.rev)
        if shipped is not None:
            return shipped, 0
        print(f"dualflow export: {exc}", file=sys.stderr)
        return None, 1
    finally:
        storage.close()
    return revision.document, revision.meta.revision


def register(subparsers: Any) -> None:
    """Add `serve` and `export` to the `dualflow` subcommands (an argparse
    `add_subparsers()` object); each sets `func`."""
    p = subparsers.add_parser(
        "serve",
        help="start the server (REST API, OpenAPI docs)",
        description="Serve the API on 127.0.0.1:8000 by default; a fresh database is seeded "
        "with the documents in examples/.",
    )
    p.add_argument("--host", default=None, help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="port (default 8000)")
    p.add_argument(
        "--view3d-port",
        type=int,
        default=None,
        metavar="P",
        help="port of the 3D view's viser server on 127.0.0.1 (default 8081; 0 = any free)",
    )
    p.add_argument(
        "--db",
        default=None,
        metavar="URL",
        help="SQLite file, sqlite:///path URL or postgresql://user@host/db URL"
        f" (default {DEFAULT_DATABASE}, or $DUALFLOW_DB)",
    )
    p.add_argument("--no-seed", action="store_true", help="do not seed a fresh database")
    p.add_argument(
        "--auth",
        action="store_true",
        help="require a login or an API token on every route (needed off loopback; "
        "dualflow user add, dualflow token new; docs/security.md)",
    )
    p.add_argument(
        "--allow-host",
        action="append",
        default=None,
        metavar="NAME",
        help="one more Host name the server answers to (name or name:port; repeatable)",
    )
    p.set_defaults(func=serve)

    p = subparsers.add_parser(
        "export",
        help="write a stored program (or library) as canonical JSON",
        description="Read the database directly (no server needed) and write one revision.",
    )
    p.add_argument("name")
    p.add_argument("--rev", type=int, default=None, metavar="N", help="revision (default latest)")
    p.add_argument("--out", default=None, metavar="FILE", help="output file (default stdout)")
    p.add_argument(
        "--db", default=None, metavar="URL", help=f"database (default {DEFAULT_DATABASE})"
    )
    p.add_argument("--library", action="store_true", help="export a library, not a program")
    p.set_defaults(func=export)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dualflow")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
