"""Documents built in Python, element by element: the one builder of the tools and the tests.

Two ways to build, as docs/testing.md describes:

- `Drawing` puts model elements (`blocks.model`) straight into the two views of one body,
  a program's or a composite's, with readable ids `<prefix><hint><n>` (`v3`, `Servo.a4`)
  from one counter, so a document is stable from run to run; `program` wraps a drawing
  into a program document, `Drawing.implementation` into a composite's implementation
  (tools/build_std.py draws the composites of `std` so).
- `Editing` builds a program through the logical editing operations (`apply_ops`,
  docs/operations.md), gesture by gesture, as the editor would, layout boxes included
  (tools/build_pick_and_place.py, tools/build_three_axis.py).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from typing import Any

from ._model import new_program
from ._ops import apply_ops, parse_operations
from .model import (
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
    Document,
    EndNode,
    Endpoint,
    ExternalEvent,
    FlowConnection,
    FlowPort,
    GenericOutput,
    GenericSpec,
    Import,
    InstanceNode,
    InterruptTrigger,
    ParallelNode,
    ParallelPath,
    PortDecl,
    PortNode,
    SourceNode,
    StartNode,
    TerminalNode,
    TimerTrigger,
    VariableNode,
    WaitCondition,
    WaitNode,
)

__all__ = ["Drawing", "Editing", "endpoint", "program"]

# A wait condition: its text, or (text, source) where a source node may end the wait.
Condition = str | tuple[str | None, str | None]


def endpoint(t: tuple[Any, ...]) -> Endpoint:
    """`(node, "port", 1, "x")` → node `node`, path `["port", 1, "x"]`."""
    return Endpoint(node=t[0], path=list(t[1:]))


class Drawing:
    """The data-flow and control-flow views of one body under construction; every method
    adds one element and returns its id."""

    def __init__(self, prefix: str = "", *, dataflow: str = "df", controlflow: str = "cf") -> None:
        self.prefix = prefix
        self.df = DataFlowView(id=dataflow)
        self.cf = ControlFlowView(id=controlflow)
        self.attributes: list[AttributeDecl] = []
        self._n = itertools.count(1)

    def new_id(self, hint: str) -> str:
        return f"{self.prefix}{hint}{next(self._n)}"

    def _df(self, node: DataFlowNode) -> str:
        self.df.nodes.append(node)
        return str(node.id)

    def _cf(self, node: ControlFlowNode) -> str:
        self.cf.nodes.append(node)
        return str(node.id)

    # declarations of the body's owner
    def attr(self, name: str, type_: str, value: str) -> str:
        i = self.new_id("at")
        self.attributes.append(AttributeDecl(id=i, name=name, type=type_, value=value))
        return i

    # data flow
    def port(self, port: str) -> str:
        return self._df(PortNode(id=self.new_id("p"), port=port))

    def device(self, name: str, dtype: str, **attrs: str) -> str:
        """A device, used by the control flow (its `uses`)."""
        i = self._df(
            DeviceNode(id=self.new_id("d"), name=name, device_type=dtype, attributes=attrs)
        )
        self.cf.uses.append(i)
        return i

    def var(self, name: str, type_: str = "REAL", initial: Any = None) -> str:
        return self._df(VariableNode(id=self.new_id("v"), name=name, type=type_, initial=initial))

    def const(self, type_: str, value: Any) -> str:
        return self._df(ConstantNode(id=self.new_id("k"), type=type_, value=value))

    def inst(self, name: str, fn: str, *, generic: GenericSpec | None = None, **attrs: str) -> str:
        return self._df(
            InstanceNode(
                id=self.new_id("i"), name=name, function=fn, attributes=attrs, generic=generic
            )
        )

    def expr(
        self,
        name: str,
        inputs: Iterable[tuple[str, str]],
        outputs: Iterable[tuple[str, str, str]],
        function: str = "std.Expr",
    ) -> str:
        """An expression evaluator: inputs (name, type), outputs (name, type, formula);
        its ports' ids are `<instance>.<port>`."""
        i = self.new_id("i")
        spec = GenericSpec(
            inputs=[PortDecl(id=f"{i}.{n}", name=n, type=t) for n, t in inputs],
            outputs=[
                GenericOutput(port=PortDecl(id=f"{i}.{n}", name=n, type=t), formula=f)
                for n, t, f in outputs
            ],
        )
        return self._df(InstanceNode(id=i, name=name, function=function, generic=spec))

    def conn(self, src: tuple[Any, ...], *sinks: tuple[Any, ...]) -> str:
        """A connection: each end `(node, *path)`."""
        i = self.new_id("c")
        self.df.connections.append(
            Connection(id=i, source=endpoint(src), sinks=[endpoint(s) for s in sinks])
        )
        return i

    # control flow
    def start(self, scope: str | None = None) -> str:
        return self._cf(StartNode(id=self.new_id("s"), scope=scope))

    def action(
        self, *instances: str, scope: str | None = None, external: list[ExternalEvent] | None = None
    ) -> str:
        return self._cf(
            ActionNode(
                id=self.new_id("a"), instances=list(instances), scope=scope, external=external or []
            )
        )

    def timer(self, period: str, phase: str = "0.0", scope: str | None = None) -> str:
        trigger = TimerTrigger(period=period, phase=phase)
        return self._cf(SourceNode(id=self.new_id("t"), scope=scope, trigger=trigger))

    def interrupt(self, condition: str, scope: str | None = None) -> str:
        trigger = InterruptTrigger(condition=condition)
        return self._cf(SourceNode(id=self.new_id("t"), scope=scope, trigger=trigger))

    def wait(self, *conditions: Condition, scope: str | None = None) -> tuple[str, list[str]]:
        """A wait and the ids of its conditions (`<wait>.<k>`, its out-ports)."""
        i = self.new_id("w")
        pairs = [(c, None) if isinstance(c, str) else c for c in conditions]
        cs = [WaitCondition(id=f"{i}.{k}", condition=c, source=s) for k, (c, s) in enumerate(pairs)]
        self._cf(WaitNode(id=i, conditions=cs, scope=scope))
        return i, [c.id for c in cs]

    def case(self, *conditions: str, scope: str | None = None) -> tuple[str, list[str]]:
        """A case and the ids of its branches (`<case>.<k>`)."""
        i = self.new_id("q")
        bs = [CaseBranch(id=f"{i}.{k}", condition=c) for k, c in enumerate(conditions)]
        self._cf(CaseNode(id=i, branches=bs, scope=scope))
        return i, [b.id for b in bs]

    def parallel(self, join: str, *names: str, scope: str | None = None) -> tuple[str, list[str]]:
        """A parallel block and the ids of its paths (`<block>.<name>`, their scopes)."""
        i = self.new_id("par")
        paths = [ParallelPath(id=f"{i}.{n}", name=n) for n in names]
        self._cf(ParallelNode(id=i, join=join, paths=paths, scope=scope))  # type: ignore[arg-type]
        return i, [p.id for p in paths]

    def terminal(self, event: str, scope: str | None = None) -> str:
        return self._cf(TerminalNode(id=self.new_id("term"), event=event, scope=scope))

    def end(self, scope: str | None = None) -> str:
        return self._cf(EndNode(id=self.new_id("e"), scope=scope))

    def body(self, scope: str | None = None) -> str:
        return self._cf(BodyNode(id=self.new_id("b"), scope=scope))

    def flow(self, node: str, port: str, target: str) -> str:
        i = self.new_id("f")
        self.cf.connections.append(
            FlowConnection(id=i, source=FlowPort(node=node, port=port), target=target)
        )
        return i

    # what was drawn
    def implementation(self) -> CompositeImpl:
        """The two views as a composite function's or device type's implementation."""
        return CompositeImpl(dataflow=self.df, controlflow=self.cf)


