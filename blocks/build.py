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

Every `Drawing` method takes an `id=` to name its element instead (the checker tests,
tests/flowlib.py, name every element so that their assertions read `("F003", "af")`);
ids so given do not advance the counter. `Drawing(flow_ids="ends")` names each flow
connection after its ends, `<source>-<port>-<target>`, unless `id=` is given.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from typing import Any, Literal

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
    DeviceTypeDecl,
    Document,
    EndNode,
    Endpoint,
    ExternalEvent,
    FlowConnection,
    FlowPort,
    FunctionDecl,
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

__all__ = ["Condition", "Drawing", "Editing", "EndpointSpec", "endpoint", "program"]

# A wait condition: its text, or (text, source) where a source node may end the wait.
Condition = str | tuple[str | None, str | None]
# A connection's end: `(node, *path)`, or the same as text, `"node.port.1.x"`.
EndpointSpec = tuple[Any, ...] | str


def endpoint(t: EndpointSpec) -> Endpoint:
    """`(node, "port", 1, "x")` → node `node`, path `["port", 1, "x"]`; the text
    `"node.port.1.x"` is the same end (split at the dots, digits as indices: for node ids
    without a dot)."""
    if isinstance(t, str):
        node, *rest = t.split(".")
        return Endpoint(node=node, path=[int(p) if p.isdigit() else p for p in rest])
    return Endpoint(node=t[0], path=list(t[1:]))


