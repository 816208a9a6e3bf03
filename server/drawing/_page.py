"""One page per part: a title, the data-flow and the control-flow view in their own
panels (side by side or stacked, whichever fits A4 landscape at the larger scale), the
uses-list as a small table and a legend of the line styles."""

from __future__ import annotations

from blocks import Context, Part

from . import _controlflow, _dataflow
from ._scene import (
    CONTROL,
    FAINT,
    INK,
    MUTED,
    PAPER,
    Group,
    Line,
    Marker,
    Page,
    Rect,
    Stroke,
    Text,
    bounds_of,
    clean,
    fit,
    text_width,
    translate,
)
from ._view import ViewDrawing

MARGIN = 24.0
GAP = 18.0
PANEL_PAD = 16.0
CAPTION = 22.0
TITLE_H = 46.0
# A4 landscape in points, less a 10 mm margin on each side.
A4 = (841.89, 595.28)
PRINT_MARGIN = 28.35

KIND_LABEL = {"program": "program", "function": "function", "device_type": "device type"}


def part_label(part: Part) -> str:
    if part.kind == "program":
        return f"program {part.name}"
    return f"{KIND_LABEL[part.kind]} {part.name}"


def page_title(part: Part, revision: int | None) -> str:
    doc = part.document
    where = doc.name if part.kind == "program" else f"{doc.name} · {part_label(part)}"
    return clean(where + ("" if revision is None else f" · revision {revision}"))


def fit_scale(w: float, h: float) -> float:
    return min((A4[0] - 2 * PRINT_MARGIN) / w, (A4[1] - 2 * PRINT_MARGIN) / h)


_Box = tuple[float, float, float, float]


def _measure(view: ViewDrawing, caption: str) -> tuple[_Box | None, float, float]:
    """The bounds of a view's drawing and the natural size of its panel."""
    box = bounds_of(list(view.groups()))
    x0, y0, x1, y1 = box if box is not None else (0.0, 0.0, 160.0, 40.0)
    cap_w = text_width(caption, 11, True) + text_width(view.view, 8.5) + 30
    return box, max(x1 - x0 + 2 * PANEL_PAD, cap_w), y1 - y0 + 2 * PANEL_PAD + CAPTION


def _panel(view: ViewDrawing, caption: str, box: _Box | None, w: float, h: float) -> Group:
    """The view's groups moved into a w x h panel whose top-left is (0, 0): centred
    across, from the top down."""
    g = Group("view", {"view": view.view, "view-kind": view.kind})
    g.add(Rect(0, 0, w, h, Stroke(FAINT, 0.8, fill=PAPER), 4))
    g.add(Text(10, 15, caption, 11, bold=True))
    g.add(Text(14 + text_width(caption, 11, True), 15, clean(view.view), 8.5, color=MUTED))
    g.add(Line(((0, CAPTION), (w, CAPTION)), Stroke(FAINT, 0.6)))
    if box is None:
        g.add(
            Text(
                w / 2,
                CAPTION + PANEL_PAD + 24,
                "(empty view)",
                9,
                "middle",
                italic=True,
                color=MUTED,
            )
        )
        return g
    x0, y0, x1, _ = box
    dx = (w - (x1 - x0)) / 2 - x0
    dy = CAPTION + PANEL_PAD - y0
    for grp in view.groups():
        g.add(translate(grp, dx, dy))
    return g


def _uses(ctx: Context, part: Part) -> Group | None:
    uses = part.controlflow.uses
    if not uses:
        return None
    nodes = ctx.nodes(part)
    rows = []
    for k, i in enumerate(uses, 1):
        n = nodes.get(i)
        name = getattr(n, "name", None) or i
        dtype = getattr(n, "device_type", "?")
        rows.append((str(k), fit(name, 8.5, 160), fit(dtype, 8.5, 180)))
    head = ("#", "device", "device type")
    widths = [
        max(text_width(r[c], 8.5, c == 0 and r is head) for r in [head, *rows]) + 14
        for c in range(3)
    ]
    row_h = 13.0
    g = Group("uses", {"view": part.controlflow.id})
    g.add(Text(0, 10, "Uses-list (devices initialised in this order)", 9, bold=True))
    top = 16.0
    total_w = sum(widths)
    g.add(Rect(0, top, total_w, row_h * (len(rows) + 1), Stroke(FAINT, 0.7, fill=PAPER)))
    g.add(Rect(0, top, total_w, row_h, Stroke(None, 0, fill="#eceef2")))
    for r_i, row in enumerate([head, *rows]):
        y = top + row_h * r_i + 9.5
        x = 0.0
        for c, cell in enumerate(row):
            g.add(Text(x + 6, y, cell, 8.5, bold=r_i == 0, color=INK if r_i else MUTED))
            x += widths[c]
        if r_i:
            g.add(Line(((0, top + row_h * r_i), (total_w, top + row_h * r_i)), Stroke(FAINT, 0.4)))
    x = 0.0
    for w in widths[:-1]:
        x += w
        g.add(Line(((x, top), (x, top + row_h * (len(rows) + 1))), Stroke(FAINT, 0.4)))
    return g


