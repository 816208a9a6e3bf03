"""Pass `resolve`: composite part instances: their datums, the types of their
ports and the elaboration of their data-flow views (`_composite`).
"""

from __future__ import annotations

from typing import Any

from blocks import AttrInfo, Document, SourceRef, specialise
from blocks import Part as DefPart
from blocks import types as ty
from blocks.model import ConstantNode, DeviceNode, Endpoint, InstanceNode, PortNode, VariableNode

from .._common import CodegenError, leaf_span, leaf_values, leaves
from ..ir.res import Const, Datum, DatumKind, HalField, Loc, ResPart, Src, path_text
from ._state import ResolveState


class Composites(ResolveState):
    """Elaborating a composite part instance."""

    def _datum(
        self,
        path: str,
        kind: DatumKind,
        t: ty.Type,
        ref: SourceRef,
        owner: str,
        init: Any = None,
        hal: HalField | None = None,
    ) -> Datum:
        if ty.is_open(t):
            raise CodegenError(f"{path}: the length of {ty.format_type(t)} is not known", ref)
        lv = leaves(t)
        value = init if init is not None else ty.default_value(t)
        try:
            value = ty.coerce_value(t, value)
        except ValueError as exc:
            raise CodegenError(f"{path}: bad initial value: {exc}", ref) from None
        d = Datum(len(self.datums), path, kind, t, lv, leaf_values(t, value), ref, hal, owner)
        self.datums.append(d)
        return d

    def _resolve_type(self, text: str, owner: Document, length: int | None) -> ty.Type:
        t = self.ctx.types(owner).resolve(text)
        if isinstance(t, str):
            raise CodegenError(f"type {text!r}: {t}")
        return specialise(t, length) if length is not None else t

    def _composite(
        self,
        me: ResPart,
        dp: DefPart,
        env: dict[str, AttrInfo],
        length: int | None,
        bindings: dict[str, list[list[Src]]],
    ) -> None:
        """Elaborate the views of a composite part instance. `bindings`: the part's own
        interface ports (port name → per leaf, the locations it stands for)."""
        self.depth += 1
        if self.depth > 64:
            raise CodegenError(f"{me.path}: composites nested too deeply (a recursive part?)")
        doc = dp.document
        view_df, view_cf = dp.dataflow.id, dp.controlflow.id
        me.dataflow_view = view_df
        nodes = {n.id: n for n in dp.dataflow.nodes}

        def ref(
            element: str | None = None, port: str | None = None, view: str = view_df
        ) -> SourceRef:
            return SourceRef(document=doc.name, view=view, element=element, port=port)

        local: dict[str, list[list[Src]]] = {}  # node id → per leaf, its locations
        node_types: dict[str, ty.Type] = {}
        children: dict[str, ResPart] = {}
        # 1. variables, constants, devices (their fields), port nodes
        for n in dp.dataflow.nodes:
            if isinstance(n, VariableNode):
                t = self._resolve_type(n.type, doc, length)
                d = self._datum(
                    f"{me.path}.{n.name or n.id}", "variable", t, ref(n.id), me.path, n.initial
                )
                local[n.id] = [[Loc(d.id, i)] for i in range(len(d.leaves))]
                node_types[n.id] = t
            elif isinstance(n, ConstantNode):
                t = self._resolve_type(n.type, doc, length)
                try:
                    value = ty.coerce_value(t, n.value)
                except ValueError as exc:
                    raise CodegenError(f"constant: {exc}", ref(n.id)) from None
                local[n.id] = [
                    [Const(v, s)]
                    for v, (_p, s) in zip(leaf_values(t, value), leaves(t), strict=True)
                ]
                node_types[n.id] = t
            elif isinstance(n, PortNode):
                if n.port not in bindings:
                    raise CodegenError(f"no interface port {n.port!r}", ref(n.id))
                local[n.id] = bindings[n.port]
                node_types[n.id] = self._port_type(me, n.port)
            elif isinstance(n, DeviceNode):
                child = self._device(me, dp, n, env, ref(n.id))
                children[n.id] = child
        # 2. function instances: interfaces specialised
        for n in dp.dataflow.nodes:
            if isinstance(n, InstanceNode):
                children[n.id] = self._instance(me, dp, n, env, length, node_types, ref(n.id))
        me.children = [c.path for c in children.values()]

        def end_locs(ep: Endpoint) -> tuple[list[list[Src]], ty.Type]:
            node = nodes.get(ep.node)
            path = tuple(ep.path)
            if node is None:
                raise CodegenError(f"no node {ep.node!r}", ref(ep.node))
            if isinstance(node, DeviceNode):
                child = children[node.id]
                fname = str(path[0])
                d = self.datums[child.fields[fname]]
                start, count = leaf_span(d.type, path[1:])
                sub = ty.subpath_type(d.type, path[1:])
                assert sub is not None
                return [[Loc(d.id, start + i)] for i in range(count)], sub
            t = node_types[node.id]
            start, count = leaf_span(t, path)
            sub = ty.subpath_type(t, path)
            assert sub is not None
            return local[node.id][start : start + count], sub

        # 3. connections, at leaf level
        wires = 0
        for c in dp.dataflow.connections:
            src_node = nodes.get(c.source.node)
            if isinstance(src_node, InstanceNode):
                inst = children[src_node.id]
                port = inst.ports[str(c.source.path[0])]
                start, count = leaf_span(port.type, tuple(c.source.path[1:]))
                for sink in c.sinks:
                    snode = nodes.get(sink.node)
                    if isinstance(snode, InstanceNode):
                        # direct connection (data triggering): a wire between the two
                        sub = ty.subpath_type(port.type, tuple(c.source.path[1:]))
                        assert sub is not None
                        wires += 1
                        w = self._datum(
                            f"{me.path}.{src_node.name}.{path_text(c.source.path)}~w{wires}",
                            "wire",
                            sub,
                            ref(c.id),
                            me.path,
                        )
                        wlocs: list[list[Src]] = [[Loc(w.id, i)] for i in range(count)]
                        for i in range(count):
                            port.dsts[start + i].append(Loc(w.id, i))
                        self._sink_instance(children[snode.id], sink, wlocs, ref(c.id))
                    else:
                        locs, _t = end_locs(sink)
                        if len(locs) != count:
                            raise CodegenError("connection ends of different sizes", ref(c.id))
                        for i in range(count):
                            for loc in locs[i]:
                                if not isinstance(loc, Loc):
                                    raise CodegenError("a constant cannot be written", ref(c.id))
                                port.dsts[start + i].append(loc)
            else:
                srcs, _t = end_locs(c.source)
                for sink in c.sinks:
                    snode = nodes.get(sink.node)
                    if not isinstance(snode, InstanceNode):
                        raise CodegenError(
                            "a connection between two data elements without a function "
                            "instance is not supported by the code generator",
                            ref(c.id),
                        )
                    self._sink_instance(children[snode.id], sink, srcs, ref(c.id))
        # 4. composite children: bindings, then their own views
        for n in dp.dataflow.nodes:
            child = children.get(n.id)
            if child is None or child.impl != "composite":
                continue
            if child.kind == "device":
                fb: dict[str, list[list[Src]]] = {}
                for fname, did in child.fields.items():
                    d = self.datums[did]
                    fb[fname] = [[Loc(did, i)] for i in range(len(d.leaves))]
                self._composite(child, *self._child_def(child, dp), fb)
            else:
                cb = self._bind_ports(child)
                self._composite(child, *self._child_def(child, dp), cb)
        # 5. names for expressions
        me.names = self._names(me, dp, local, node_types, children)
        me.uses = [children[i].path for i in dp.controlflow.uses if i in children]
        # 6. control flow
        me.flow = self._flow(me, dp, env, view_cf, children)
        self.depth -= 1

    def _child_def(
        self, child: ResPart, dp: DefPart
    ) -> tuple[DefPart, dict[str, AttrInfo], int | None]:
        return self._defs[child.path]

    def _port_type(self, me: ResPart, port: str) -> ty.Type:
        if me.kind == "device":
            return self.datums[me.fields[port]].type
        return me.ports[port].type

    def _sink_instance(
        self, inst: ResPart, sink: Endpoint, srcs: list[list[Src]], where: SourceRef
    ) -> None:
        port = inst.ports.get(str(sink.path[0]))
        if port is None or port.direction != "input":
            # an output as a sink: only a bidirectional output of ... is never a sink
            raise CodegenError(f"{inst.name} has no input {sink.path[0]!r}", where)
        start, count = leaf_span(port.type, tuple(sink.path[1:]))
        if len(srcs) != count:
            raise CodegenError("connection ends of different sizes", where)
        for i in range(count):
            if port.srcs[start + i] is not None:
                raise CodegenError(f"{inst.name}.{port.name} has two sources", where)
            port.srcs[start + i] = srcs[i][0]
