"""The pass driver: one helper runs every pass, names it, times it and can dump its IR
(after Heptagon's pass list).

    check    doc → doc           the checker (blocks.check): no errors, or stop
    resolve  doc2res             elaborated, typed program (codegen/doc2res/)
    threads  res2thr             the static threads (codegen/res2thr.py)
    schedule thr2sch             state machines per thread (codegen/thr2sch.py)
    lower    sch2seq             the sequential IR (codegen/sch2seq/, codegen/ir/seq.py)
    map      seq2map             tasks and processors (codegen/seq2map.py)
    emit     map2<lang>          the back end's files (codegen/backends/)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import blocks
from blocks import Document, LibraryLoader, package_libraries

from ._common import CodegenError
from .backends import backend
from .doc2res import doc2res
from .ir.map import MappedProgram, print_map
from .ir.res import print_res
from .ir.sch import print_sch
from .ir.seq import check_locals, print_seq
from .ir.thr import print_thr
from .res2thr import res2thr
from .sch2seq import sch2seq
from .seq2map import seq2map
from .thr2sch import thr2sch


@dataclass(frozen=True)
class PassInfo:
    stage: str
    src2dst: str
    printer: Callable[[Any], str] | None


PASSES: list[PassInfo] = [
    PassInfo("check", "doc2doc", None),
    PassInfo("resolve", "doc2res", print_res),
    PassInfo("threads", "res2thr", print_thr),
    PassInfo("schedule", "thr2sch", print_sch),
    PassInfo("lower", "sch2seq", print_seq),
    PassInfo("map", "seq2map", print_map),
    PassInfo("emit", "map2lang", None),
]

PASS_NAMES = [p.stage for p in PASSES] + [p.src2dst for p in PASSES]


class CheckFailed(CodegenError):
    def __init__(self, diagnostics: list[blocks.Diagnostic]) -> None:
        first = next(d for d in diagnostics if d.severity == "error")
        super().__init__(f"the program has errors: {first.code} {first.message}", first.ref)
        self.diagnostics = diagnostics


@dataclass
class Compiled:
    mapped: MappedProgram
    files: dict[str, str]
    timings: list[tuple[str, float]] = field(default_factory=list)
    dumps: dict[str, str] = field(default_factory=dict)


def stage_of(name: str) -> str:
    """The stage a pass name stands for (its stage or its src2dst name), as `--dump` and
    `Compiled.dumps` use it."""
    for p in PASSES:
        if name in (p.stage, p.src2dst):
            return p.stage
    raise CodegenError(f"unknown pass {name!r} (passes: {', '.join(p.stage for p in PASSES)})")


def compile_program(
    doc: Document,
    *,
    language: str = "python",
    mapping: str = "sequential",
    overrides: dict[str, str] | None = None,
    loader: LibraryLoader = package_libraries,
    provenance: bool = True,
    dump: list[str] | None = None,
    measured: dict[str, float] | None = None,
    check: bool = True,
    tunable: bool = False,
) -> Compiled:
    """Run every pass from the document to the back end's files (with the objects that
    exist before out of the garbage collector's walks: `blocks.frozen_heap`).
    `tunable`: the program's parameters that primitives read unchanged live in "param"
    slots of the instance's state instead of folded constants (the FMU's compile,
    docs/fmu.md "Parameters"); `dualflow gen` and `run` fold them all."""
    with blocks.frozen_heap():
        return _compile(
            doc,
            language,
            mapping,
            overrides,
            loader,
            provenance,
            dump,
            measured,
            check,
            tunable,
        )


def _compile(
    doc: Document,
    language: str,
    mapping: str,
    overrides: dict[str, str] | None,
    loader: LibraryLoader,
    provenance: bool,
    dump: list[str] | None,
    measured: dict[str, float] | None,
    check: bool,
    tunable: bool = False,
) -> Compiled:
    wanted = {stage_of(d) for d in dump or []}
    be = backend(language)
    timings: list[tuple[str, float]] = []
    dumps: dict[str, str] = {}

    def run(info: PassInfo, fn: Callable[[], Any]) -> Any:
        t0 = time.perf_counter()
        out = fn()
        timings.append(
            (info.src2dst if info.stage != "emit" else be.src2dst, time.perf_counter() - t0)
        )
        if info.stage in wanted and info.printer is not None:
            dumps[info.stage] = info.printer(out)
        # a pass's output lives until the end: its garbage cycles collected, the rest out
        # of the collector's walks (given back when `frozen_heap` ends)
        blocks.settle_heap()
        return out

    p = {x.stage: x for x in PASSES}
    # one context for the checker and the resolve pass: what the checker resolved (types,
    # interfaces, out-ports) is not resolved again
    ctx = blocks.Context(blocks.Workspace(doc, loader))
    if check:

        def do_check() -> Document:
            diags = blocks.check(doc, loader, context=ctx)
            if blocks.has_errors(diags):
                raise CheckFailed(diags)
            return doc

        run(p["check"], do_check)
    res = run(p["resolve"], lambda: doc2res(doc, loader, overrides, ctx, tunable))
    thr = run(p["threads"], lambda: res2thr(res))
    sch = run(p["schedule"], lambda: thr2sch(thr))
    # the IR is complete (every local declared): checked here, at its source, since a back
    # end would fail later with less to say (one walk, a few milliseconds)
    seq = run(p["lower"], lambda: check_locals(sch2seq(sch)))
    mapped = run(p["map"], lambda: seq2map(seq, mapping, language, measured))
    mapped.overrides = dict(overrides or {})
    files = run(p["emit"], lambda: be.files(mapped, provenance))
    if "emit" in wanted:
        dumps["emit"] = files[be.main]
    return Compiled(mapped, files, timings, dumps)
