"""The display list both renderers draw: a few primitives in page coordinates (y down,
one unit = one layout pixel = one PostScript point before the PDF scales the page to A4),
grouped per drawn element. The SVG and the PDF are two translations of the same list, so
they cannot disagree.

Text is measured with the Helvetica metrics (reportlab's AFM tables), the font both
renderers ask for; user text is cleaned here (characters XML cannot carry become U+FFFD)
and escaped by each renderer for its own format.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Literal

from reportlab.pdfbase.pdfmetrics import stringWidth

Point = tuple[float, float]
Anchor = Literal["start", "middle", "end"]
Marker = Literal["arrow", "double", "open"]

FONT = "Helvetica"
FONT_BOLD = "Helvetica-Bold"
FONT_ITALIC = "Helvetica-Oblique"

# Colours: dark enough to print in grey, distinct on screen.
INK = "#1a1a1a"
MUTED = "#6b6b6b"
FAINT = "#a8a8a8"
CONTROL = "#1f4e9c"
PAPER = "#ffffff"
FILL_NODE = "#f4f6f9"
FILL_DEVICE = "#eef5ec"
FILL_VALUE = "#fdf7e8"
FILL_FRAME = "#fbfbfd"

# XML 1.0 allows tab, newline, carriage return and most of the BMP outside surrogates.
_NOT_XML = re.compile("[^\t\n\r\u0020-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def clean(text: str) -> str:
    """User text as it may be drawn: one line, no characters XML cannot carry."""
    return _NOT_XML.sub("\ufffd", text).replace("\r", " ").replace("\n", " ").replace("\t", " ")


def font_of(bold: bool, italic: bool) -> str:
    return FONT_BOLD if bold else FONT_ITALIC if italic else FONT


def text_width(text: str, size: float, bold: bool = False, italic: bool = False) -> float:
    return float(stringWidth(text, font_of(bold, italic), size))


def fit(text: str, size: float, width: float, bold: bool = False) -> str:
    """`text`, cut with an ellipsis so that it is at most `width` wide."""
    text = clean(text)
    if text_width(text, size, bold) <= width:
        return text
    # the longest prefix that fits with the ellipsis (widths only grow with the prefix):
    # a binary search, so a megabyte of text costs a few measures, not a million
    lo, hi = 0, len(text)  # prefix lo fits (or is empty), prefix hi does not
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if text_width(text[:mid] + "…", size, bold) > width:
            hi = mid
        else:
            lo = mid
    return text[:lo] + "…"


# --------------------------------------------------------------------------------------
# Primitives


@dataclass(frozen=True)
class Stroke:
    color: str | None = INK
    width: float = 1.0
    dash: tuple[float, ...] = ()
    fill: str | None = None


@dataclass(frozen=True)
class Rect:
    x: float
    y: float
    w: float
    h: float
    stroke: Stroke = Stroke()
    rx: float = 0.0


@dataclass(frozen=True)
class Circle:
    cx: float
    cy: float
    r: float
    stroke: Stroke = Stroke()


@dataclass(frozen=True)
class Polygon:
    points: tuple[Point, ...]
    stroke: Stroke = Stroke()


@dataclass(frozen=True)
class Line:
    """An open polyline, optionally ending in an arrow head (`marker`) at its last point."""

    points: tuple[Point, ...]
    stroke: Stroke = Stroke()
    marker: Marker | None = None


@dataclass(frozen=True)
class Text:
    """One line of text; `y` is the baseline."""

    x: float
    y: float
    text: str
    size: float = 9.0
    anchor: Anchor = "start"
    bold: bool = False
    italic: bool = False
    color: str = INK


Primitive = Rect | Circle | Polygon | Line | Text


@dataclass
class Group:
    """The drawing of one element (a node, a connection) or of a part of the page.
    `attrs` become `data-*` attributes in the SVG (`data-element`, `data-kind`, …);
    `title` is a tooltip."""

    role: str
    attrs: dict[str, str] = field(default_factory=dict)
    items: list[Primitive | Group] = field(default_factory=list)
    title: str | None = None

    def add(self, *items: Primitive | Group) -> None:
        self.items.extend(items)

    def bounds(self) -> tuple[float, float, float, float] | None:
        return bounds_of(self.items)

    def walk(self) -> list[Group]:
        out = [self]
        for it in self.items:
            if isinstance(it, Group):
                out.extend(it.walk())
        return out


@dataclass
class Page:
    """One drawn part: the whole page in natural size."""

    width: float
    height: float
    title: str
    root: Group
    part: str = "program"  # the part's key


# --------------------------------------------------------------------------------------
# Geometry helpers


def bounds_of(items: list[Primitive | Group]) -> tuple[float, float, float, float] | None:
    """(x0, y0, x1, y1) of everything drawn, or None for nothing."""
    box: list[float] | None = None

    def grow(x0: float, y0: float, x1: float, y1: float) -> None:
        nonlocal box
        if box is None:
            box = [x0, y0, x1, y1]
        else:
            box = [min(box[0], x0), min(box[1], y0), max(box[2], x1), max(box[3], y1)]

    for it in items:
        if isinstance(it, Group):
            b = it.bounds()
            if b is not None:
                grow(*b)
        elif isinstance(it, Rect):
            grow(it.x, it.y, it.x + it.w, it.y + it.h)
        elif isinstance(it, Circle):
            grow(it.cx - it.r, it.cy - it.r, it.cx + it.r, it.cy + it.r)
        elif isinstance(it, Polygon | Line):
            xs = [p[0] for p in it.points]
            ys = [p[1] for p in it.points]
            if xs:
                pad = ARROW_WIDTH / 2 if isinstance(it, Line) and it.marker else 0.0
                grow(min(xs) - pad, min(ys) - pad, max(xs) + pad, max(ys) + pad)
        else:
            w = text_width(it.text, it.size, it.bold, it.italic)
            x0 = it.x - (w if it.anchor == "end" else w / 2 if it.anchor == "middle" else 0)
            grow(x0, it.y - it.size, x0 + w, it.y + it.size * 0.25)
    return None if box is None else (box[0], box[1], box[2], box[3])


def translate(group: Group, dx: float, dy: float) -> Group:
    """A copy of `group` moved by (dx, dy)."""

    def move(it: Primitive | Group) -> Primitive | Group:
        if isinstance(it, Group):
            return translate(it, dx, dy)
        if isinstance(it, Rect):
            return Rect(it.x + dx, it.y + dy, it.w, it.h, it.stroke, it.rx)
        if isinstance(it, Circle):
            return Circle(it.cx + dx, it.cy + dy, it.r, it.stroke)
        if isinstance(it, Polygon):
            return Polygon(tuple((x + dx, y + dy) for x, y in it.points), it.stroke)
        if isinstance(it, Line):
            return Line(tuple((x + dx, y + dy) for x, y in it.points), it.stroke, it.marker)
        return Text(it.x + dx, it.y + dy, it.text, it.size, it.anchor, it.bold, it.italic, it.color)

    return Group(group.role, dict(group.attrs), [move(i) for i in group.items], group.title)


# Arrow heads: a filled triangle (`arrow`), two in a row (`double`: a continuous
# connection), or an open V (`open`: control flow).
ARROW_LENGTH = 9.0
ARROW_WIDTH = 7.0


def marker_length(marker: Marker) -> float:
    return 2 * ARROW_LENGTH - 2 if marker == "double" else ARROW_LENGTH


def marker_shapes(marker: Marker) -> list[tuple[tuple[Point, ...], bool]]:
    """The head in marker space (x along the line, the tip at x = marker_length, the
    line's shortened end at x = 0): closed filled polygons (True) or open strokes."""
    half = ARROW_WIDTH / 2
    if marker == "arrow":
        return [(((0.0, -half), (ARROW_LENGTH, 0.0), (0.0, half)), True)]
    if marker == "open":
        return [(((0.0, -half), (ARROW_LENGTH, 0.0), (0.0, half)), False)]
    second = ARROW_LENGTH - 2
    return [
        (((0.0, -half), (ARROW_LENGTH, 0.0), (0.0, half)), True),
        (((second, -half), (second + ARROW_LENGTH, 0.0), (second, half)), True),
    ]


def shorten(points: tuple[Point, ...], marker: Marker | None) -> tuple[Point, ...]:
    """The polyline without the part its arrow head covers (the head's base is the new
    end), so a thick line never shows past the tip."""
    if marker is None or marker == "open" or len(points) < 2:
        return points  # an open head's arms meet at the line's end
    (x0, y0), (x1, y1) = points[-2], points[-1]
    seg = math.hypot(x1 - x0, y1 - y0)
    cut = marker_length(marker)
    if seg <= cut:
        return points
    f = (seg - cut) / seg
    return (*points[:-1], (x0 + (x1 - x0) * f, y0 + (y1 - y0) * f))


def head_polygons(points: tuple[Point, ...], marker: Marker) -> list[tuple[list[Point], bool]]:
    """The arrow head at the end of `points` in page coordinates (for the PDF; the SVG
    uses <marker> definitions of the same shapes)."""
    if len(points) < 2:
        return []
    (x0, y0), (x1, y1) = points[-2], points[-1]
    seg = math.hypot(x1 - x0, y1 - y0) or 1.0
    ux, uy = (x1 - x0) / seg, (y1 - y0) / seg
    base_x, base_y = x1 - ux * marker_length(marker), y1 - uy * marker_length(marker)
    out = []
    for shape, filled in marker_shapes(marker):
        pts = [(base_x + ux * a - uy * b, base_y + uy * a + ux * b) for a, b in shape]
        out.append((pts, filled))
    return out


def simplify(points: list[Point]) -> tuple[Point, ...]:
    """Drop repeated and collinear points of an orthogonal polyline."""
    out: list[Point] = []
    for p in points:
        p = (round(p[0], 2), round(p[1], 2))
        if out and out[-1] == p:
            continue
        if len(out) >= 2:
            (ax, ay), (bx, by) = out[-2], out[-1]
            if (ax == bx == p[0]) or (ay == by == p[1]):
                out[-1] = p
                continue
        out.append(p)
    return tuple(out)
