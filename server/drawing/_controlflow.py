"""The control-flow view of a part as drawn elements (docs/language.md §8).

Control flows downwards. Nodes by kind: `start` a filled circle; `action` a rounded box
naming its instance(s) and their functions; `case` and `wait` hexagons (the wait with an
hourglass); `parallel` a frame holding one dashed lane per path with that path's nodes;
`source` a clock (a timer, with its period) or a flash (an interrupt, with its
condition); `terminal` a bullseye with its event; `end` a crossed circle; `body` a box
with double side bars. Out-ports sit on the bottom edge in their order (the node's
events, then its external events, hollow); each control-flow connection is an open-headed
arrow from its out-port to the top of the node it runs next, labelled with the event
(a case branch and a wait condition with their condition). An event source's arrow is
dashed: those are events created by the source, not the end of an execution.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

from blocks import Context, Part, out_ports
from blocks import model as m

from ._layout import Placed, layered
from ._scene import (
    CONTROL,
    FAINT,
    FILL_FRAME,
    FILL_NODE,
    INK,
    MUTED,
    PAPER,
    Circle,
    Group,
    Line,
    Polygon,
    Rect,
    Stroke,
    Text,
    clean,
    fit,
    text_width,
)
from ._view import GAP, ViewDrawing, channels, route, stored_box, union

TITLE = 10.0
SUB = 8.5
LABEL = 7.5
LABEL_MAX = 110.0
# Parallel frames: header, padding, lanes.
HEAD = 20.0
PAD = 8.0
LANE_HEAD = 16.0
LANE_PAD = 10.0
LANE_GAP = 8.0
LAYER_GAP = 36.0
NODE_GAP = 30.0


@dataclass
class Slot:
    port: str
    label: str
    role: str
    known: bool = True


@dataclass
class Spec:
    node: m.ControlFlowNode
    lines: list[str] = field(default_factory=list)
    sub: str = ""
    slots: list[Slot] = field(default_factory=list)
    w: float = 0.0
    h: float = 0.0
    tooltip: str = ""


def _trigger_text(node: m.SourceNode) -> str:
    t = node.trigger
    if isinstance(t, m.TimerTrigger):
        phase = "" if t.phase.strip() in ("0", "0.0", "") else f", phase {t.phase}"
        return f"timer({t.period}{phase})"
    return f"interrupt({t.condition})"


def _slot_label(node: m.ControlFlowNode, port: str, sources: dict[str, m.SourceNode]) -> str:
    if isinstance(node, m.CaseNode):
        if port == "else":
            return "else"
        b = next((b for b in node.branches if b.id == port), None)
        return f"[{b.condition}]" if b is not None else port
    if isinstance(node, m.WaitNode):
        c = next((c for c in node.conditions if c.id == port), None)
        if c is None:
            return port
        if c.source is not None:
            src = sources.get(c.source)
            return f"on {_trigger_text(src)}" if src is not None else f"on {c.source}"
        return f"[{c.condition or ''}]"
    return port


def spec_of(
    ctx: Context, part: Part, node: m.ControlFlowNode, sources: dict[str, m.SourceNode]
) -> Spec:
    spec = Spec(node)
    ports = out_ports(ctx, part, node)
    connected = [c.source.port for c in part.controlflow.connections if c.source.node == node.id]
    if ports is None:
        # An action whose instance or function does not resolve: the ports its
        # connections name, and its external events.
        names = list(dict.fromkeys(connected))
        ports_named = [(p, "event") for p in names]
        if isinstance(node, m.ActionNode):
            ports_named += [(e.name, "external") for e in node.external if e.name not in names]
    else:
        ports_named = [(p.name, str(p.role)) for p in ports]
    for name, role in ports_named:
        label = fit(_slot_label(node, name, sources), LABEL, LABEL_MAX)
        spec.slots.append(Slot(name, label, role))
    have = {s.port for s in spec.slots}
    for name in dict.fromkeys(connected):
        if name not in have:
            spec.slots.append(Slot(name, fit(name, LABEL, LABEL_MAX) + " ?", "event", False))
    nodes = ctx.nodes(part)
    if isinstance(node, m.ActionNode):
        insts = [nodes.get(i) for i in node.instances]
        spec.lines = [
            clean(getattr(n, "name", None) or i) for n, i in zip(insts, node.instances, strict=True)
        ]
        fns = [getattr(n, "function", "?") for n in insts]
        spec.sub = clean(", ".join(dict.fromkeys(fns))) if fns else ""
        if not spec.lines:
            spec.lines = ["(no instance)"]
        spec.tooltip = "action " + " + ".join(spec.lines)
    elif isinstance(node, m.CaseNode):
        spec.lines = ["case"]
    elif isinstance(node, m.WaitNode):
        spec.lines = ["wait"]
    elif isinstance(node, m.SourceNode):
        spec.lines = [fit(_trigger_text(node), SUB, 160)]
        spec.tooltip = clean(_trigger_text(node))
    elif isinstance(node, m.TerminalNode):
        spec.lines = [clean(node.event)]
        spec.tooltip = f"terminal {node.event}"
    elif isinstance(node, m.BodyNode):
        spec.lines = ["body"]
    elif isinstance(node, m.ParallelNode):
        spec.lines = [f"parallel · join {node.join}"]
    spec.tooltip = spec.tooltip or node.kind
    _size(spec)
    return spec


def _slots_width(spec: Spec) -> float:
    return sum(text_width(s.label, LABEL) + 12 for s in spec.slots)


def _single(spec: Spec) -> float:
    """A lone out-port sits in the middle with its label to the right of it."""
    if len(spec.slots) != 1:
        return 0.0
    return 2 * (text_width(spec.slots[0].label, LABEL) + 8)


def _size(spec: Spec) -> None:
    n = spec.node
    text = max((text_width(t, TITLE, True) for t in spec.lines), default=0.0)
    if isinstance(n, m.StartNode):
        spec.w = spec.h = 16.0
    elif isinstance(n, m.EndNode):
        spec.w = spec.h = 18.0
    elif isinstance(n, m.TerminalNode):
        spec.w, spec.h = max(20.0, text_width(spec.lines[0], SUB) + 4), 32.0
    elif isinstance(n, m.SourceNode):
        spec.w, spec.h = max(24.0, text_width(spec.lines[0], SUB) + 4), 38.0
    elif isinstance(n, m.BodyNode):
        spec.w, spec.h = 80.0, 28.0
    elif isinstance(n, m.CaseNode | m.WaitNode):
        spec.w, spec.h = max(72.0, text + 40, _slots_width(spec) + 24, _single(spec)), 32.0
    elif isinstance(n, m.ActionNode):
        sub = text_width(spec.sub, SUB)
        spec.w = max(84.0, text + 24, sub + 24, _slots_width(spec) + 12, _single(spec))
        spec.h = 14.0 + 13.0 * len(spec.lines) + (11.0 if spec.sub else 0.0)
    else:  # parallel: sized by its paths
        spec.w, spec.h = max(120.0, text + 2 * PAD), HEAD + 30.0


def slot_positions(spec: Spec, r: Placed) -> list[float]:
    """The x of each out-port on the bottom edge."""
    n = len(spec.slots)
    if n == 0:
        return []
    if n == 1:
        return [r.x + r.w / 2]
    widths = [text_width(s.label, LABEL) + 12 for s in spec.slots]
    total = sum(widths)
    if total + 8 > r.w:
        return [r.x + r.w * (i + 1) / (n + 1) for i in range(n)]
    x = r.x + (r.w - total) / 2
    out = []
    for w in widths:
        out.append(x + 6)
        x += w
    return out


# --------------------------------------------------------------------------------------
# Layout: stored boxes, and the fallback for what has none


@dataclass
class _Tree:
    """The scopes of a view: the view (None) and each parallel path."""

    nodes: dict[str, m.ControlFlowNode]
    order: list[str]
    scope: dict[str, str | None]  # node -> effective scope (None when unknown or cyclic)
    owner: dict[str, m.ParallelNode]  # path id -> its parallel node

    def members(self, scope: str | None) -> list[str]:
        return [i for i in self.order if self.scope[i] == scope]

    def descendants(self, node: str) -> list[str]:
        n = self.nodes[node]
        out: list[str] = []
        if isinstance(n, m.ParallelNode):
            for p in n.paths:
                for k in self.members(p.id):
                    out.append(k)
                    out.extend(self.descendants(k))
        return out


def _tree(view: m.ControlFlowView) -> _Tree:
    nodes = {n.id: n for n in view.nodes}
    owner: dict[str, m.ParallelNode] = {}
    for n in view.nodes:
        if isinstance(n, m.ParallelNode):
            for p in n.paths:
                owner.setdefault(p.id, n)
    scope: dict[str, str | None] = {}
    for n in view.nodes:
        s = n.scope if n.scope in owner else None
        # A parallel block inside one of its own paths (directly or not) is drawn at the
        # top: the checker reports it.
        seen = {n.id}
        up = s
        while up is not None:
            par = owner[up]
            if par.id in seen:
                s = None
                break
            seen.add(par.id)
            up = par.scope if par.scope in owner else None
        scope[n.id] = s
    return _Tree(nodes, [n.id for n in view.nodes], scope, owner)


def _edges(view: m.ControlFlowView, members: list[str]) -> list[tuple[str, str]]:
    inside = set(members)
    return [
        (c.source.node, c.target)
        for c in view.connections
        if c.source.node in inside and c.target in inside
    ]


class _Auto:
    """The fallback layout of a whole view: scopes laid out top-down, each parallel
    block's paths side by side in its frame."""

    def __init__(self, view: m.ControlFlowView, tree: _Tree, specs: dict[str, Spec]) -> None:
        self.view = view
        self.tree = tree
        self.specs = specs
        _, self.rects, self.lanes = self._scope(None, set())

    def _scope(
        self, scope: str | None, stack: set[str]
    ) -> tuple[tuple[float, float], dict[str, Placed], dict[str, Placed]]:
        members = self.tree.members(scope)
        sizes: dict[str, tuple[float, float]] = {}
        inner: dict[str, tuple[dict[str, Placed], dict[str, Placed]]] = {}
        for i in members:
            n = self.tree.nodes[i]
            if isinstance(n, m.ParallelNode) and i not in stack:
                size, rel, lanes = self._parallel(n, stack | {i})
                sizes[i] = size
                inner[i] = (rel, lanes)
            else:
                sizes[i] = (self.specs[i].w, self.specs[i].h)
        pos = layered(members, sizes, _edges(self.view, members), "down", LAYER_GAP, NODE_GAP)
        rects: dict[str, Placed] = dict(pos)
        lanes: dict[str, Placed] = {}
        for i, (rel, rel_lanes) in inner.items():
            ox, oy = pos[i].x, pos[i].y
            for k, r in rel.items():
                rects[k] = Placed(r.x + ox, r.y + oy, r.w, r.h)
            for k, r in rel_lanes.items():
                lanes[k] = Placed(r.x + ox, r.y + oy, r.w, r.h)
        box = union(pos.values())
        return ((box.x1, box.y1) if box else (0.0, 0.0)), rects, lanes

    def _parallel(
        self, par: m.ParallelNode, stack: set[str]
    ) -> tuple[tuple[float, float], dict[str, Placed], dict[str, Placed]]:
        x = PAD
        rects: dict[str, Placed] = {}
        lanes: dict[str, Placed] = {}
        laid = []
        for p in par.paths:
            (w, h), rel, rel_lanes = self._scope(p.id, stack)
            label = text_width(clean(p.name or p.id), LABEL, True) + 2 * LANE_PAD
            lane_w = max(w + 2 * LANE_PAD, label, 60.0)
            laid.append((p, x, lane_w, w, h, rel, rel_lanes))
            x += lane_w + LANE_GAP
        lane_h = max((h for *_, h, _, _ in laid), default=0.0) + LANE_HEAD + LANE_PAD
        for p, lx, lane_w, w, _h, rel, rel_lanes in laid:
            ox, oy = lx + (lane_w - w) / 2, HEAD + LANE_HEAD
            for k, r in rel.items():
                rects[k] = Placed(r.x + ox, r.y + oy, r.w, r.h)
            for k, r in rel_lanes.items():
                lanes[k] = Placed(r.x + ox, r.y + oy, r.w, r.h)
            lanes[p.id] = Placed(lx, HEAD, lane_w, lane_h)
        spec = self.specs[par.id]
        width = max(spec.w, x - LANE_GAP + PAD if laid else spec.w)
        height = HEAD + (lane_h if laid else 30.0) + PAD
        return (width, height), rects, lanes


