"""A document with its imported libraries, and the parts (program, composite function
and device-type implementations) each with its two views."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Generic, Literal, TypeVar

from ._io import load
from ._model import (
    CompositeImpl,
    ControlFlowView,
    DataFlowView,
    DeviceTypeDecl,
    Document,
    FunctionDecl,
)

STDLIB_DIR = Path(__file__).parent / "stdlib"
EXAMPLE_LIBRARIES = Path(__file__).resolve().parent.parent / "examples" / "libraries"

# (library name, version) -> document, or None when it does not exist.
LibraryLoader = Callable[[str, str], Document | None]


def library_dirs() -> list[Path]:
    """Where libraries are looked up by name, in order: the standard library's directory,
    the directories of DUALFLOW_LIBRARIES (os.pathsep between them), and, in a checkout,
    the examples' libraries (examples/libraries/, docs/language.md §13.4)."""
    dirs = [STDLIB_DIR]
    dirs += [Path(p) for p in os.environ.get("DUALFLOW_LIBRARIES", "").split(os.pathsep) if p]
    if EXAMPLE_LIBRARIES.is_dir():
        dirs.append(EXAMPLE_LIBRARIES)
    return dirs


def package_libraries(name: str, version: str) -> Document | None:
    """The libraries shipped with Dualflow (`std`, and the examples' in a checkout)."""
    if not name.isidentifier():
        return None
    found = (d / f"{name}.json" for d in library_dirs())
    path = next((p for p in found if p.is_file()), None)
    if path is None:
        return None
    doc = load(path)
    if version and doc.version != version:
        return None
    return doc


T = TypeVar("T")

PartKind = Literal["program", "function", "device_type"]


@dataclass(frozen=True)
class Part:
    """One program part with its own two views."""

    kind: PartKind
    name: str
    document: Document
    decl: FunctionDecl | DeviceTypeDecl | None
    dataflow: DataFlowView
    controlflow: ControlFlowView

    @property
    def key(self) -> str:
        return "program" if self.decl is None else f"{self.kind}:{self.decl.id}"


def parts(doc: Document) -> Iterator[Part]:
    if doc.body is not None:
        yield Part("program", doc.name, doc, None, doc.body.dataflow, doc.body.controlflow)
    for fn in doc.functions:
        if isinstance(fn.implementation, CompositeImpl):
            impl = fn.implementation
            yield Part("function", fn.name, doc, fn, impl.dataflow, impl.controlflow)
    for dt in doc.device_types:
        if isinstance(dt.implementation, CompositeImpl):
            impl = dt.implementation
            yield Part("device_type", dt.name, doc, dt, impl.dataflow, impl.controlflow)


def part_of_view(doc: Document, view_id: str) -> Part | None:
    for part in parts(doc):
        if view_id in (part.dataflow.id, part.controlflow.id):
            return part
    return None


@dataclass(frozen=True)
class Resolved(Generic[T]):
    decl: T
    document: Document

    @property
    def library(self) -> str | None:
        return None if self.document.kind == "program" else self.document.name


@dataclass
class Workspace:
    """A document and the libraries it imports, loaded once."""

    document: Document
    loader: LibraryLoader = package_libraries
    libraries: dict[str, Document] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        for imp in self.document.imports:
            lib = self.loader(imp.library, imp.version)
            if lib is None or lib.kind != "library":
                self.missing.append(imp.library)
            else:
                self.libraries[imp.library] = lib

    def _split(self, ref: str) -> tuple[Document | None, str]:
        if "." in ref:
            lib, _, name = ref.partition(".")
            return self.libraries.get(lib), name
        return self.document, ref

    def function(self, ref: str) -> Resolved[FunctionDecl] | None:
        doc, name = self._split(ref)
        if doc is None:
            return None
        for fn in doc.functions:
            if fn.name == name:
                return Resolved(fn, doc)
        return None

    def device_type(self, ref: str) -> Resolved[DeviceTypeDecl] | None:
        doc, name = self._split(ref)
        if doc is None:
            return None
        for dt in doc.device_types:
            if dt.name == name:
                return Resolved(dt, doc)
        return None

    def for_library(self, name: str) -> Workspace:
        """The workspace seen from inside an imported library (its own imports)."""
        return Workspace(self.libraries[name], self.loader)
