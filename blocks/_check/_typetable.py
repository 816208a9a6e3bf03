"""What the checker makes of the type texts a document writes, as a table for the browser
editor (docs/api.md, "Types"): for every text, in the document where it is written, the
canonical key of the type it denotes (`TypeEnv.resolve`, then `base_of`: subranges and
re-definitions are their base), and for every key its structure and the other keys a
value of it may flow into by the checker's own rule (`compatible` in blocks/_types.py,
which the connection rules use: blocks/_check/_connections.py). The editor draws
structured ports, walks paths and offers element connections from it, and computes no
type rule of its own.

Keys: a predefined scalar is its name (STRING of any capacity is `STRING`); an anonymous
array `ARRAY n OF <element key>` (`ARRAY OF ...` when open); an enumeration, record or
named array its name, with `#2`, `#3`, ... when the table holds a different type of the
same name (a library's `Pose` beside the program's). Equal keys are types the checker
treats alike against every other type; `compatible` is not an equivalence (a named
array meets anonymous arrays of its length, not another named one), hence the explicit
`into` lists.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from .. import _types as ty
from .._model import (
    AliasTypeDecl,
    ArrayTypeDecl,
    ConstantNode,
    DeviceNode,
    Document,
    InstanceNode,
    RecordTypeDecl,
    SubrangeTypeDecl,
    VariableNode,
)
from .._workspace import parts
from ._context import Context

# Bounds of one table (docs/api.md, "Types"): texts beyond them are left out (the editor
# treats a text it does not find as unknown) and `complete` is false.
MAX_TYPE_TEXTS = 1000
MAX_TYPE_KEYS = 1000

TypeKind = Literal["scalar", "enum", "array", "record"]


class TypeField(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    type: str = Field(description="The key of the field's type.")


class TypeEntry(BaseModel):
    """One type of the table, by its key."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: TypeKind = Field(description="scalar (predefined), enum, array or record.")
    length: int | None = Field(
        default=None, description="An array's length; null for an open array (ARRAY OF T)."
    )
    element: str | None = Field(default=None, description="An array's element type key.")
    fields: list[TypeField] = Field(default=[], description="A record's fields in order.")
    into: list[str] = Field(
        default=[],
        description="The other keys a value of this type may flow into (the checker's"
        " compatibility; open arrays take any length). A key always flows into itself.",
    )