class _Merge:
    """Stored boxes where there are some; what has none is placed by the fallback layout
    below the stored content of its scope, and parallel frames grow round their paths."""

    def __init__(
        self,
        doc: m.Document,
        view: m.ControlFlowView,
        tree: _Tree,
        specs: dict[str, Spec],
        auto: _Auto,
    ) -> None:
        self.doc = doc
        self.view = view
        self.tree = tree
        self.specs = specs
        self.auto = auto
        self.rects: dict[str, Placed] = {}
        self.lanes: dict[str, Placed] = {}
        self.auto_placed: list[str] = []
        self._finish(None, set())

    def _stored(self, i: str) -> Placed | None:
        s = self.specs[i]
        return stored_box(self.doc, self.view.id, i, (s.w, s.h))

    def _move(self, node: str, dx: float, dy: float) -> None:
        """Put a node and everything inside it at its fallback position moved by dx, dy."""
        for k in [node, *self.tree.descendants(node)]:
            r = self.auto.rects[k]
            self.rects[k] = Placed(r.x + dx, r.y + dy, r.w, r.h)
            self.auto_placed.append(k)
            n = self.tree.nodes[k]
            if isinstance(n, m.ParallelNode):
                for p in n.paths:
                    lane = self.auto.lanes.get(p.id)
                    if lane is not None:
                        self.lanes[p.id] = Placed(lane.x + dx, lane.y + dy, lane.w, lane.h)

    def _finish(self, owner: m.ParallelNode | None, stack: set[str]) -> Placed | None:
        scopes: list[str | None] = [None] if owner is None else [p.id for p in owner.paths]
        placed: dict[str, Placed] = {}
        loose: dict[str | None, list[str]] = {}
        for scope in scopes:
            for i in self.tree.members(scope):
                n = self.tree.nodes[i]
                if isinstance(n, m.ParallelNode) and i not in stack:
                    frame = self._finish(n, stack | {i})
                else:
                    frame = self._stored(i)
                    if frame is not None:
                        self.rects[i] = frame
                if frame is not None:
                    placed[i] = frame
                else:
                    loose.setdefault(scope, []).append(i)
        content = union(placed.values())
        own = self._stored(owner.id) if owner is not None else None
        if content is not None:
            anchor = (content.x, content.y1 + GAP)
        elif own is not None:
            anchor = (own.x + PAD + LANE_PAD, own.y + HEAD + LANE_HEAD)
        else:
            return None  # wholly unplaced: the enclosing scope moves it as one piece
        x = anchor[0]
        for scope in scopes:
            group = loose.get(scope, [])
            if not group:
                continue
            # The loose nodes of a scope are laid out among themselves (an unplaced
            # parallel block keeps its fallback inside) and put below the stored
            # content, under the scope's own stored nodes, right of the groups before.
            mine = [placed[i] for i in self.tree.members(scope) if i in placed]
            sizes = {g: (self.auto.rects[g].w, self.auto.rects[g].h) for g in group}
            pos = layered(group, sizes, _edges(self.view, group), "down", LAYER_GAP, NODE_GAP)
            gx = max(x, min((r.x for r in mine), default=x))
            for g in group:
                dx = gx + pos[g].x - self.auto.rects[g].x
                dy = anchor[1] + pos[g].y - self.auto.rects[g].y
                self._move(g, dx, dy)
            box = union([*mine, *(self.rects[g] for g in group)])
            x = (box.x1 if box else x) + GAP + 2 * LANE_PAD
        if owner is None:
            return None
        # The frame: one lane round each path's nodes, the frame round the lanes.
        lanes: list[Placed] = []
        empty: list[str] = []
        for p in owner.paths:
            inside = [
                self.rects[k]
                for i in self.tree.members(p.id)
                for k in [i, *self.tree.descendants(i)]
                if k in self.rects
            ]
            box = union(inside)
            if box is None:
                empty.append(p.id)
                continue
            lane = Placed(
                box.x - LANE_PAD,
                box.y - LANE_HEAD,
                box.w + 2 * LANE_PAD,
                box.h + LANE_HEAD + LANE_PAD,
            )
            self.lanes[p.id] = lane
            lanes.append(lane)
        around = union(lanes) or own or Placed(anchor[0], anchor[1], 60.0, 40.0)
        for pid in empty:
            lane = Placed(around.x1 + LANE_GAP, around.y, 60.0, max(around.h, 40.0))
            self.lanes[pid] = lane
            lanes.append(lane)
            around = union([around, lane]) or around
        frame = Placed(around.x - PAD, around.y - HEAD, around.w + 2 * PAD, around.h + HEAD + PAD)
        if own is not None:
            frame = union([frame, own]) or frame
        self.rects[owner.id] = frame
        return frame


