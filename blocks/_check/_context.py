"""What every checker module needs to know about a document: resolved types, interfaces
of instances (open arrays specialised), device fields, typed endpoints, the attributes in
scope with their folded values, and expression scopes.

Resolution never reports: it answers None (or an error text) and the module that owns
the rule reports it once, with its own code. Everything is cached per context.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from .. import _expr as ex
from .. import _types as ty
from .._diagnostics import Diagnostic, SourceRef
from .._model import (
    AliasTypeDecl,
    ArrayTypeDecl,
    AttributeDecl,
    Connection,
    ConstantNode,
    DataFlowNode,
    DeviceNode,
    DeviceTypeDecl,
    Document,
    Endpoint,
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
from .._rules import function_events
from .._workspace import Part, Workspace, parts
from ._codes import severity_of

Flow = Literal["discrete", "continuous"]

# The base tick Δ (docs/language.md §9.1): visible everywhere, 1 ms unless a program declares
# `tick`.
TICK = AttributeDecl(id="builtin.tick", name="tick", type="REAL", mode="global", value="0.001")


@dataclass(frozen=True)
class PortInfo:
    name: str
    type: ty.Type
    flow: Flow
    direction: Literal["input", "output"]
    bidirectional: bool = False
    decl: PortDecl | None = None


@dataclass
class Interface:
    """A function's interface as one instance sees it."""

    decl: FunctionDecl
    document: Document
    inputs: dict[str, PortInfo]
    outputs: dict[str, PortInfo]
    events: list[str]  # declared events, then the implicit `error`
    array_length: int | None = None
    # Ports whose type text did not resolve: (port name, error text).
    bad_ports: list[tuple[str, str]] = field(default_factory=list)

    def port(self, name: str) -> PortInfo | None:
        return self.inputs.get(name) or self.outputs.get(name)


@dataclass(frozen=True)
class FieldInfo:
    name: str
    type: ty.Type
    direction: Literal["in", "out", "inout"]
    flow: Flow


@dataclass(frozen=True)
class EndpointInfo:
    """A typed end of a data-flow connection."""

    node: DataFlowNode
    root: str | None  # port/field name, None for a variable or constant itself
    type: ty.Type
    flow: Flow | None  # None: takes the connection's kind (devices, variables, constants)
    can_source: bool
    can_sink: bool
    port: PortInfo | None = None


@dataclass(frozen=True)
class AttrInfo:
    decl: AttributeDecl
    owner: str  # "builtin", "document", or the function/device type name
    type: ty.Type | None
    value: ty.Value | None  # folded value, None when unknown or in error


def _symbol_for_attr(a: AttrInfo) -> ex.Symbol | None:
    if a.type is None:
        return None
    return ex.Symbol(kind="attribute", type=a.type, value=a.value)


