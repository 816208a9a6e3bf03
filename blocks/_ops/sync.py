"""Keeping the actions of a control-flow view equal to the data-triggered sets of its
data-flow view after every change, with connections following their events."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from .._dataflow import triggered_sets
from .._model import (
    ActionNode,
    ExternalEvent,
    FlowConnection,
    FlowPort,
    InstanceNode,
)
from .._workspace import Part
from .core import (
    EditorCore,
    find_by_id,
)
from .ports import (
    ActionSig,
    action_ports,
    decode_port,
    encode_port,
    without_external,
)


class ActionSync(EditorCore):
    """Actions kept equal to data-triggered sets (`sync`), and connections remapped."""

    def sync(
        self,
        part: Part,
        old: dict[str, ActionSig],
        *,
        prefer: Sequence[str] = (),
        removed: set[str] | None = None,
    ) -> None:
        """After a change of the data flow: every data-triggered set in one action.

        Actions emptied by removed instances are removed (re-joining the control flow);
        an action whose set fell apart splits (the part holding its first instance keeps
        it, each other part gets a new action in the same scope); actions holding parts of
        one set merge into the first (the action of `prefer[0]`, …, else view order);
        out-ports are remapped (docs/operations.md)."""
        df, cf = part.dataflow, part.controlflow
        removed = removed or set()
        sets = triggered_sets(df)
        set_of = {i: k for k, s in enumerate(sets) for i in s}
        # 1. Actions emptied by this change go, re-joining the flow around them.
        for a in [n for n in cf.nodes if isinstance(n, ActionNode)]:
            if not a.instances and a.id in old and old[a.id].instances:
                self._remove_action(part, a)
        # 2. Split actions whose instances belong to several sets.
        for a in [n for n in cf.nodes if isinstance(n, ActionNode)]:
            groups: dict[int, list[str]] = {}
            for i in a.instances:
                if i in set_of:
                    groups.setdefault(set_of[i], []).append(i)
            if len(groups) < 2:
                continue
            keys = list(groups)
            moved = {i for k in keys[1:] for i in groups[k]}
            a.instances = [i for i in a.instances if i not in moved]
            at = cf.nodes.index(a)
            for offset, k in enumerate(keys[1:], start=1):
                cf.nodes.insert(
                    at + offset,
                    ActionNode(id=self.new_id("a"), scope=a.scope, instances=groups[k]),
                )
        # 3. Merge actions holding parts of one set.
        actions = [n for n in cf.nodes if isinstance(n, ActionNode)]
        rank = {i: k for k, i in enumerate(prefer)}
        merged_into: dict[str, str] = {}
        priority: list[str] = []
        for s in sets:
            holders = [a for a in actions if any(i in s for i in a.instances)]
            holders.sort(
                key=lambda a: min(
                    (rank.get(i, len(rank)) for i in a.instances if i in s), default=len(rank)
                )
            )
            if not holders:
                continue
            keep = holders[0]
            priority.extend(h.id for h in holders)
            held = {i for h in holders for i in h.instances}
            missing = [i for i in df.nodes if i.id in s and i.id not in held]
            if len(holders) == 1 and not missing:
                continue
            instances = list(keep.instances)
            external = list(keep.external)
            for other in holders[1:]:
                instances += [i for i in other.instances if i not in instances]
                external += other.external
                merged_into[other.id] = keep.id
            instances += [i.id for i in missing if i.id not in instances]
            keep.instances = instances
            keep.external = self._unique_external(part, keep, external)
            for other in holders[1:]:
                self._absorb(part, other, keep, {h.id for h in holders})
        # 4. External events keep names of their own; out-ports follow the new structure.
        self._fix_external(part, old)
        self.remap(part, old, merged_into, priority)

    def _fix_external(self, part: Part, old: dict[str, ActionSig]) -> None:
        """Rename the external events of changed actions that now share a name with
        another out-port (`abort` becomes `abort2`); the remapping carries their
        connections along."""
        for a in part.controlflow.nodes:
            if isinstance(a, ActionNode) and a.external:
                sig = self.sig(part, a)
                before = old.get(a.id)
                if before is None or before.instances != sig.instances or before != sig:
                    fixed = self._unique_external(part, a, list(a.external))
                    if fixed != a.external:
                        a.external = fixed

    def _unique_external(
        self, part: Part, action: ActionNode, external: list[ExternalEvent]
    ) -> list[ExternalEvent]:
        taken = set(action_ports(without_external(self.sig(part, action))))
        out: list[ExternalEvent] = []
        for x in external:
            name, k = x.name, 2
            while name in taken:
                name, k = f"{x.name}{k}", k + 1
            taken.add(name)
            out.append(x if name == x.name else x.model_copy(update={"name": name}))
        return out

    def _absorb(self, part: Part, other: ActionNode, keep: ActionNode, merged: set[str]) -> None:
        """`other` merged into `keep`: its incoming connections now lead to `keep` (those
        from another scope, and those between the merged actions, go); it leaves the
        view."""
        cf = part.controlflow
        drop: set[str] = set()
        for c in cf.connections:
            if c.target == other.id:
                src = find_by_id(cf.nodes, c.source.node)
                if src is None or src.scope != keep.scope or c.source.node in merged:
                    drop.add(c.id)
                else:
                    c.target = keep.id
        self._drop_flow(part, drop)
        cf.nodes = [n for n in cf.nodes if n.id != other.id]
        self.drop_layout(cf.id, {other.id})

    def remap(
        self,
        part: Part,
        old: dict[str, ActionSig],
        merged_into: dict[str, str],
        priority: Sequence[str],
        event_map: Callable[[InstanceNode, str], str | None] | None = None,
    ) -> None:
        """Move every flow connection leaving an action to the out-port that now stands
        for the same event; when two land on one out-port, the first in `priority` order
        is kept; a connection whose event no longer exists goes."""
        cf, df = part.controlflow, part.dataflow
        actions = {n.id: n for n in cf.nodes if isinstance(n, ActionNode)}
        holder_inst: dict[str, str] = {}
        holder_ext: dict[str, str] = {}
        for a in actions.values():
            for i in a.instances:
                holder_inst.setdefault(i, a.id)
            for x in a.external:
                holder_ext.setdefault(x.id, a.id)
        sigs = {aid: self.sig(part, a) for aid, a in actions.items()}
        nodes = {n.id: n for n in cf.nodes}
        plan: list[tuple[int, FlowConnection, FlowPort | None]] = []
        order = {aid: k for k, aid in enumerate(priority)}
        for c in cf.connections:
            src = c.source.node
            if src not in old:
                plan.append((-1, c, c.source))
                continue
            logical = decode_port(old[src], c.source.port)
            target: str | None
            if logical[0] == "ev":
                if event_map is not None:
                    inst = find_by_id(df.nodes, logical[1])
                    event = event_map(inst, logical[2]) if inst is not None else logical[2]
                    if event is None:
                        plan.append((0, c, None))
                        continue
                    logical = ("ev", logical[1], event)
                target = holder_inst.get(logical[1])
            elif logical[0] == "ext":
                target = holder_ext.get(logical[1])
            else:
                target = merged_into.get(src, src)
                target = target if target in actions else None
            port = encode_port(sigs[target], logical) if target is not None else None
            new = FlowPort(node=target, port=port) if target and port else None
            if new is not None and new != c.source:
                dest = nodes.get(c.target)
                if dest is None or dest.scope != nodes[target].scope or c.target == target:
                    new = None
            plan.append((order.get(src, len(order)), c, new))
        claimed: set[tuple[str, str]] = set()
        drop: set[str] = set()
        # Connections that keep their out-port claim it first, then the moved ones in
        # priority order.
        for _, c, new in sorted(plan, key=lambda t: (t[2] != t[1].source, t[0])):
            if new is None:
                drop.add(c.id)
                continue
            key = (new.node, new.port)
            if key in claimed and new != c.source:
                drop.add(c.id)
                continue
            claimed.add(key)
            if new != c.source:
                c.source = new
        if drop:
            self._drop_flow(part, drop)
