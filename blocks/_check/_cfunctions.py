"""Imported C functions (I): a primitive whose symbol is `c:<hash>:<name>` calls the C
function `name` of the source with that content hash (docs/language.md §13.4). Its
source must be found (I001), and its interface must still be the one the mapping rule
gives its prototype (I002): the code generators call the function by the prototype, so a
library edited by hand (a port renamed, a type changed, an event added) would call it
with other arguments than its ports carry.
"""

from __future__ import annotations

from collections.abc import Iterator

from .._diagnostics import Diagnostic, Severity
from .._model import PrimitiveImpl
from ..cimport import function_decl, signature
from ._context import Context

CODES: dict[str, tuple[Severity, str]] = {
    "I001": ("error", "the C source of an imported function is not found"),
    "I002": ("error", "an imported function's interface differs from its C prototype"),
}


def _shape(fn: object) -> tuple[object, ...]:
    ins = tuple((p.name, p.type, p.flow) for p in fn.inputs)  # type: ignore[attr-defined]
    outs = tuple(
        (p.name, p.type, p.flow, p.bidirectional)
        for p in fn.outputs  # type: ignore[attr-defined]
    )
    return ins, outs, tuple(fn.events), fn.generic  # type: ignore[attr-defined]


def check(ctx: Context) -> Iterator[Diagnostic]:
    for fn in ctx.doc.functions:
        impl = fn.implementation
        if not isinstance(impl, PrimitiveImpl) or not impl.symbol.startswith("c:"):
            continue
        try:
            f, _h, _files = signature(impl.symbol)
        except LookupError as exc:
            yield ctx.diag("I001", f"function '{fn.name}': {exc}", element=fn.id)
            continue
        expected = function_decl(f, impl.symbol)
        if _shape(expected) != _shape(fn):
            yield ctx.diag(
                "I002",
                f"function '{fn.name}' is not what its C prototype {f.name} maps to "
                "(docs/language.md §13.1): import the header again rather than editing "
                "the library",
                element=fn.id,
            )