# --------------------------------------------------------------------------------------
# Drawing


def _depth(tree: _Tree, i: str) -> int:
    d = 0
    s = tree.scope[i]
    while s is not None:
        d += 1
        s = tree.scope[tree.owner[s].id]
    return d


def _hexagon(r: Placed) -> tuple[tuple[float, float], ...]:
    k = min(12.0, r.w / 4)
    mid = r.y + r.h / 2
    return (
        (r.x, mid),
        (r.x + k, r.y),
        (r.x1 - k, r.y),
        (r.x1, mid),
        (r.x1 - k, r.y1),
        (r.x + k, r.y1),
    )


def _shape(spec: Spec, r: Placed) -> Iterator[Rect | Circle | Polygon | Line | Text]:
    n = spec.node
    cx = r.x + r.w / 2
    if isinstance(n, m.StartNode):
        yield Circle(cx, r.y + r.h / 2, r.w / 2, Stroke(INK, 1, fill=INK))
    elif isinstance(n, m.EndNode):
        c, rad = (cx, r.y + r.h / 2), r.w / 2
        yield Circle(c[0], c[1], rad, Stroke(INK, 1.3, fill=PAPER))
        d = rad * 0.62
        yield Line(((c[0] - d, c[1] - d), (c[0] + d, c[1] + d)), Stroke(INK, 1.3))
        yield Line(((c[0] - d, c[1] + d), (c[0] + d, c[1] - d)), Stroke(INK, 1.3))
    elif isinstance(n, m.TerminalNode):
        cy = r.y + 10
        yield Circle(cx, cy, 9.5, Stroke(INK, 1.3, fill=PAPER))
        yield Circle(cx, cy, 5.5, Stroke(INK, 0.5, fill=INK))
        yield Text(cx, r.y + 30, spec.lines[0], SUB, "middle", bold=True)
    elif isinstance(n, m.SourceNode):
        cy = r.y + 12
        yield Circle(cx, cy, 11, Stroke(CONTROL, 1.3, fill=PAPER))
        if isinstance(n.trigger, m.TimerTrigger):
            yield Line(((cx, cy - 7), (cx, cy), (cx + 5, cy + 3)), Stroke(CONTROL, 1.3))
            for a, b in ((0, -11), (11, 0), (0, 11), (-11, 0)):
                yield Line(((cx + a * 0.8, cy + b * 0.8), (cx + a, cy + b)), Stroke(CONTROL, 1))
        else:
            flash = ((cx + 2, cy - 8), (cx - 4, cy + 1), (cx + 1, cy + 1), (cx - 2, cy + 8))
            yield Line(flash, Stroke(CONTROL, 1.4))
        yield Text(cx, r.y + 34, spec.lines[0], SUB, "middle", color=CONTROL)
    elif isinstance(n, m.BodyNode):
        yield Rect(r.x, r.y, r.w, r.h, Stroke(INK, 1.2, fill=FILL_NODE))
        for x in (r.x + 6, r.x1 - 6):
            yield Line(((x, r.y), (x, r.y1)), Stroke(INK, 0.9))
        yield Text(cx, r.y + r.h / 2 + 3.5, "body", TITLE, "middle", bold=True)
    elif isinstance(n, m.CaseNode | m.WaitNode):
        yield Polygon(_hexagon(r), Stroke(INK, 1.2, fill=FILL_NODE))
        ty_ = r.y + r.h / 2 + 3.5
        if isinstance(n, m.WaitNode):
            hx, hy = cx - 20, r.y + r.h / 2
            yield Polygon(
                (
                    (hx - 4, hy - 6),
                    (hx + 4, hy - 6),
                    (hx, hy),
                    (hx + 4, hy + 6),
                    (hx - 4, hy + 6),
                    (hx, hy),
                ),
                Stroke(INK, 0.9),
            )
            yield Text(cx + 5, ty_, spec.lines[0], TITLE, "middle", bold=True)
        else:
            yield Text(cx, ty_, spec.lines[0], TITLE, "middle", bold=True)
    elif isinstance(n, m.ActionNode):
        yield Rect(r.x, r.y, r.w, r.h, Stroke(INK, 1.2, fill=FILL_NODE), 8)
        for k, line in enumerate(spec.lines):
            yield Text(cx, r.y + 15 + 13 * k, line, TITLE, "middle", bold=True)
        if spec.sub:
            yield Text(
                cx, r.y + 15 + 13 * len(spec.lines) - 1, spec.sub, SUB, "middle", color=MUTED
            )


