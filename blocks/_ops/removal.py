"""Removing nodes from either view, with what goes with them (connections, flow, actions,
nested blocks, layout)."""

from __future__ import annotations

from typing import Any

from .._model import (
    ActionNode,
    ParallelNode,
    SourceNode,
    StartNode,
    WaitNode,
)
from .._workspace import Part
from .core import (
    EditorCore,
    find_by_id,
    nodes_in_paths,
)
from .errors import OperationError
from .schema import (
    RemoveNode,
)


class Removal(EditorCore):
    """The handler of `remove_node`, and the removal of nodes from either view."""

    def _op_remove_node(self, op: RemoveNode) -> None:
        part = self._part(op.view)
        if part.dataflow.id == op.view:
            node = self.df_node(part, op.node)
            old = self.sigs(part)
            self._remove_df_nodes(part, {node.id})
            self.sync(part, old, removed={node.id})
        else:
            self._remove_cf_node(part, self.cf_node(part, op.node))

    def _remove_df_nodes(self, part: Part, ids: set[str]) -> None:
        df, cf = part.dataflow, part.controlflow
        dropped: set[str] = set()
        for c in df.connections:
            if c.source.node in ids:
                dropped.add(c.id)
            elif any(s.node in ids for s in c.sinks):
                rest = [s for s in c.sinks if s.node not in ids]
                if rest:
                    c.sinks = rest
                else:
                    dropped.add(c.id)
        self._drop_connections(part, dropped)
        df.nodes = [n for n in df.nodes if n.id not in ids]
        if any(u in ids for u in cf.uses):
            cf.uses = [u for u in cf.uses if u not in ids]
        for a in cf.nodes:
            if isinstance(a, ActionNode) and any(i in ids for i in a.instances):
                a.instances = [i for i in a.instances if i not in ids]
        self.drop_layout(df.id, ids)

    def _drop_flow(self, part: Part, ids: set[str]) -> None:
        cf = part.controlflow
        cf.connections = [c for c in cf.connections if c.id not in ids]
        self.drop_layout(cf.id, ids)

    def _remove_cf_nodes(self, part: Part, ids: set[str]) -> None:
        """Remove nodes and every flow connection touching them (no re-joining)."""
        cf = part.controlflow
        self._drop_flow(
            part, {c.id for c in cf.connections if c.source.node in ids or c.target in ids}
        )
        cf.nodes = [n for n in cf.nodes if n.id not in ids]
        self.drop_layout(cf.id, ids)
        # References to removed event sources go with them.
        for n in cf.nodes:
            if isinstance(n, ActionNode) and any(x.source in ids for x in n.external):
                gone = {x.name for x in n.external if x.source in ids}
                self._drop_flow(
                    part,
                    {
                        c.id
                        for c in cf.connections
                        if c.source.node == n.id and c.source.port in gone
                    },
                )
                n.external = [x for x in n.external if x.source not in ids]
            if isinstance(n, WaitNode) and any(w.source in ids for w in n.conditions):
                gone = {w.id for w in n.conditions if w.source in ids}
                self._drop_flow(
                    part,
                    {
                        c.id
                        for c in cf.connections
                        if c.source.node == n.id and c.source.port in gone
                    },
                )
                n.conditions = [w for w in n.conditions if w.source not in ids]

    def _remove_action(self, part: Part, action: ActionNode) -> None:
        """Remove an action, re-joining the control flow around it: with incoming
        connections and exactly one connected out-port, the incoming ones are redirected
        to that out-port's target (except those from event sources); otherwise they go."""
        cf = part.controlflow
        incoming = [c for c in cf.connections if c.target == action.id]
        outgoing = [c for c in cf.connections if c.source.node == action.id]
        drop = {c.id for c in outgoing}
        target = outgoing[0].target if len(outgoing) == 1 else None
        for c in incoming:
            src = find_by_id(cf.nodes, c.source.node)
            if target is None or target == action.id or isinstance(src, SourceNode):
                drop.add(c.id)
            else:
                c.target = target
        self._drop_flow(part, drop)
        self._remove_cf_nodes(part, {action.id})

    def _remove_cf_node(self, part: Part, node: Any) -> None:
        cf = part.controlflow
        if isinstance(node, StartNode):
            raise OperationError("not_allowed", "every scope keeps its start node", node.id)
        if isinstance(node, ActionNode):
            old = self.sigs(part)
            instances = {
                i for i in node.instances if find_by_id(part.dataflow.nodes, i) is not None
            }
            if instances:
                self._remove_df_nodes(part, instances)
                self.sync(part, old, removed=instances)
            if find_by_id(cf.nodes, node.id) is not None:
                self._remove_action(part, node)
            return
        if isinstance(node, ParallelNode):
            inner = nodes_in_paths(cf, {p.id for p in node.paths})
            self._remove_nested(part, inner)
        self._remove_cf_nodes(part, {node.id})

    def _remove_nested(self, part: Part, inner: list[Any]) -> None:
        """Remove the nodes of removed paths, with the instances of their actions."""
        old = self.sigs(part)
        instances = {
            i
            for n in inner
            if isinstance(n, ActionNode)
            for i in n.instances
            if find_by_id(part.dataflow.nodes, i) is not None
        }
        self._remove_cf_nodes(part, {n.id for n in inner})
        if instances:
            self._remove_df_nodes(part, instances)
            self.sync(part, old, removed=instances)
