"""C — data-flow connections (docs/language.md §7).

Each end must exist; one end at least is a function instance or an interface port;
sources can be read and sinks written; types match (`compatible(sink, source)`);
discrete ports join discrete ports; a function input (and an output port of the part)
has one source; a structured sink filled field by field is covered exactly once;
discrete inputs are connected, and a bidirectional output keeps its state somewhere.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass

from .. import _types as ty
from .._diagnostics import Diagnostic, Severity
from .._model import (
    Connection,
    ConstantNode,
    DataFlowNode,
    DeviceNode,
    Endpoint,
    FunctionDecl,
    InstanceNode,
    PortNode,
    VariableNode,
)
from .._workspace import Part
from ._context import Context, EndpointInfo

CODES: dict[str, tuple[Severity, str]] = {
    "C001": ("error", "connection end does not exist"),
    "C002": ("error", "connection without a function or interface port"),
    "C003": ("error", "connection source cannot be read"),
    "C004": ("error", "connection sink cannot be written"),
    "C005": ("error", "types do not match"),
    "C006": ("error", "discrete and continuous ports joined"),
    "C007": ("error", "input with more than one source"),
    "C008": ("error", "structured sink not fully covered"),
    "C009": ("error", "structured sink covered twice by one writer"),
    "C010": ("error", "input not connected"),
    "C011": ("warning", "bidirectional output not connected"),
}

PathT = tuple[str | int, ...]


@dataclass(frozen=True)
class _End:
    """A resolved connection end."""

    ep: Endpoint
    info: EndpointInfo
    node: DataFlowNode  # the element at the end

    @property
    def label(self) -> str:
        """The end as a message names it ("MoveP1.goal", "variable k", "constant c3")."""
        return _describe(self.node, list(self.ep.path))


def check(ctx: Context) -> Iterator[Diagnostic]:
    for part in ctx.parts():
        yield from _part(ctx, part)


def _part(ctx: Context, part: Part) -> Iterator[Diagnostic]:
    view = part.dataflow.id
    # (group key) -> [(path below the port, connection id, sink end)]
    single: dict[tuple[str, str], list[tuple[PathT, str, _End]]] = {}
    multi: dict[tuple[str, str | None, str], list[tuple[PathT, str, _End]]] = {}
    for conn in part.dataflow.connections:
        source = _resolve(ctx, part, conn, conn.source, "source")
        if isinstance(source, Diagnostic):
            yield source
            source = None
        sinks: list[_End] = []
        for k, ep in enumerate(conn.sinks):
            end = _resolve(ctx, part, conn, ep, f"sink {k + 1}" if len(conn.sinks) > 1 else "sink")
            if isinstance(end, Diagnostic):
                yield end
            elif end is not None:
                sinks.append(end)
        yield from _roles(ctx, part, conn, source, sinks)
        usable = [s for s in sinks if s.info.can_sink]
        if source is not None and source.info.can_source:
            for s in usable:
                if not ty.compatible(s.info.type, source.info.type):
                    yield ctx.diag(
                        "C005",
                        f"{connection_label(ctx, part, conn)}: {source.label} is "
                        f"{ty.format_type(source.info.type)}, but {s.label} is "
                        f"{ty.format_type(s.info.type)}",
                        view=view,
                        element=conn.id,
                        related=_related(conn.source.node, s.ep.node),
                    )
        yield from _flows(ctx, part, conn, source, sinks)
        writer = conn.source.node
        for s in usable:
            key, root, below = _sink_key(ctx, part, s)
            if key is None:
                continue
            if _single_source(part, s):
                single.setdefault((key, root or ""), []).append((below, conn.id, s))
            else:
                multi.setdefault((key, root, writer), []).append((below, conn.id, s))
    for (_key, _root), entries in single.items():
        yield from _overlaps(ctx, part, entries, "C007")
        yield from _gaps(ctx, part, entries)
    nodes = ctx.nodes(part)
    for (_key, _root, writer), entries in multi.items():
        src = nodes.get(writer)
        label = _describe(src, []) if src is not None else writer
        yield from _overlaps(ctx, part, entries, "C009", label)
        yield from _gaps(ctx, part, entries)
    yield from _unconnected(ctx, part)


# ---- ends ---------------------------------------------------------------------------


def _value_text(value: object) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def connection_label(ctx: Context, part: Part, conn: Connection) -> str:
    """A connection by its ends, as drawn: `connection MoveP1.pos[0] → xAxis.pos`."""
    nodes = ctx.nodes(part)

    def end(ep: Endpoint) -> str:
        node = nodes.get(ep.node)
        return _describe(node, list(ep.path)) if node is not None else "a missing element"

    return f"connection {end(conn.source)} → {', '.join(end(s) for s in conn.sinks)}"


def _describe(node: DataFlowNode, path: list[str | int]) -> str:
    text = _fmt_path(path)
    if isinstance(node, InstanceNode | DeviceNode):
        return f"{node.name}.{text}" if text else node.name
    if isinstance(node, VariableNode):
        base = f"variable '{node.name}'" if node.name else f"an unnamed {node.type} variable"
    elif isinstance(node, ConstantNode):
        base = f"constant {_value_text(node.value)}"
    else:
        assert isinstance(node, PortNode)
        base = f"port '{node.port}'"
    return f"{base} (at {text})" if text else base


def _fmt_path(path: list[str | int] | PathT) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def _reported_elsewhere(ctx: Context, part: Part, node: DataFlowNode, ep: Endpoint) -> bool:
    """An end that does not resolve because of a declaration already reported (an
    unknown function or device type, a type that does not resolve, a port node naming
    no interface port): no second diagnostic here."""
    doc = part.document
    if isinstance(node, InstanceNode):
        iface = ctx.interface(part, node)
        if iface is None:
            return True
        return bool(ep.path) and any(name == ep.path[0] for name, _ in iface.bad_ports)
    if isinstance(node, DeviceNode):
        found = ctx.device_type(node.device_type, doc)
        if found is None:
            return True
        fields = ctx.device_fields(part, node) or {}
        declared = {f.name for f in found[0].fields}
        return bool(ep.path) and ep.path[0] in declared and ep.path[0] not in fields
    if isinstance(node, VariableNode | ConstantNode):
        try:
            t = ctx.types(doc).resolve(node.type)
        except ValueError:
            return True
        return isinstance(t, str)
    assert isinstance(node, PortNode)
    info = ctx.part_ports(part).get(node.port)
    return info is None or isinstance(info, str)


def _resolve(
    ctx: Context, part: Part, conn: Connection, ep: Endpoint, which: str
) -> _End | Diagnostic | None:
    view = part.dataflow.id
    node = ctx.nodes(part).get(ep.node)
    if node is None:
        return ctx.diag(
            "C001",
            f"{connection_label(ctx, part, conn)}: its {which} is element '{ep.node}', "
            "which is not in this view",
            view=view,
            element=conn.id,
        )
    if _reported_elsewhere(ctx, part, node, ep):
        return None
    try:
        info = ctx.endpoint(part, ep)
    except ValueError:
        return None  # a declaration the types module refuses; reported with it
    if isinstance(info, str):
        where = _describe(node, list(ep.path))
        return ctx.diag(
            "C001",
            f"{connection_label(ctx, part, conn)}: its {which} {where} does not exist: {info}",
            view=view,
            element=conn.id,
            related=[node.id],
        )
    return _End(ep, info, node)


def _related(*nodes: str) -> list[str]:
    out: list[str] = []
    for n in nodes:
        if n not in out:
            out.append(n)
    return out


def _active(node: DataFlowNode) -> bool:
    return isinstance(node, InstanceNode | PortNode)


def _why_not_source(part: Part, end: _End) -> str:
    node = end.info.node
    if isinstance(node, InstanceNode):
        return f"'{end.info.root}' is an input of '{node.name}'"
    if isinstance(node, DeviceNode):
        return f"'{end.info.root}' is an 'in' field of '{node.name}': the device reads it"
    if isinstance(node, PortNode):
        if part.kind == "device_type":
            return f"'{node.port}' is an 'out' field: the device publishes it"
        return f"'{node.port}' is an output of {part.name}: it can only be written here"
    return "it cannot be read"


def _why_not_sink(part: Part, end: _End) -> str:
    node = end.info.node
    if isinstance(node, ConstantNode):
        return "a constant cannot be written"
    if isinstance(node, InstanceNode):
        return f"'{end.info.root}' is an output of '{node.name}'"
    if isinstance(node, DeviceNode):
        return f"'{end.info.root}' is an 'out' field of '{node.name}': the device writes it"
    if isinstance(node, PortNode):
        if part.kind == "device_type":
            return f"'{node.port}' is an 'in' field: the device's users write it"
        return f"'{node.port}' is an input of {part.name}: it can only be read here"
    return "it cannot be written"


def _roles(
    ctx: Context, part: Part, conn: Connection, source: _End | None, sinks: list[_End]
) -> Iterator[Diagnostic]:
    view = part.dataflow.id
    nodes = ctx.nodes(part)
    src_node = nodes.get(conn.source.node)
    if src_node is not None and not _active(src_node):
        passive = [s.node for s in conn.sinks if s.node in nodes and not _active(nodes[s.node])]
        if passive:
            yield ctx.diag(
                "C002",
                f"{connection_label(ctx, part, conn)} joins {_kind(src_node)} directly to "
                f"{_kind(nodes[passive[0]])}; one end must be a function instance or an "
                "interface port (put a function between them)",
                view=view,
                element=conn.id,
                related=_related(conn.source.node, *passive),
            )
    if source is not None and not source.info.can_source:
        yield ctx.diag(
            "C003",
            f"{connection_label(ctx, part, conn)} starts at {source.label}, which cannot be "
            "a source: "
            f"{_why_not_source(part, source)}",
            view=view,
            element=conn.id,
            related=[conn.source.node],
        )
    for s in sinks:
        if not s.info.can_sink:
            yield ctx.diag(
                "C004",
                f"{connection_label(ctx, part, conn)} ends at {s.label}, which cannot be a sink: "
                f"{_why_not_sink(part, s)}",
                view=view,
                element=conn.id,
                related=[s.ep.node],
            )


def _kind(node: DataFlowNode) -> str:
    if isinstance(node, DeviceNode):
        return f"device '{node.name}'"
    if isinstance(node, VariableNode):
        return f"variable '{node.name}'" if node.name else "a variable"
    if isinstance(node, ConstantNode):
        return "a constant"
    return node.id


def _flows(
    ctx: Context, part: Part, conn: Connection, source: _End | None, sinks: list[_End]
) -> Iterator[Diagnostic]:
    """All ends that have a kind (function and interface ports) must agree; devices,
    variables and constants take the kind of the connection."""
    ends = ([source] if source is not None else []) + sinks
    kinded = [e for e in ends if e.info.flow is not None]
    if not kinded:
        return
    first = kinded[0]
    for other in kinded[1:]:
        if other.info.flow != first.info.flow:
            yield ctx.diag(
                "C006",
                f"{connection_label(ctx, part, conn)} joins {first.label} ({first.info.flow}) and "
                f"{other.label} ({other.info.flow}); a connection is either discrete or "
                "continuous",
                view=part.dataflow.id,
                element=conn.id,
                related=_related(first.ep.node, other.ep.node),
            )
            return


# ---- sources per sink -------------------------------------------------------------------


def _single_source(part: Part, end: _End) -> bool:
    """Function inputs and output ports of a function part have at most one source;
    variables and device fields may be written by several instances (docs/language.md §7.3)."""
    node = end.info.node
    if isinstance(node, InstanceNode):
        return True
    return isinstance(node, PortNode) and isinstance(part.decl, FunctionDecl)


def _sink_key(ctx: Context, part: Part, end: _End) -> tuple[str | None, str | None, PathT]:
    """(what is written, the port or field, the path below it)."""
    node = end.info.node
    path = tuple(end.ep.path)
    if isinstance(node, InstanceNode | DeviceNode):
        return node.id, str(path[0]), path[1:]
    if isinstance(node, PortNode):
        return f"port:{node.port}", node.port, path
    if isinstance(node, VariableNode):
        return node.id, None, path
    return None, None, path


def _target(part: Part, entries: list[tuple[PathT, str, _End]]) -> tuple[str, str | None, str]:
    """(element, port, description) of the sink written by `entries`."""
    end = entries[0][2]
    node = end.info.node
    if isinstance(node, InstanceNode):
        return node.id, end.info.root, f"input '{end.info.root}' of '{node.name}'"
    if isinstance(node, DeviceNode):
        return node.id, end.info.root, f"field '{end.info.root}' of '{node.name}'"
    if isinstance(node, PortNode):
        return node.id, node.port, f"port '{node.port}' of {part.name}"
    assert isinstance(node, VariableNode)
    if node.name:
        return node.id, None, f"variable '{node.name}'"
    return node.id, None, f"an unnamed {node.type} variable"


def _prefix(a: PathT, b: PathT) -> bool:
    return len(a) <= len(b) and b[: len(a)] == a


def _overlaps(
    ctx: Context,
    part: Part,
    entries: list[tuple[PathT, str, _End]],
    code: str,
    writer: str = "",
) -> Iterator[Diagnostic]:
    involved: list[str] = []
    for i, (pa, ca, _ea) in enumerate(entries):
        for pb, cb, _eb in entries[i + 1 :]:
            if _prefix(pa, pb) or _prefix(pb, pa):
                for c in (ca, cb):
                    if c not in involved:
                        involved.append(c)
    if not involved:
        return
    element, port, what = _target(part, entries)
    if code == "C007":
        msg = f"{what} has {len(involved)} sources: {', '.join(involved)}; it can have only one"
    else:
        msg = (
            f"{what} is filled field by field by {writer}, but some of it twice "
            f"({', '.join(involved)}); cover each field exactly once"
        )
    yield ctx.diag(code, msg, view=part.dataflow.id, element=element, port=port, related=involved)


def _gaps(ctx: Context, part: Part, entries: list[tuple[PathT, str, _End]]) -> Iterator[Diagnostic]:
    if all(not p for p, _c, _e in entries):
        return  # only whole-port sinks: nothing is filled field by field
    element, port, what = _target(part, entries)
    root_type = _root_type(ctx, part, entries[0][2])
    if root_type is None:
        return
    try:
        leaves = ty.leaf_paths(root_type)
    except ValueError:
        return  # an open array whose length is not known
    missing = [leaf for leaf in leaves if not any(_prefix(p, leaf) for p, _c, _e in entries)]
    if not missing:
        return
    shown = ", ".join(_fmt_path(m) for m in missing[:5]) + (", ..." if len(missing) > 5 else "")
    conns: list[str] = []
    for _p, c, _e in entries:
        if c not in conns:
            conns.append(c)
    yield ctx.diag(
        "C008",
        f"{what} is filled field by field, but nothing writes {shown}",
        view=part.dataflow.id,
        element=element,
        port=port,
        related=conns,
    )


def _root_type(ctx: Context, part: Part, end: _End) -> ty.Type | None:
    """The type of the whole port, field or variable an end lands in."""
    whole = Endpoint(node=end.ep.node, path=end.ep.path[:1])
    if isinstance(end.info.node, VariableNode | PortNode):
        whole = Endpoint(node=end.ep.node, path=[])
    try:
        info = ctx.endpoint(part, whole)
    except ValueError:
        return None
    if isinstance(info, str):
        return None
    return info.type


# ---- unconnected ports --------------------------------------------------------------


def _unconnected(ctx: Context, part: Part) -> Iterator[Diagnostic]:
    used: set[tuple[str, str]] = set()
    written: set[tuple[str, str]] = set()
    for conn in part.dataflow.connections:
        for ep in (conn.source, *conn.sinks):
            if ep.path and isinstance(ep.path[0], str):
                used.add((ep.node, ep.path[0]))
        for ep in conn.sinks:
            if ep.path and isinstance(ep.path[0], str):
                written.add((ep.node, ep.path[0]))
    for node in part.dataflow.nodes:
        if not isinstance(node, InstanceNode):
            continue
        iface = ctx.interface(part, node)
        if iface is None:
            continue
        for p in iface.inputs.values():
            if p.flow == "discrete" and (node.id, p.name) not in written:
                yield ctx.diag(
                    "C010",
                    f"input '{p.name}' of '{node.name}' is not connected; it is read at "
                    "every execution, so give it a source (a constant if it never changes)",
                    view=part.dataflow.id,
                    element=node.id,
                    port=p.name,
                )
        for p in iface.outputs.values():
            if p.bidirectional and (node.id, p.name) not in used:
                yield ctx.diag(
                    "C011",
                    f"bidirectional output '{p.name}' of '{node.name}' is not connected; "
                    "the value it keeps between executions is lost (connect it to a "
                    "variable or a device field)",
                    view=part.dataflow.id,
                    element=node.id,
                    port=p.name,
                )