def _port_mark(x: float, y: float, slot: Slot) -> Rect | Polygon:
    s = 3.0
    if slot.role == "external":
        return Polygon(
            ((x - s, y), (x, y - s), (x + s, y), (x, y + s)), Stroke(CONTROL, 0.9, fill=PAPER)
        )
    color = CONTROL if slot.known else FAINT
    return Rect(x - s * 0.8, y - s * 0.8, s * 1.6, s * 1.6, Stroke(color, 0.6, fill=color))


def _draw_parallel(spec: Spec, r: Placed, par: m.ParallelNode, lanes: dict[str, Placed]) -> Group:
    g = Group(
        "cf-node", {"element": par.id, "kind": "parallel"}, title=f"parallel, join {par.join}"
    )
    g.add(Rect(r.x, r.y, r.w, r.h, Stroke(INK, 1.4, fill=FILL_FRAME), 4))
    g.add(Line(((r.x, r.y + HEAD - 4), (r.x1, r.y + HEAD - 4)), Stroke(INK, 0.7)))
    g.add(Text(r.x + 6, r.y + 12, spec.lines[0], SUB, bold=True))
    for p in par.paths:
        lane = lanes.get(p.id)
        if lane is None:
            continue
        lg = Group("cf-path", {"path": p.id})
        lg.add(Rect(lane.x, lane.y, lane.w, lane.h, Stroke(MUTED, 0.8, (4.0, 3.0)), 3))
        lg.add(
            Text(
                lane.x + 5,
                lane.y + 11,
                fit(p.name or p.id, LABEL, lane.w - 10),
                LABEL,
                bold=True,
                color=MUTED,
            )
        )
        g.add(lg)
    return g


