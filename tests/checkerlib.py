"""Small documents for checker tests, built in a few lines.

`program()` is an empty program with a handful of local declarations (so that tests do
not depend on the standard library):

- `Scale`  — primitive function: input `x: REAL`, output `y: REAL`, attribute
  `k: REAL := 1.0`, events `done`.
- `Pair`   — primitive function: input `p: Pt` (a record of `x`, `y: REAL`), output
  `q: Pt`, events `done`.
- `Hold`   — primitive function: input `x: REAL`, bidirectional output `state: REAL`.
- `Stream` — primitive function: continuous input `x: REAL`, continuous output `y: REAL`.
- `Move`   — primitive function: input `goal: ARRAY OF REAL`, continuous bidirectional
  output `pos: ARRAY OF REAL`, events `done`, `failed`.
- `Eval`   — the generic expression evaluator (primitive).
- `Axis`   — primitive device type: continuous fields `pos` (in), `x` (out), `mode`
  (inout, INTEGER), attribute `channel: INTEGER` (no default).
- the record type `Pt`.

The program's data-flow view is `df`, its control-flow view `cf`. Nodes and connections
are added with the one document builder, `blocks.build.Drawing` (`drawing(doc, view)`
draws into a view of the document; `instance`, `variable`, `connect`, … are one-node
shorthands for it), and one checker module is run.
"""

from __future__ import annotations

from collections.abc import Iterable
from types import ModuleType
from typing import Any, Literal

from blocks import Context, Diagnostic, LibraryLoader, Workspace
from blocks import codes as checker_codes
from blocks.build import Drawing
from blocks.model import (
    AttributeDecl,
    Body,
    CompositeImpl,
    ControlFlowView,
    DataFlowView,
    DeviceTypeDecl,
    Document,
    FieldDecl,
    FunctionDecl,
    GenericOutput,
    GenericSpec,
    PortDecl,
    PrimitiveImpl,
    RecordField,
    RecordTypeDecl,
)

Flow = Literal["discrete", "continuous"]
Direction = Literal["in", "out", "inout"]
Mode = Literal["local", "global"]


def port(
    id: str,
    name: str,
    type: str = "REAL",
    *,
    flow: Flow = "discrete",
    bidirectional: bool = False,
) -> PortDecl:
    return PortDecl(id=id, name=name, type=type, flow=flow, bidirectional=bidirectional)


def field(id: str, name: str, type: str = "REAL", direction: Direction = "inout") -> FieldDecl:
    return FieldDecl(id=id, name=name, type=type, direction=direction)


def attribute(
    id: str, name: str, type: str = "REAL", value: str | None = None, mode: Mode = "global"
) -> AttributeDecl:
    return AttributeDecl(id=id, name=name, type=type, value=value, mode=mode)


def primitive(symbol: str = "prim") -> PrimitiveImpl:
    return PrimitiveImpl(symbol=symbol)


def composite(view: str) -> CompositeImpl:
    """An empty composite implementation with views `<view>.df` and `<view>.cf`."""
    return CompositeImpl(
        dataflow=DataFlowView(id=f"{view}.df"), controlflow=ControlFlowView(id=f"{view}.cf")
    )


def declarations() -> tuple[list[RecordTypeDecl], list[FunctionDecl], list[DeviceTypeDecl]]:
    pt = RecordTypeDecl(
        id="t.Pt",
        name="Pt",
        fields=[RecordField(name="x", type="REAL"), RecordField(name="y", type="REAL")],
    )
    functions = [
        FunctionDecl(
            id="f.Scale",
            name="Scale",
            inputs=[port("f.Scale.x", "x")],
            outputs=[port("f.Scale.y", "y")],
            attributes=[attribute("f.Scale.k", "k", "REAL", "1.0")],
            implementation=primitive("scale"),
        ),
        FunctionDecl(
            id="f.Pair",
            name="Pair",
            inputs=[port("f.Pair.p", "p", "Pt")],
            outputs=[port("f.Pair.q", "q", "Pt")],
            implementation=primitive("pair"),
        ),
        FunctionDecl(
            id="f.Hold",
            name="Hold",
            inputs=[port("f.Hold.x", "x")],
            outputs=[port("f.Hold.state", "state", bidirectional=True)],
            implementation=primitive("hold"),
        ),
        FunctionDecl(
            id="f.Stream",
            name="Stream",
            inputs=[port("f.Stream.x", "x", flow="continuous")],
            outputs=[port("f.Stream.y", "y", flow="continuous")],
            implementation=primitive("stream"),
        ),
        FunctionDecl(
            id="f.Move",
            name="Move",
            inputs=[port("f.Move.goal", "goal", "ARRAY OF REAL")],
            outputs=[
                port("f.Move.pos", "pos", "ARRAY OF REAL", flow="continuous", bidirectional=True)
            ],
            events=["done", "failed"],
            implementation=primitive("move"),
        ),
        FunctionDecl(id="f.Eval", name="Eval", generic=True, implementation=primitive("eval")),
    ]
    devices = [
        DeviceTypeDecl(
            id="d.Axis",
            name="Axis",
            fields=[
                field("d.Axis.pos", "pos", direction="in"),
                field("d.Axis.x", "x", direction="out"),
                field("d.Axis.mode", "mode", "INTEGER", direction="inout"),
            ],
            attributes=[attribute("d.Axis.channel", "channel", "INTEGER")],
            implementation=primitive("axis"),
        )
    ]
    return [pt], functions, devices