LEGEND: list[tuple[str, str, float, tuple[float, ...], Marker]] = [
    ("discrete data", INK, 1.1, (), "arrow"),
    ("continuous data", INK, 1.1, (), "double"),
    ("structured data (record, array)", INK, 3.2, (), "arrow"),
    ("control flow: next, on an event", CONTROL, 1.1, (), "open"),
    ("control flow: events of an event source", CONTROL, 1.1, (4.0, 3.0), "open"),
]


PORTS: list[tuple[str, str | None, bool]] = [
    ("discrete port", "discrete", False),
    ("continuous port", "continuous", False),
    ("bidirectional output", "discrete", True),
]


def _legend(note: str | None) -> Group:
    g = Group("legend")
    g.add(Text(0, 10, "Legend", 9, bold=True))
    y = 24.0
    for label, color, width, dash, marker in LEGEND:
        g.add(Line(((0, y - 3), (38, y - 3)), Stroke(color, width, dash), marker))
        g.add(Text(46, y, label, 8.5))
        y += 13
    yp = 24.0
    for label, flow, bidi in PORTS:
        g.add(*_dataflow.port_mark(226, yp - 3, flow, bidi))
        g.add(Text(236, yp, label, 8.5))
        yp += 13
    if note:
        g.add(Text(0, y + 4, note, 8, italic=True, color=MUTED))
    return g


def compose(ctx: Context, part: Part, revision: int | None, shipped: bool = False) -> Page:
    df = _dataflow.build(ctx, part)
    cf = _controlflow.build(ctx, part)
    b1, w1, h1 = _measure(df, "Data flow")
    b2, w2, h2 = _measure(cf, "Control flow")
    auto = len(df.auto_placed) + len(cf.auto_placed)
    note = (
        f"{auto} element{'s' if auto != 1 else ''} without a stored box placed automatically"
        if auto
        else None
    )
    footer = [g for g in (_uses(ctx, part), _legend(note)) if g is not None]
    sizes = []
    for g in footer:
        b = g.bounds() or (0, 0, 0, 0)
        sizes.append((b[2], b[3]))
    foot_w = sum(w for w, _ in sizes) + GAP * 2 * max(0, len(sizes) - 1)
    foot_h = max((h for _, h in sizes), default=0.0)

    title = page_title(part, revision)
    side_w = max(w1 + GAP + w2, foot_w)
    side_h = TITLE_H + max(h1, h2) + GAP + foot_h
    stack_w = max(w1, w2, foot_w)
    stack_h = TITLE_H + h1 + GAP + h2 + GAP + foot_h
    side = fit_scale(side_w + 2 * MARGIN, side_h + 2 * MARGIN) >= fit_scale(
        stack_w + 2 * MARGIN, stack_h + 2 * MARGIN
    )

    root = Group("page", {"part": part.key, "arrangement": "side-by-side" if side else "stacked"})
    width = (side_w if side else stack_w) + 2 * MARGIN
    t = Group("title")
    t.add(Text(MARGIN, MARGIN + 16, fit(title, 16, width - 2 * MARGIN - 120, True), 16, bold=True))
    desc = (part.decl.doc if part.decl is not None else part.document.doc) or ""
    sub = (
        "program"
        if part.kind == "program"
        else f"{KIND_LABEL[part.kind]} of {part.document.kind} {part.document.name}"
    )
    if shipped:
        sub += " (shipped with Dualflow)"
    if desc:
        sub += " — " + desc
    t.add(Text(MARGIN, MARGIN + 31, fit(sub, 9, width - 2 * MARGIN), 9, color=MUTED))
    root.add(t)

    top = MARGIN + TITLE_H
    if side:
        h = max(h1, h2)
        root.add(translate(_panel(df, "Data flow", b1, w1, h), MARGIN, top))
        root.add(translate(_panel(cf, "Control flow", b2, w2, h), MARGIN + w1 + GAP, top))
        y = top + h + GAP
    else:
        w = max(w1, w2)
        root.add(translate(_panel(df, "Data flow", b1, w, h1), MARGIN, top))
        root.add(translate(_panel(cf, "Control flow", b2, w, h2), MARGIN, top + h1 + GAP))
        y = top + h1 + GAP + h2 + GAP
    x = MARGIN
    for g, (w, _) in zip(footer, sizes, strict=True):
        root.add(translate(g, x, y))
        x += w + 2 * GAP
    height = y + foot_h + MARGIN
    return Page(width, height, title, root, part.key)
