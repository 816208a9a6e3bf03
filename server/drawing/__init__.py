"""Printable drawings of program parts, generated from the document and its stored
layout (not a screenshot): both views of a part on one page, as plain SVG or as PDF.

    pages = draw(doc, loader, ["program"], revision=3)   # raises UnknownPart
    svg = render_svg(pages[0])                            # str
    pdf = render_pdf(pages, title)                        # bytes, one page per part

Geometry (`_dataflow`, `_controlflow`, `_page`) builds one display list per page
(`_scene`); the SVG and PDF renderers translate that list, so both show the same
drawing. Elements without a stored box are placed by a deterministic layered layout
(`_layout`). See docs/drawing.md.
"""

from __future__ import annotations

from collections.abc import Sequence

from blocks import Context, Document, LibraryLoader, Workspace, parts

from ._page import compose
from ._pdf import render_pdf
from ._scene import Group, Page
from ._svg import render_svg

__all__ = ["Group", "Page", "UnknownPart", "draw", "part_keys", "render_pdf", "render_svg"]


class UnknownPart(Exception):
    def __init__(self, key: str, known: list[str]) -> None:
        super().__init__(f"no part {key!r}")
        self.key = key
        self.known = known


def part_keys(doc: Document) -> list[str]:
    """The parts a document has, in document order: `program`, `function:<id>`,
    `device_type:<id>` (composite implementations only)."""
    return [p.key for p in parts(doc)]


def draw(
    doc: Document,
    loader: LibraryLoader,
    keys: Sequence[str] | None = None,
    revision: int | None = None,
    shipped: bool = False,
) -> list[Page]:
    """One page per requested part (all parts for None; repeated keys drawn once)."""
    ctx = Context(Workspace(doc, loader))
    by_key = {p.key: p for p in ctx.parts()}
    wanted = list(dict.fromkeys(keys)) if keys is not None else list(by_key)
    for key in wanted:
        if key not in by_key:
            raise UnknownPart(key, list(by_key))
    return [compose(ctx, by_key[k], revision, shipped) for k in wanted]
