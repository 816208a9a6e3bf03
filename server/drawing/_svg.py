"""A page as plain SVG 1.1: shapes, polylines with <marker> arrow heads, and <text> in
Helvetica (falling back to Arial, Liberation Sans, any sans-serif). No <foreignObject>,
no script, no external references; the viewBox fits the content. Every drawn element is
one <g> with `data-element` (its id) and `data-kind`; all text is XML-escaped."""

from __future__ import annotations

from xml.sax.saxutils import escape, quoteattr

from ._scene import (
    ARROW_WIDTH,
    PAPER,
    Circle,
    Group,
    Line,
    Marker,
    Page,
    Polygon,
    Rect,
    Stroke,
    Text,
    clean,
    marker_length,
    marker_shapes,
    shorten,
)

FONT_FAMILY = "Helvetica, Arial, 'Liberation Sans', sans-serif"


def _n(v: float) -> str:
    """A coordinate: at most two decimals, no trailing zeros (stable text)."""
    s = f"{v:.2f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _attr(value: str) -> str:
    return quoteattr(clean(value))


def _stroke(s: Stroke) -> str:
    out = [f"fill={_attr(s.fill or 'none')}"]
    if s.color is None or s.width <= 0:
        out.append('stroke="none"')
    else:
        out.append(f"stroke={_attr(s.color)} stroke-width={_attr(_n(s.width))}")
        if s.dash:
            out.append(f"stroke-dasharray={_attr(' '.join(_n(d) for d in s.dash))}")
    return " ".join(out)


def _marker_id(marker: Marker, color: str) -> str:
    return f"arrow-{marker}-{color.lstrip('#').lower()}"


class _Writer:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self.markers: dict[str, tuple[Marker, str]] = {}

    def item(self, it: Rect | Circle | Polygon | Line | Text | Group, depth: int) -> None:
        pad = "  " * depth
        if isinstance(it, Group):
            attrs = [f"class={_attr(it.role)}"]
            for k, v in it.attrs.items():
                attrs.append(f"data-{k}={_attr(v)}")
            self.lines.append(f"{pad}<g {' '.join(attrs)}>")
            if it.title:
                self.lines.append(f"{pad}  <title>{escape(clean(it.title))}</title>")
            for child in it.items:
                self.item(child, depth + 1)
            self.lines.append(f"{pad}</g>")
        elif isinstance(it, Rect):
            rx = f' rx="{_n(it.rx)}"' if it.rx else ""
            self.lines.append(
                f'{pad}<rect x="{_n(it.x)}" y="{_n(it.y)}" width="{_n(it.w)}" '
                f'height="{_n(it.h)}"{rx} {_stroke(it.stroke)}/>'
            )
        elif isinstance(it, Circle):
            self.lines.append(
                f'{pad}<circle cx="{_n(it.cx)}" cy="{_n(it.cy)}" r="{_n(it.r)}" '
                f"{_stroke(it.stroke)}/>"
            )
        elif isinstance(it, Polygon):
            pts = " ".join(f"{_n(x)},{_n(y)}" for x, y in it.points)
            self.lines.append(f'{pad}<polygon points="{pts}" {_stroke(it.stroke)}/>')
        elif isinstance(it, Line):
            pts = " ".join(f"{_n(x)},{_n(y)}" for x, y in shorten(it.points, it.marker))
            end = ""
            if it.marker is not None and it.stroke.color is not None:
                mid = _marker_id(it.marker, it.stroke.color)
                self.markers[mid] = (it.marker, it.stroke.color)
                end = f' marker-end="url(#{mid})"'
            style = _stroke(Stroke(it.stroke.color, it.stroke.width, it.stroke.dash, None))
            self.lines.append(
                f'{pad}<polyline points="{pts}" {style} stroke-linejoin="round"{end}/>'
            )
        else:
            weight = ' font-weight="bold"' if it.bold else ""
            style = ' font-style="italic"' if it.italic else ""
            anchor = f' text-anchor="{it.anchor}"' if it.anchor != "start" else ""
            self.lines.append(
                f'{pad}<text x="{_n(it.x)}" y="{_n(it.y)}" font-size="{_n(it.size)}"'
                f"{weight}{style}{anchor} fill={_attr(it.color)}>{escape(clean(it.text))}</text>"
            )

    def defs(self) -> list[str]:
        out = ["  <defs>"]
        for mid, (marker, color) in sorted(self.markers.items()):
            length = marker_length(marker)
            # A filled head sits on the shortened line (its base at x = 0) and reaches the
            # true end; an open head's tip is the line's end.
            ref = _n(length) if marker == "open" else "0"
            out.append(
                f'    <marker id="{mid}" class="arrow-{marker}" markerUnits="userSpaceOnUse" '
                f'viewBox="0 {_n(-ARROW_WIDTH / 2 - 1)} {_n(length + 1)} {_n(ARROW_WIDTH + 2)}" '
                f'refX="{ref}" refY="0" markerWidth="{_n(length + 1)}" '
                f'markerHeight="{_n(ARROW_WIDTH + 2)}" orient="auto">'
            )
            for pts, filled in marker_shapes(marker):
                p = " ".join(f"{_n(x)},{_n(y)}" for x, y in pts)
                if filled:
                    out.append(f'      <polygon points="{p}" fill={_attr(color)}/>')
                else:
                    out.append(
                        f'      <polyline points="{p}" fill="none" stroke={_attr(color)} '
                        f'stroke-width="1.2"/>'
                    )
            out.append("    </marker>")
        out.append("  </defs>")
        return out


def render_svg(page: Page) -> str:
    """The page as an SVG document (UTF-8 text)."""
    w = _Writer()
    w.item(page.root, 1)
    width, height = _n(page.width), _n(page.height)
    head = [
        '<?xml version="1.0" encoding="UTF-8" standalone="no"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{width}" '
        f'height="{height}" viewBox="0 0 {width} {height}" '
        f"font-family={quoteattr(FONT_FAMILY)}>",
        f"  <title>{escape(clean(page.title))}</title>",
        f'  <rect class="paper" x="0" y="0" width="{width}" height="{height}" fill="{PAPER}"/>',
    ]
    return "\n".join([*head, *w.defs(), *w.lines, "</svg>", ""])
