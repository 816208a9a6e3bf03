"""`dualflow import-c`: existing C functions as primitive functions of a library
(docs/language.md §13).

    dualflow import-c HEADER.h SOURCE.c [--function NAME] --library LIB.json

Maps every prototype of the header (or only NAME) by the rule of docs/language.md §13,
checks the source (it compiles, keeps no state of its own, calls only the math library:
codegen/cfun_check.py), and creates LIB.json (a library named after the file) or updates
it (a function of the same name replaced); the header and source are stored by content
hash in `csrc/<hash>/` beside LIB.json. Each refusal is a line with its code
(docs/diagnostics.md, "Imported C functions") naming the function and the parameter;
nothing is written then, and the exit status is 1.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import blocks
from blocks.cimport import MAX_HEADER, MAX_SOURCE, import_library, write_bundle
from codegen.cfun_check import check_source


def _read(path: str, limit: int) -> tuple[str | None, str | None]:
    p = Path(path)
    try:
        if p.stat().st_size > 4 * limit:
            return None, f"CI024 error {path}: larger than {limit} characters"
        return p.read_text(encoding="utf-8"), None
    except OSError as exc:
        return None, f"IO001 error {path}: cannot read: {exc.strerror or exc}"
    except UnicodeDecodeError:
        return None, f"IO001 error {path}: not UTF-8 text"


def _import_c(args: argparse.Namespace) -> int:
    header, err = _read(args.header, MAX_HEADER)
    if err:
        print(err)
        return 1
    source, err = _read(args.source, MAX_SOURCE)
    if err:
        print(err)
        return 1
    assert header is not None and source is not None
    lib_path = Path(args.library)
    library: blocks.Document | str
    if lib_path.exists():
        try:
            library = blocks.load(lib_path)
        except (OSError, blocks.DocumentError) as exc:
            print(f"IO002 error {lib_path}: {exc}")
            return 1
        if library.kind != "library":
            print(f"IO002 error {lib_path}: a {library.kind}, not a library")
            return 1
    else:
        library = lib_path.stem
        if not library.isidentifier():
            print(f"CI017 error {lib_path}: the library's name {library!r} is no identifier")
            return 1
    hname, sname = Path(args.header).name, Path(args.source).name
    result = import_library(hname, header, sname, source, library=library, function=args.function)
    diags = list(result.diagnostics)
    if not diags:
        from blocks.cimport import parse_header

        diags = check_source(hname, header, sname, source, list(parse_header(header).functions))
    if diags or result.document is None:
        for d in diags:
            print(d.format(hname))
        print(f"{hname}: {len(diags)} error{'s' if len(diags) != 1 else ''}, nothing written")
        return 1
    write_bundle(lib_path.parent / "csrc", hname, header, sname, source)
    lib_path.write_text(blocks.dumps(result.document), encoding="utf-8")
    for f in result.functions:
        decl = next(fn for fn in result.document.functions if fn.name == f.name)
        ins = ", ".join(f"{p.name}: {p.type}" for p in decl.inputs)
        outs = ", ".join(
            f"{'↔' if p.bidirectional else ''}{p.name}: {p.type}" for p in decl.outputs
        )
        print(f"{result.document.name}.{f.name}({ins}) → ({outs}) events {decl.events}")
    print(f"{lib_path}: {len(result.functions)} function(s), source {result.digest}")
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser(
        "import-c",
        help="import C functions into a library (docs/language.md §13)",
        description=__doc__.split("\n\n")[1] if __doc__ else None,
    )
    p.add_argument("header", metavar="HEADER.h")
    p.add_argument("source", metavar="SOURCE.c")
    p.add_argument("--function", metavar="NAME", default=None, help="only this prototype")
    p.add_argument("--library", metavar="LIB.json", required=True, help="created or updated")
    p.set_defaults(func=_import_c)
