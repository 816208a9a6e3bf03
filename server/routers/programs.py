"""/api/programs: programs with their revision history."""

from __future__ import annotations

from ._documents import document_router

router = document_router(
    "program",
    {
        "list": "listPrograms",
        "create": "createProgram",
        "get": "getProgram",
        "revisions": "listProgramRevisions",
        "history": "programHistory",
        "operations": "applyOperations",
        "import": "importProgram",
        "restore": "restoreProgramRevision",
        "check": "checkProgram",
        "export": "exportProgram",
        "events": "programEvents",
    },
)
