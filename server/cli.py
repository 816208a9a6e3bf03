"""`dualflow` command line: headless and CI use."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import blocks

from .cli_run import register as register_run
from .cli_serve import register


def _check(args: argparse.Namespace) -> int:
    try:
        doc = blocks.load(args.file)
    except OSError as exc:
        print(f"IO001 error {args.file}: cannot read: {exc.strerror or exc}", file=sys.stdout)
        return 1
    except blocks.DocumentError as exc:
        print(f"IO002 error {args.file}: {exc.message}")
        for loc, msg in exc.errors[1:20]:
            print(f"IO002 error {args.file}: invalid document at {loc or '(root)'}: {msg}")
        return 1
    diagnostics = blocks.check(doc)
    for d in diagnostics:
        print(d.format())
    return 1 if blocks.has_errors(diagnostics) else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dualflow", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser(
        "check",
        help="check a program or library document",
        description="Print one line per diagnostic (code first); exit 0 when there is no error.",
    )
    p.add_argument("file")
    p.set_defaults(func=_check)
    register(sub)
    register_run(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