class Context:
    def __init__(self, ws: Workspace) -> None:
        self.ws = ws
        self.doc = ws.document
        self._types: dict[int, TypeEnv] = {}
        self._interfaces: dict[tuple[str, str], Interface | None] = {}
        # the interface of a function with neither generic ports nor open arrays is the
        # same for every instance of it: built once (by the declaration's identity)
        self._plain: dict[tuple[int, int], tuple[FunctionDecl, Interface]] = {}
        self._attrs: dict[str, dict[str, AttrInfo]] = {}
        self._parts: list[Part] | None = None
        self._nodes: dict[str, dict[str, DataFlowNode]] = {}
        self._connections: dict[int, dict[str, list[Connection]]] = {}
        self._scopes: dict[str, dict[str, ex.Symbol]] = {}
        # (id of a document, type text) → its type, for texts that resolved without a
        # diagnostic there (blocks/_check/_decls.py, `_type_text`)
        self.clean_type_texts: dict[tuple[int, str], ty.Type] = {}
        # (data-flow view id, id of an action node) → its out-ports (_flow.py `out_ports`)
        self.action_ports: dict[tuple[str, int], Any] = {}

    # ---- diagnostics -----------------------------------------------------------------

    def ref(
        self,
        view: str | None = None,
        element: str | None = None,
        port: str | None = None,
        span: tuple[int, int] | None = None,
    ) -> SourceRef:
        return SourceRef(document=self.doc.name, view=view, element=element, port=port, span=span)

    def diag(
        self,
        code: str,
        message: str,
        *,
        view: str | None = None,
        element: str | None = None,
        port: str | None = None,
        span: tuple[int, int] | None = None,
        related: Iterable[SourceRef | str] = (),
    ) -> Diagnostic:
        rel = tuple(r if isinstance(r, SourceRef) else self.ref(view, r) for r in related)
        return Diagnostic(
            code=code,
            severity=severity_of(code),
            message=message,
            ref=self.ref(view, element, port, span),
            related=rel,
        )

    # ---- parts and nodes -------------------------------------------------------------

    def parts(self) -> list[Part]:
        if self._parts is None:
            self._parts = list(parts(self.doc))
        return self._parts

    def nodes(self, part: Part) -> dict[str, DataFlowNode]:
        got = self._nodes.get(part.dataflow.id)
        if got is None:
            got = {n.id: n for n in part.dataflow.nodes}
            self._nodes[part.dataflow.id] = got
        return got

    # ---- types -----------------------------------------------------------------------

    def types(self, doc: Document | None = None) -> TypeEnv:
        doc = doc or self.doc
        env = self._types.get(id(doc))
        if env is None:
            env = TypeEnv(self, doc)
            self._types[id(doc)] = env
        return env

    def library_docs(self, doc: Document) -> dict[str, Document]:
        """The libraries visible from `doc` (the main document's imports, or, inside a
        library, that library's own imports as far as they are loaded here)."""
        if doc is self.doc:
            return self.ws.libraries
        return {
            imp.library: self.ws.libraries[imp.library]
            for imp in doc.imports
            if imp.library in self.ws.libraries
        }

    # ---- declarations ----------------------------------------------------------------

    def function(
        self, ref: str, doc: Document | None = None
    ) -> tuple[FunctionDecl, Document] | None:
        doc = doc or self.doc
        owner, name = self._split(ref, doc)
        if owner is None:
            return None
        for fn in owner.functions:
            if fn.name == name:
                return fn, owner
        return None

    def device_type(
        self, ref: str, doc: Document | None = None
    ) -> tuple[DeviceTypeDecl, Document] | None:
        doc = doc or self.doc
        owner, name = self._split(ref, doc)
        if owner is None:
            return None
        for dt in owner.device_types:
            if dt.name == name:
                return dt, owner
        return None

    def _split(self, ref: str, doc: Document) -> tuple[Document | None, str]:
        if "." in ref:
            lib, _, name = ref.partition(".")
            if lib == doc.name and doc.kind == "library":
                return doc, name
            return self.library_docs(doc).get(lib), name
        return doc, ref

    # ---- interfaces ------------------------------------------------------------------

    def interface(self, part: Part, node: InstanceNode) -> Interface | None:
        key = (part.dataflow.id, node.id)
        if key in self._interfaces:
            return self._interfaces[key]
        found = self.function(node.function, part.document)
        iface = None
        if found is not None:
            fn, owner = found
            plain = (id(fn), id(owner))
            cached = self._plain.get(plain)
            if cached is not None and cached[0] is fn and not node.array_length:
                iface = cached[1]
            else:
                iface = self._build_interface(part, node, fn, owner)
                if (
                    not fn.generic
                    and not node.array_length
                    and iface.array_length is None
                    and not self._has_open_arrays(fn, owner)
                ):
                    self._plain[plain] = (fn, iface)
        self._interfaces[key] = iface
        return iface

    def _has_open_arrays(self, fn: FunctionDecl, owner: Document) -> bool:
        tenv = self.types(owner)
        for p in (*fn.inputs, *fn.outputs):
            t = tenv.resolve(p.type)
            if isinstance(t, ty.ArrayType) and t.length is None:
                return True
        return False

    def _build_interface(
        self, part: Part, node: InstanceNode, fn: FunctionDecl, owner: Document
    ) -> Interface:
        tenv = self.types(owner)
        length = self._open_length(part, node, fn, owner, {})
        ins: dict[str, PortInfo] = {}
        outs: dict[str, PortInfo] = {}
        bad: list[tuple[str, str]] = []
        in_ports: list[PortDecl] = list(fn.inputs)
        out_ports: list[PortDecl] = list(fn.outputs)
        if fn.generic and node.generic is not None:
            # Generic ports are written at the instance, in the user's document.
            tenv = self.types(part.document)
            in_ports = list(node.generic.inputs)
            out_ports = [o.port for o in node.generic.outputs]
        for decls, target, direction in ((in_ports, ins, "input"), (out_ports, outs, "output")):
            for p in decls:
                t = tenv.resolve(p.type)
                if isinstance(t, str):
                    bad.append((p.name, t))
                    continue
                if length is not None:
                    t = specialise(t, length)
                target[p.name] = PortInfo(
                    p.name, t, p.flow, direction, p.bidirectional and direction == "output", p
                )
        return Interface(fn, owner, ins, outs, function_events(fn.events), length, bad)

    def open_length(
        self, part: Part, node: InstanceNode, known: Mapping[str, ty.Type] | None = None
    ) -> int | None:
        """The length an instance's open arrays take (docs/language.md §2.3), None when it
        is not known or the function has none: its `array_length`, else the fixed length
        of a whole array connected to one of its open-array ports, else one more than the
        highest index used on them.

        The other ends' types are their declared ones; `known` gives better ones by node
        id (code generation: an elaborated composite's variables, constants and interface
        ports, whose open arrays the composite's instance has fixed)."""
        found = self.function(node.function, part.document)
        if found is None:
            return None  # no function, no ports (the reference rules report it)
        return self._open_length(part, node, *found, known or {})

    def _open_length(
        self,
        part: Part,
        node: InstanceNode,
        fn: FunctionDecl,
        owner: Document,
        known: Mapping[str, ty.Type],
    ) -> int | None:
        if node.array_length:
            return node.array_length
        tenv = self.types(owner)
        open_ports = set()
        for p in (*fn.inputs, *fn.outputs):
            t = tenv.resolve(p.type)
            if isinstance(t, ty.ArrayType) and t.length is None:
                open_ports.add(p.name)
        if not open_ports:
            return None
        best: int | None = None
        highest = -1
        for conn in self.connections_of(part, node.id):
            ends = [conn.source, *conn.sinks]
            for e in ends:
                if e.node != node.id or not e.path or e.path[0] not in open_ports:
                    continue
                if len(e.path) >= 2 and isinstance(e.path[1], int):
                    highest = max(highest, e.path[1])
                elif len(e.path) == 1:
                    for o in ends:
                        if o.node == node.id or best is not None:
                            continue
                        t = known.get(o.node)
                        if t is None:
                            t = self._declared_type(part, o)
                        else:
                            t = ty.subpath_type(t, tuple(o.path))
                        # A named array type (a re-definition) has its base's length.
                        b = ty.base_of(t) if t is not None else None
                        if isinstance(b, ty.ArrayType) and b.length is not None:
                            best = b.length
        if best is not None:
            return best
        return highest + 1 if highest >= 0 else None

    def connections_of(self, part: Part, node: str) -> list[Connection]:
        """The data-flow connections with an end at `node`, in view order (indexed once
        per view, so that inferring every instance's length is linear in the view)."""
        # By the view itself: a library's view ids are its own and may equal the
        # program's (the view objects live as long as the workspace).
        index = self._connections.get(id(part.dataflow))
        if index is None:
            index = {}
            for conn in part.dataflow.connections:
                for n in dict.fromkeys(e.node for e in (conn.source, *conn.sinks)):
                    index.setdefault(n, []).append(conn)
            self._connections[id(part.dataflow)] = index
        return index.get(node, [])

    def _declared_type(self, part: Part, ep: Endpoint) -> ty.Type | None:
        """An end's type without inferring open arrays (used while inferring them, so
        that two open-array instances joined together do not chase each other)."""
        node = self.nodes(part).get(ep.node)
        if isinstance(node, InstanceNode):
            found = self.function(node.function, part.document)
            if found is None or not ep.path:
                return None
            fn, owner = found
            ports = [*fn.inputs, *fn.outputs]
            if fn.generic and node.generic is not None:
                owner = part.document
                ports = [*node.generic.inputs, *(o.port for o in node.generic.outputs)]
            decl = next((p for p in ports if p.name == ep.path[0]), None)
            if decl is None:
                return None
            t = self.types(owner).resolve(decl.type)
            if isinstance(t, str):
                return None
            if node.array_length is not None:
                t = specialise(t, node.array_length)
            sub = _sub(t, list(ep.path[1:]))
            return None if isinstance(sub, str) else sub
        info = self.endpoint(part, ep)
        return info.type if isinstance(info, EndpointInfo) else None

    def device_fields(self, part: Part, node: DeviceNode) -> dict[str, FieldInfo] | None:
        found = self.device_type(node.device_type, part.document)
        if found is None:
            return None
        dt, owner = found
        tenv = self.types(owner)
        fields: dict[str, FieldInfo] = {}
        for f in dt.fields:
            t = tenv.resolve(f.type)
            if not isinstance(t, str):
                fields[f.name] = FieldInfo(f.name, t, f.direction, f.flow)
        return fields

    def device_record(self, part: Part, node: DeviceNode) -> ty.Type | None:
        """A device seen in an expression: a record of its fields."""
        fields = self.device_fields(part, node)
        if fields is None:
            return None
        try:
            return ty.RecordType(
                name=node.device_type,
                fields=tuple(ty.FieldSpec(f.name, f.type) for f in fields.values()),
            )
        except ValueError:  # an open-array field: reported by the declarations rules
            return None

    def part_ports(self, part: Part) -> dict[str, EndpointInfo | str]:
        """The interface ports of the part being implemented, as seen from inside:
        a function's inputs are sources, its outputs sinks (a bidirectional one also a
        source); a device type's `in` fields are sources, `out` fields sinks. Inside, a
        port takes the kind (discrete/continuous) of its connection, like a variable:
        a continuous input read by a discrete input samples it."""
        out: dict[str, EndpointInfo | str] = {}
        decl = part.decl
        if decl is None:
            return out
        tenv = self.types(part.document)
        dummy = PortNode(id="-", port="-")
        if isinstance(decl, FunctionDecl):
            for p in decl.inputs:
                t = tenv.resolve(p.type)
                pi = None if isinstance(t, str) else PortInfo(p.name, t, p.flow, "input", False, p)
                out[p.name] = (
                    t
                    if isinstance(t, str)
                    else EndpointInfo(dummy, p.name, t, None, True, False, pi)
                )
            for p in decl.outputs:
                t = tenv.resolve(p.type)
                pi = (
                    None
                    if isinstance(t, str)
                    else PortInfo(p.name, t, p.flow, "output", p.bidirectional, p)
                )
                out[p.name] = (
                    t
                    if isinstance(t, str)
                    else EndpointInfo(dummy, p.name, t, None, p.bidirectional, True, pi)
                )
        else:
            for f in decl.fields:
                t = tenv.resolve(f.type)
                out[f.name] = (
                    t
                    if isinstance(t, str)
                    else EndpointInfo(
                        dummy,
                        f.name,
                        t,
                        None,
                        f.direction in ("in", "inout"),
                        f.direction in ("out", "inout"),
                    )
                )
        return out

    # ---- endpoints -------------------------------------------------------------------

    def endpoint(self, part: Part, ep: Endpoint) -> EndpointInfo | str:
        """Type and role of a connection end, or a text saying why it does not exist."""
        node = self.nodes(part).get(ep.node)
        if node is None:
            return f"no element {ep.node!r} in this view"
        path = list(ep.path)
        if isinstance(node, InstanceNode):
            iface = self.interface(part, node)
            if iface is None:
                return f"function {node.function!r} is not declared"
            if not path or not isinstance(path[0], str):
                return f"a connection to instance {node.name!r} must name one of its ports"
            port = iface.port(path[0])
            if port is None:
                return f"{node.name!r} ({node.function}) has no port {path[0]!r}"
            t = _sub(port.type, path[1:])
            if isinstance(t, str):
                return f"{node.name}.{_fmt_path(path)}: {t}"
            is_out = port.direction == "output"
            return EndpointInfo(node, port.name, t, port.flow, is_out, not is_out, port)
        if isinstance(node, DeviceNode):
            fields = self.device_fields(part, node)
            if fields is None:
                return f"device type {node.device_type!r} is not declared"
            if not path or not isinstance(path[0], str):
                return f"a connection to device {node.name!r} must name one of its fields"
            f = fields.get(path[0])
            if f is None:
                return f"device {node.name!r} ({node.device_type}) has no field {path[0]!r}"
            t = _sub(f.type, path[1:])
            if isinstance(t, str):
                return f"{node.name}.{_fmt_path(path)}: {t}"
            return EndpointInfo(
                node,
                f.name,
                t,
                None,
                f.direction in ("out", "inout"),
                f.direction in ("in", "inout"),
            )
        if isinstance(node, VariableNode | ConstantNode):
            base = self.types(part.document).resolve(node.type)
            if isinstance(base, str):
                return base
            t = _sub(base, path)
            if isinstance(t, str):
                return t
            return EndpointInfo(node, None, t, None, True, isinstance(node, VariableNode))
        assert isinstance(node, PortNode)
        ports = self.part_ports(part)
        info = ports.get(node.port)
        if info is None:
            return f"the part has no interface port {node.port!r}"
        if isinstance(info, str):
            return info
        t = _sub(info.type, path)
        if isinstance(t, str):
            return t
        return EndpointInfo(
            node, info.root, t, info.flow, info.can_source, info.can_sink, info.port
        )

    # ---- attributes ------------------------------------------------------------------

    def attributes(self, part: Part | None, doc: Document | None = None) -> dict[str, AttrInfo]:
        """Attributes visible in a part: the tick and the document's (folded in the
        document's scope), and on top the part's own (folded where the document's are
        visible; a part's own shadow the document's)."""
        doc = part.document if part is not None else (doc or self.doc)
        key = f"{id(doc)}:{part.key if part else '-'}"
        got = self._attrs.get(key)
        if got is not None:
            return got
        base_key = f"{id(doc)}:-"
        base = self._attrs.get(base_key)
        if base is None:
            layer = [(TICK, "builtin"), *((a, "document") for a in doc.attributes)]
            base = self._fold(layer, doc, {})
            self._attrs[base_key] = base
        scope = base
        if part is not None and part.decl is not None:
            own = [(a, part.decl.name) for a in part.decl.attributes]
            scope = {**base, **self._fold(own, doc, base)}
        self._attrs[key] = scope
        return scope

    def declaration_attributes(
        self,
        decl: FunctionDecl | DeviceTypeDecl,
        owner: Document,
        settings: dict[str, AttrInfo] | None = None,
    ) -> dict[str, AttrInfo]:
        """A function's or device type's own attributes, folded in its declaration's
        scope (siblings and the owner document's attributes visible); `settings` are
        folded values that replace the declared ones (an instance's settings)."""
        layer = [(a, decl.name) for a in decl.attributes]
        return self._fold(layer, owner, self.attributes(None, owner), settings or {})

    def _fold(
        self,
        decls: list[tuple[AttributeDecl, str]],
        doc: Document,
        outer: dict[str, AttrInfo],
        settings: dict[str, AttrInfo] | None = None,
    ) -> dict[str, AttrInfo]:
        """Fold one layer of attribute declarations whose values may name each other and
        anything in `outer`. A cycle leaves the values on it unknown (None)."""
        tenv = self.types(doc)
        settings = settings or {}
        pending = {a.name: (a, owner) for a, owner in decls}  # later ones shadow
        done: dict[str, AttrInfo] = {}
        visiting: set[str] = set()

        def fold(name: str) -> AttrInfo | None:
            if name in done:
                return done[name]
            if name not in pending:
                return outer.get(name)
            if name in visiting:
                return None
            a, owner = pending[name]
            if name in settings:
                done[name] = settings[name]
                return done[name]
            visiting.add(name)
            t = tenv.resolve(a.type)
            t_ok = None if isinstance(t, str) else t
            value: ty.Value | None = None
            if t_ok is not None and a.value is not None:
                value = self.fold_constant(a.value, t_ok, fold)
            info = AttrInfo(a, owner, t_ok, value)
            visiting.discard(name)
            done[name] = info
            return info

        for name in pending:
            fold(name)
        return done

    def fold_constant(
        self, text: str, expected: ty.Type, lookup_attr: Callable[[str], AttrInfo | None]
    ) -> ty.Value | None:
        """The value of a constant expression over attributes, or None if it does not
        parse, type-check or evaluate (the attributes module reports why)."""

        def lookup(name: str) -> ex.Symbol | None:
            a = lookup_attr(name)
            return None if a is None else _symbol_for_attr(a)

        try:
            typed = ex.typecheck_expected(ex.parse_expr(text), lookup, expected)
            if not ex.is_constant(typed):
                return None
            env = {}
            for n in ex.free_names(ex.parse_expr(text)):
                a = lookup_attr(n)
                if a is None or a.value is None:
                    return None
                env[n] = a.value
            return ty.coerce_value(expected, ex.evaluate(typed, env))
        except (ex.ExprError, ValueError, TypeError):
            return None

    def instance_attributes(
        self, part: Part, node: InstanceNode | DeviceNode
    ) -> dict[str, AttrInfo]:
        """The attributes of an instance's function or device type with this instance's
        settings applied: a setting is folded in the using part's scope, the other
        values in the declaration's scope where the settings are visible."""
        if isinstance(node, InstanceNode):
            found: tuple[FunctionDecl | DeviceTypeDecl, Document] | None = self.function(
                node.function, part.document
            )
        else:
            found = self.device_type(node.device_type, part.document)
        if found is None:
            return {}
        decl, owner = found
        outer = self.attributes(part)
        tenv = self.types(owner)
        settings: dict[str, AttrInfo] = {}
        for a in decl.attributes:
            text = node.attributes.get(a.name)
            if text is None:
                continue
            t = tenv.resolve(a.type)
            t_ok = None if isinstance(t, str) else t
            value = None if t_ok is None else self.fold_constant(text, t_ok, outer.get)
            settings[a.name] = AttrInfo(a, decl.name, t_ok, value)
        return self.declaration_attributes(decl, owner, settings)

    # ---- expression scopes -----------------------------------------------------------

    def scope(
        self, part: Part, *, inputs_only: dict[str, ty.Type] | None = None
    ) -> Callable[[str], ex.Symbol | None]:
        """Names an expression in this part may use: attributes, and, unless
        `inputs_only` is given (a generic instance's formula sees its inputs alone),
        named variables, devices and the part's interface ports."""
        attrs = self.attributes(part)
        names: dict[str, ex.Symbol] = {}
        for name, a in attrs.items():
            sym = _symbol_for_attr(a)
            if sym is not None:
                names[name] = sym
        if inputs_only is not None:
            for name, t in inputs_only.items():
                names[name] = ex.Symbol(kind="input", type=t)
            return names.get
        # Built once per part: rules ask for it once per expression.
        cached = self._scopes.get(part.dataflow.id)
        if cached is not None:
            return cached.get
        self._scopes[part.dataflow.id] = names
        for pname, info in self.part_ports(part).items():
            if isinstance(info, EndpointInfo):
                kind = "input" if info.can_source and not info.can_sink else "output"
                if part.kind == "device_type":
                    kind = "field"
                names[pname] = ex.Symbol(kind=kind, type=info.type)
        for n in part.dataflow.nodes:
            if isinstance(n, VariableNode) and n.name:
                t = self.types(part.document).resolve(n.type)
                if not isinstance(t, str):
                    names[n.name] = ex.Symbol(kind="variable", type=t)
            elif isinstance(n, DeviceNode):
                rec = self.device_record(part, n)
                if rec is not None:
                    names[n.name] = ex.Symbol(kind="device", type=rec)
        return names.get


