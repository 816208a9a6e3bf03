"""The language rules written once (blocks/_rules.py, `Context.open_length`): the
operations, the checker, code generation and the table the server sends to the editor
(`document_ports`) give the same answers."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from blocks import STDLIB_DIR, Context, Workspace, document_ports, load, loads, out_ports, parts
from blocks._ops import out_ports as operation_out_ports
from blocks.model import InstanceNode
from codegen.doc2res import doc2res

ROOT = Path(__file__).resolve().parent.parent
DOCUMENTS = [
    ROOT / "examples" / "pick_and_place.json",
    ROOT / "examples" / "three_axis_servo.json",
    STDLIB_DIR / "std.json",
]


@pytest.mark.parametrize("path", DOCUMENTS, ids=lambda p: p.stem)
def test_operations_checker_and_table_give_every_node_the_same_out_ports(path: Path) -> None:
    doc = load(path)
    ctx = Context(Workspace(doc))
    table = document_ports(doc)
    seen = 0
    for part in parts(doc):
        for node in part.controlflow.nodes:
            checked = out_ports(ctx, part, node)
            assert checked is not None, node.id
            names = [p.name for p in checked]
            assert operation_out_ports(doc, part.controlflow.id, node.id) == names
            sent = table.out_ports[part.controlflow.id][node.id]
            assert sent is not None
            assert [(p.name, p.role) for p in sent] == [(p.name, p.role) for p in checked]
            seen += 1
    assert seen >= 5


def test_the_table_holds_the_interfaces_lengths() -> None:
    doc = load(DOCUMENTS[0])
    ctx = Context(Workspace(doc))
    table = document_ports(doc)
    lengths: dict[str, int] = {}
    for part in parts(doc):
        for node in part.dataflow.nodes:
            if isinstance(node, InstanceNode):
                iface = ctx.interface(part, node)
                if iface is not None and iface.array_length is not None:
                    lengths[node.id] = iface.array_length
    assert lengths  # PickAndPlace's Moves take their goals' lengths
    assert table.open_lengths[doc.body.dataflow.id] == lengths  # type: ignore[union-attr]


def _pick_and_place() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(DOCUMENTS[0].read_text(encoding="utf-8"))
    return data


def _named(data: dict[str, Any], name: str) -> str:
    ident: str = next(n["id"] for n in data["body"]["dataflow"]["nodes"] if n.get("name") == name)
    return ident


def test_a_named_array_type_fixes_an_open_array_as_its_base_does() -> None:
    # MoveP1's length can only come from its goal, a constant of an alias of ARRAY 2 OF
    # REAL: the checker and code generation both see the alias's length (the checker
    # used to look at the alias itself and leave the length unknown).
    data = _pick_and_place()
    data["types"].append(
        {"id": "tyV2", "kind": "alias", "name": "V2", "base": "ARRAY 2 OF REAL", "default": [0, 0]}
    )
    mp1 = _named(data, "MoveP1")
    df = data["body"]["dataflow"]
    df["connections"] = [c for c in df["connections"] if c["source"]["node"] != mp1]
    goal = next(c for c in df["connections"] if c["sinks"][0]["node"] == mp1)
    konst = next(n for n in df["nodes"] if n["id"] == goal["source"]["node"])
    assert konst["type"] == "ARRAY 2 OF REAL"
    konst["type"] = "V2"
    doc = loads(json.dumps(data))
    program = next(iter(parts(doc)))
    node = next(n for n in program.dataflow.nodes if n.id == mp1)
    assert isinstance(node, InstanceNode)
    assert Context(Workspace(doc)).open_length(program, node) == 2
    assert document_ports(doc).open_lengths[program.dataflow.id][mp1] == 2
    assert doc2res(doc).parts[f"{doc.name}/MoveP1"].length == 2


def test_inside_a_composite_the_checker_leaves_the_length_open_code_generation_fixes_it() -> None:
    # The checker judges std.Move once, for every instance: its open `goal` port feeding
    # Plan leaves Plan's length unknown there. Code generation elaborates each instance
    # of Move and passes the port's fixed type to the same rule (`known`).
    std = load(STDLIB_DIR / "std.json")
    ctx = Context(Workspace(std))
    move = next(p for p in parts(std) if p.name == "Move")
    plan = next(n for n in move.dataflow.nodes if getattr(n, "name", None) == "Plan")
    assert isinstance(plan, InstanceNode)
    assert ctx.open_length(move, plan) is None
    assert move.dataflow.id not in document_ports(std).open_lengths
    res = doc2res(load(DOCUMENTS[0]))
    assert res.parts["PickAndPlace/MoveP1/Plan"].length == 2
    assert res.parts["PickAndPlace/OpenF/Plan"].length == 1
