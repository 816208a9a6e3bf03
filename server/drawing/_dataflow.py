"""The data-flow view of a part as drawn elements (docs/language.md §7).

Nodes: a function instance is a box with its name and function, inputs on the left and
outputs on the right in declared order; a device a double-bordered box with its fields
(written fields on the left, read fields on the right); a variable a rounded box with a
register bar; a constant a flattened hexagon holding its value; an interface port of
the part a tag pointing the way data flows.

Connections run from the source's port on the right of its node to each sink's port on
the left of its node, orthogonally. A continuous connection ends in a double arrow head,
a structured one (record or array typed) is a thick line; a path deeper than the port
(`pos[0]`, `goal.x`) is written next to its end.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from blocks import Context, Part
from blocks import model as m
from blocks import types as ty

from ._layout import Placed, layered
from ._scene import (
    FAINT,
    FILL_DEVICE,
    FILL_NODE,
    FILL_VALUE,
    INK,
    MUTED,
    PAPER,
    Circle,
    Group,
    Line,
    Marker,
    Polygon,
    Rect,
    Stroke,
    Text,
    clean,
    fit,
    text_width,
)
from ._view import GAP, ViewDrawing, channels, place_below, route, stored_box

Side = Literal["in", "out"]

TITLE = 10.5
SUB = 8.5
NOTE = 8.0
PORT = 8.5
ROW = 15.0
HEADER = 31.0
NOTE_ROW = 11.0
MAX_NOTES = 4
THIN = 1.1
LEAD = 22.0  # the last straight run holds a double arrow head
THICK = 3.2


@dataclass
class Port:
    name: str
    label: str
    flow: str | None  # discrete, continuous, or None (takes the connection's)
    structured: bool = False
    bidirectional: bool = False
    type_text: str = ""
    known: bool = True


@dataclass
class Spec:
    """What a node shows, and its natural size."""

    node: m.DataFlowNode
    shape: Literal["instance", "device", "variable", "constant", "port"]
    title: str
    subtitle: str
    notes: list[str] = field(default_factory=list)
    inputs: list[Port] = field(default_factory=list)  # left side, in order
    outputs: list[Port] = field(default_factory=list)  # right side, in order
    # Device fields: one row each, a port on the left (written), right (read) or both.
    rows: list[tuple[Port, bool, bool]] = field(default_factory=list)
    w: float = 0.0
    h: float = 0.0
    tooltip: str = ""


def _structured(t: ty.Type | None) -> bool:
    return t is not None and isinstance(ty.base_of(t), ty.RecordType | ty.ArrayType)


def _resolve(ctx: Context, part: Part, text: str) -> ty.Type | None:
    got = ctx.types(part.document).resolve(text)
    return None if isinstance(got, str) else got


def _fmt_path(path: list[str | int]) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)


def _referenced(part: Part) -> dict[str, dict[str, Side]]:
    """Node id → the root names the connections use, with the side they are used on."""
    out: dict[str, dict[str, Side]] = {}

    def use(ep: m.Endpoint, side: Side) -> None:
        if ep.path and isinstance(ep.path[0], str):
            out.setdefault(ep.node, {}).setdefault(ep.path[0], side)

    for c in part.dataflow.connections:
        use(c.source, "out")
        for sink in c.sinks:
            use(sink, "in")
    return out


def _instance_spec(ctx: Context, part: Part, node: m.InstanceNode, used: dict[str, Side]) -> Spec:
    found = ctx.function(node.function, part.document)
    iface = ctx.interface(part, node)
    spec = Spec(node, "instance", clean(node.name), clean(node.function))
    if found is None:
        spec.subtitle = clean(node.function) + " (not declared)"
    else:
        fn, _ = found
        ins: list[m.PortDecl] = list(fn.inputs)
        outs: list[m.PortDecl] = list(fn.outputs)
        if fn.generic and node.generic is not None:
            ins = list(node.generic.inputs)
            outs = [o.port for o in node.generic.outputs]
            for o in node.generic.outputs:
                spec.notes.append(f"{o.port.name} := {o.formula}")
        for decls, target in ((ins, spec.inputs), (outs, spec.outputs)):
            for p in decls:
                info = iface.port(p.name) if iface is not None else None
                target.append(
                    Port(
                        p.name,
                        clean(p.name),
                        p.flow,
                        _structured(info.type if info else None),
                        p.bidirectional and target is spec.outputs,
                        ty.format_type(info.type) if info else p.type,
                    )
                )
        if node.array_length is not None:
            spec.notes.append(f"length = {node.array_length}")
    for name, value in node.attributes.items():
        spec.notes.append(f"{name} = {value}")
    _add_unknown(spec, used)
    ports = "; ".join(f"{p.name}: {p.type_text}" for p in [*spec.inputs, *spec.outputs] if p.known)
    spec.tooltip = f"{node.name}: {node.function}" + (f" ({ports})" if ports else "")
    return spec


def _add_unknown(spec: Spec, used: dict[str, Side]) -> None:
    """Ports the connections name but the declaration does not have (a broken document
    is drawn as it is, its connections still ending somewhere)."""
    have = {p.name for p in [*spec.inputs, *spec.outputs]} | {r[0].name for r in spec.rows}
    for name, side in used.items():
        if name in have:
            continue
        port = Port(name, clean(name) + " ?", None, known=False)
        if spec.shape == "device":
            spec.rows.append((port, side == "in", side == "out"))
        else:
            (spec.inputs if side == "in" else spec.outputs).append(port)


def _device_spec(ctx: Context, part: Part, node: m.DeviceNode, used: dict[str, Side]) -> Spec:
    spec = Spec(node, "device", clean(node.name), "device · " + clean(node.device_type))
    found = ctx.device_type(node.device_type, part.document)
    fields = ctx.device_fields(part, node) or {}
    if found is None:
        spec.subtitle += " (not declared)"
    else:
        dt, _ = found
        for f in dt.fields:
            info = fields.get(f.name)
            port = Port(
                f.name,
                clean(f.name),
                f.flow,
                _structured(info.type if info else None),
                type_text=ty.format_type(info.type) if info else f.type,
            )
            spec.rows.append(
                (port, f.direction in ("in", "inout"), f.direction in ("out", "inout"))
            )
    for name, value in node.attributes.items():
        spec.notes.append(f"{name} = {value}")
    _add_unknown(spec, used)
    fields = "; ".join(f"{p.name}: {p.type_text}" for p, _, _ in spec.rows if p.known)
    spec.tooltip = f"device {node.name}: {node.device_type}" + (f" ({fields})" if fields else "")
    return spec


def _value_text(ctx: Context, part: Part, node: m.ConstantNode) -> str:
    t = _resolve(ctx, part, node.type)
    if t is not None:
        try:
            return ty.format_value(t, ty.coerce_value(t, node.value))
        except (TypeError, ValueError, KeyError):
            pass
    return str(node.value)


def spec_of(ctx: Context, part: Part, node: m.DataFlowNode, used: dict[str, Side]) -> Spec:
    if isinstance(node, m.InstanceNode):
        spec = _instance_spec(ctx, part, node, used)
    elif isinstance(node, m.DeviceNode):
        spec = _device_spec(ctx, part, node, used)
    elif isinstance(node, m.VariableNode):
        spec = Spec(node, "variable", clean(node.name or "variable"), clean(node.type))
        spec.tooltip = f"variable {node.name or node.id}: {node.type}"
    elif isinstance(node, m.ConstantNode):
        spec = Spec(node, "constant", fit(_value_text(ctx, part, node), TITLE, 220, True), "")
        spec.subtitle = "constant · " + clean(node.type)
        spec.tooltip = f"constant {_value_text(ctx, part, node)}: {node.type}"
    else:
        info = ctx.part_ports(part).get(node.port)
        role = "port"
        if not isinstance(info, str) and info is not None:
            role = (
                "inout"
                if info.can_source and info.can_sink
                else ("input" if info.can_source else "output")
            )
            role += " · " + ty.format_type(info.type)
        spec = Spec(node, "port", clean(node.port), clean(role))
        spec.tooltip = f"interface port {node.port} ({role})"
    spec.notes = [fit(n, NOTE, 200) for n in spec.notes[:MAX_NOTES]] + (
        ["…"] if len(spec.notes) > MAX_NOTES else []
    )
    _size(spec)
    return spec


def _size(spec: Spec) -> None:
    head = max(text_width(spec.title, TITLE, True), text_width(spec.subtitle, SUB))
    notes = max((text_width(n, NOTE, italic=True) for n in spec.notes), default=0.0)
    if spec.shape == "instance":
        left = max((text_width(p.label, PORT) for p in spec.inputs), default=0.0)
        right = max((text_width(p.label, PORT) for p in spec.outputs), default=0.0)
        rows = max(len(spec.inputs), len(spec.outputs))
        spec.w = max(96.0, head + 16, notes + 16, left + right + 30)
        spec.h = HEADER + NOTE_ROW * len(spec.notes) + ROW * rows + (6 if rows else 0)
    elif spec.shape == "device":
        fields = max((text_width(p.label, PORT) for p, _, _ in spec.rows), default=0.0)
        spec.w = max(96.0, head + 20, notes + 20, fields + 30)
        rows = len(spec.rows)
        spec.h = HEADER + NOTE_ROW * len(spec.notes) + ROW * rows + (6 if rows else 0)
    elif spec.shape in ("constant", "variable"):
        spec.w, spec.h = max(64.0, head + 30), 36.0
    else:
        spec.w, spec.h = max(64.0, head + 34), 36.0


# --------------------------------------------------------------------------------------
# Anchors


def _rows_top(spec: Spec, r: Placed) -> float:
    return r.y + HEADER + NOTE_ROW * len(spec.notes) + 3


def anchor(spec: Spec, r: Placed, root: str | None, side: Side) -> tuple[float, float]:
    """Where a connection meets the node: a port on the box edge (left for a sink,
    right for a source), or the middle of the side for variables, constants and ports."""
    if spec.shape in ("variable", "constant", "port") or root is None:
        if spec.shape == "port":
            return (r.x + 6 if side == "in" else r.x1, r.y + r.h / 2)
        return (r.x if side == "in" else r.x1, r.y + r.h / 2)
    top = _rows_top(spec, r)
    if spec.shape == "device":
        for i, (p, _, _) in enumerate(spec.rows):
            if p.name == root:
                return (r.x if side == "in" else r.x1, top + ROW * i + ROW / 2)
        return (r.x if side == "in" else r.x1, r.y + r.h / 2)
    ports = spec.inputs if side == "in" else spec.outputs
    for i, p in enumerate(ports):
        if p.name == root:
            return (r.x if side == "in" else r.x1, top + ROW * i + ROW / 2)
    # A sink on an output (a bidirectional one is read) or the other way round.
    other = spec.outputs if side == "in" else spec.inputs
    for i, p in enumerate(other):
        if p.name == root:
            return (r.x1 if side == "in" else r.x, top + ROW * i + ROW / 2)
    return (r.x if side == "in" else r.x1, r.y + r.h / 2)


# --------------------------------------------------------------------------------------
# Drawing the nodes


def port_mark(
    x: float, y: float, flow: str | None, bidirectional: bool, known: bool = True
) -> list[Polygon | Rect | Circle]:
    """A port on a box edge: a filled square (discrete), a ring (continuous), a diamond
    (a bidirectional output: read when the execution starts)."""
    s = 3.2
    fill = Stroke(INK, 0.8, fill=INK) if known else Stroke(FAINT, 0.8, fill=PAPER)
    if bidirectional:
        return [Polygon(((x - s, y), (x, y - s), (x + s, y), (x, y + s)), fill)]
    if flow == "continuous":
        return [Circle(x, y, s, Stroke(INK if known else FAINT, 1.2, fill=PAPER))]
    return [Rect(x - s * 0.8, y - s * 0.8, s * 1.6, s * 1.6, fill)]


def _port_mark(x: float, y: float, port: Port) -> list[Polygon | Rect | Circle]:
    return port_mark(x, y, port.flow, port.bidirectional, port.known)


def draw_node(spec: Spec, r: Placed) -> Group:
    node = spec.node
    g = Group("df-node", {"element": node.id, "kind": node.kind}, title=clean(spec.tooltip))
    cx = r.x + r.w / 2
    if spec.shape in ("instance", "device"):
        if spec.shape == "device":
            g.add(Rect(r.x, r.y, r.w, r.h, Stroke(INK, 1.2, fill=FILL_DEVICE), 3))
            g.add(Rect(r.x + 2.5, r.y + 2.5, r.w - 5, r.h - 5, Stroke(INK, 0.6), 2))
        else:
            g.add(Rect(r.x, r.y, r.w, r.h, Stroke(INK, 1.2, fill=FILL_NODE), 3))
        g.add(Text(cx, r.y + 13.5, spec.title, TITLE, "middle", bold=True))
        g.add(Text(cx, r.y + 25, spec.subtitle, SUB, "middle", color=MUTED))
        for i, note in enumerate(spec.notes):
            y = r.y + HEADER + NOTE_ROW * i + 7
            g.add(Text(cx, y, note, NOTE, "middle", italic=True, color=MUTED))
        top = _rows_top(spec, r)
        if spec.inputs or spec.outputs or spec.rows:
            g.add(Line(((r.x + 3, top - 2), (r.x1 - 3, top - 2)), Stroke(FAINT, 0.6)))
        for i, p in enumerate(spec.inputs):
            y = top + ROW * i + ROW / 2
            g.add(*_port_mark(r.x, y, p))
            g.add(Text(r.x + 7, y + 3, p.label, PORT, color=INK if p.known else MUTED))
        for i, p in enumerate(spec.outputs):
            y = top + ROW * i + ROW / 2
            g.add(*_port_mark(r.x1, y, p))
            g.add(Text(r.x1 - 7, y + 3, p.label, PORT, "end", color=INK if p.known else MUTED))
        for i, (p, left, right) in enumerate(spec.rows):
            y = top + ROW * i + ROW / 2
            if left:
                g.add(*_port_mark(r.x, y, p))
            if right:
                g.add(*_port_mark(r.x1, y, p))
            anchor_ = "middle" if left == right else "start" if left else "end"
            x = cx if left == right else r.x + 8 if left else r.x1 - 8
            g.add(Text(x, y + 3, p.label, PORT, anchor_, color=INK if p.known else MUTED))
    elif spec.shape == "variable":
        g.add(Rect(r.x, r.y, r.w, r.h, Stroke(INK, 1.2, fill=PAPER), 9))
        g.add(Line(((r.x + 8, r.y + 4), (r.x + 8, r.y1 - 4)), Stroke(INK, 0.8)))
        g.add(Text(cx + 4, r.y + 15, spec.title, TITLE, "middle", bold=True))
        g.add(Text(cx + 4, r.y + 28, spec.subtitle, SUB, "middle", color=MUTED))
    elif spec.shape == "constant":
        k = 9.0
        pts = (
            (r.x, r.y + r.h / 2),
            (r.x + k, r.y),
            (r.x1 - k, r.y),
            (r.x1, r.y + r.h / 2),
            (r.x1 - k, r.y1),
            (r.x + k, r.y1),
        )
        g.add(Polygon(pts, Stroke(INK, 1.2, fill=FILL_VALUE)))
        g.add(Text(cx, r.y + 15, spec.title, TITLE, "middle", bold=True))
        g.add(Text(cx, r.y + 28, spec.subtitle, SUB, "middle", color=MUTED))
    else:
        k = 10.0
        pts = (
            (r.x, r.y),
            (r.x1 - k, r.y),
            (r.x1, r.y + r.h / 2),
            (r.x1 - k, r.y1),
            (r.x, r.y1),
            (r.x + 6, r.y + r.h / 2),
        )
        g.add(Polygon(pts, Stroke(INK, 1.4, fill=PAPER)))
        g.add(Text(cx, r.y + 15, spec.title, TITLE, "middle", bold=True))
        g.add(Text(cx, r.y + 28, spec.subtitle, SUB, "middle", color=MUTED))
    return g


# --------------------------------------------------------------------------------------
# The view


@dataclass
class _Conn:
    conn: m.Connection
    continuous: bool
    structured: bool
    type_text: str


def _conn_style(ctx: Context, part: Part, c: m.Connection) -> _Conn:
    infos = [ctx.endpoint(part, ep) for ep in (c.source, *c.sinks)]
    typed = [i for i in infos if not isinstance(i, str)]
    continuous = any(i.flow == "continuous" for i in typed)
    t = typed[0].type if typed else None
    return _Conn(c, continuous, _structured(t), ty.format_type(t) if t is not None else "?")


def build(ctx: Context, part: Part) -> ViewDrawing:
    view = part.dataflow
    doc = part.document
    out = ViewDrawing(view.id, "dataflow")
    used = _referenced(part)
    specs = {n.id: spec_of(ctx, part, n, used.get(n.id, {})) for n in view.nodes}
    ids = [n.id for n in view.nodes]
    rects: dict[str, Placed] = {}
    for i in ids:
        box = stored_box(doc, view.id, i, (specs[i].w, specs[i].h))
        if box is not None:
            rects[i] = box
    missing = [i for i in ids if i not in rects]
    if missing:
        edges = [
            (c.source.node, s.node)
            for c in view.connections
            for s in c.sinks
            if c.source.node in missing and s.node in missing
        ]
        auto = layered(
            missing, {i: (specs[i].w, specs[i].h) for i in missing}, edges, "right", 70, 26
        )
        if rects:
            x0 = min(r.x for r in rects.values())
            y1 = max(r.y1 for r in rects.values())
            rects.update(place_below(missing, auto, (x0, y1 + GAP)))
        else:
            rects.update(auto)
        out.auto_placed = missing
    for i in ids:
        out.nodes.append(draw_node(specs[i], rects[i]))
    # Connections are drawn under the nodes: a line that must cross a box hides there.
    _connections(ctx, part, specs, rects, out)
    return out


def _connections(
    ctx: Context, part: Part, specs: dict[str, Spec], rects: dict[str, Placed], out: ViewDrawing
) -> None:
    styled = [_conn_style(ctx, part, c) for c in part.dataflow.connections]

    def end_of(ep: m.Endpoint, side: Side) -> tuple[tuple[float, float], str | None, str]:
        spec = specs[ep.node]
        deep = spec.shape in ("instance", "device")
        root = ep.path[0] if deep and ep.path and isinstance(ep.path[0], str) else None
        rest = list(ep.path[1:]) if deep else list(ep.path)
        return anchor(spec, rects[ep.node], root, side), root, _fmt_path(rest)

    runs = []
    for s in styled:
        c = s.conn
        if c.source.node not in specs:
            continue
        (sx, sy), _, _ = end_of(c.source, "out")
        for sink in c.sinks:
            if sink.node not in specs:
                continue
            (tx, _), _, _ = end_of(sink, "in")
            runs.append((f"{c.id}", sx, tx, sy))
    lanes = channels(runs, LEAD)
    boxes = list(rects.values())
    taken: list[tuple[float, float, float]] = []
    for s in styled:
        c = s.conn
        kinds = ["continuous" if s.continuous else "discrete"]
        if s.structured:
            kinds.append("structured")
        g = Group(
            "df-connection",
            {"element": c.id, "kind": "connection", "flow": " ".join(kinds)},
            title=clean(f"{c.id}: {s.type_text}{' (continuous)' if s.continuous else ''}"),
        )
        out.connections.append(g)
        if c.source.node not in specs:
            continue
        start, _, src_label = end_of(c.source, "out")
        width = THICK if s.structured else THIN
        marker: Marker = "double" if s.continuous else "arrow"
        if src_label:
            g.add(Text(start[0] + 4, start[1] - 3, fit(src_label, 7.5, 60), 7.5, color=MUTED))
        for sink in c.sinks:
            if sink.node not in specs:
                continue
            end, _, dst_label = end_of(sink, "in")
            lane = lanes.get((c.id, round(start[0]), round(end[0])))
            pts = route(
                start,
                end,
                rects[c.source.node],
                rects[sink.node],
                "right",
                lane,
                obstacles=boxes,
                lead=LEAD,
                taken=taken,
            )
            g.add(Line(pts, Stroke(INK, width), marker))
            if dst_label:
                g.add(
                    Text(end[0] - 12, end[1] - 4, fit(dst_label, 7.5, 60), 7.5, "end", color=MUTED)
                )
