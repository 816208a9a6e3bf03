"""/api/libraries: stored libraries with their revision history, and the libraries shipped
with Dualflow (`std`, read-only, revision 0). Programs' imports resolve from the stored
libraries first, then the shipped ones."""

from __future__ import annotations

from ._documents import document_router

router = document_router(
    "library",
    {
        "list": "listLibraries",
        "create": "createLibrary",
        "get": "getLibrary",
        "revisions": "listLibraryRevisions",
        "history": "libraryHistory",
        "operations": "applyLibraryOperations",
        "import": "importLibrary",
        "restore": "restoreLibraryRevision",
        "check": "checkLibrary",
        "export": "exportLibrary",
        "events": "libraryEvents",
    },
)
