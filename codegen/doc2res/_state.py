"""Pass `resolve`: the state every part of the elaboration shares (`ResolveState`: the
document read, the overrides, the parts and datums written).
"""

from __future__ import annotations

import re

from blocks import AttrInfo, Context, Document, LibraryLoader, Workspace
from blocks import Part as DefPart

from ..ir.res import Datum, ResPart

_PATH_SAFE = re.compile(r"[^A-Za-z0-9_]")


class ResolveState:
    """The state of one elaboration, shared by its parts (the mixins of `_Elaborator`
    in codegen/doc2res/__init__.py): each part reads and writes these attributes and
    calls the others' methods through `self`."""

    # what is elaborated, and the overrides of the run configuration
    doc: Document
    ctx: Context
    overrides: dict[str, str]
    used: set[str]  # the overrides applied
    plain: dict[str, str]  # "name": every global attribute of that name
    qualified: dict[tuple[str, str], str]  # "path.name", by (path, name)
    qualified_key: dict[tuple[str, str], str]  # the key it was given as
    # what the program gets (ResProgram's fields)
    parts: dict[str, ResPart]
    datums: list[Datum]
    tick: float
    prog_env: dict[str, AttrInfo]  # the program's attributes (set by `run`)
    # the elaboration's own
    depth: int
    _defs: dict[str, tuple[DefPart, dict[str, AttrInfo], int | None]]
    # tunable elaboration (docs/fmu.md, "Parameters"): the program's parameters are
    # tracked through the attributes that copy them; any other read of one folds it
    tunable: bool
    param_folded: set[str]  # parameters some fold, expression or period read
    param_quiet: int  # > 0: a read is the tracking's own, not a fold

    def __init__(
        self,
        doc: Document,
        loader: LibraryLoader,
        overrides: dict[str, str],
        ctx: Context | None = None,
        tunable: bool = False,
    ) -> None:
        self.doc = doc
        self.tunable = tunable
        self.param_folded = set()
        self.param_quiet = 0
        self.ctx = ctx if ctx is not None else Context(Workspace(doc, loader))
        self.overrides = overrides
        self.used = set()
        self.parts = {}
        self.datums = []
        self.tick = 0.001
        self.depth = 0
        self._defs = {}
        # overrides: "name" (every global attribute of that name) or "path.name"
        self.plain = {}
        self.qualified = {}
        self.qualified_key = {}
        for key, text in overrides.items():
            if "." in key:
                where, _, name = key.rpartition(".")
                where = where.strip("/")
                if where != doc.name and not where.startswith(doc.name + "/"):
                    where = f"{doc.name}/{where}"
                self.qualified[(where, name)] = text
                self.qualified_key[(where, name)] = key
            else:
                self.plain[key] = text
