"""The checker: every rule of DESIGN sections 1 and 2 that can be checked statically.

Each module owns a family of codes and yields diagnostics from a shared `Context`:
declarations and types (D, T), attributes (A), connections (C), expressions (E), names
(N), references (R), view consistency (V), control flow (F), causality (K), timing (S),
write conflicts (W).
"""

from __future__ import annotations

from collections.abc import Iterator
from types import ModuleType

from .._diagnostics import Diagnostic
from .._heap import frozen_heap
from .._model import Document
from .._workspace import LibraryLoader, Workspace, package_libraries
from . import _codes
from ._context import Context

MODULES: list[ModuleType] = []


def _load_modules() -> list[ModuleType]:
    if MODULES:
        return MODULES
    import importlib
    import pkgutil

    for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name):
        if info.name.startswith("_") and info.name not in ("_context", "_codes"):
            mod = importlib.import_module(f"{__name__}.{info.name}")
            if hasattr(mod, "CODES") and hasattr(mod, "check"):
                _codes.register(info.name, mod.CODES)
                MODULES.append(mod)
    return MODULES


def iter_diagnostics(ctx: Context) -> Iterator[Diagnostic]:
    for mod in _load_modules():
        yield from mod.check(ctx)


def check(
    doc: Document, loader: LibraryLoader = package_libraries, *, context: Context | None = None
) -> list[Diagnostic]:
    """All diagnostics of a document, errors first, then in document order. `context`: a
    fresh `Context` of `doc` and `loader` to check in (a caller that goes on resolving the
    document, the code generator, keeps what the checker resolved)."""
    seen: set[tuple[str, str | None, str | None, str | None, str]] = set()
    out: list[Diagnostic] = []
    with frozen_heap():
        ctx = context if context is not None else Context(Workspace(doc, loader))
        for d in iter_diagnostics(ctx):
            key = (d.code, d.ref.view, d.ref.element, d.ref.port, d.message)
            if key not in seen:
                seen.add(key)
                out.append(d)
    out.sort(key=lambda d: 0 if d.severity == "error" else 1)
    return out


def codes() -> dict[str, tuple[str, str]]:
    """Every code with its severity and title."""
    _load_modules()
    return {c: (s, t) for c, (s, t, _m) in sorted(_codes.REGISTRY.items())}


__all__ = ["Context", "check", "codes", "iter_diagnostics"]
