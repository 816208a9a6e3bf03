"""View consistency rules (V): one small document per rule, breaking exactly that rule."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from blocks import Diagnostic, apply_ops, build, parse_operations
from blocks._check._views import CODES, views_consistent
from blocks.model import (
    ActionNode,
    Connection,
    ControlFlowView,
    Document,
    EndNode,
    Endpoint,
    FlowConnection,
    FlowPort,
)

REAL = {"type": "REAL"}


def program() -> Document:
    """F, G instances (i1, i2 by name), a variable, a device, each instance in its action,
    no flow connections."""
    dr = build.Drawing()
    dr.start(id="s")
    doc = build.program("P", dr, imports=())
    ops = parse_operations(
        [
            {
                "op": "add_function",
                "name": "F",
                "inputs": [{"name": "u", **REAL}],
                "outputs": [{"name": "y", **REAL}],
            },
            {"op": "add_device_type", "name": "Axis", "fields": [{"name": "pos", **REAL}]},
            {"op": "add_instance", "view": "df", "function": "F", "name": "A"},
            {"op": "add_instance", "view": "df", "function": "F", "name": "B"},
            {"op": "add_variable", "view": "df", "type": "REAL", "name": "v"},
            {"op": "add_device", "view": "df", "device_type": "Axis", "name": "x"},
        ]
    )
    doc = apply_ops(doc, ops).document
    assert views_consistent(doc) == []
    return doc


def ids(doc: Document) -> dict[str, str]:
    """name → id of the data-flow nodes, and `act:<name>` → id of each one's action."""
    assert doc.body is not None
    out = {getattr(n, "name", None) or n.id: n.id for n in doc.body.dataflow.nodes}
    for n in doc.body.controlflow.nodes:
        if isinstance(n, ActionNode):
            name = next(k for k, v in out.items() if v == n.instances[0])
            out[f"act:{name}"] = n.id
    return out


def broken(
    change: Callable[[Document, dict[str, str]], None],
) -> tuple[list[Diagnostic], dict[str, str]]:
    doc = program()
    names = ids(doc)
    change(doc, names)
    return views_consistent(Document.model_validate(doc.model_dump())), names


def only(diags: list[Diagnostic], code: str) -> list[Diagnostic]:
    assert {d.code for d in diags} == {code}, [d.format() for d in diags]
    return diags


def _cf(doc: Document) -> ControlFlowView:
    assert doc.body is not None
    return doc.body.controlflow


def _action(doc: Document, ident: str) -> ActionNode:
    node = next(n for n in _cf(doc).nodes if n.id == ident)
    assert isinstance(node, ActionNode)
    return node


def test_codes_have_titles_and_severities() -> None:
    assert all(sev in ("error", "warning") and title for sev, title in CODES.values())
    assert sorted(CODES) == [f"V{k:03}" for k in range(1, 15)]


def test_v001_instance_in_no_action() -> None:
    def change(doc: Document, n: dict[str, str]) -> None:
        _cf(doc).nodes = [x for x in _cf(doc).nodes if x.id != n["act:A"]]

    diags, n = broken(change)
    (d,) = only(diags, "V001")
    assert (d.ref.view, d.ref.element) == ("df", n["A"])


def test_v002_instance_in_several_actions() -> None:
    def change(doc: Document, n: dict[str, str]) -> None:
        _cf(doc).nodes.append(ActionNode(id="extra", instances=[n["A"]]))

    diags, n = broken(change)
    (d,) = only(diags, "V002")
    assert d.ref.element == n["A"]
    assert {r.element for r in d.related} == {n["act:A"], "extra"}


def test_v003_action_names_a_missing_element() -> None:
    def change(doc: Document, n: dict[str, str]) -> None:
        _action(doc, n["act:A"]).instances = [n["A"], "ghost"]

    diags, n = broken(change)
    (d,) = only(diags, "V003")
    assert (d.ref.view, d.ref.element) == ("cf", n["act:A"])
    assert "ghost" in d.message


