"""Printable drawings of programs and libraries: both views of a part on one page, as
SVG (one part) or PDF (one page per part), generated from the stored revision and its
layout (server/drawing, docs/drawing.md). Downloads, like the JSON export.

    GET /api/programs/{name}/drawing.svg?part=program&revision=N    getProgramDrawingSvg
    GET /api/programs/{name}/drawing.pdf?part=…&part=…&revision=N   getProgramDrawingPdf
    GET /api/libraries/{name}/drawing.svg?part=function:<id>        getLibraryDrawingSvg
    GET /api/libraries/{name}/drawing.pdf                           getLibraryDrawingPdf
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Response
from pydantic import StringConstraints

from blocks import Document, LibraryLoader, document_from_json, parts

from ..doccache import DocumentCache
from ..drawing import Page, UnknownPart, draw, part_keys, render_pdf, render_svg
from ..errors import ERROR_RESPONSES, ApiError
from ..pool import CpuSlot, busy_responses
from ..storage import DocumentKind, Storage
from ._documents import PLURAL, NamePath, RevisionQuery, _read, _ShippedLibrary
from .deps import DocumentsDep, LoaderDep, SettingsDep, StorageDep

PART_PATTERN = r"^(program|function:[A-Za-z0-9_.:-]{1,64}|device_type:[A-Za-z0-9_.:-]{1,64})$"
PART_HELP = (
    "A part of the document: `program`, `function:<declaration id>` or "
    "`device_type:<declaration id>` (a composite implementation)."
)
SvgPart = Annotated[
    str | None,
    Query(
        pattern=PART_PATTERN,
        max_length=80,
        description=PART_HELP + " Default: `program` for a program, the first part of a library.",
    ),
]
PartKey = Annotated[str, StringConstraints(pattern=PART_PATTERN, max_length=80)]
PdfParts = Annotated[
    list[PartKey] | None,
    Query(
        max_length=200,
        description=PART_HELP + " Repeat for several pages, in order; default: every part.",
    ),
]

IDS: dict[DocumentKind, tuple[str, str]] = {
    "program": ("getProgramDrawingSvg", "getProgramDrawingPdf"),
    "library": ("getLibraryDrawingSvg", "getLibraryDrawingPdf"),
}


def _load(
    storage: Storage,
    documents: DocumentCache,
    kind: DocumentKind,
    name: str,
    revision: int | None,
    keys: list[str] | None,
    bound: int,
    first_only: bool = False,
) -> tuple[Document, int, bool]:
    """The document, its revision number (0 for a shipped library) and whether it is a
    shipped one; unknown documents and revisions raise NotFound (404). A stored document
    whose parts `keys` (None: all, or the first for `first_only`) hold more than `bound`
    blocks is refused from its JSON, before the document is validated (which costs more
    than the refusal, docs/performance.md). A document the edit cache holds
    (server/doccache.py) is counted and refused from its tree there, without a second
    tree of it (docs/performance.md, "server RSS")."""
    with documents.held(storage, kind, name, revision) as entry:
        if entry is not None:
            sizes = _raw_sizes(entry.tree)
            wanted = keys or (list(sizes)[:1] if first_only else list(sizes))
            _refuse_over(kind, name, sizes, wanted, bound)
            revision = entry.revision  # read below: the revision just counted
    try:
        rev = _read(storage, kind, name, revision)
    except _ShippedLibrary as shipped:
        return shipped.doc, 0, True
    raw = rev.data
    sizes = _raw_sizes(raw)
    wanted = keys or (list(sizes)[:1] if first_only else list(sizes))
    _refuse_over(kind, name, sizes, wanted, bound)
    return document_from_json(raw), rev.meta.revision, False


def _raw_sizes(raw: Any) -> dict[str, int]:
    """Blocks per part key in the JSON of a document, as `blocks.parts` names the parts
    (whatever does not have the shape of the current format counts nothing)."""
    sizes: dict[str, int] = {}

    def count(views: Any) -> int:
        if not isinstance(views, dict):
            return 0
        return sum(
            len(v["nodes"])
            for v in (views.get("dataflow"), views.get("controlflow"))
            if isinstance(v, dict) and isinstance(v.get("nodes"), list)
        )

    if not isinstance(raw, dict):
        return sizes
    if isinstance(raw.get("body"), dict):
        sizes["program"] = count(raw["body"])
    for field, kind in (("functions", "function"), ("device_types", "device_type")):
        for decl in raw.get(field) or []:
            impl = decl.get("implementation") if isinstance(decl, dict) else None
            if isinstance(impl, dict) and "dataflow" in impl and isinstance(decl.get("id"), str):
                sizes[f"{kind}:{decl['id']}"] = count(impl)
    return sizes


def _check_size(doc: Document, keys: list[str], bound: int) -> None:
    """Refuse (413, rule `max_drawing_blocks`) a drawing whose parts hold more blocks than
    the setting allows: drawing time and size grow with them (docs/drawing.md)."""
    sizes = {p.key: len(p.dataflow.nodes) + len(p.controlflow.nodes) for p in parts(doc)}
    _refuse_over(doc.kind, doc.name, sizes, keys, bound)


def _refuse_over(kind: str, name: str, sizes: dict[str, int], keys: list[str], bound: int) -> None:
    blocks = sum(sizes.get(k, 0) for k in dict.fromkeys(keys))
    if blocks > bound:
        doc_name = name
        raise ApiError(
            413,
            "drawing_too_large",
            f"{kind} {doc_name!r}: the parts asked for hold {blocks} blocks, more than a"
            f" drawing may hold (max_drawing_blocks = {bound}, DUALFLOW_MAX_DRAWING_BLOCKS);"
            " draw fewer parts or raise the setting",
            element=doc_name,
            rule="max_drawing_blocks",
        )


def _pages(
    doc: Document,
    loader: LibraryLoader,
    keys: list[str] | None,
    number: int,
    shipped: bool,
    max_blocks: int,
    first_only: bool = False,
) -> list[Page]:
    """The pages of the parts asked for (all, or the first for `first_only`, when none
    is named); unknown parts are a structured 404, too many blocks a 413."""
    known = part_keys(doc)
    if not keys:
        keys = known[:1] if first_only else known
    if not keys:
        raise ApiError(
            404,
            "not_found",
            f"{doc.kind} {doc.name!r} has no part to draw (no program body, no composite "
            "implementation)",
            element=doc.name,
            rule="part",
        )
    _check_size(doc, keys, max_blocks)
    try:
        return draw(doc, loader, keys, number, shipped)
    except UnknownPart as exc:
        raise ApiError(
            404,
            "not_found",
            f"{doc.kind} {doc.name!r} has no part {exc.key!r}",
            element=exc.key,
            rule="part",
            details=[("query/part", f"known parts: {', '.join(known) or '(none)'}")],
        ) from None


def _slug(key: str) -> str:
    return key.replace(":", "-")


def _download(content: bytes, media_type: str, filename: str) -> Response:
    return Response(
        content=content,
        media_type=media_type,
        headers={
            "Content-Disposition": f'attachment; filename="{filename}"',
            "Cache-Control": "no-cache",
        },
    )


def _responses(media_type: str, what: str) -> dict[int | str, dict[str, Any]]:
    # SVG is text (a string); a PDF is bytes, described without a schema so that no
    # client tries to read it as text.
    content: dict[str, Any] = (
        {"schema": {"type": "string"}} if media_type.startswith("image/") else {}
    )
    return {
        **ERROR_RESPONSES,
        **busy_responses(),
        200: {
            "content": {media_type: content},
            "description": what,
            "headers": {
                "Content-Disposition": {
                    "description": "attachment; filename=…",
                    "schema": {"type": "string"},
                }
            },
        },
        404: {
            "model": ERROR_RESPONSES[404]["model"],
            "description": "Unknown document, revision or part (rule `part`)",
        },
        413: {
            "model": ERROR_RESPONSES[413]["model"],
            "description": "The parts hold more blocks than a drawing may"
            " (rule `max_drawing_blocks`, a setting)",
        },
    }


def _add_routes(router: APIRouter, kind: DocumentKind) -> None:
    plural = PLURAL[kind]
    svg_id, pdf_id = IDS[kind]

    @router.get(
        f"/api/{plural}/{{name}}/drawing.svg",
        operation_id=svg_id,
        tags=[plural],
        summary=f"Download both views of one part of a {kind} revision as SVG",
        response_class=Response,
        responses=_responses(
            "image/svg+xml",
            "Plain SVG 1.1 of the part's data-flow and control-flow views, as a download.",
        ),
    )
    def drawing_svg(
        name: NamePath,
        storage: StorageDep,
        loader: LoaderDep,
        settings: SettingsDep,
        documents: DocumentsDep,
        _cpu: CpuSlot,
        revision: RevisionQuery = None,
        part: SvgPart = None,
    ) -> Response:
        if part is None and kind == "program":
            part = "program"
        keys = None if part is None else [part]
        doc, number, shipped = _load(
            storage,
            documents,
            kind,
            name,
            revision,
            keys,
            settings.max_drawing_blocks,
            first_only=True,
        )
        page = _pages(
            doc, loader, keys, number, shipped, settings.max_drawing_blocks, first_only=True
        )[0]
        filename = f"{name}-{_slug(page.part)}-r{number}.svg"
        return _download(render_svg(page).encode("utf-8"), "image/svg+xml", filename)

    @router.get(
        f"/api/{plural}/{{name}}/drawing.pdf",
        operation_id=pdf_id,
        tags=[plural],
        summary=f"Download both views of parts of a {kind} revision as PDF, a page per part",
        response_class=Response,
        responses=_responses(
            "application/pdf",
            "A4 landscape PDF, one page per requested part, as a download.",
        ),
    )
    def drawing_pdf(
        name: NamePath,
        storage: StorageDep,
        loader: LoaderDep,
        settings: SettingsDep,
        documents: DocumentsDep,
        _cpu: CpuSlot,
        revision: RevisionQuery = None,
        part: PdfParts = None,
    ) -> Response:
        doc, number, shipped = _load(
            storage, documents, kind, name, revision, part, settings.max_drawing_blocks
        )
        pages = _pages(doc, loader, part, number, shipped, settings.max_drawing_blocks)
        suffix = f"-{_slug(pages[0].part)}" if len(pages) == 1 else ""
        filename = f"{name}{suffix}-r{number}.pdf"
        title = f"{doc.name} · revision {number}"
        return _download(render_pdf(pages, title), "application/pdf", filename)


router = APIRouter(responses=ERROR_RESPONSES)
_add_routes(router, "program")
_add_routes(router, "library")
