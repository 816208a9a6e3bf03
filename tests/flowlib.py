"""Small documents for the control-flow, causality, timing and conflict checkers.

Every document is a program with these local declarations:
- `F` (primitive): input `x`, output `y` (REAL), event `done`;
- `G` (primitive): input `a`, output `z` (REAL), events `done`, `failed`;
- `Expr` (primitive, generic): the expression evaluator;
- `H` (composite function): attribute `T_h` (REAL, default 0.01), events `done`; its
  control flow is `start → timer(T_h)-driven Fh … → terminal done`;
- `Dev` (composite device type): field `pos` (REAL, in), attribute `T_dev` (0.02); its
  control flow is `start → body → end`.
The program's own views are built with `DF` and `CF`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from types import ModuleType
from typing import Literal

from blocks import Context, Diagnostic, Workspace
from blocks import codes as checker_codes
from blocks.model import (
    ActionNode,
    AttributeDecl,
    Body,
    BodyNode,
    CaseBranch,
    CaseNode,
    CompositeImpl,
    Connection,
    ConstantNode,
    ControlFlowNode,
    ControlFlowView,
    DataFlowNode,
    DataFlowView,
    DeviceNode,
    DeviceTypeDecl,
    Document,
    EndNode,
    Endpoint,
    ExternalEvent,
    FieldDecl,
    FlowConnection,
    FlowPort,
    FunctionDecl,
    InstanceNode,
    InterruptTrigger,
    ParallelNode,
    ParallelPath,
    PortDecl,
    PortNode,
    PrimitiveImpl,
    SourceNode,
    StartNode,
    TerminalNode,
    TimerTrigger,
    VariableNode,
    WaitCondition,
    WaitNode,
)

Join = Literal["all", "first"]


class CF:
    """A control-flow view under construction; every method returns the new id."""

    def __init__(self, view_id: str = "cf") -> None:
        self.view = ControlFlowView(id=view_id)

    def add(self, node: ControlFlowNode) -> str:
        self.view.nodes.append(node)
        return str(node.id)

    def start(self, id: str = "start", scope: str | None = None) -> str:
        return self.add(StartNode(id=id, scope=scope))

    def act(
        self,
        id: str,
        *instances: str,
        scope: str | None = None,
        external: Iterable[ExternalEvent] = (),
    ) -> str:
        return self.add(
            ActionNode(id=id, scope=scope, instances=list(instances), external=list(external))
        )

    def case(self, id: str, branches: dict[str, str], scope: str | None = None) -> str:
        bs = [CaseBranch(id=b, condition=c) for b, c in branches.items()]
        return self.add(CaseNode(id=id, scope=scope, branches=bs))

    def wait(self, id: str, *conditions: WaitCondition, scope: str | None = None) -> str:
        return self.add(WaitNode(id=id, scope=scope, conditions=list(conditions)))

    def par(self, id: str, *paths: str, join: Join = "all", scope: str | None = None) -> str:
        ps = [ParallelPath(id=p) for p in paths]
        return self.add(ParallelNode(id=id, scope=scope, paths=ps, join=join))

    def timer(
        self, id: str, period: str = "0.02", phase: str = "0.0", scope: str | None = None
    ) -> str:
        trig = TimerTrigger(period=period, phase=phase)
        return self.add(SourceNode(id=id, scope=scope, trigger=trig))

    def interrupt(self, id: str, condition: str, scope: str | None = None) -> str:
        trig = InterruptTrigger(condition=condition)
        return self.add(SourceNode(id=id, scope=scope, trigger=trig))

    def term(self, id: str, event: str = "done", scope: str | None = None) -> str:
        return self.add(TerminalNode(id=id, scope=scope, event=event))

    def end(self, id: str, scope: str | None = None) -> str:
        return self.add(EndNode(id=id, scope=scope))

    def body(self, id: str = "body", scope: str | None = None) -> str:
        return self.add(BodyNode(id=id, scope=scope))

    def link(self, source: str, port: str, target: str, id: str | None = None) -> str:
        cid = id or f"{source}-{port}-{target}"
        self.view.connections.append(
            FlowConnection(id=cid, source=FlowPort(node=source, port=port), target=target)
        )
        return cid


def ext(name: str, condition: str | None = None, source: str | None = None) -> ExternalEvent:
    return ExternalEvent(id=f"x-{name}", name=name, condition=condition, source=source)


def cond(id: str, condition: str | None = None, source: str | None = None) -> WaitCondition:
    return WaitCondition(id=id, condition=condition, source=source)


def endpoint(text: str) -> Endpoint:
    """`node.port.1.x` → node `node`, path `["port", 1, "x"]`."""
    node, *rest = text.split(".")
    return Endpoint(node=node, path=[int(p) if p.isdigit() else p for p in rest])


class DF:
    """A data-flow view under construction."""

    def __init__(self, view_id: str = "df") -> None:
        self.view = DataFlowView(id=view_id)

    def add(self, node: DataFlowNode) -> str:
        self.view.nodes.append(node)
        return str(node.id)

    def inst(self, id: str, function: str, name: str | None = None, **attrs: str) -> str:
        return self.add(InstanceNode(id=id, name=name or id, function=function, attributes=attrs))

    def var(self, id: str, type: str = "REAL", name: str | None = None) -> str:
        return self.add(VariableNode(id=id, name=name or id, type=type))

    def const(self, id: str, value: object, type: str = "REAL") -> str:
        return self.add(ConstantNode(id=id, type=type, value=value))

    def dev(self, id: str, device_type: str = "Dev", name: str | None = None, **attrs: str) -> str:
        return self.add(
            DeviceNode(id=id, name=name or id, device_type=device_type, attributes=attrs)
        )

    def port(self, id: str, port: str) -> str:
        return self.add(PortNode(id=id, port=port))

    def wire(self, id: str, source: str, *sinks: str) -> str:
        self.view.connections.append(
            Connection(id=id, source=endpoint(source), sinks=[endpoint(s) for s in sinks])
        )
        return id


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
    df = DF("h-df")
    df.inst("fh", "F", "Fh")
    cf = CF("h-cf")
    cf.start("h-start")
    cf.par("h-par", "h-p1", join="first")
    cf.start("h-s1", scope="h-p1")
    cf.timer("h-timer", "T_h", scope="h-p1")
    cf.act("h-act", "fh", scope="h-p1")
    cf.wait("h-wait", cond("h-c1", condition="NOW() >= 1.0"), scope="h-p1")
    cf.end("h-end", scope="h-p1")
    cf.term("h-done", "done")
    cf.link("h-start", "out", "h-par")
    cf.link("h-timer", "event", "h-act")
    cf.link("h-s1", "out", "h-wait")
    cf.link("h-wait", "h-c1", "h-end")
    cf.link("h-par", "done", "h-done")
    return FunctionDecl(
        id="fn-H",
        name="H",
        events=["done"],
        attributes=[AttributeDecl(id="a-T_h", name="T_h", type="REAL", value="0.01")],
        implementation=CompositeImpl(dataflow=df.view, controlflow=cf.view),
    )


def device_dev() -> DeviceTypeDecl:
    cf = CF("dev-cf")
    cf.start("dev-start")
    cf.body("dev-body")
    cf.end("dev-end")
    cf.link("dev-start", "out", "dev-body")
    cf.link("dev-body", "out", "dev-end")
    return DeviceTypeDecl(
        id="dt-Dev",
        name="Dev",
        fields=[
            FieldDecl(id="f-pos", name="pos", type="REAL", direction="in"),
            FieldDecl(id="f-vec", name="vec", type="ARRAY 3 OF REAL", direction="in"),
        ],
        attributes=[AttributeDecl(id="a-T_dev", name="T_dev", type="REAL", value="0.02")],
        implementation=CompositeImpl(dataflow=DataFlowView(id="dev-df"), controlflow=cf.view),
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
    cf: CF,
    df: DF | None = None,
    *,
    attributes: Iterable[AttributeDecl] = (),
    functions: Iterable[FunctionDecl] = (),
    device_types: Iterable[DeviceTypeDecl] = (),
) -> Document:
    if df is None:
        df = standard_dataflow()
    return Document(
        kind="program",
        name="Test",
        attributes=list(attributes),
        functions=[*standard_functions(), *functions],
        device_types=[device_dev(), *device_types],
        body=Body(dataflow=df.view, controlflow=cf.view),
    )


def standard_dataflow() -> DF:
    """Instances `f` (F), `g` (G), `h` (H); variable `v` (REAL), `flag` (BOOLEAN);
    device `d` (Dev)."""
    df = DF()
    df.inst("f", "F")
    df.inst("g", "G")
    df.inst("h", "H")
    df.var("v")
    df.var("flag", "BOOLEAN")
    df.dev("d")
    return df


def good_program() -> Document:
    """start → f → g; g.done → terminal done; g.failed → terminal error."""
    df = DF()
    df.inst("f", "F")
    df.inst("g", "G")
    df.var("v")
    df.wire("w1", "f.y", "v")
    cf = CF()
    cf.start()
    cf.act("af", "f")
    cf.act("ag", "g")
    cf.term("t-done", "done")
    cf.term("t-err", "error")
    cf.link("start", "out", "af")
    cf.link("af", "done", "ag")
    cf.link("ag", "done", "t-done")
    cf.link("ag", "failed", "t-err")
    return program(cf, df)


def rich_program() -> Document:
    """A correct program using every kind of node:
    start → h (aborted by an interrupt on `v > 1.0`) → parallel(first){
    [a 20 ms timer drives f; a wait for NOW() >= 2.0 ends the path] ∥
    [a case on `flag` runs g or ends] } → terminal done; the device `d` is used."""
    df = standard_dataflow()
    df.wire("w1", "f.y", "d.pos")
    df.wire("w2", "g.z", "v")
    df.wire("w3", "v", "f.x")
    cf = CF()
    cf.view.uses = ["d"]
    cf.start()
    cf.interrupt("irq", "v > 1.0")
    cf.act("ah", "h", external=[ext("stop", source="irq")])
    cf.par("p", "p1", "p2", join="first")
    cf.start("s1", scope="p1")
    cf.timer("tm", "0.02", scope="p1")
    cf.act("af", "f", scope="p1")
    cf.wait("w", cond("c1", condition="NOW() >= 2.0"), scope="p1")
    cf.end("e1", scope="p1")
    cf.start("s2", scope="p2")
    cf.case("c", {"b1": "flag"}, scope="p2")
    cf.act("ag", "g", scope="p2")
    cf.end("e2", scope="p2")
    cf.term("t-done", "done")
    cf.term("t-err", "error")
    cf.link("start", "out", "ah")
    cf.link("ah", "done", "p")
    cf.link("ah", "stop", "t-err")
    cf.link("tm", "event", "af")
    cf.link("s1", "out", "w")
    cf.link("w", "c1", "e1")
    cf.link("s2", "out", "c")
    cf.link("c", "b1", "ag")
    cf.link("c", "else", "e2")
    cf.link("ag", "done", "e2")
    cf.link("ag", "failed", "e2", id="ag-failed")
    cf.link("p", "done", "t-done")
    return program(cf, df)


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