class Drawing:
    """The data-flow and control-flow views of one body under construction; every method
    adds one element and returns its id: `id` when given, else a new one.

    `dataflow` and `controlflow` are the views' ids, or views that exist already (a
    document's body, a composite's implementation) to add to; `flow_ids` how a flow
    connection without an `id` is named: `"counter"`, like every other element, or
    `"ends"`, `<source>-<port>-<target>`."""

    def __init__(
        self,
        prefix: str = "",
        *,
        dataflow: str | DataFlowView = "df",
        controlflow: str | ControlFlowView = "cf",
        flow_ids: Literal["counter", "ends"] = "counter",
    ) -> None:
        self.prefix = prefix
        self.df = DataFlowView(id=dataflow) if isinstance(dataflow, str) else dataflow
        self.cf = ControlFlowView(id=controlflow) if isinstance(controlflow, str) else controlflow
        self.attributes: list[AttributeDecl] = []
        self.flow_ids = flow_ids
        self._n = itertools.count(1)

    def new_id(self, hint: str) -> str:
        """The next id from the counter: `<prefix><hint><n>`."""
        return f"{self.prefix}{hint}{next(self._n)}"

    def _id(self, given: str | None, hint: str) -> str:
        return given if given is not None else self.new_id(hint)

    def _df(self, node: DataFlowNode) -> str:
        self.df.nodes.append(node)
        return str(node.id)

    def _cf(self, node: ControlFlowNode) -> str:
        self.cf.nodes.append(node)
        return str(node.id)

    # declarations of the body's owner
    def attr(self, name: str, type_: str, value: str, *, id: str | None = None) -> str:
        """An attribute of the body's owner (the program's, with `program`)."""
        i = self._id(id, "at")
        self.attributes.append(AttributeDecl(id=i, name=name, type=type_, value=value))
        return i

    # data flow
    def port(self, port: str, *, id: str | None = None) -> str:
        """A port node of the composite's interface port `port`."""
        return self._df(PortNode(id=self._id(id, "p"), port=port))

    def device(
        self, name: str, dtype: str, *, id: str | None = None, used: bool = True, **attrs: str
    ) -> str:
        """A device of type `dtype` with attribute settings; `used` by the control flow (its
        `uses`) unless told otherwise."""
        i = self._df(
            DeviceNode(id=self._id(id, "d"), name=name, device_type=dtype, attributes=attrs)
        )
        if used:
            self.cf.uses.append(i)
        return i

    def var(
        self, name: str | None, type_: str = "REAL", initial: Any = None, *, id: str | None = None
    ) -> str:
        return self._df(VariableNode(id=self._id(id, "v"), name=name, type=type_, initial=initial))

    def const(self, type_: str, value: Any, *, id: str | None = None) -> str:
        return self._df(ConstantNode(id=self._id(id, "k"), type=type_, value=value))

    def inst(
        self,
        name: str,
        fn: str,
        *,
        id: str | None = None,
        generic: GenericSpec | None = None,
        array_length: int | None = None,
        **attrs: str,
    ) -> str:
        """An instance of function `fn` with attribute settings (an array of instances with
        `array_length`)."""
        return self._df(
            InstanceNode(
                id=self._id(id, "i"),
                name=name,
                function=fn,
                attributes=attrs,
                generic=generic,
                array_length=array_length,
            )
        )

    def expr(
        self,
        name: str,
        inputs: Iterable[tuple[str, str]],
        outputs: Iterable[tuple[str, str, str]],
        function: str = "std.Expr",
        *,
        id: str | None = None,
    ) -> str:
        """An expression evaluator: inputs (name, type), outputs (name, type, formula);
        its ports' ids are `<instance>.<port>`."""
        i = self._id(id, "i")
        spec = GenericSpec(
            inputs=[PortDecl(id=f"{i}.{n}", name=n, type=t) for n, t in inputs],
            outputs=[
                GenericOutput(port=PortDecl(id=f"{i}.{n}", name=n, type=t), formula=f)
                for n, t, f in outputs
            ],
        )
        return self._df(InstanceNode(id=i, name=name, function=function, generic=spec))

    def conn(self, src: EndpointSpec, *sinks: EndpointSpec, id: str | None = None) -> str:
        """A connection: each end `(node, *path)` or `"node.path"` (`endpoint`)."""
        i = self._id(id, "c")
        self.df.connections.append(
            Connection(id=i, source=endpoint(src), sinks=[endpoint(s) for s in sinks])
        )
        return i

    # control flow
    def start(self, scope: str | None = None, *, id: str | None = None) -> str:
        return self._cf(StartNode(id=self._id(id, "s"), scope=scope))

    def action(
        self,
        *instances: str,
        id: str | None = None,
        scope: str | None = None,
        external: Iterable[ExternalEvent] = (),
    ) -> str:
        """An action executing `instances`, aborted by its `external` events (`external`)."""
        return self._cf(
            ActionNode(
                id=self._id(id, "a"),
                instances=list(instances),
                scope=scope,
                external=list(external),
            )
        )

    def external(
        self,
        name: str,
        *,
        condition: str | None = None,
        source: str | None = None,
        id: str | None = None,
    ) -> ExternalEvent:
        """An external event for `action`: a condition, or the event of a source node (the
        checker wants exactly one of them); it is the action's out-port `name`."""
        return ExternalEvent(id=self._id(id, "x"), name=name, condition=condition, source=source)

    def timer(
        self, period: str, phase: str = "0.0", scope: str | None = None, *, id: str | None = None
    ) -> str:
        trigger = TimerTrigger(period=period, phase=phase)
        return self._cf(SourceNode(id=self._id(id, "t"), scope=scope, trigger=trigger))

    def interrupt(self, condition: str, scope: str | None = None, *, id: str | None = None) -> str:
        trigger = InterruptTrigger(condition=condition)
        return self._cf(SourceNode(id=self._id(id, "t"), scope=scope, trigger=trigger))

    def wait(
        self,
        *conditions: Condition,
        scope: str | None = None,
        id: str | None = None,
        ids: Sequence[str] | None = None,
    ) -> tuple[str, list[str]]:
        """A wait and the ids of its conditions (its out-ports): `ids`, one a condition, or
        `<wait>.<k>`."""
        i = self._id(id, "w")
        pairs = [(c, None) if isinstance(c, str) else c for c in conditions]
        names = _sub_ids(i, ids, range(len(pairs)))
        cs = [
            WaitCondition(id=n, condition=c, source=s)
            for n, (c, s) in zip(names, pairs, strict=True)
        ]
        self._cf(WaitNode(id=i, conditions=cs, scope=scope))
        return i, [c.id for c in cs]

    def case(
        self,
        *conditions: str,
        scope: str | None = None,
        id: str | None = None,
        ids: Sequence[str] | None = None,
    ) -> tuple[str, list[str]]:
        """A case and the ids of its branches: `ids`, one a condition, or `<case>.<k>`."""
        i = self._id(id, "q")
        names = _sub_ids(i, ids, range(len(conditions)))
        bs = [CaseBranch(id=n, condition=c) for n, c in zip(names, conditions, strict=True)]
        self._cf(CaseNode(id=i, branches=bs, scope=scope))
        return i, [b.id for b in bs]

    def parallel(
        self,
        join: Literal["all", "first"],
        *names: str,
        scope: str | None = None,
        id: str | None = None,
        ids: Sequence[str] | None = None,
    ) -> tuple[str, list[str]]:
        """A parallel block and the ids of its paths (their scopes): `ids`, or
        `<block>.<name>`; with `ids` and no `names` the paths have no names."""
        i = self._id(id, "par")
        path_names: list[str | None] = list(names) if names or ids is None else [None] * len(ids)
        pids = _sub_ids(i, ids, path_names)
        paths = [ParallelPath(id=p, name=n) for p, n in zip(pids, path_names, strict=True)]
        self._cf(ParallelNode(id=i, join=join, paths=paths, scope=scope))
        return i, [p.id for p in paths]

    def terminal(self, event: str, scope: str | None = None, *, id: str | None = None) -> str:
        return self._cf(TerminalNode(id=self._id(id, "term"), event=event, scope=scope))

    def end(self, scope: str | None = None, *, id: str | None = None) -> str:
        return self._cf(EndNode(id=self._id(id, "e"), scope=scope))

    def body(self, scope: str | None = None, *, id: str | None = None) -> str:
        return self._cf(BodyNode(id=self._id(id, "b"), scope=scope))

    def flow(self, node: str, port: str, target: str, *, id: str | None = None) -> str:
        """A flow connection from out-port `port` of `node` to `target`."""
        if id is None and self.flow_ids == "ends":
            id = f"{node}-{port}-{target}"
        i = self._id(id, "f")
        self.cf.connections.append(
            FlowConnection(id=i, source=FlowPort(node=node, port=port), target=target)
        )
        return i

    # what was drawn
    def implementation(self) -> CompositeImpl:
        """The two views as a composite function's or device type's implementation."""
        return CompositeImpl(dataflow=self.df, controlflow=self.cf)


def _sub_ids(owner: str, given: Sequence[str] | None, keys: Iterable[Any]) -> list[str]:
    """The ids of a node's parts (branches, conditions, paths): given, or `<owner>.<key>`."""
    keys = list(keys)
    if given is None:
        return [f"{owner}.{k}" for k in keys]
    if len(given) != len(keys):
        raise ValueError(f"{owner}: {len(given)} ids for {len(keys)} parts")
    return list(given)


def program(
    name: str,
    drawing: Drawing,
    imports: Iterable[tuple[str, str]] = (("std", "1.0"),),
    *,
    attributes: Iterable[AttributeDecl] = (),
    functions: Iterable[FunctionDecl] = (),
    device_types: Iterable[DeviceTypeDecl] = (),
) -> Document:
    """A program whose body and attributes are the drawing's, importing (library, version),
    with further `attributes` and local `functions` and `device_types`."""
    return Document(
        kind="program",
        name=name,
        imports=[Import(library=lib, version=v) for lib, v in imports],
        attributes=[*drawing.attributes, *attributes],
        functions=list(functions),
        device_types=list(device_types),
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
