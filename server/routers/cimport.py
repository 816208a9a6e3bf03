"""POST /api/c-functions/import: existing C functions as primitive functions of a stored
library (docs/language.md §13), the editor's File ▸ Import C function. A dry run answers
the interface only (the dialog's preview); a refusal is a 422 whose details list each
coded diagnostic (docs/diagnostics.md, "CI") by function and parameter. The sources are
kept by content hash in `csrc/` beside the database (`sources_root`)."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter

from blocks import Document, DocumentError, dumps, loads
from blocks.cimport import add_source_root, import_library, parse_header, write_bundle
from codegen.cfun_check import check_source

from ..errors import ERROR_RESPONSES, ApiError
from ..settings import Settings
from ..storage import NewRevision, NotFound
from ..wire import CFunctionInfo, CImportRequest, CImportResult, CPortInfo
from .deps import SettingsDep, StorageDep

router = APIRouter(
    prefix="/api/c-functions",
    tags=["libraries"],
    responses={k: ERROR_RESPONSES[k] for k in (400, 409, 413, 422, 500)},
)


def sources_root(settings: Settings) -> Path:
    """`csrc/` beside the database file (var/csrc by default), made known to this
    process's code generators (blocks.cimport.add_source_root)."""
    db = settings.database
    base = Path(db).parent if "://" not in db and db != ":memory:" else Path("var")
    root = (base / "csrc").resolve()
    add_source_root(root)
    return root


@router.post(
    "/import",
    operation_id="importCFunctions",
    summary="Import C functions into a library (or preview their interfaces)",
)
def import_c(body: CImportRequest, storage: StorageDep, settings: SettingsDep) -> CImportResult:
    try:
        rev = storage.get_revision("library", body.library)
        base: int | None = rev.meta.revision
        library: Document | str = loads(rev.document)
    except NotFound:
        base, library = None, body.library
    except DocumentError as exc:  # pragma: no cover - stored documents are valid
        raise ApiError(422, "invalid_document", str(exc)) from None
    result = import_library(
        body.header_name,
        body.header,
        body.source_name,
        body.source,
        library=library,
        function=body.function,
    )
    diags = list(result.diagnostics)
    if not diags:
        functions = list(parse_header(body.header).functions)
        diags = check_source(
            body.header_name, body.header, body.source_name, body.source, functions
        )
    if diags or result.document is None:
        first = diags[0]
        raise ApiError(
            422,
            "c_import_refused",
            first.format(body.header_name),
            element=f"{first.function}({first.parameter})" if first.function else None,
            rule=first.code,
            details=[
                (
                    f"body/header/{d.function or ''}/{d.parameter or ''}".rstrip("/"),
                    d.format(body.header_name),
                )
                for d in diags
            ],
        )
    doc = result.document
    infos = []
    for f in result.functions:
        decl = next(fn for fn in doc.functions if fn.name == f.name)
        infos.append(
            CFunctionInfo(
                name=decl.name,
                doc=decl.doc,
                inputs=[CPortInfo(name=p.name, type=p.type) for p in decl.inputs],
                outputs=[
                    CPortInfo(name=p.name, type=p.type, bidirectional=p.bidirectional)
                    for p in decl.outputs
                ],
                events=decl.events,
            )
        )
    revision = None
    if not body.dry_run:
        write_bundle(
            sources_root(settings), body.header_name, body.header, body.source_name, body.source
        )
        new = NewRevision(
            dumps(doc), "import", author=body.author, comment=f"C functions from {body.header_name}"
        )
        meta = (
            storage.create("library", body.library, new)
            if base is None
            else storage.commit("library", body.library, base, new)
        )
        revision = meta.revision
    return CImportResult(
        library=body.library, revision=revision, digest=result.digest, functions=infos
    )
