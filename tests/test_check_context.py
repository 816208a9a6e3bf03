"""Attribute scopes as the checker and the code generators see them (docs/language.md §3)."""

from __future__ import annotations

from blocks import Context, Workspace, new_program, parts
from blocks.build import Drawing
from blocks.model import AttributeDecl, FunctionDecl, PrimitiveImpl


def _attr(name: str, value: str | None, mode: str = "global") -> AttributeDecl:
    return AttributeDecl(id=f"a.{name}", name=name, type="REAL", value=value, mode=mode)  # type: ignore[arg-type]


def _program() -> Context:
    doc = new_program("P")
    doc.attributes = [_attr("gain", "1.0"), _attr("speed", "gain * 2.0")]
    doc.functions = [
        FunctionDecl(
            id="f.Scale",
            name="Scale",
            attributes=[
                AttributeDecl(id="fa.gain", name="gain", type="REAL", value="5.0"),
                AttributeDecl(id="fa.k", name="k", type="REAL", value="3.0"),
                AttributeDecl(id="fa.k2", name="k2", type="REAL", value="k * 2.0"),
            ],
            implementation=PrimitiveImpl(symbol="x"),
        )
    ]
    assert doc.body is not None
    Drawing(dataflow=doc.body.dataflow).inst("S", "Scale", id="i1", k="speed * 10.0")
    return Context(Workspace(doc))


def test_document_attributes_fold_in_the_document_scope() -> None:
    ctx = _program()
    program = next(iter(parts(ctx.doc)))
    scope = ctx.attributes(program)
    assert scope["speed"].value == 2.0
    assert scope["tick"].value == 0.001


def test_instance_settings_reach_the_sibling_defaults() -> None:
    ctx = _program()
    program = next(iter(parts(ctx.doc)))
    node = ctx.doc.body.dataflow.nodes[0]  # type: ignore[union-attr]
    attrs = ctx.instance_attributes(program, node)  # type: ignore[arg-type]
    assert attrs["k"].value == 20.0  # set by the instance, in the program's scope
    assert attrs["k2"].value == 40.0  # the declared default sees the setting
    assert attrs["gain"].value == 5.0
