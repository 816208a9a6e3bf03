"""R, T, D, N — references, types, declarations and names (docs/language.md
§1.3, §2, §7).

R: imports that cannot be loaded, instances and devices of undeclared functions and
device types, port nodes naming no interface port.
T: type texts that do not parse or name no type, types defined in terms of themselves.
D: invalid declarations (enumerations, subranges, records, defaults, open arrays,
events, bidirectional inputs, values of constants and variables, missing
implementations or bodies).
N: names — invalid, declared twice, ambiguous — and element ids used twice.

Only the checked document itself is judged; imported libraries are checked on their own
(their declarations are only used to resolve references).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

from .. import _types as ty
from .._diagnostics import Diagnostic, Severity
from .._graph import cycles
from .._model import (
    AliasTypeDecl,
    ArrayTypeDecl,
    AttributeDecl,
    ConstantNode,
    DeviceNode,
    DeviceTypeDecl,
    Document,
    EnumTypeDecl,
    FunctionDecl,
    InstanceNode,
    PortDecl,
    PortNode,
    RecordTypeDecl,
    SubrangeTypeDecl,
    TypeDecl,
    VariableNode,
)
from .._workspace import Part
from ._context import AttrInfo, Context, TypeEnv

CODES: dict[str, tuple[Severity, str]] = {
    "R001": ("error", "imported library not found"),
    "R002": ("error", "unknown function"),
    "R003": ("error", "unknown device type"),
    "R004": ("error", "unknown interface port"),
    "T001": ("error", "unknown type"),
    "T002": ("error", "invalid type expression"),
    "T003": ("error", "type defined in terms of itself"),
    "D001": ("error", "enumeration without values"),
    "D002": ("error", "duplicate enumeration value"),
    "D003": ("error", "empty subrange"),
    "D004": ("error", "invalid subrange base"),
    "D005": ("error", "subrange bound not a value of its base"),
    "D006": ("error", "default does not fit its type"),
    "D007": ("error", "duplicate record field"),
    "D008": ("error", "open array outside a function interface"),
    "D009": ("error", "function declares the implicit event error"),
    "D010": ("error", "function without termination events"),
    "D011": ("error", "bidirectional input"),
    "D012": ("error", "constant value does not fit its type"),
    "D013": ("error", "initial value does not fit its type"),
    "D014": ("warning", "declaration without implementation"),
    "D015": ("error", "program without body"),
    "D016": ("error", "library with a body"),
    "D017": ("error", "type too large"),
    "N001": ("error", "duplicate type name"),
    "N002": ("error", "duplicate function name"),
    "N003": ("error", "duplicate device type name"),
    "N004": ("error", "duplicate attribute name"),
    "N005": ("error", "duplicate port name"),
    "N006": ("error", "duplicate event name"),
    "N007": ("error", "duplicate field name"),
    "N008": ("error", "duplicate name in a data-flow view"),
    "N009": ("error", "name used for data and for an attribute"),
    "N010": ("error", "duplicate element id"),
    "N011": ("error", "invalid name"),
}


# --------------------------------------------------------------------------------------
# Helpers shared with the other checker modules


def resolve_type(tenv: TypeEnv, text: str) -> ty.Type | str:
    """`tenv.resolve(text)`, never raising: a declaration the types module refuses to
    build (e.g. a record with an open-array field) answers its message."""
    try:
        return tenv.resolve(text)
    except ValueError as exc:
        return str(exc)


def lookup_type(tenv: TypeEnv, name: str) -> ty.Type | str:
    """`tenv.lookup_or_error(name)`, never raising."""
    try:
        return tenv.lookup_or_error(name)
    except ValueError as exc:
        return str(exc)


def type_size(t: ty.Type) -> int:
    """Number of scalar values in a value of `t` (an open array counts one element)."""
    b = ty.base_of(t)
    if isinstance(b, ty.RecordType):
        return sum(type_size(f.type) for f in b.fields)
    if isinstance(b, ty.ArrayType):
        return (b.length or 1) * type_size(b.element)
    return 1


def duplicates(items: Iterable[tuple[str, str]]) -> Iterator[tuple[str, str, str]]:
    """(name, id) pairs → (name, id of a later one, id of the first one)."""
    first: dict[str, str] = {}
    for name, ident in items:
        if name in first:
            yield name, ident, first[name]
        else:
            first[name] = ident


# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Where:
    """Where a type text is written, for the diagnostic."""

    what: str  # "port 'goal' of Move"
    element: str
    view: str | None = None
    port: str | None = None
    # A function's interface port, or a variable inside a function with open ports.
    allow_open: bool = False


def check(ctx: Context) -> Iterator[Diagnostic]:
    doc = ctx.doc
    yield from _document(ctx, doc)
    yield from _types(ctx, doc)
    yield from _attribute_decls(ctx, doc, doc.attributes, "the document")
    yield from _functions(ctx, doc)
    yield from _device_types(ctx, doc)
    for part in ctx.parts():
        yield from _part(ctx, part)
    yield from _element_ids(ctx, doc)


# ---- the document ---------------------------------------------------------------------


def _document(ctx: Context, doc: Document) -> Iterator[Diagnostic]:
    if not _name_ok(doc.name):
        yield _bad_name(ctx, doc.kind, doc.name, element=doc.id)
    for name in ctx.ws.missing:
        imp = next(i for i in doc.imports if i.library == name)
        version = f" version {imp.version}" if imp.version else ""
        yield ctx.diag(
            "R001",
            f"the imported library '{name}'{version} cannot be found",
            element=doc.id,
        )
    if doc.kind == "program" and doc.body is None:
        yield ctx.diag(
            "D015",
            f"program '{doc.name}' has no data-flow and control-flow views",
            element=doc.id,
        )
    if doc.kind == "library" and doc.body is not None:
        yield ctx.diag(
            "D016",
            f"library '{doc.name}' has a body, but a library holds declarations only; "
            "make it a program or move the views into a composite function",
            element=doc.id,
        )


def _name_ok(name: str) -> bool:
    return ty.is_identifier(name)


def _bad_name(ctx: Context, what: str, name: str, of: str = "", **where: Any) -> Diagnostic:
    """`what` 'name' `of` is not a valid name: "the field 'x y' of record 'R'"."""
    of = f" {of}" if of else ""
    return ctx.diag(
        "N011",
        f"the {what} '{name}'{of} is not a valid name (a letter or '_' followed by "
        "letters, digits or '_', and not a keyword)",
        **where,
    )


# ---- type texts -----------------------------------------------------------------------


def _type_known(ctx: Context, doc: Document, name: str) -> str | None:
    """None if `name` names a declared type (well formed or not), else why not."""
    if name in ty.PREDEFINED:
        return None
    libs = ctx.library_docs(doc)
    if "." in name:
        lib, _, inner = name.partition(".")
        libdoc = libs.get(lib)
        if libdoc is None:
            if lib in ctx.ws.missing:
                return f"library '{lib}' could not be loaded"
            return f"library '{lib}' is not imported"
        if any(d.name == inner for d in libdoc.types):
            return None
        return f"library '{lib}' declares no type '{inner}'"
    if any(d.name == name for d in doc.types):
        return None
    if any(d.name == name for lib in libs.values() for d in lib.types):
        return None
    upper = name.upper()
    if upper != name and upper in ty.PREDEFINED:
        return f"no type '{name}' is declared (predefined types are upper case: {upper})"
    return f"no type '{name}' is declared"


def _type_text(
    ctx: Context, doc: Document, text: str, where: _Where
) -> tuple[ty.Type | None, list[Diagnostic]]:
    """Check one type text; the type when it resolves, and the diagnostics. A text that
    resolved without a diagnostic in a document is remembered (the same text is written on
    many elements), so only the open-array rule, which depends on `where`, runs again."""
    key = (id(doc), text)
    known = ctx.clean_type_texts.get(key)
    if known is not None:
        return _open_rule(ctx, known, text, where)
    loc: dict[str, Any] = {"view": where.view, "element": where.element, "port": where.port}
    try:
        node = ty.parse_type_expr(text)
    except ty.TypeExprError as exc:
        span = (exc.pos, min(exc.pos + 1, len(text)))
        return None, [ctx.diag("T002", f"type of {where.what}: {exc.message}", span=span, **loc)]
    chain: list[ty.ArrayOf] = []
    while isinstance(node, ty.ArrayOf):
        chain.append(node)
        node = node.element
    why = _type_known(ctx, doc, node.name)
    if why is not None:
        span = (node.pos, node.pos + len(node.name))
        return None, [ctx.diag("T001", f"type of {where.what}: {why}", span=span, **loc)]
    if any(a.length is None for a in chain[1:]):
        return None, [
            ctx.diag(
                "D008",
                f"type of {where.what} ({text}): an open array (ARRAY OF ...) can only be "
                "the outermost type of a function's port",
                **loc,
            )
        ]
    tenv = ctx.types(doc)
    t = resolve_type(tenv, text)
    if isinstance(t, str):
        named = lookup_type(tenv, node.name)
        if isinstance(named, str):
            return None, []  # the named type is broken: reported at its declaration
        return None, [ctx.diag("T002", f"type of {where.what}: {t}", **loc)]
    ctx.clean_type_texts[key] = t
    return _open_rule(ctx, t, text, where)


def _open_rule(
    ctx: Context, t: ty.Type, text: str, where: _Where
) -> tuple[ty.Type | None, list[Diagnostic]]:
    if ty.is_open(t) and not where.allow_open:
        return None, [
            ctx.diag(
                "D008",
                f"{where.what} has the open array type {text}; only a function's "
                "interface ports may leave the length open: give the length (ARRAY n OF ...)",
                view=where.view,
                element=where.element,
                port=where.port,
            )
        ]
    return t, []


def _check_text(ctx: Context, doc: Document, text: str, where: _Where) -> Iterator[Diagnostic]:
    yield from _type_text(ctx, doc, text, where)[1]


def _fits(
    ctx: Context,
    code: str,
    t: ty.Type | None,
    value: object,
    what: str,
    **where: Any,
) -> Iterator[Diagnostic]:
    if t is None or ty.is_open(t):
        return
    msg = ty.check_value(t, value)
    if msg is not None:
        yield ctx.diag(code, f"{what} does not fit {ty.format_type(t)}: {msg}", **where)


# ---- type declarations ----------------------------------------------------------------


def _type_refs(d: TypeDecl) -> list[str]:
    """The type texts a declaration is written with."""
    if isinstance(d, SubrangeTypeDecl | AliasTypeDecl):
        return [d.base]
    if isinstance(d, RecordTypeDecl):
        return [f.type for f in d.fields]
    if isinstance(d, ArrayTypeDecl):
        return [d.element]
    return []


def _named(text: str) -> str | None:
    try:
        node = ty.parse_type_expr(text)
    except ty.TypeExprError:
        return None
    while isinstance(node, ty.ArrayOf):
        node = node.element
    return node.name


def _type_cycles(doc: Document) -> list[list[TypeDecl]]:
    """Declarations defined in terms of themselves, one list per cycle (document
    order of its first member, members in dependency order)."""
    local: dict[str, TypeDecl] = {}
    for d in doc.types:
        local.setdefault(d.name, d)
    edges: dict[str, list[str]] = {}
    for name, d in local.items():
        refs = [_named(text) for text in _type_refs(d)]
        edges[name] = [r for r in refs if r is not None and r in local and r not in ty.PREDEFINED]
    return [[local[n] for n in comp] for comp in cycles(list(local), edges)]


def _types(ctx: Context, doc: Document) -> Iterator[Diagnostic]:
    for name, later, first in duplicates((d.name, d.id) for d in doc.types):
        yield ctx.diag("N001", f"type '{name}' is declared twice", element=later, related=[first])
    cyclic: set[str] = set()
    for cycle in _type_cycles(doc):
        names = [d.name for d in cycle]
        cyclic.update(d.id for d in cycle)
        path = " → ".join([*names, names[0]])
        yield ctx.diag(
            "T003",
            f"type '{names[0]}' is defined in terms of itself ({path}); a value of it "
            "would never end",
            element=cycle[0].id,
            related=[d.id for d in cycle[1:]],
        )
    for d in doc.types:
        if d.name in ty.PREDEFINED:
            yield ctx.diag(
                "N001",
                f"type '{d.name}' is predefined and cannot be declared again",
                element=d.id,
            )
        elif not _name_ok(d.name):
            yield _bad_name(ctx, "type", d.name, element=d.id)
        yield from _type_decl(ctx, doc, d, d.id in cyclic)


def _type_decl(ctx: Context, doc: Document, d: TypeDecl, cyclic: bool) -> Iterator[Diagnostic]:
    el = d.id
    if isinstance(d, EnumTypeDecl):
        if not d.values:
            yield ctx.diag("D001", f"enumeration '{d.name}' has no values", element=el)
        for value, _later, _first in duplicates((v, v) for v in d.values):
            yield ctx.diag(
                "D002", f"enumeration '{d.name}' lists the value '{value}' twice", element=el
            )
        for v in d.values:
            if not _name_ok(v):
                yield _bad_name(ctx, "value", v, f"of enumeration '{d.name}'", element=el)
        if d.default is not None and d.values and d.default not in d.values:
            yield ctx.diag(
                "D006",
                f"default '{d.default}' of enumeration '{d.name}' is not one of its values "
                f"({', '.join(d.values)})",
                element=el,
            )
        return
    if cyclic:
        return
    if isinstance(d, SubrangeTypeDecl):
        yield from _subrange(ctx, doc, d)
    elif isinstance(d, RecordTypeDecl):
        yield from _record(ctx, doc, d)
    elif isinstance(d, ArrayTypeDecl):
        what = f"the elements of array type '{d.name}'"
        et, diags = _type_text(ctx, doc, d.element, _Where(what, el))
        yield from diags
        if et is None:
            return
        size = d.length * type_size(et)
        if size > ty.MAX_ELEMENTS:
            yield ctx.diag(
                "D017",
                f"array type '{d.name}' holds {size} values, more than {ty.MAX_ELEMENTS}",
                element=el,
            )
            return
        if d.default is not None:
            yield from _fits(
                ctx,
                "D006",
                ty.ArrayType(d.name, d.length, et),
                d.default,
                f"default of type '{d.name}'",
                element=el,
            )
    else:
        base, diags = _type_text(ctx, doc, d.base, _Where(f"re-definition '{d.name}'", el))
        yield from diags
        yield from _fits(ctx, "D006", base, d.default, f"default of type '{d.name}'", element=el)


def _order(base: ty.Type, value: Any) -> int | float:
    if isinstance(base, ty.EnumType):
        return base.values.index(value)
    if isinstance(value, str):
        return ord(value)
    return float(value)


def _subrange(ctx: Context, doc: Document, d: SubrangeTypeDecl) -> Iterator[Diagnostic]:
    el = d.id
    base, diags = _type_text(ctx, doc, d.base, _Where(f"the base of subrange '{d.name}'", el))
    yield from diags
    if base is None:
        return
    if not (
        isinstance(base, ty.EnumType)
        or (isinstance(base, ty.ScalarType) and base.kind in ("INTEGER", "REAL", "CHAR"))
    ):
        yield ctx.diag(
            "D004",
            f"subrange '{d.name}' is of {ty.format_type(base)}; the base of a subrange must "
            "be INTEGER, REAL, CHAR or an enumeration",
            element=el,
        )
        return
    bad = False
    for which, v in (("low", d.low), ("high", d.high)):
        msg = ty.check_value(base, v)
        if msg is not None:
            bad = True
            yield ctx.diag(
                "D005",
                f"{which} bound of subrange '{d.name}' is not a value of "
                f"{ty.format_type(base)}: {msg}",
                element=el,
            )
    if bad:
        return
    low, high = ty.coerce_value(base, d.low), ty.coerce_value(base, d.high)
    if _order(base, low) > _order(base, high):
        yield ctx.diag(
            "D003",
            f"subrange '{d.name}' is empty: its low bound {ty.format_value(base, low)} is "
            f"greater than its high bound {ty.format_value(base, high)}",
            element=el,
        )
        return
    if d.default is not None:
        t = ty.SubrangeType(d.name, base, low, high)  # type: ignore[arg-type]
        yield from _fits(ctx, "D006", t, d.default, f"default of type '{d.name}'", element=el)


def _record(ctx: Context, doc: Document, d: RecordTypeDecl) -> Iterator[Diagnostic]:
    el = d.id
    for name, _later, _first in duplicates((f.name, f.name) for f in d.fields):
        yield ctx.diag("D007", f"record '{d.name}' has two fields '{name}'", element=el)
    size = 0
    for f in d.fields:
        if not _name_ok(f.name):
            yield _bad_name(ctx, "field", f.name, f"of record '{d.name}'", element=el)
        what = f"field '{f.name}' of record '{d.name}'"
        ft, diags = _type_text(ctx, doc, f.type, _Where(what, el))
        yield from diags
        if ft is None:
            continue
        size += type_size(ft)
        if f.default is not None:
            yield from _fits(ctx, "D006", ft, f.default, f"default of {what}", element=el)
    if size > ty.MAX_ELEMENTS:
        yield ctx.diag(
            "D017",
            f"record type '{d.name}' holds {size} values, more than {ty.MAX_ELEMENTS}",
            element=el,
        )


# ---- attributes, functions, device types ---------------------------------------------


def _attribute_decls(
    ctx: Context,
    doc: Document,
    attrs: list[AttributeDecl],
    owner: str,
) -> Iterator[Diagnostic]:
    for name, later, first in duplicates((a.name, a.id) for a in attrs):
        yield ctx.diag(
            "N004",
            f"attribute '{name}' is declared twice in {owner}",
            element=later,
            related=[first],
        )
    for a in attrs:
        if not _name_ok(a.name):
            yield _bad_name(ctx, "attribute", a.name, element=a.id)
        yield from _check_text(ctx, doc, a.type, _Where(f"attribute '{a.name}'", a.id))


def _ports(
    ctx: Context,
    owner: str,
    ports: Sequence[PortDecl],
    *,
    view: str | None = None,
    node: str | None = None,
) -> Iterator[Diagnostic]:
    """Names of an interface's ports (inputs and outputs together). A declared
    interface reports on the port declarations; a generic instance's (`node`) on the
    instance, naming the port."""
    for name, later, first in duplicates((p.name, p.id) for p in ports):
        msg = f"{owner} has two ports '{name}'"
        if node is None:
            yield ctx.diag("N005", msg, element=later, related=[first])
        else:
            yield ctx.diag("N005", msg, view=view, element=node, port=name)
    for p in ports:
        if not _name_ok(p.name):
            of = f"of {owner}"
            if node is None:
                yield _bad_name(ctx, "port", p.name, of, element=p.id)
            else:
                yield _bad_name(ctx, "port", p.name, of, view=view, element=node, port=p.name)


def _functions(ctx: Context, doc: Document) -> Iterator[Diagnostic]:
    for name, later, first in duplicates((f.name, f.id) for f in doc.functions):
        yield ctx.diag(
            "N002", f"function '{name}' is declared twice", element=later, related=[first]
        )
    for fn in doc.functions:
        yield from _function(ctx, doc, fn)


def _function(ctx: Context, doc: Document, fn: FunctionDecl) -> Iterator[Diagnostic]:
    if not _name_ok(fn.name):
        yield _bad_name(ctx, "function", fn.name, element=fn.id)
    yield from _ports(ctx, f"function '{fn.name}'", [*fn.inputs, *fn.outputs])
    for p in fn.inputs:
        if p.bidirectional:
            yield ctx.diag(
                "D011",
                f"input '{p.name}' of '{fn.name}' is marked bidirectional; only an output "
                "can be (its value is read when an execution starts)",
                element=p.id,
            )
    for p in (*fn.inputs, *fn.outputs):
        where = _Where(f"port '{p.name}' of '{fn.name}'", p.id, allow_open=True)
        yield from _check_text(ctx, doc, p.type, where)
    if not fn.events:
        yield ctx.diag(
            "D010",
            f"function '{fn.name}' has no termination events; list at least one (the "
            "first is the normal end, e.g. done)",
            element=fn.id,
        )
    if "error" in fn.events:
        yield ctx.diag(
            "D009",
            f"function '{fn.name}' lists the event 'error', which every function has "
            "implicitly; remove it from the list",
            element=fn.id,
        )
    for name, _later, _first in duplicates((e, e) for e in fn.events):
        yield ctx.diag(
            "N006", f"function '{fn.name}' lists the event '{name}' twice", element=fn.id
        )
    yield from _attribute_decls(ctx, doc, fn.attributes, f"function '{fn.name}'")
    if doc.kind == "program" and fn.implementation is None:
        yield ctx.diag(
            "D014",
            f"function '{fn.name}' has no implementation yet; its instances cannot run",
            element=fn.id,
        )


def _device_types(ctx: Context, doc: Document) -> Iterator[Diagnostic]:
    for name, later, first in duplicates((d.name, d.id) for d in doc.device_types):
        yield ctx.diag(
            "N003", f"device type '{name}' is declared twice", element=later, related=[first]
        )
    for dt in doc.device_types:
        yield from _device_type(ctx, doc, dt)


def _device_type(ctx: Context, doc: Document, dt: DeviceTypeDecl) -> Iterator[Diagnostic]:
    if not _name_ok(dt.name):
        yield _bad_name(ctx, "device type", dt.name, element=dt.id)
    for name, later, first in duplicates((f.name, f.id) for f in dt.fields):
        yield ctx.diag(
            "N007",
            f"device type '{dt.name}' has two fields '{name}'",
            element=later,
            related=[first],
        )
    for f in dt.fields:
        if not _name_ok(f.name):
            yield _bad_name(ctx, "field", f.name, f"of device type '{dt.name}'", element=f.id)
        yield from _check_text(ctx, doc, f.type, _Where(f"field '{f.name}' of '{dt.name}'", f.id))
    yield from _attribute_decls(ctx, doc, dt.attributes, f"device type '{dt.name}'")
    if doc.kind == "program" and dt.implementation is None:
        yield ctx.diag(
            "D014",
            f"device type '{dt.name}' has no implementation yet; its devices cannot run",
            element=dt.id,
        )


# ---- data-flow views ------------------------------------------------------------------


def _reference_problem(ctx: Context, doc: Document, ref: str, what: str) -> str:
    """Why `ref` names no function (what="function") or device type."""
    if "." in ref:
        lib, _, name = ref.partition(".")
        if lib in ctx.ws.missing:
            return f"library '{lib}' could not be loaded"
        if lib not in ctx.library_docs(doc) and not (doc.kind == "library" and lib == doc.name):
            return f"library '{lib}' is not imported"
        return f"library '{lib}' declares no {what} '{name}'"
    other = ctx.device_type(ref, doc) if what == "function" else ctx.function(ref, doc)
    if other is not None:
        kind = "a device type" if what == "function" else "a function"
        return f"'{ref}' is {kind}, not a {what}"
    return f"no {what} '{ref}' is declared"


def _interface_names(part: Part) -> list[str]:
    decl = part.decl
    if isinstance(decl, FunctionDecl):
        return [p.name for p in (*decl.inputs, *decl.outputs)]
    if isinstance(decl, DeviceTypeDecl):
        return [f.name for f in decl.fields]
    return []


def _has_open_ports(ctx: Context, part: Part) -> bool:
    """A composite function with an open-array port: each instance fixes one length,
    which its own variables may take too (`ARRAY OF REAL` inside `Move`)."""
    decl = part.decl
    if not isinstance(decl, FunctionDecl):
        return False
    tenv = ctx.types(part.document)
    for p in (*decl.inputs, *decl.outputs):
        t = resolve_type(tenv, p.type)
        if not isinstance(t, str) and ty.is_open(t):
            return True
    return False


def _part(ctx: Context, part: Part) -> Iterator[Diagnostic]:
    doc = part.document
    view = part.dataflow.id
    ports = _interface_names(part)
    open_part = _has_open_ports(ctx, part)
    for node in part.dataflow.nodes:
        if isinstance(node, InstanceNode):
            if not _name_ok(node.name):
                yield _bad_name(ctx, "instance", node.name, view=view, element=node.id)
            if ctx.function(node.function, doc) is None:
                why = _reference_problem(ctx, doc, node.function, "function")
                yield ctx.diag(
                    "R002",
                    f"instance '{node.name}' is of an unknown function: {why}",
                    view=view,
                    element=node.id,
                )
            if node.generic is not None:
                spec = [*node.generic.inputs, *(o.port for o in node.generic.outputs)]
                owner = f"'{node.name}'"
                yield from _ports(ctx, owner, spec, view=view, node=node.id)
                for p in spec:
                    where = _Where(f"port '{p.name}' of '{node.name}'", node.id, view, p.name)
                    yield from _check_text(ctx, doc, p.type, where)
        elif isinstance(node, DeviceNode):
            if not _name_ok(node.name):
                yield _bad_name(ctx, "device", node.name, view=view, element=node.id)
            if ctx.device_type(node.device_type, doc) is None:
                why = _reference_problem(ctx, doc, node.device_type, "device type")
                yield ctx.diag(
                    "R003",
                    f"device '{node.name}' is of an unknown device type: {why}",
                    view=view,
                    element=node.id,
                )
        elif isinstance(node, VariableNode):
            label = f"variable '{node.name}'" if node.name else "variable"
            if node.name is not None and not _name_ok(node.name):
                yield _bad_name(ctx, "variable", node.name, view=view, element=node.id)
            where = _Where(label, node.id, view, allow_open=open_part)
            t, diags = _type_text(ctx, doc, node.type, where)
            yield from diags
            if node.initial is not None:
                yield from _fits(
                    ctx,
                    "D013",
                    t,
                    node.initial,
                    f"initial value of {label}",
                    view=view,
                    element=node.id,
                )
        elif isinstance(node, ConstantNode):
            t, diags = _type_text(ctx, doc, node.type, _Where("constant", node.id, view))
            yield from diags
            yield from _fits(
                ctx, "D012", t, node.value, "value of the constant", view=view, element=node.id
            )
        elif isinstance(node, PortNode) and node.port not in ports:
            if part.decl is None:
                why = "a program has no interface ports"
            else:
                why = f"{part.name} has no port or field '{node.port}'"
            yield ctx.diag(
                "R004",
                f"the port node names the interface port '{node.port}', but {why}",
                view=view,
                element=node.id,
            )
    yield from _view_names(ctx, part)


def _view_names(ctx: Context, part: Part) -> Iterator[Diagnostic]:
    view = part.dataflow.id
    named: list[tuple[str, str]] = []
    for node in part.dataflow.nodes:
        name = node.name if isinstance(node, InstanceNode | DeviceNode | VariableNode) else None
        if name:
            named.append((name, node.id))
    for name, later, first in duplicates(named):
        yield ctx.diag(
            "N008",
            f"two elements of this view are named '{name}'; names in a data-flow view "
            "must be unique",
            view=view,
            element=later,
            related=[first],
        )
    attrs = ctx.attributes(part)
    for node in part.dataflow.nodes:
        if isinstance(node, DeviceNode | VariableNode) and node.name and node.name in attrs:
            kind = "device" if isinstance(node, DeviceNode) else "variable"
            a = attrs[node.name]
            yield ctx.diag(
                "N009",
                f"{kind} '{node.name}' has the name of {_owner(a)}; an expression "
                "naming it would be ambiguous: rename one of them",
                view=view,
                element=node.id,
                related=_attr_ref(ctx, a.decl),
            )
    decl = part.decl
    if decl is not None:
        items = decl.inputs + decl.outputs if isinstance(decl, FunctionDecl) else decl.fields
        for p in items:
            if p.name in attrs:
                a = attrs[p.name]
                yield ctx.diag(
                    "N009",
                    f"interface port '{p.name}' of '{decl.name}' has the name of "
                    f"{_owner(a)}; an expression naming it would be ambiguous: rename "
                    "one of them",
                    element=p.id,
                    related=_attr_ref(ctx, a.decl),
                )


def _owner(a: AttrInfo) -> str:
    if a.owner == "builtin":
        return "the built-in base tick"
    if a.owner == "document":
        return "an attribute of the document"
    return f"an attribute of {a.owner}"


def _attr_ref(ctx: Context, a: AttributeDecl) -> list[Any]:
    if a.id.startswith("builtin."):
        return []
    return [ctx.ref(None, a.id)]


# ---- element ids ----------------------------------------------------------------------


_FIELDS: dict[type, tuple[bool, tuple[str, ...]]] = {}


def _fields_of(cls: type[BaseModel]) -> tuple[bool, tuple[str, ...]]:
    """Whether a model class has an `id` field, and its fields but `layout`, once per
    class (pydantic's `model_fields` is a property that builds its answer per call)."""
    got = _FIELDS.get(cls)
    if got is None:
        names = tuple(n for n in cls.model_fields if n != "layout")
        got = _FIELDS[cls] = ("id" in names, names)
    return got


def _ids(model: BaseModel) -> list[str]:
    """Every element id in a document, in document order (layout excluded): a depth-first
    walk in field order that descends only into models, lists, tuples and dicts."""
    out: list[str] = []
    containers = (list, tuple, dict)

    def walk(item: BaseModel) -> None:
        has_id, names = _fields_of(type(item))
        fields = item.__dict__
        if has_id:
            ident = fields["id"]
            if isinstance(ident, str):
                out.append(ident)
        for n in names:
            v = fields[n]
            if isinstance(v, BaseModel):
                walk(v)
            elif isinstance(v, containers):
                values(v.values() if isinstance(v, dict) else v)

    def values(items: Iterable[Any]) -> None:
        for v in items:
            if isinstance(v, BaseModel):
                walk(v)
            elif isinstance(v, containers):
                values(v.values() if isinstance(v, dict) else v)

    walk(model)
    return out


def _element_ids(ctx: Context, doc: Document) -> Iterator[Diagnostic]:
    counts: dict[str, int] = {}
    for ident in _ids(doc):
        counts[ident] = counts.get(ident, 0) + 1
    for ident, n in counts.items():
        if n > 1:
            yield ctx.diag(
                "N010",
                f"the id '{ident}' is used by {n} elements; every element needs its own id",
                element=ident,
            )