class DocumentTypes(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    texts: dict[str, dict[str, str | None]] = Field(
        description='Where a text is written ("": this document; else an imported'
        " library, for its functions' ports and its device types' fields used here) ->"
        " type text -> its type's key (null: the text does not resolve; the checker says"
        " why)."
    )
    types: dict[str, TypeEntry] = Field(
        description="Type key -> its structure and the keys it flows into; holds every"
        " key the texts, fields and elements name."
    )
    complete: bool = Field(
        description="False when the table's bounds left texts out (docs/api.md, Types)."
    )


def _written(doc: Document) -> Iterator[str]:
    """Every type text `doc` writes itself, in document order."""
    yield from ty.PREDEFINED
    for d in doc.types:
        yield d.name
        if isinstance(d, SubrangeTypeDecl | AliasTypeDecl):
            yield d.base
        elif isinstance(d, ArrayTypeDecl):
            yield d.element
        elif isinstance(d, RecordTypeDecl):
            yield from (f.type for f in d.fields)
    yield from (a.type for a in doc.attributes)
    for fn in doc.functions:
        yield from (p.type for p in (*fn.inputs, *fn.outputs))
        yield from (a.type for a in fn.attributes)
    for dt in doc.device_types:
        yield from (f.type for f in dt.fields)
        yield from (a.type for a in dt.attributes)
    for part in parts(doc):
        for node in part.dataflow.nodes:
            if isinstance(node, VariableNode | ConstantNode):
                yield node.type
            elif isinstance(node, InstanceNode) and node.generic is not None:
                yield from (p.type for p in node.generic.inputs)
                yield from (o.port.type for o in node.generic.outputs)


def _used(ctx: Context, doc: Document) -> Iterator[tuple[Document, str]]:
    """The texts of other documents that `doc`'s parts use: the ports of the functions
    its instances are of, the fields of its devices' types (where they are declared)."""
    for part in parts(doc):
        for node in part.dataflow.nodes:
            if isinstance(node, InstanceNode):
                found = ctx.function(node.function, doc)
                if found is None or found[1] is doc:
                    continue
                fn, owner = found
                if fn.generic and node.generic is not None:
                    continue  # written at the instance
                for p in (*fn.inputs, *fn.outputs):
                    yield owner, p.type
            elif isinstance(node, DeviceNode):
                dt = ctx.device_type(node.device_type, doc)
                if dt is not None and dt[1] is not doc:
                    for f in dt[0].fields:
                        yield dt[1], f.type


class _Table:
    def __init__(self) -> None:
        self.keys: dict[ty.Type, str] = {}  # a base type -> its key
        self.rep: dict[str, ty.Type] = {}  # a key -> the first type given it
        self.entries: dict[str, TypeEntry] = {}

    def key(self, t: ty.Type) -> str:
        b = ty.base_of(t)
        if isinstance(b, ty.ScalarType):
            b = ty.PREDEFINED[b.kind]  # compatible ignores STRING capacities
        got = self.keys.get(b)
        if got is not None:
            return got
        entry: TypeEntry
        if isinstance(b, ty.ScalarType):
            k, entry = b.kind, TypeEntry(kind="scalar")
        elif isinstance(b, ty.ArrayType):
            element = self.key(b.element)
            entry = TypeEntry(kind="array", length=b.length, element=element)
            if b.name is None:  # structural: equal keys are equal for compatible
                size = "" if b.length is None else f"{b.length} "
                k = f"ARRAY {size}OF {element}"
            else:
                k = self._unique(b.name)
        elif isinstance(b, ty.RecordType):
            fields = [TypeField(name=f.name, type=self.key(f.type)) for f in b.fields]
            k, entry = self._unique(b.name), TypeEntry(kind="record", fields=fields)
        else:
            assert isinstance(b, ty.EnumType)
            k, entry = self._unique(b.name), TypeEntry(kind="enum")
        self.keys[b] = k
        if k not in self.entries:
            self.entries[k] = entry
            self.rep[k] = b
        return k

    def _unique(self, name: str) -> str:
        k, n = name, 1
        while k in self.entries:
            n += 1
            k = f"{name}#{n}"
        return k

    def finish(self) -> dict[str, TypeEntry]:
        """The entries with their `into` lists: only arrays meet types of other keys."""
        arrays = [k for k, e in self.entries.items() if e.kind == "array"]
        out = dict(self.entries)
        for a in arrays:
            into = [b for b in arrays if b != a and ty.compatible(self.rep[b], self.rep[a])]
            if into:
                out[a] = out[a].model_copy(update={"into": into})
        return out


def document_types(ctx: Context) -> DocumentTypes:
    """The types table of `ctx`'s document."""
    doc = ctx.doc
    table = _Table()
    texts: dict[str, dict[str, str | None]] = {}
    complete = True
    count = 0
    written = ((doc, t) for t in _written(doc))
    for owner, text in (*written, *_used(ctx, doc)):
        scope = "" if owner is doc else owner.name
        got = texts.setdefault(scope, {})
        if text in got:
            continue
        if count >= MAX_TYPE_TEXTS or len(table.entries) >= MAX_TYPE_KEYS:
            complete = False
            break
        count += 1
        t = ctx.types(owner).resolve(text)
        got[text] = None if isinstance(t, str) else table.key(t)
    return DocumentTypes(
        texts={s: m for s, m in texts.items() if m}, types=table.finish(), complete=complete
    )