def build(ctx: Context, part: Part) -> ViewDrawing:
    view = part.controlflow
    out = ViewDrawing(view.id, "controlflow")
    sources = {n.id: n for n in view.nodes if isinstance(n, m.SourceNode)}
    specs = {n.id: spec_of(ctx, part, n, sources) for n in view.nodes}
    tree = _tree(view)
    auto = _Auto(view, tree, specs)
    stored = part.document.layout.get(view.id, {})
    if any(n.id in stored for n in view.nodes):
        merged = _Merge(part.document, view, tree, specs, auto)
        rects, lanes = merged.rects, merged.lanes
        out.auto_placed = merged.auto_placed
    else:
        rects, lanes = auto.rects, auto.lanes
        out.auto_placed = list(tree.order)
    _place_rest(tree, auto, rects, out)
    frames = sorted(
        (i for i in tree.order if isinstance(tree.nodes[i], m.ParallelNode)),
        key=lambda i: (_depth(tree, i), tree.order.index(i)),
    )
    connected = {(c.source.node, c.source.port) for c in view.connections}
    for i in frames:
        par = tree.nodes[i]
        assert isinstance(par, m.ParallelNode)
        g = _draw_parallel(specs[i], rects[i], par, lanes)
        _add_ports(g, specs[i], rects[i], connected)
        out.frames.append(g)
    for i in tree.order:
        n = tree.nodes[i]
        if isinstance(n, m.ParallelNode):
            continue
        spec, r = specs[i], rects[i]
        attrs = {"element": i, "kind": n.kind}
        if tree.scope[i] is not None:
            attrs["scope"] = str(tree.scope[i])
        g = Group("cf-node", attrs, title=clean(spec.tooltip))
        g.add(*_shape(spec, r))
        _add_ports(g, spec, r, connected)
        out.nodes.append(g)
    _connections(view, specs, rects, out)
    return out


