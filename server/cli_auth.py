"""The `user` and `token` subcommands of `dualflow` (docs/security.md "Authentication").

    dualflow user add NAME [--password-stdin] [--db URL]     add a user, or set its password
    dualflow token new USER [--label TEXT] [--db URL]        print a new API token, once

Both write the server's SQLite database directly (no server needs to run). The password
is asked twice on the terminal, or read as the first line of standard input with
`--password-stdin` (scripts); it is never an argument (it would show in `ps`).
"""

from __future__ import annotations

import argparse
import getpass
import sys
from typing import Any

from .settings import DEFAULT_DATABASE, Settings
from .storage import StorageError, open_storage


def _storage(args: argparse.Namespace, command: str) -> Any:
    url: str = args.db or Settings.from_env().database
    try:
        return open_storage(url)
    except (ValueError, StorageError, OSError) as exc:
        print(f"dualflow {command}: cannot open the database {url!r}: {exc}", file=sys.stderr)
        return None


def _password(args: argparse.Namespace) -> str | None:
    if args.password_stdin:
        return sys.stdin.readline().rstrip("\r\n")
    first = getpass.getpass(f"password for {args.name}: ")
    if getpass.getpass("again: ") != first:
        print("dualflow user add: the two passwords differ", file=sys.stderr)
        return None
    return first


def user_add(args: argparse.Namespace) -> int:
    from .auth import add_user, check_user_name

    try:
        check_user_name(args.name)
    except ValueError as exc:
        print(f"dualflow user add: {exc}", file=sys.stderr)
        return 2
    password = _password(args)
    if password is None:
        return 2
    storage = _storage(args, "user add")
    if storage is None:
        return 2
    try:
        new = add_user(storage, args.name, password)
    except ValueError as exc:
        print(f"dualflow user add: {exc}", file=sys.stderr)
        return 2
    finally:
        storage.close()
    print(f"user {args.name} {'added' if new else 'has a new password'}", file=sys.stderr)
    return 0


def token_new(args: argparse.Namespace) -> int:
    from .auth import new_token

    storage = _storage(args, "token new")
    if storage is None:
        return 2
    try:
        token = new_token(storage, args.user, args.label)
    except ValueError as exc:
        print(f"dualflow token new: {exc}", file=sys.stderr)
        return 1
    finally:
        storage.close()
    print(token)
    print(
        f"a new API token of {args.user}: send it as 'Authorization: Bearer <token>'; "
        "it is shown only now",
        file=sys.stderr,
    )
    return 0


def register(subparsers: Any) -> None:
    db_help = f"database (default {DEFAULT_DATABASE}, or $DUALFLOW_DB)"
    user = subparsers.add_parser("user", help="user accounts of a server with authentication")
    users = user.add_subparsers(dest="user_command", required=True)
    p = users.add_parser("add", help="add a user, or set a user's password")
    p.add_argument("name")
    p.add_argument(
        "--password-stdin", action="store_true", help="read the password from standard input"
    )
    p.add_argument("--db", default=None, metavar="URL", help=db_help)
    p.set_defaults(func=user_add)

    token = subparsers.add_parser("token", help="API tokens for the CLI and scripts")
    tokens = token.add_subparsers(dest="token_command", required=True)
    p = tokens.add_parser("new", help="make a new API token of a user and print it")
    p.add_argument("user")
    p.add_argument("--label", default=None, help="what the token is for (kept with it)")
    p.add_argument("--db", default=None, metavar="URL", help=db_help)
    p.set_defaults(func=token_new)
