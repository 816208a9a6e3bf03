"""A — attributes (docs/language.md §3, docs/language.md §9.1): named, typed values fixed for a run.

A declared value and an instance's setting are constant expressions (literals and other
attributes) of the attribute's type; attributes are not defined in terms of each other;
an instance sets only the global attributes its function or device type declares, and
every attribute has a value where it is used; a program's `tick` is a REAL with a
value (that it is positive is S008, a timing rule).

An attribute whose type does not resolve is reported once, as T001/T002 by the
declarations module, and skipped here.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from .. import _expr as ex
from .. import _types as ty
from .._diagnostics import Diagnostic, Severity
from .._graph import cycles
from .._model import (
    AttributeDecl,
    ControlFlowView,
    DataFlowView,
    DeviceNode,
    DeviceTypeDecl,
    Document,
    FunctionDecl,
    InstanceNode,
)
from .._workspace import Part
from ._context import AttrInfo, Context
from ._decls import resolve_type
from ._expressions import analyse_expr

CODES: dict[str, tuple[Severity, str]] = {
    "A001": ("error", "attribute value does not parse"),
    "A002": ("error", "attribute value does not type-check"),
    "A003": ("error", "attribute value is not constant"),
    "A004": ("error", "attributes defined in terms of each other"),
    "A005": ("error", "unknown attribute"),
    "A006": ("error", "local attribute set from outside"),
    "A007": ("error", "attribute without value"),
    "A008": ("error", "tick is not a REAL with a known value"),
}

Lookup = Callable[[str], ex.Symbol | None]


@dataclass(frozen=True)
class _Site:
    """Where a value is written: for the diagnostic."""

    what: str  # "value of attribute 'k'", "setting of 'k' on 'MoveP1'"
    view: str | None
    element: str
    port: str | None = None


def check(ctx: Context) -> Iterator[Diagnostic]:
    doc = ctx.doc
    yield from _level(ctx, doc, doc.attributes, ctx.attributes(None, doc), None)
    for decl in (*doc.functions, *doc.device_types):
        part = _part_of(ctx, decl)
        wider = ctx.scope(part) if part.dataflow.id in _views(ctx) else None
        yield from _level(ctx, doc, decl.attributes, ctx.attributes(part), wider)
    yield from _tick(ctx, doc)
    yield from _unset_locals(ctx, doc)
    for part in ctx.parts():
        for node in part.dataflow.nodes:
            if isinstance(node, InstanceNode | DeviceNode):
                yield from _settings(ctx, part, node)


def _views(ctx: Context) -> set[str]:
    return {p.dataflow.id for p in ctx.parts()}


def _part_of(ctx: Context, decl: FunctionDecl | DeviceTypeDecl) -> Part:
    """The composite part of a declaration, or a part without views for a primitive
    one (its attributes are in scope the same way)."""
    for part in ctx.parts():
        if part.decl is decl:
            return part
    kind = "function" if isinstance(decl, FunctionDecl) else "device_type"
    return Part(
        kind,
        decl.name,
        ctx.doc,
        decl,
        DataFlowView(id=f"{decl.id}:no-dataflow"),
        ControlFlowView(id=f"{decl.id}:no-controlflow"),
    )


def _attr_lookup(attrs: dict[str, AttrInfo]) -> Lookup:
    def lookup(name: str) -> ex.Symbol | None:
        a = attrs.get(name)
        if a is None or a.type is None:
            return None
        return ex.Symbol(kind="attribute", type=a.type, value=a.value)

    return lookup


def _value(
    ctx: Context,
    text: str,
    expected: ty.Type,
    attrs: dict[str, AttrInfo],
    wider: Lookup | None,
    site: _Site,
) -> Iterator[Diagnostic]:
    """A constant expression of type `expected` over the attributes `attrs`."""
    loc = {"view": site.view, "element": site.element, "port": site.port}
    lookup = _attr_lookup(attrs)
    result = analyse_expr(text, lookup, expected)
    if result.problem is not None and result.problem.kind == "syntax":
        problem = result.problem
        yield ctx.diag("A001", f"{site.what}: {problem.message}", span=problem.span, **loc)
        return
    parsed = ex.parse_expr(text)
    for name in ex.free_names(parsed):
        a = attrs.get(name)
        if a is not None:
            if a.type is None:
                return  # an attribute of unknown type: reported with its declaration
            continue
        sym = wider(name) if wider is not None else None
        if sym is not None:
            yield ctx.diag(
                "A003",
                f"{site.what} uses the {sym.kind} '{name}', which can change while the "
                "program runs; an attribute's value may only use literals and other "
                "attributes",
                **loc,
            )
            return
    if result.problem is not None:
        yield ctx.diag(
            "A002",
            f"{site.what} (of type {ty.format_type(expected)}): {result.problem.message}",
            span=result.problem.span,
            **loc,
        )
        return
    assert result.typed is not None
    if not ex.is_constant(result.typed):
        yield ctx.diag(
            "A003",
            f"{site.what} uses NOW(), which changes while the program runs; an "
            "attribute's value may only use literals and other attributes",
            **loc,
        )


def _level(
    ctx: Context,
    doc: Document,
    decls: list[AttributeDecl],
    attrs: dict[str, AttrInfo],
    wider: Lookup | None,
) -> Iterator[Diagnostic]:
    """The attributes declared at one level (the document, a function, a device type):
    their values, and cycles among them."""
    tenv = ctx.types(doc)
    edges: dict[str, list[str]] = {}
    first: dict[str, AttributeDecl] = {}
    for a in decls:
        if a.name in first:
            continue  # a duplicate: N004
        first[a.name] = a
        t = resolve_type(tenv, a.type)
        if isinstance(t, str) or a.value is None:
            continue
        site = _Site(f"value of attribute '{a.name}'", None, a.id)
        yield from _value(ctx, a.value, t, attrs, wider, site)
        with contextlib.suppress(ex.ExprError):
            edges[a.name] = ex.free_names(ex.parse_expr(a.value))
    level = list(first)
    edges = {n: [m for m in refs if m in first] for n, refs in edges.items()}
    for cycle in cycles(level, edges):
        names = " → ".join([*cycle, cycle[0]])
        yield ctx.diag(
            "A004",
            f"attribute '{cycle[0]}' is defined in terms of itself ({names}); give one "
            "of them a value of its own",
            element=first[cycle[0]].id,
            related=[first[n].id for n in cycle[1:]],
        )


def _tick(ctx: Context, doc: Document) -> Iterator[Diagnostic]:
    """A program's `tick` (Δ, docs/language.md §9.1): a REAL number of seconds, known before the
    run. Its sign is checked by the timing rules (S008)."""
    if doc.kind != "program":
        return
    decl = next((a for a in doc.attributes if a.name == "tick"), None)
    if decl is None:
        return
    t = resolve_type(ctx.types(doc), decl.type)
    if isinstance(t, str):
        return
    b = ty.base_of(t)
    if not (isinstance(b, ty.ScalarType) and b.kind == "REAL"):
        yield ctx.diag(
            "A008",
            f"attribute 'tick' is the base tick in seconds and must be a REAL, not "
            f"{ty.format_type(t)}",
            element=decl.id,
        )
        return
    if decl.value is None:
        yield ctx.diag(
            "A008",
            "attribute 'tick' has no value; give the base tick in seconds (e.g. 0.001)",
            element=decl.id,
        )
        return
    attrs = ctx.attributes(None, doc)
    if analyse_expr(decl.value, _attr_lookup(attrs), t).problem is not None:
        return  # A001/A002
    if attrs["tick"].value is None:
        yield ctx.diag(
            "A008",
            f"the value of 'tick' ({decl.value}) cannot be computed before the program runs",
            element=decl.id,
        )
    # A tick that is zero or negative is S008 (the timing rules, which use it).


def _unset_locals(ctx: Context, doc: Document) -> Iterator[Diagnostic]:
    """A program's local attribute without a value: nothing can ever set it."""
    if doc.kind != "program":
        return
    for a in doc.attributes:
        if a.mode == "local" and a.value is None:
            yield ctx.diag(
                "A007",
                f"local attribute '{a.name}' has no value, and being local nothing else can set it",
                element=a.id,
            )