def _place_rest(tree: _Tree, auto: _Auto, rects: dict[str, Placed], out: ViewDrawing) -> None:
    """Whatever the merge left without a position (a document whose scopes cannot be
    resolved) at its fallback position, below everything else."""
    rest = [i for i in tree.order if i not in rects]
    if not rest:
        return
    box = union(rects.values())
    dy = (box.y1 + GAP if box else 0.0) - min(auto.rects[i].y for i in rest)
    for i in rest:
        r = auto.rects[i]
        rects[i] = Placed(r.x, r.y + dy, r.w, r.h)
        out.auto_placed.append(i)


def _add_ports(g: Group, spec: Spec, r: Placed, connected: set[tuple[str, str]]) -> None:
    if isinstance(spec.node, m.StartNode | m.SourceNode | m.BodyNode):
        return  # one way out, drawn by its connection
    for x, slot in zip(slot_positions(spec, r), spec.slots, strict=True):
        g.add(_port_mark(x, r.y1, slot))
        if (spec.node.id, slot.port) not in connected:
            g.add(
                Text(
                    x + 3, r.y1 + 10, slot.label, LABEL, color=FAINT, italic=slot.role == "external"
                )
            )


def _connections(
    view: m.ControlFlowView, specs: dict[str, Spec], rects: dict[str, Placed], out: ViewDrawing
) -> None:
    def start_of(c: m.FlowConnection) -> tuple[float, float] | None:
        spec = specs.get(c.source.node)
        if spec is None:
            return None
        r = rects[c.source.node]
        for x, slot in zip(slot_positions(spec, r), spec.slots, strict=True):
            if slot.port == c.source.port:
                return (x, r.y1)
        return (r.x + r.w / 2, r.y1)

    runs = []
    for c in view.connections:
        s = start_of(c)
        if s is None or c.target not in rects:
            continue
        runs.append((f"{c.source.node}/{c.source.port}", s[1], rects[c.target].y, s[0]))
    lanes = channels(runs)
    obstacles = [r for i, r in rects.items() if not isinstance(specs[i].node, m.ParallelNode)]
    taken: list[tuple[float, float, float]] = []
    for c in view.connections:
        src = specs.get(c.source.node)
        g = Group("cf-connection", {"element": c.id, "kind": "flow", "port": c.source.port})
        out.connections.append(g)
        s = start_of(c)
        if src is None or s is None or c.target not in rects:
            continue
        slot = next((sl for sl in src.slots if sl.port == c.source.port), None)
        label = slot.label if slot is not None else c.source.port
        g.title = clean(f"{c.source.port} → {c.target}")
        t = rects[c.target]
        end = (t.x + t.w / 2, t.y)
        key = f"{c.source.node}/{c.source.port}"
        lane = lanes.get((key, round(s[1]), round(end[1])))
        pts = route(s, end, rects[c.source.node], t, "down", lane, obstacles=obstacles, taken=taken)
        from_source = isinstance(src.node, m.SourceNode)
        dash = (4.0, 3.0) if from_source else ()
        g.attrs["event"] = "source" if from_source else "termination"
        g.add(Line(pts, Stroke(CONTROL, 1.1, dash), "open"))
        if not isinstance(src.node, m.StartNode | m.SourceNode | m.BodyNode):
            italic = slot is not None and slot.role == "external"
            g.add(Text(s[0] + 3, s[1] + 10, label, LABEL, color=CONTROL, italic=italic))