def specialise(t: ty.Type, length: int) -> ty.Type:
    """Fix the length of an open array (ARRAY OF T → ARRAY length OF T)."""
    if isinstance(t, ty.ArrayType) and t.length is None:
        return ty.ArrayType(name=None, length=length, element=t.element)
    return t


def _sub(t: ty.Type, path: list[str | int]) -> ty.Type | str:
    got = ty.subpath_type(t, tuple(path))
    if got is None:
        return f"no element {_fmt_path(path)!r} in {ty.format_type(t)}"
    return got


def _fmt_path(path: list[str | int]) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


class TypeEnv:
    """Named types visible in one document: predefined, its own declarations, and the
    declarations of its imports (qualified `lib.Name`, or unqualified when unambiguous)."""

    def __init__(self, ctx: Context, doc: Document) -> None:
        self.ctx = ctx
        self.doc = doc
        self.decls: dict[str, TypeDecl] = {}
        for d in doc.types:
            self.decls.setdefault(d.name, d)
        self.built: dict[str, ty.Type | str] = {}
        self._resolved: dict[str, ty.Type | str] = {}
        self._building: set[str] = set()

    def lookup(self, name: str) -> ty.Type | None:
        got = self.lookup_or_error(name)
        return None if isinstance(got, str) else got

    def lookup_or_error(self, name: str) -> ty.Type | str:
        pre = ty.PREDEFINED.get(name)
        if pre is not None:
            return pre
        if name in self.built:
            return self.built[name]
        if "." in name:
            lib, _, inner = name.partition(".")
            libdoc = self.ctx.library_docs(self.doc).get(lib)
            if libdoc is None:
                return f"unknown library {lib!r} in type {name!r}"
            return self.ctx.types(libdoc).lookup_or_error(inner)
        decl = self.decls.get(name)
        if decl is None:
            for libdoc in self.ctx.library_docs(self.doc).values():
                got = self.ctx.types(libdoc)
                if name in got.decls:
                    return got.lookup_or_error(name)
            return f"unknown type {name!r}"
        if name in self._building:
            return f"type {name!r} is defined in terms of itself"
        self._building.add(name)
        try:
            built = self._build(decl)
        except ValueError as exc:
            built = str(exc)
        finally:
            self._building.discard(name)
        self.built[name] = built
        return built

    def resolve(self, text: str) -> ty.Type | str:
        got = self._resolved.get(text)
        if got is None:
            try:
                got = ty.resolve_type_expr(text, self._lookup_strict)
            except ty.TypeExprError as exc:
                got = exc.message
            except _Unresolved as exc:
                got = exc.message
            self._resolved[text] = got
        return got

    def _lookup_strict(self, name: str) -> ty.Type | None:
        got = self.lookup_or_error(name)
        if isinstance(got, str):
            raise _Unresolved(got)
        return got

    def _build(self, d: TypeDecl) -> ty.Type | str:
        """A declaration as a type; defaults are validated by the types module, and a bad
        default falls back to the derived one here so that checking can go on."""
        if isinstance(d, EnumTypeDecl):
            if not d.values:
                return f"enumeration {d.name!r} has no values"
            t: ty.Type = ty.EnumType(name=d.name, values=tuple(d.values))
            if d.default is not None and d.default in d.values:
                t = ty.redefine(t, d.name, d.default)
            return t
        if isinstance(d, SubrangeTypeDecl):
            base = self.resolve(d.base)
            if isinstance(base, str):
                return base
            try:
                t = ty.SubrangeType(name=d.name, base=base, low=d.low, high=d.high)  # type: ignore[arg-type]
                if d.default is not None and ty.check_value(t, d.default) is None:
                    t = ty.redefine(t, d.name, ty.coerce_value(t, d.default))
                return t
            except (TypeError, ValueError) as exc:
                return f"subrange {d.name!r}: {exc}"
        if isinstance(d, RecordTypeDecl):
            specs = []
            for f in d.fields:
                ft = self.resolve(f.type)
                if isinstance(ft, str):
                    return f"field {f.name!r} of {d.name!r}: {ft}"
                default = ty.default_value(ft)
                if f.default is not None and ty.check_value(ft, f.default) is None:
                    default = ty.coerce_value(ft, f.default)
                specs.append(ty.FieldSpec(f.name, ft, default))
            return ty.RecordType(name=d.name, fields=tuple(specs))
        if isinstance(d, ArrayTypeDecl):
            et = self.resolve(d.element)
            if isinstance(et, str):
                return et
            t = ty.ArrayType(name=d.name, length=d.length, element=et)
            if d.default is not None and ty.check_value(t, d.default) is None:
                t = ty.redefine(t, d.name, ty.coerce_value(t, d.default))
            return t
        assert isinstance(d, AliasTypeDecl)
        base = self.resolve(d.base)
        if isinstance(base, str):
            return base
        default = ty.default_value(base)
        if ty.check_value(base, d.default) is None:
            default = ty.coerce_value(base, d.default)
        return ty.redefine(base, d.name, default)


class _Unresolved(Exception):
    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message
