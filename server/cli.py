"""`dualflow` command line: headless and CI use."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import blocks

from .cli_auth import register as register_auth
from .cli_db import register as register_db
from .cli_run import register as register_run
from .cli_serve import register


def _check(args: argparse.Namespace) -> int:
    failed = False
    for file in args.files:
        failed |= _check_one(file, quiet=args.quiet)
    return 1 if failed else 0


def _check_one(file: str, *, quiet: bool) -> bool:
    """Print one file's diagnostics, then (unless quiet) its summary line; whether it has
    an error. An unreadable file is one error, summed up under its path."""
    try:
        doc = blocks.load(file)
    except OSError as exc:
        print(f"IO001 error {file}: cannot read: {exc.strerror or exc}")
        return _summary(file, 1, 0, quiet)
    except blocks.DocumentError as exc:
        print(f"IO002 error {file}: {exc.message}")
        for loc, msg in exc.errors[1:20]:
            print(f"IO002 error {file}: invalid document at {loc or '(root)'}: {msg}")
        return _summary(file, 1, 0, quiet)
    diagnostics = blocks.check(doc)
    for d in diagnostics:
        print(d.format())
    errors = sum(1 for d in diagnostics if d.severity == "error")
    return _summary(doc.name, errors, len(diagnostics) - errors, quiet)


def _summary(name: str, errors: int, warnings: int, quiet: bool) -> bool:
    if not quiet:
        print(f"{name}: {_count(errors, 'error')}, {_count(warnings, 'warning')}")
    return errors > 0


def _count(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dualflow", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser(
        "check",
        help="check a program or library document",
        description="For each file, print one line per diagnostic (code first), then a "
        "summary line (NAME: N errors, N warnings); exit 0 when no file has an error.",
    )
    p.add_argument("files", nargs="+", metavar="FILE")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary line")
    p.set_defaults(func=_check)
    register(sub)
    register_run(sub)
    register_auth(sub)
    register_db(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