def _settings(ctx: Context, part: Part, node: InstanceNode | DeviceNode) -> Iterator[Diagnostic]:
    """An instance's or device's attribute settings, in the using part's scope."""
    view = part.dataflow.id
    if isinstance(node, InstanceNode):
        found = ctx.function(node.function, part.document)
        ref = node.function
    else:
        found = ctx.device_type(node.device_type, part.document)
        ref = node.device_type
    if found is None:
        return  # R002/R003
    decl, owner = found
    declared: dict[str, AttributeDecl] = {}
    for a in decl.attributes:
        declared.setdefault(a.name, a)
    attrs = ctx.attributes(part)
    wider = ctx.scope(part)
    tenv = ctx.types(owner)
    for name, text in node.attributes.items():
        a = declared.get(name)
        if a is None:
            known = ", ".join(declared) or "none"
            yield ctx.diag(
                "A005",
                f"'{node.name}' sets attribute '{name}', but {ref} has no such attribute "
                f"(its attributes: {known})",
                view=view,
                element=node.id,
                port=name,
            )
            continue
        if a.mode == "local":
            yield ctx.diag(
                "A006",
                f"'{node.name}' sets attribute '{name}' of {ref}, which is local: only "
                f"{ref} itself gives its value",
                view=view,
                element=node.id,
                port=name,
            )
            continue
        t = resolve_type(tenv, a.type)
        if isinstance(t, str):
            continue
        site = _Site(f"setting of '{name}' on '{node.name}'", view, node.id, name)
        yield from _value(ctx, text, t, attrs, wider, site)
    for name, a in declared.items():
        if a.value is None and name not in node.attributes:
            yield ctx.diag(
                "A007",
                f"attribute '{name}' of {ref} has no default and '{node.name}' does not set it",
                view=view,
                element=node.id,
                port=name,
            )
