"""Small documents for the control-flow, causality, timing and conflict checkers.

Every document is a program with these local declarations:
- `F` (primitive): input `x`, output `y` (REAL), event `done`;
- `G` (primitive): input `a`, output `z` (REAL), events `done`, `failed`;
- `Expr` (primitive, generic): the expression evaluator;
- `H` (composite function): attribute `T_h` (REAL, default 0.01), events `done`; its
  control flow is `start → timer(T_h)-driven Fh … → terminal done`;
- `Dev` (composite device type): field `pos` (REAL, in), attribute `T_dev` (0.02); its
  control flow is `start → body → end`.
The program's own views are drawn with the one document builder, `blocks.build.Drawing`
(docs/testing.md): `drawing()` gives an empty one, `standard_drawing()` one with the standard
data flow, `program(drawing)` the document.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from types import ModuleType
from typing import Literal

from blocks import Context, Diagnostic, Workspace, build
from blocks import codes as checker_codes
from blocks.build import Drawing
from blocks.model import (
    AttributeDecl,
    DeviceTypeDecl,
    Document,
    FieldDecl,
    FunctionDecl,
    PortDecl,
    PrimitiveImpl,
)

Join = Literal["all", "first"]


def drawing(dataflow: str = "df", controlflow: str = "cf") -> Drawing:
    """An empty drawing (`blocks.build.Drawing`) whose flow connections are named by their
    ends, `<source>-<port>-<target>`, as the assertions name them."""
    return Drawing(dataflow=dataflow, controlflow=controlflow, flow_ids="ends")


def real(name: str) -> PortDecl:
    return PortDecl(id=f"p-{name}", name=name, type="REAL")


def prim(
    name: str,
    inputs: Iterable[str] = (),
    outputs: Iterable[str] = (),
    events: Iterable[str] = ("done",),
) -> FunctionDecl:
    return FunctionDecl(
        id=f"fn-{name}",
        name=name,
        inputs=[real(i) for i in inputs],
        outputs=[real(o) for o in outputs],
        events=list(events),
        implementation=PrimitiveImpl(symbol=name.lower()),
    )


def composite_h() -> FunctionDecl:
    """`H`: a timer(T_h) drives Fh; a wait on another timer ends it after 1 s."""
    dr = drawing("h-df", "h-cf")
    dr.inst("Fh", "F", id="fh")
    dr.start(id="h-start")
    dr.parallel("first", id="h-par", ids=["h-p1"])
    dr.start(id="h-s1", scope="h-p1")
    dr.timer("T_h", id="h-timer", scope="h-p1")
    dr.action("fh", id="h-act", scope="h-p1")
    dr.wait("NOW() >= 1.0", id="h-wait", ids=["h-c1"], scope="h-p1")
    dr.end(id="h-end", scope="h-p1")
    dr.terminal("done", id="h-done")
    dr.flow("h-start", "out", "h-par")
    dr.flow("h-timer", "event", "h-act")
    dr.flow("h-s1", "out", "h-wait")
    dr.flow("h-wait", "h-c1", "h-end")
    dr.flow("h-par", "done", "h-done")
    return FunctionDecl(
        id="fn-H",
        name="H",
        events=["done"],
        attributes=[AttributeDecl(id="a-T_h", name="T_h", type="REAL", value="0.01")],
        implementation=dr.implementation(),
    )


def device_dev() -> DeviceTypeDecl:
    dr = drawing("dev-df", "dev-cf")
    dr.start(id="dev-start")
    dr.body(id="dev-body")
    dr.end(id="dev-end")
    dr.flow("dev-start", "out", "dev-body")
    dr.flow("dev-body", "out", "dev-end")
    return DeviceTypeDecl(
        id="dt-Dev",
        name="Dev",
        fields=[
            FieldDecl(id="f-pos", name="pos", type="REAL", direction="in"),
            FieldDecl(id="f-vec", name="vec", type="ARRAY 3 OF REAL", direction="in"),
        ],
        attributes=[AttributeDecl(id="a-T_dev", name="T_dev", type="REAL", value="0.02")],
        implementation=dr.implementation(),
    )


def standard_functions() -> list[FunctionDecl]:
    return [
        prim("F", ["x"], ["y"], ["done"]),
        prim("G", ["a"], ["z"], ["done", "failed"]),
        FunctionDecl(
            id="fn-Expr", name="Expr", generic=True, implementation=PrimitiveImpl(symbol="expr")
        ),
        composite_h(),
    ]


def program(
    dr: Drawing,
    *,
    attributes: Iterable[AttributeDecl] = (),
    functions: Iterable[FunctionDecl] = (),
    device_types: Iterable[DeviceTypeDecl] = (),
) -> Document:
    """The program `Test` drawn in `dr`, with the local declarations above (and more)."""
    return build.program(
        "Test",
        dr,
        imports=(),
        attributes=attributes,
        functions=[*standard_functions(), *functions],
        device_types=[device_dev(), *device_types],
    )


def standard_drawing() -> Drawing:
    """A `drawing` whose data flow has instances `f` (F), `g` (G), `h` (H); variables `v`
    (REAL), `flag` (BOOLEAN); device `d` (Dev, not in the control flow's `uses`)."""
    dr = drawing()
    dr.inst("f", "F", id="f")
    dr.inst("g", "G", id="g")
    dr.inst("h", "H", id="h")
    dr.var("v", id="v")
    dr.var("flag", "BOOLEAN", id="flag")
    dr.device("d", "Dev", id="d", used=False)
    return dr


def good_program() -> Document:
    """start → f → g; g.done → terminal done; g.failed → terminal error."""
    dr = drawing()
    dr.inst("f", "F", id="f")
    dr.inst("g", "G", id="g")
    dr.var("v", id="v")
    dr.conn("f.y", "v", id="w1")
    dr.start(id="start")
    dr.action("f", id="af")
    dr.action("g", id="ag")
    dr.terminal("done", id="t-done")
    dr.terminal("error", id="t-err")
    dr.flow("start", "out", "af")
    dr.flow("af", "done", "ag")
    dr.flow("ag", "done", "t-done")
    dr.flow("ag", "failed", "t-err")
    return program(dr)


def rich_program() -> Document:
    """A correct program using every kind of node:
    start → h (aborted by an interrupt on `v > 1.0`) → parallel(first){
    [a 20 ms timer drives f; a wait for NOW() >= 2.0 ends the path] ∥
    [a case on `flag` runs g or ends] } → terminal done; the device `d` is used."""
    dr = standard_drawing()
    dr.conn("f.y", "d.pos", id="w1")
    dr.conn("g.z", "v", id="w2")
    dr.conn("v", "f.x", id="w3")
    dr.cf.uses = ["d"]
    dr.start(id="start")
    dr.interrupt("v > 1.0", id="irq")
    dr.action("h", id="ah", external=[dr.external("stop", source="irq")])
    dr.parallel("first", id="p", ids=["p1", "p2"])
    dr.start(id="s1", scope="p1")
    dr.timer("0.02", id="tm", scope="p1")
    dr.action("f", id="af", scope="p1")
    dr.wait("NOW() >= 2.0", id="w", ids=["c1"], scope="p1")
    dr.end(id="e1", scope="p1")
    dr.start(id="s2", scope="p2")
    dr.case("flag", id="c", ids=["b1"], scope="p2")
    dr.action("g", id="ag", scope="p2")
    dr.end(id="e2", scope="p2")
    dr.terminal("done", id="t-done")
    dr.terminal("error", id="t-err")
    dr.flow("start", "out", "ah")
    dr.flow("ah", "done", "p")
    dr.flow("ah", "stop", "t-err")
    dr.flow("tm", "event", "af")
    dr.flow("s1", "out", "w")
    dr.flow("w", "c1", "e1")
    dr.flow("s2", "out", "c")
    dr.flow("c", "b1", "ag")
    dr.flow("c", "else", "e2")
    dr.flow("ag", "done", "e2")
    dr.flow("ag", "failed", "e2", id="ag-failed")
    dr.flow("p", "done", "t-done")
    return program(dr)


def no_libraries(name: str, version: str) -> Document | None:
    return None


def run(doc: Document, *modules: ModuleType) -> list[Diagnostic]:
    """The diagnostics of the given checker modules alone."""
    ctx = Context(Workspace(doc, no_libraries))
    out: list[Diagnostic] = []
    checker_codes()  # every rule module's codes registered, as `check` has them
    for mod in modules:
        out += list(mod.check(ctx))
    return out


def found(diags: Iterable[Diagnostic]) -> set[tuple[str, str | None]]:
    """(code, element) of each diagnostic."""
    return {(d.code, d.ref.element) for d in diags}


def codes(diags: Iterable[Diagnostic]) -> list[str]:
    return [d.code for d in diags]


def of(diags: Iterable[Diagnostic], code: str) -> Iterator[Diagnostic]:
    return (d for d in diags if d.code == code)