def program(name: str = "P", *, body: bool = True) -> Document:
    types, functions, devices = declarations()
    return Document(
        kind="program",
        name=name,
        types=list(types),
        functions=functions,
        device_types=devices,
        body=Body(dataflow=DataFlowView(id="df"), controlflow=ControlFlowView(id="cf"))
        if body
        else None,
    )


def library(name: str = "lib") -> Document:
    """A library with the same declarations as `program()` (ids prefixed by `name`)."""
    doc = program(name, body=False).model_copy(update={"kind": "library"})
    return Document.model_validate(_prefix_ids(doc.model_dump(), f"{name}:"))


def _prefix_ids(data: Any, prefix: str) -> Any:
    if isinstance(data, dict):
        return {
            k: (
                prefix + v
                if k == "id" and isinstance(v, str) and v != "doc"
                else _prefix_ids(v, prefix)
            )
            for k, v in data.items()
        }
    if isinstance(data, list):
        return [_prefix_ids(v, prefix) for v in data]
    return data


def dataflow(doc: Document, view: str | None = None) -> DataFlowView:
    """The program's data-flow view, or the one with id `view` (a composite part's)."""
    if view is None or (doc.body is not None and doc.body.dataflow.id == view):
        assert doc.body is not None
        return doc.body.dataflow
    for decl in (*doc.functions, *doc.device_types):
        impl = decl.implementation
        if isinstance(impl, CompositeImpl) and impl.dataflow.id == view:
            return impl.dataflow
    raise KeyError(view)


def drawing(doc: Document, view: str | None = None) -> Drawing:
    """The one document builder (`blocks.build.Drawing`) drawing into the program's
    data-flow view, or into the one with id `view`."""
    return Drawing(dataflow=dataflow(doc, view))


# Shorthands for one node or connection each, `(doc, id, ...)` as the tests read best;
# `drawing` does the work.


def instance(
    doc: Document,
    id: str,
    function: str,
    name: str | None = None,
    *,
    view: str | None = None,
    attributes: dict[str, str] | None = None,
    array_length: int | None = None,
    generic: GenericSpec | None = None,
) -> str:
    return drawing(doc, view).inst(
        name or id,
        function,
        id=id,
        generic=generic,
        array_length=array_length,
        **(attributes or {}),
    )


def generic_spec(
    inputs: Iterable[PortDecl] = (), outputs: Iterable[tuple[PortDecl, str]] = ()
) -> GenericSpec:
    return GenericSpec(
        inputs=list(inputs), outputs=[GenericOutput(port=p, formula=f) for p, f in outputs]
    )


def device(
    doc: Document,
    id: str,
    device_type: str = "Axis",
    name: str | None = None,
    *,
    view: str | None = None,
    attributes: dict[str, str] | None = None,
) -> str:
    """A device (not in a control flow's `uses`); an `Axis` gets `channel = 0` unless told."""
    if attributes is None and device_type == "Axis":
        attributes = {"channel": "0"}
    return drawing(doc, view).device(
        name or id, device_type, id=id, used=False, **(attributes or {})
    )


def variable(
    doc: Document,
    id: str,
    type: str = "REAL",
    name: str | None = None,
    *,
    initial: Any = None,
    view: str | None = None,
) -> str:
    return drawing(doc, view).var(name, type, initial, id=id)


def constant(
    doc: Document, id: str, type: str = "REAL", value: Any = 0.0, *, view: str | None = None
) -> str:
    return drawing(doc, view).const(type, value, id=id)


def port_node(doc: Document, id: str, port_name: str, *, view: str) -> str:
    return drawing(doc, view).port(port_name, id=id)


def connect(doc: Document, id: str, source: str, *sinks: str, view: str | None = None) -> str:
    """A connection; its ends `"inst.pos.x"` (`blocks.build.endpoint`: digits are indices)."""
    return drawing(doc, view).conn(source, *sinks, id=id)


def loader_for(*libraries: Document) -> LibraryLoader:
    libs = {lib.name: lib for lib in libraries}

    def load(name: str, version: str) -> Document | None:
        lib = libs.get(name)
        if lib is None or (version and lib.version != version):
            return None
        return lib

    return load


def context(doc: Document, *libraries: Document) -> Context:
    return Context(Workspace(doc, loader_for(*libraries)))


def run(module: ModuleType, doc: Document, *libraries: Document) -> list[Diagnostic]:
    """The diagnostics one checker module gives for `doc`."""
    checker_codes()  # every rule module's codes registered, as `check` has them
    ctx = context(doc, *libraries)
    return list(module.check(ctx))


def codes(diags: Iterable[Diagnostic]) -> list[str]:
    return [d.code for d in diags]


def only(diags: Iterable[Diagnostic], code: str) -> list[Diagnostic]:
    return [d for d in diags if d.code == code]


def one(diags: list[Diagnostic], code: str) -> Diagnostic:
    """The single diagnostic with `code` (fails the test otherwise)."""
    found = only(diags, code)
    assert len(found) == 1, f"expected one {code}, got {[d.format() for d in diags]}"
    return found[0]


def related_elements(d: Diagnostic) -> set[str | None]:
    return {r.element for r in d.related}
