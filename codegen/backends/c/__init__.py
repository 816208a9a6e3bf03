"""The C back end: a mapped sequential program → a self-contained directory of C99
sources (the program, its runtime, the hardware-abstraction header, the simulated
machine, runners, a Makefile and a README). docs/codegen_c.md describes it.

    emit_c(seq, mapping, provenance=True) -> {path: text}
    output_files(mapped, provenance=True) -> {path: text}    # the back-end table's entry
    have_cc() -> bool                                        # is the compiler `CC` there?

Back ends see only the IR (`codegen.ir.seq.SeqProgram` and the task table of
`codegen.ir.map`), never the document.
"""

from __future__ import annotations

from ._build import CC, have_cc
from ._emit import CEmitter, c_string, comment, emit_module
from ._output import emit_c, output_files

__all__ = [
    "CC",
    "CEmitter",
    "c_string",
    "comment",
    "emit_c",
    "emit_module",
    "have_cc",
    "output_files",
]