def program(
    name: str, drawing: Drawing, imports: Iterable[tuple[str, str]] = (("std", "1.0"),)
) -> Document:
    """A program whose body and attributes are the drawing's, importing (library, version)."""
    return Document(
        kind="program",
        name=name,
        imports=[Import(library=lib, version=v) for lib, v in imports],
        attributes=drawing.attributes,
        body=Body(dataflow=drawing.df, controlflow=drawing.cf),
    )


class Editing:
    """A program built by editing operations (docs/operations.md), one gesture at a time,
    from `new_program(name, doc)`. `gestures` keeps the wire form of each gesture: the ids
    the operations hand out come from a deterministic counter, so a replay of them (over
    HTTP, in the editor) gets the same ids."""

    def __init__(self, name: str, doc: str = "") -> None:
        self.doc: Document = new_program(name, doc)
        self.gestures: list[list[dict[str, Any]]] = []
        assert self.doc.body is not None
        self.df = self.doc.body.dataflow.id
        self.cf = self.doc.body.controlflow.id
        self.start = self.doc.body.controlflow.nodes[0].id

    def gesture(self, *ops: dict[str, Any]) -> list[str]:
        """Apply operations (in their JSON form) as one gesture; the ids they created."""
        result = apply_ops(self.doc, parse_operations(list(ops)))
        self.doc = result.document
        self.gestures.append(list(ops))
        return result.created

    def box(self, view: str, element: str, x: float, y: float) -> None:
        """Place an element of a view (its layout box, by `set_box`)."""
        self.gesture({"op": "set_box", "view": view, "element": element, "box": {"x": x, "y": y}})

    def flow_node(self, node_id: str) -> ControlFlowNode:
        assert self.doc.body is not None
        return next(n for n in self.doc.body.controlflow.nodes if n.id == node_id)

    def action_of(self, instance: str) -> str:
        """The action of the program's control flow that executes `instance`."""
        assert self.doc.body is not None
        for node in self.doc.body.controlflow.nodes:
            if isinstance(node, ActionNode) and instance in node.instances:
                return node.id
        raise LookupError(instance)