def test_v003_names_an_instance_of_another_part() -> None:
    doc = program()
    n = ids(doc)
    fn = doc.functions[0].id
    doc = apply_ops(
        doc,
        parse_operations(
            [
                {
                    "op": "set_implementation",
                    "declaration": fn,
                    "implementation": {"kind": "composite"},
                }
            ]
        ),
    ).document
    impl = doc.functions[0].implementation
    impl.controlflow.nodes.append(ActionNode(id="stray", instances=[n["A"]]))  # type: ignore[union-attr]
    diags = views_consistent(doc)
    assert {(d.code, d.ref.element) for d in diags} == {("V003", "stray")}


def test_v004_action_names_a_non_instance() -> None:
    def change(doc: Document, n: dict[str, str]) -> None:
        _action(doc, n["act:A"]).instances = [n["A"], n["v"]]

    diags, n = broken(change)
    (d,) = only(diags, "V004")
    assert d.ref.element == n["act:A"]
    assert [r.element for r in d.related] == [n["v"]]


def test_v005_action_splits_a_data_triggered_set() -> None:
    def change(doc: Document, n: dict[str, str]) -> None:
        assert doc.body is not None
        doc.body.dataflow.connections.append(
            Connection(
                id="c",
                source=Endpoint(node=n["A"], path=["y"]),
                sinks=[Endpoint(node=n["B"], path=["u"])],
            )
        )

    diags, n = broken(change)
    only(diags, "V005")
    assert {d.ref.element for d in diags} == {n["act:A"], n["act:B"]}
    assert all({r.element for r in d.related} == {n["A"], n["B"]} for d in diags)


def test_v006_action_joins_different_sets() -> None:
    def change(doc: Document, n: dict[str, str]) -> None:
        _action(doc, n["act:A"]).instances = [n["A"], n["B"]]
        _cf(doc).nodes = [x for x in _cf(doc).nodes if x.id != n["act:B"]]

    diags, n = broken(change)
    (d,) = only(diags, "V006")
    assert d.ref.element == n["act:A"]
    assert [r.element for r in d.related] == [n["A"], n["B"]]


def test_v007_device_missing_from_uses() -> None:
    def change(doc: Document, n: dict[str, str]) -> None:
        _cf(doc).uses = []

    diags, n = broken(change)
    (d,) = only(diags, "V007")
    assert (d.ref.view, d.ref.element) == ("df", n["x"])


@pytest.mark.parametrize(
    ("extra", "code"),
    [("ghost", "V008"), ("A", "V009"), ("x", "V010")],
)
def test_v008_v009_v010_uses_list(extra: str, code: str) -> None:
    def change(doc: Document, n: dict[str, str]) -> None:
        _cf(doc).uses = [*_cf(doc).uses, n.get(extra, extra)]

    diags, n = broken(change)
    (d,) = only(diags, code)
    assert (d.ref.view, d.ref.element) == ("cf", n.get(extra, extra))


def test_v011_action_without_instances() -> None:
    def change(doc: Document, n: dict[str, str]) -> None:
        _cf(doc).nodes.append(ActionNode(id="empty", instances=[]))

    diags, _ = broken(change)
    (d,) = only(diags, "V011")
    assert d.ref.element == "empty"


@pytest.mark.parametrize(
    ("source", "target", "code"), [("ghost", "s", "V012"), ("s", "ghost", "V013")]
)
def test_v012_v013_flow_connection_to_missing_nodes(source: str, target: str, code: str) -> None:
    def change(doc: Document, n: dict[str, str]) -> None:
        _cf(doc).connections.append(
            FlowConnection(id="f", source=FlowPort(node=source, port="out"), target=target)
        )

    diags, _ = broken(change)
    (d,) = only(diags, code)
    assert d.ref.element == "f"


def test_v014_scope_names_a_missing_path() -> None:
    def change(doc: Document, n: dict[str, str]) -> None:
        _cf(doc).nodes.append(EndNode(id="e", scope="nowhere"))

    diags, _ = broken(change)
    (d,) = only(diags, "V014")
    assert d.ref.element == "e"


def test_registered_with_the_checker() -> None:
    from blocks import codes

    assert set(CODES) <= set(codes())
