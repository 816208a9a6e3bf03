"""Dependencies shared by the routers: the storage and settings of the running app, the
library loader that resolves imports from stored libraries first, then the shipped
ones, the ports tables of the revisions answered last (server/ports.py), the latest
revisions of documents being edited (server/doccache.py) and the background checks of
large documents (server/checks.py)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from blocks import Document, LibraryLoader, document_from_json, package_libraries

from ..checks import BackgroundChecks
from ..doccache import DocumentCache
from ..ports import PortsCache
from ..settings import Settings
from ..storage import NotFound, Storage


def get_storage(request: Request) -> Storage:
    storage: Storage = request.app.state.storage
    return storage


def get_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


def get_ports(request: Request) -> PortsCache:
    ports: PortsCache = request.app.state.ports
    return ports


def get_documents(request: Request) -> DocumentCache:
    documents: DocumentCache = request.app.state.documents
    return documents


def get_checks(request: Request) -> BackgroundChecks:
    checks: BackgroundChecks = request.app.state.checks
    return checks


def library_loader(storage: Storage) -> LibraryLoader:
    """Imports resolve to the latest stored library of that name (and version, when one
    is asked for), else to the library shipped with Dualflow. Each library is read once
    per loader."""
    cache: dict[tuple[str, str], Document | None] = {}

    def load(name: str, version: str) -> Document | None:
        key = (name, version)
        if key not in cache:
            doc: Document | None = None
            try:
                doc = document_from_json(storage.get_revision("library", name).data)
            except NotFound:
                doc = None
            if doc is None or (version and doc.version != version):
                doc = package_libraries(name, version)
            cache[key] = doc
        return cache[key]

    return load


def get_loader(storage: Annotated[Storage, Depends(get_storage)]) -> LibraryLoader:
    return library_loader(storage)


StorageDep = Annotated[Storage, Depends(get_storage)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
LoaderDep = Annotated[LibraryLoader, Depends(get_loader)]
PortsDep = Annotated[PortsCache, Depends(get_ports)]
DocumentsDep = Annotated[DocumentCache, Depends(get_documents)]
ChecksDep = Annotated[BackgroundChecks, Depends(get_checks)]
