"""The types table the server sends with every document (blocks/_check/_typetable.py,
docs/api.md "Types") against the checker it is taken from: for every pair of types a
document writes or uses, the table says a value of one flows into the other exactly when
the checker's `compatible` accepts the connection; its structures are the resolved
types' own. Over the examples, the corpus of valid programs, the standard library and a
document made to hold what makes matching subtle (subranges, aliases, named arrays,
open arrays, records of one name in two documents)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from blocks import (
    STDLIB_DIR,
    Context,
    Document,
    DocumentPorts,
    Workspace,
    check,
    document_ports,
    load,
    loads,
    package_libraries,
)
from blocks import types as ty

ROOT = Path(__file__).resolve().parent.parent
DOCUMENTS = [
    ROOT / "examples" / "pick_and_place.json",
    ROOT / "examples" / "three_axis_servo.json",
    STDLIB_DIR / "std.json",
    *sorted(p for p in (ROOT / "tests" / "programs").glob("*.json") if ".expect." not in p.name),
]

_TYPES = 0


def _decl(kind: str, name: str, **rest: Any) -> dict[str, Any]:
    global _TYPES
    _TYPES += 1
    return {"id": f"ty{_TYPES}", "kind": kind, "name": name, **rest}


def _port(name: str, type_: str) -> dict[str, Any]:
    return {"id": f"p.{name}", "name": name, "type": type_}


# A library `geo` and a program importing it, each with a `Pose` of its own.
GEO: dict[str, Any] = {
    "kind": "library",
    "name": "geo",
    "version": "1.0",
    "types": [
        _decl("record", "Pose", fields=[{"name": "x", "type": "REAL"}]),
        _decl("array", "Vec3", length=3, element="REAL"),
        _decl("array", "Trio", length=3, element="REAL"),
        _decl("alias", "Dist", base="REAL", default=1.0),
        _decl("subrange", "Small", base="INTEGER", low=0, high=10),
        _decl("enum", "Mode", values=["Idle", "Busy"]),
        _decl("subrange", "Active", base="Mode", low="Busy", high="Busy"),
        _decl("array", "Poses", length=2, element="Pose"),
    ],
    "functions": [
        {
            "id": "fn.Shift",
            "name": "Shift",
            "inputs": [_port("v", "ARRAY OF REAL"), _port("p", "Pose"), _port("t", "Vec3")],
            "outputs": [
                _port("w", "ARRAY OF REAL"),
                _port("m", "Mode"),
                _port("s", "ARRAY OF Small"),
            ],
        }
    ],
}

_NODES = [
    "REAL",
    "Dist",
    "geo.Dist",
    "INTEGER",
    "Small",
    "STRING",
    "CHAR",
    "Pose",
    "geo.Pose",
    "Vec3",
    "Trio",
    "Mine",
    "ARRAY 3 OF REAL",
    "ARRAY 3 OF Dist",
    "ARRAY 3 OF INTEGER",
    "ARRAY 3 OF Small",
    "ARRAY 2 OF REAL",
    "ARRAY 2 OF Vec3",
    "ARRAY 2 OF ARRAY 3 OF REAL",
    "ARRAY 2 OF Trio",
    "ARRAY 2 OF Pose",
    "ARRAY 2 OF geo.Pose",
    "geo.Poses",
    "Mode",
    "Active",
    "Nowhere",
    "ARRAY 2 OF Nowhere",
]

PROGRAM: dict[str, Any] = {
    "kind": "program",
    "name": "Subtle",
    "imports": [{"library": "geo", "version": "1.0"}],
    "types": [
        _decl(
            "record", "Pose", fields=[{"name": "x", "type": "REAL"}, {"name": "y", "type": "REAL"}]
        ),
        _decl("alias", "Mine", base="geo.Vec3", default=[1, 2, 3]),
    ],
    "functions": [
        {
            "id": "fn.Local",
            "name": "Local",
            "inputs": [_port("q", "ARRAY OF Pose"), _port("r", "ARRAY OF ARRAY 3 OF REAL")],
            "outputs": [_port("o", "ARRAY OF Vec3")],
        }
    ],
    "body": {
        "dataflow": {
            "id": "df1",
            "nodes": [
                *(
                    {"id": f"v{i}", "kind": "variable", "name": f"v{i}", "type": t}
                    for i, t in enumerate(_NODES)
                ),
                {"id": "i1", "kind": "instance", "name": "S", "function": "geo.Shift"},
            ],
            "connections": [],
        },
        "controlflow": {"id": "cf2", "nodes": [{"id": "s3", "kind": "start"}]},
    },
}


def _subtle() -> tuple[Document, dict[str, Document]]:
    geo = loads(json.dumps(GEO))
    return loads(json.dumps(PROGRAM)), {"geo": geo}


def _documents() -> Iterator[tuple[str, Document, dict[str, Document] | None]]:
    for path in DOCUMENTS:
        yield path.stem, load(path), None
    doc, libs = _subtle()
    yield "subtle", doc, libs


CASES = list(_documents())


def _context(doc: Document, libs: dict[str, Document] | None) -> tuple[Context, DocumentPorts]:
    if libs is None:
        return Context(Workspace(doc)), document_ports(doc)

    def loader(name: str, version: str) -> Document | None:
        return libs.get(name)

    return Context(Workspace(doc, loader)), document_ports(doc, loader)


def _pairs(ctx: Context, table: DocumentPorts) -> list[tuple[ty.Type, str]]:
    """Every type of the table with its key: the texts' types, resolved as the checker
    resolves them, and the fields and elements below them (walked in the table and in
    the type together, which must agree on the way)."""
    docs = {"": ctx.doc, **ctx.library_docs(ctx.doc)}
    out: list[tuple[ty.Type, str]] = []

    def walk(t: ty.Type, key: str) -> None:
        out.append((t, key))
        entry = table.types.types[key]
        b = ty.base_of(t)
        if isinstance(b, ty.ScalarType):
            assert (entry.kind, key) == ("scalar", b.kind)
        elif isinstance(b, ty.EnumType):
            assert entry.kind == "enum"
        elif isinstance(b, ty.RecordType):
            assert entry.kind == "record"
            assert [f.name for f in entry.fields] == [f.name for f in b.fields]
            for spec, f in zip(b.fields, entry.fields, strict=True):
                walk(spec.type, f.type)
        else:
            assert isinstance(b, ty.ArrayType)
            assert (entry.kind, entry.length) == ("array", b.length)
            assert entry.element is not None
            walk(b.element, entry.element)

    for scope, texts in table.types.texts.items():
        env = ctx.types(docs[scope])
        for text, key in texts.items():
            t = env.resolve(text)
            if isinstance(t, str):
                assert key is None, (text, t)
            else:
                assert key is not None, text
                walk(t, key)
    return out


def _flows(table: DocumentPorts, source: str, sink: str) -> bool:
    return source == sink or sink in table.types.types[source].into


@pytest.mark.parametrize(("name", "doc", "libs"), CASES, ids=[c[0] for c in CASES])
def test_the_table_matches_types_exactly_as_the_checker_does(
    name: str, doc: Document, libs: dict[str, Document] | None
) -> None:
    ctx, table = _context(doc, libs)
    assert table.types.complete
    pairs = _pairs(ctx, table)
    assert len({k for _, k in pairs}) >= 5
    for s, ks in pairs:
        for t, kt in pairs:
            assert _flows(table, ks, kt) == ty.compatible(t, s), (
                ty.format_type(s),
                ty.format_type(t),
            )


def test_the_table_holds_every_type_text_a_document_writes_and_the_ones_it_uses() -> None:
    doc, libs = _subtle()
    _, table = _context(doc, libs)
    texts = table.types.texts
    assert set(_NODES) <= set(texts[""])
    assert texts[""]["Nowhere"] is None and texts[""]["ARRAY 2 OF Nowhere"] is None
    # Shift's ports, as written in geo (where `Pose` is geo's, not the program's)
    assert set(texts["geo"]) == {"ARRAY OF REAL", "Pose", "Vec3", "Mode", "ARRAY OF Small"}
    assert texts["geo"]["Pose"] == texts[""]["geo.Pose"] != texts[""]["Pose"]
    # subranges and aliases are keyed as their base; a named array by its name
    assert texts[""]["Small"] == "INTEGER" and texts[""]["Dist"] == "REAL"
    assert texts[""]["ARRAY 3 OF Small"] == texts[""]["ARRAY 3 OF INTEGER"] == "ARRAY 3 OF INTEGER"
    assert texts[""]["Mine"] == texts[""]["Vec3"] == "Vec3"
    assert texts[""]["Active"] == texts[""]["Mode"] == "Mode"
    pose = table.types.types[texts[""]["Pose"]]  # type: ignore[index]
    assert [f.name for f in pose.fields] == ["x", "y"]


def test_the_answer_of_a_huge_document_is_bounded_and_says_so() -> None:
    from blocks._check._typetable import MAX_TYPE_KEYS, MAX_TYPE_TEXTS  # the bound itself

    data = dict(PROGRAM, imports=[], types=[], functions=[])
    nodes = [
        {"id": f"v{n}", "kind": "variable", "name": f"v{n}", "type": f"ARRAY {n} OF REAL"}
        for n in range(1, MAX_TYPE_TEXTS + 200)
    ]
    data["body"] = dict(PROGRAM["body"], dataflow={"id": "df1", "nodes": nodes, "connections": []})
    table = document_ports(loads(json.dumps(data))).types
    assert not table.complete
    assert sum(len(t) for t in table.texts.values()) <= MAX_TYPE_TEXTS
    assert len(table.types) <= MAX_TYPE_KEYS + 33  # the last text's nested types


def test_the_checker_refuses_a_connection_exactly_when_the_table_says_no_match() -> None:
    # The checker itself, not its helper: every fixed type of the subtle program feeds an
    # expression instance's input of every other such type, one connection each; C005
    # (types differ) comes for a connection exactly when the table has no match. (Open
    # arrays are left out: an instance fixes their length, which the table, for the
    # editor's hand, leaves open.)
    doc, libs = _subtle()
    _, table = _context(doc, libs)
    own = table.types.texts[""]

    def fixed_type(text: str) -> bool:
        key = own[text]
        return key is not None and (
            table.types.types[key].kind != "array" or table.types.types[key].length is not None
        )

    fixed = [t for t in dict.fromkeys(_NODES) if fixed_type(t)]
    assert len(fixed) >= 20
    data = json.loads(json.dumps(PROGRAM))
    data["imports"].append({"library": "std", "version": "1.0"})
    nodes = [
        {"id": f"v{i}", "kind": "variable", "name": f"v{i}", "type": t} for i, t in enumerate(fixed)
    ]
    connections = []
    expected: dict[str, bool] = {}
    for j, sink in enumerate(fixed):
        inputs = [_port(f"x{i}", sink) for i in range(len(fixed))]
        for p in inputs:
            p["id"] = f"e{j}.{p['id']}"
        nodes.append(
            {
                "id": f"e{j}",
                "kind": "instance",
                "name": f"E{j}",
                "function": "std.Expr",
                "generic": {"inputs": inputs, "outputs": []},
            }
        )
        for i, source in enumerate(fixed):
            cid = f"c{i}_{j}"
            connections.append(
                {
                    "id": cid,
                    "source": {"node": f"v{i}", "path": []},
                    "sinks": [{"node": f"e{j}", "path": [f"x{i}"]}],
                }
            )
            expected[cid] = _flows(table, own[source], own[sink])  # type: ignore[arg-type]
    data["body"]["dataflow"] = {"id": "df1", "nodes": nodes, "connections": connections}
    program = loads(json.dumps(data))

    def loader(name: str, version: str) -> Document | None:
        return libs.get(name) or package_libraries(name, version)

    refused = {d.ref.element for d in check(program, loader) if d.code == "C005"}
    assert {c for c, ok in expected.items() if not ok} == refused
    assert len(refused) > len(fixed)  # not a vacuous agreement
