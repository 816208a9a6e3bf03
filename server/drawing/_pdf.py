"""Pages as one PDF (reportlab): A4 landscape, one page per part, each page's drawing
scaled to fit within a 10 mm margin (never enlarged) and centred. The same display list
as the SVG: the same shapes, the same arrow heads (drawn as polygons), the same text in
the PDF standard font Helvetica (nothing to embed; reportlab writes user text as PDF
strings, escaping what needs it). An outline entry per page names its part. The output
is byte-for-byte the same for the same pages (reportlab's invariant mode: no dates, no
random ids)."""

from __future__ import annotations

import io
from collections.abc import Sequence

from reportlab.lib.colors import HexColor
from reportlab.pdfgen.canvas import Canvas

from ._page import A4, PRINT_MARGIN
from ._scene import (
    Circle,
    Group,
    Line,
    Page,
    Polygon,
    Rect,
    Stroke,
    Text,
    clean,
    font_of,
    head_polygons,
    shorten,
)


def _apply(c: Canvas, s: Stroke) -> tuple[bool, bool]:
    """Set the colours and line style; answers (stroke?, fill?)."""
    stroke = s.color is not None and s.width > 0
    if stroke:
        assert s.color is not None
        c.setStrokeColor(HexColor(s.color))
        c.setLineWidth(s.width)
        c.setDash(list(s.dash) if s.dash else [])
    if s.fill is not None:
        c.setFillColor(HexColor(s.fill))
    return stroke, s.fill is not None


def _polygon(c: Canvas, points: Sequence[tuple[float, float]], stroke: bool, fill: bool) -> None:
    p = c.beginPath()
    p.moveTo(*points[0])
    for pt in points[1:]:
        p.lineTo(*pt)
    p.close()
    c.drawPath(p, stroke=int(stroke), fill=int(fill))


def _draw(c: Canvas, it: Rect | Circle | Polygon | Line | Text | Group) -> None:
    if isinstance(it, Group):
        for child in it.items:
            _draw(c, child)
        return
    if isinstance(it, Rect):
        stroke, fill = _apply(c, it.stroke)
        if it.rx:
            c.roundRect(it.x, it.y, it.w, it.h, it.rx, stroke=int(stroke), fill=int(fill))
        else:
            c.rect(it.x, it.y, it.w, it.h, stroke=int(stroke), fill=int(fill))
    elif isinstance(it, Circle):
        stroke, fill = _apply(c, it.stroke)
        c.circle(it.cx, it.cy, it.r, stroke=int(stroke), fill=int(fill))
    elif isinstance(it, Polygon):
        stroke, fill = _apply(c, it.stroke)
        _polygon(c, it.points, stroke, fill)
    elif isinstance(it, Line):
        pts = shorten(it.points, it.marker)
        if len(pts) < 2 or it.stroke.color is None:
            return
        _apply(c, Stroke(it.stroke.color, it.stroke.width, it.stroke.dash))
        c.setLineJoin(1)
        p = c.beginPath()
        p.moveTo(*pts[0])
        for pt in pts[1:]:
            p.lineTo(*pt)
        c.drawPath(p, stroke=1, fill=0)
        if it.marker is not None:
            c.setDash([])
            c.setFillColor(HexColor(it.stroke.color))
            for head, filled in head_polygons(it.points, it.marker):
                if filled:
                    _polygon(c, head, False, True)
                else:
                    c.setLineWidth(1.2)
                    p = c.beginPath()
                    p.moveTo(*head[0])
                    for pt in head[1:]:
                        p.lineTo(*pt)
                    c.drawPath(p, stroke=1, fill=0)
    else:
        c.saveState()
        c.setFillColor(HexColor(it.color))
        c.setFont(font_of(it.bold, it.italic), it.size)
        # The page is drawn y-down; text is set upright again around its baseline.
        c.translate(it.x, it.y)
        c.scale(1, -1)
        text = clean(it.text)
        if it.anchor == "middle":
            c.drawCentredString(0, 0, text)
        elif it.anchor == "end":
            c.drawRightString(0, 0, text)
        else:
            c.drawString(0, 0, text)
        c.restoreState()


def render_pdf(pages: Sequence[Page], title: str) -> bytes:
    """The pages as one PDF document."""
    buf = io.BytesIO()
    c = Canvas(buf, pagesize=A4, invariant=True, pageCompression=1)
    c.setTitle(clean(title))
    c.setAuthor("Dualflow")
    c.setSubject("Data-flow and control-flow views")
    c.setCreator("Dualflow")
    for n, page in enumerate(pages):
        aw, ah = A4[0] - 2 * PRINT_MARGIN, A4[1] - 2 * PRINT_MARGIN
        scale = min(aw / page.width, ah / page.height, 1.0)
        ox = (A4[0] - page.width * scale) / 2
        oy = (A4[1] - page.height * scale) / 2
        key = f"page{n + 1}"
        c.bookmarkPage(key)
        c.addOutlineEntry(clean(page.title), key, level=0)
        c.saveState()
        # y down from the top-left corner of the drawing, as in the SVG.
        c.translate(ox, A4[1] - oy)
        c.scale(scale, -scale)
        c.setLineCap(0)
        _draw(c, page.root)
        c.restoreState()
        c.showPage()
    c.save()
    return _utf8_marker(buf.getvalue())


# reportlab's binary-marker comment (PDF 1.7 §7.5.2: a comment of bytes >= 128 right after
# the header tells transfer tools the file is binary) uses bytes that are not UTF-8. The
# same four bytes as two UTF-8 characters ("âã") keep the marker and let clients that
# decode every response as text (the API's schema tests do) read the file; streams are
# ASCII85-encoded, so the rest is ASCII. Same length: no offset changes.
_RL_MARKER = b"%PDF-1.4\n%\x93\x8c\x8b\x9e "
_UTF8_MARKER = b"%PDF-1.4\n%\xc3\xa2\xc3\xa3 "


def _utf8_marker(data: bytes) -> bytes:
    if data.startswith(_RL_MARKER):
        return _UTF8_MARKER + data[len(_RL_MARKER) :]
    return data
