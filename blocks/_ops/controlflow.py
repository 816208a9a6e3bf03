"""Operations on a control-flow view: flow nodes and connections, parallel paths, external
events, wrapping in a parallel block, scopes and the order of uses."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from .._model import (
    ActionNode,
    BodyNode,
    CaseBranch,
    CaseNode,
    DeviceTypeDecl,
    EndNode,
    ExternalEvent,
    FlowConnection,
    FlowPort,
    ParallelNode,
    ParallelPath,
    SourceNode,
    StartNode,
    TerminalNode,
    WaitCondition,
    WaitNode,
)
from .._workspace import Part
from .core import (
    ID_PREFIX,
    EditorCore,
    find_by_id,
    nodes_in_paths,
)
from .errors import OperationError
from .schema import (
    AddExternalEvent,
    AddFlowNode,
    AddPath,
    ConditionSpec,
    ConnectFlow,
    DisconnectFlow,
    MoveToScope,
    NewCase,
    NewEnd,
    NewParallel,
    NewSource,
    NewStart,
    NewTerminal,
    NewWait,
    RemoveExternalEvent,
    RemovePath,
    ReorderUses,
    UpdateFlowNode,
    WrapInParallel,
)


class ControlFlow(EditorCore):
    """The handlers of control-flow views."""

    def _op_add_flow_node(self, op: AddFlowNode) -> None:
        part = self.cf_part(op.view)
        cf = part.controlflow
        scope = self._scope(part, op.scope)
        spec = op.node
        ident = self.new_id(ID_PREFIX[spec.kind])
        node: Any
        if isinstance(spec, NewStart):
            if any(isinstance(n, StartNode) and n.scope == scope for n in cf.nodes):
                raise OperationError("not_allowed", "this scope already has its start node")
            node = StartNode(id=ident, scope=scope)
        elif isinstance(spec, NewCase):
            branches = [CaseBranch(id=self.new_id("br"), condition=c) for c in spec.branches]
            node = CaseNode(id=ident, scope=scope, branches=branches)
        elif isinstance(spec, NewWait):
            node = WaitNode(
                id=ident, scope=scope, conditions=self._conditions(part, spec.conditions, [])
            )
        elif isinstance(spec, NewParallel):
            paths = [ParallelPath(id=self.new_id("pa"), name=name) for name in spec.paths]
            node = ParallelNode(id=ident, scope=scope, join=spec.join, paths=paths)
        elif isinstance(spec, NewSource):
            node = SourceNode(id=ident, scope=scope, trigger=spec.trigger)
        elif isinstance(spec, NewTerminal):
            node = TerminalNode(id=ident, scope=scope, event=spec.event)
        elif isinstance(spec, NewEnd):
            node = EndNode(id=ident, scope=scope)
        else:
            if not isinstance(part.decl, DeviceTypeDecl):
                raise OperationError("not_allowed", "only a device type's control flow has a body")
            if any(isinstance(n, BodyNode) for n in cf.nodes):
                raise OperationError("not_allowed", "a device type has exactly one body node")
            node = BodyNode(id=ident, scope=scope)
        cf.nodes.append(node)
        if isinstance(node, ParallelNode):
            for p in node.paths:
                cf.nodes.append(StartNode(id=self.new_id("s"), scope=p.id))

    def _conditions(
        self, part: Part, specs: Iterable[ConditionSpec], existing: list[WaitCondition]
    ) -> list[WaitCondition]:
        known = {w.id for w in existing}
        out: list[WaitCondition] = []
        for s in specs:
            if (s.condition is None) == (s.source is None):
                raise OperationError("invalid", "a condition is an expression or a source")
            if s.source is not None:
                self._source_node(part, s.source)
            if s.id is not None and s.id not in known:
                raise OperationError("unknown_element", f"no condition {s.id!r}", s.id)
            ident = s.id if s.id is not None else self.new_id("wc")
            out.append(WaitCondition(id=ident, condition=s.condition, source=s.source))
        return out

    def _source_node(self, part: Part, ident: str) -> SourceNode:
        node = self.cf_node(part, ident)
        if not isinstance(node, SourceNode):
            raise OperationError("wrong_kind", f"{ident!r} is not an event source", ident)
        return node

    def _op_connect_flow(self, op: ConnectFlow) -> None:
        part = self.cf_part(op.view)
        cf = part.controlflow
        src = self.cf_node(part, op.source.node)
        dst = self.cf_node(part, op.target)
        if op.source.port not in self.node_ports(part, src):
            raise OperationError(
                "unknown_port", f"{src.id!r} has no out-port {op.source.port!r}", src.id
            )
        if isinstance(dst, (StartNode, SourceNode)):
            raise OperationError("not_allowed", f"nothing leads into a {dst.kind} node", dst.id)
        if isinstance(src, SourceNode) and not isinstance(dst, ActionNode):
            raise OperationError("not_allowed", "an event source drives an action", dst.id)
        if src.scope != dst.scope:
            raise OperationError(
                "not_allowed", "a control-flow connection stays inside its scope", dst.id
            )
        for c in cf.connections:
            if c.source == op.source:
                raise OperationError(
                    "port_taken", f"out-port {op.source.port!r} is already connected", c.id
                )
        cf.connections.append(FlowConnection(id=self.new_id("f"), source=op.source, target=dst.id))

    def _op_disconnect_flow(self, op: DisconnectFlow) -> None:
        part = self.cf_part(op.view)
        if find_by_id(part.controlflow.connections, op.connection) is None:
            raise OperationError(
                "unknown_element", f"no connection {op.connection!r}", op.connection
            )
        self._drop_flow(part, {op.connection})

    def _drop_ports(self, part: Part, node: str, ports: set[str]) -> None:
        cf = part.controlflow
        self._drop_flow(
            part, {c.id for c in cf.connections if c.source.node == node and c.source.port in ports}
        )

    def _op_update_flow_node(self, op: UpdateFlowNode) -> None:
        part = self.cf_part(op.view)
        node = self.cf_node(part, op.node)

        def wrong(field: str) -> OperationError:
            return OperationError("wrong_kind", f"a {node.kind} node has no {field}", node.id)

        if op.branches is not None:
            if not isinstance(node, CaseNode):
                raise wrong("branches")
            known = {b.id for b in node.branches}
            branches: list[CaseBranch] = []
            for b in op.branches:
                if b.id is not None and b.id not in known:
                    raise OperationError("unknown_element", f"no branch {b.id!r}", b.id)
                bid = b.id if b.id is not None else self.new_id("br")
                branches.append(CaseBranch(id=bid, condition=b.condition))
            if len({b.id for b in branches}) != len(branches):
                raise OperationError("not_allowed", "a branch is listed twice", node.id)
            self._drop_ports(part, node.id, known - {b.id for b in branches})
            node.branches = branches
        if op.conditions is not None:
            if not isinstance(node, WaitNode):
                raise wrong("conditions")
            conds = self._conditions(part, op.conditions, node.conditions)
            if len({w.id for w in conds}) != len(conds):
                raise OperationError("not_allowed", "a condition is listed twice", node.id)
            self._drop_ports(part, node.id, {w.id for w in node.conditions} - {w.id for w in conds})
            node.conditions = conds
        if op.event is not None:
            if not isinstance(node, TerminalNode):
                raise wrong("event")
            node.event = op.event
        if op.trigger is not None:
            if not isinstance(node, SourceNode):
                raise wrong("trigger")
            node.trigger = op.trigger
        if op.join is not None:
            if not isinstance(node, ParallelNode):
                raise wrong("join")
            node.join = op.join

    def _parallel(self, part: Part, ident: str) -> ParallelNode:
        node = self.cf_node(part, ident)
        if not isinstance(node, ParallelNode):
            raise OperationError("wrong_kind", f"{ident!r} is not a parallel block", ident)
        return node

    def _op_add_path(self, op: AddPath) -> None:
        part = self.cf_part(op.view)
        node = self._parallel(part, op.node)
        path = ParallelPath(id=self.new_id("pa"), name=op.name)
        node.paths = [*node.paths, path]
        part.controlflow.nodes.append(StartNode(id=self.new_id("s"), scope=path.id))

    def _op_remove_path(self, op: RemovePath) -> None:
        part = self.cf_part(op.view)
        node = self._parallel(part, op.node)
        if find_by_id(node.paths, op.path) is None:
            raise OperationError("unknown_element", f"no path {op.path!r} in {node.id!r}", op.path)
        if len(node.paths) == 1:
            raise OperationError("not_allowed", "a parallel block keeps at least one path", node.id)
        self._remove_nested(part, nodes_in_paths(part.controlflow, {op.path}))
        node.paths = [p for p in node.paths if p.id != op.path]

    def _action(self, part: Part, ident: str) -> ActionNode:
        node = self.cf_node(part, ident)
        if not isinstance(node, ActionNode):
            raise OperationError("wrong_kind", f"{ident!r} is not an action", ident)
        return node

    def _op_add_external_event(self, op: AddExternalEvent) -> None:
        part = self.cf_part(op.view)
        action = self._action(part, op.action)
        if (op.condition is None) == (op.source is None):
            raise OperationError("invalid", "an external event is a condition or a source")
        if op.source is not None:
            self._source_node(part, op.source)
        if op.name in self.node_ports(part, action):
            raise OperationError(
                "name_taken", f"the action already has an out-port {op.name!r}", action.id
            )
        ext = ExternalEvent(
            id=self.new_id("x"), name=op.name, condition=op.condition, source=op.source
        )
        action.external = [*action.external, ext]

    def _op_remove_external_event(self, op: RemoveExternalEvent) -> None:
        part = self.cf_part(op.view)
        action = self._action(part, op.action)
        ext = find_by_id(action.external, op.event)
        if ext is None:
            raise OperationError("unknown_element", f"no external event {op.event!r}", op.event)
        self._drop_ports(part, action.id, {ext.name})
        action.external = [x for x in action.external if x.id != ext.id]

    def _op_wrap_in_parallel(self, op: WrapInParallel) -> None:
        part = self.cf_part(op.view)
        cf = part.controlflow
        if len(set(op.nodes)) != len(op.nodes):
            raise OperationError("not_allowed", "a node is listed twice")
        nodes = [self.cf_node(part, i) for i in op.nodes]
        scope = nodes[0].scope
        for n in nodes:
            if isinstance(n, StartNode):
                raise OperationError("not_allowed", "a start node stays in its scope", n.id)
            if n.scope != scope:
                raise OperationError("not_allowed", "the nodes must share one scope", n.id)
        selected = set(op.nodes)
        if op.entry is not None and op.entry not in selected:
            raise OperationError("not_allowed", "the entry must be one of the nodes", op.entry)
        outside_in = [
            c for c in cf.connections if c.target in selected and c.source.node not in selected
        ]
        entry = op.entry
        if entry is None:
            targets = {c.target for c in outside_in}
            entry = next((i for i in op.nodes if i in targets), None)
            if entry is None:
                entry = next((n.id for n in nodes if not isinstance(n, SourceNode)), None)
        block = ParallelNode(id=self.new_id("par"), scope=scope, join=op.join, paths=[])
        path = ParallelPath(id=self.new_id("pa"))
        block.paths = [path]
        start = StartNode(id=self.new_id("s"), scope=path.id)
        at = min(cf.nodes.index(n) for n in nodes)
        cf.nodes.insert(at, start)
        cf.nodes.insert(at, block)
        for n in nodes:
            n.scope = path.id
        kinds = {n.id: n for n in cf.nodes}
        drop: set[str] = set()
        for c in outside_in:
            if isinstance(kinds.get(c.source.node), SourceNode):
                drop.add(c.id)
            else:
                c.target = block.id
        leaving = [
            c for c in cf.connections if c.source.node in selected and c.target not in selected
        ]
        exits: list[str] = []
        end: EndNode | None = None
        for c in leaving:
            if isinstance(kinds[c.source.node], SourceNode):
                drop.add(c.id)
                continue
            if c.target not in exits:
                exits.append(c.target)
            if end is None:
                end = EndNode(id=self.new_id("e"), scope=path.id)
                cf.nodes.insert(cf.nodes.index(start) + 1, end)
            c.target = end.id
        self._drop_flow(part, drop)
        if entry is not None and not isinstance(kinds[entry], SourceNode):
            cf.connections.append(
                FlowConnection(
                    id=self.new_id("f"), source=FlowPort(node=start.id, port="out"), target=entry
                )
            )
        if len(exits) == 1:
            cf.connections.append(
                FlowConnection(
                    id=self.new_id("f"),
                    source=FlowPort(node=block.id, port="done"),
                    target=exits[0],
                )
            )

    def _op_move_to_scope(self, op: MoveToScope) -> None:
        part = self.cf_part(op.view)
        cf = part.controlflow
        node = self.cf_node(part, op.node)
        scope = self._scope(part, op.scope)
        if isinstance(node, StartNode):
            raise OperationError("not_allowed", "a start node stays in its scope", node.id)
        if isinstance(node, ParallelNode):
            own = {p.id for p in node.paths}
            inner = {
                p.id
                for n in nodes_in_paths(cf, own)
                if isinstance(n, ParallelNode)
                for p in n.paths
            }
            if scope in own | inner:
                raise OperationError(
                    "not_allowed", "a parallel block cannot move into itself", node.id
                )
        if node.scope == scope:
            return
        node.scope = scope
        self._drop_flow(
            part,
            {c.id for c in cf.connections if node.id in (c.source.node, c.target)},
        )

    def _op_reorder_uses(self, op: ReorderUses) -> None:
        part = self.cf_part(op.view)
        if sorted(op.uses) != sorted(part.controlflow.uses):
            raise OperationError(
                "not_allowed", "the new uses-list must be a permutation of the old one"
            )
        part.controlflow.uses = list(op.uses)
