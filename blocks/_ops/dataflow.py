"""Operations on a data-flow view: adding and updating nodes, setting attributes, array
lengths and generics, connections and the actions that follow them."""

from __future__ import annotations

from typing import Any

from .._model import (
    ActionNode,
    Connection,
    ConstantNode,
    DataFlowView,
    DeviceNode,
    Endpoint,
    FunctionDecl,
    InstanceNode,
    PortNode,
    VariableNode,
)
from .._workspace import Part
from .core import (
    EditorCore,
    find_by_id,
    parallel_path_ids,
)
from .errors import OperationError
from .schema import (
    AddConstant,
    AddDevice,
    AddInstance,
    AddPortNode,
    AddSink,
    AddVariable,
    Connect,
    Disconnect,
    InsertVariable,
    RemoveSink,
    SetArrayLength,
    SetAttribute,
    SetGeneric,
    UpdateConstant,
    UpdateVariable,
)


class DataFlow(EditorCore):
    """The handlers of data-flow views."""

    @staticmethod
    def _names(df: DataFlowView) -> dict[str, str]:
        return {
            n.name: n.id
            for n in df.nodes
            if isinstance(n, (InstanceNode, DeviceNode, VariableNode)) and n.name is not None
        }

    def _name(self, df: DataFlowView, wanted: str | None, base: str, keep: str = "") -> str:
        names = self._names(df)
        if wanted is not None:
            if names.get(wanted, keep) != keep:
                raise OperationError(
                    "name_taken", f"{wanted!r} is already used in this view", names[wanted]
                )
            return wanted
        if base not in names:
            return base
        k = 2
        while f"{base}{k}" in names:
            k += 1
        return f"{base}{k}"

    def _scope(self, part: Part, scope: str | None) -> str | None:
        if scope is not None and scope not in parallel_path_ids(part.controlflow):
            raise OperationError(
                "unknown_element", f"no parallel path {scope!r} in this part", scope
            )
        return scope

    def _op_add_instance(self, op: AddInstance) -> None:
        part = self.df_part(op.view)
        resolved = self.ws.function(op.function)
        if resolved is None:
            raise OperationError("unknown_reference", f"no function {op.function!r}")
        if op.generic is not None and not resolved.decl.generic:
            raise OperationError(
                "not_allowed", f"{op.function!r} is not generic: it takes no generic spec"
            )
        scope = self._scope(part, op.scope)
        name = self._name(part.dataflow, op.name, op.function.rpartition(".")[2])
        inst = InstanceNode(
            id=self.new_id("i"),
            name=name,
            function=op.function,
            attributes=op.attributes,
            array_length=op.array_length,
            generic=op.generic,
        )
        part.dataflow.nodes.append(inst)
        part.controlflow.nodes.append(
            ActionNode(id=self.new_id("a"), scope=scope, instances=[inst.id])
        )

    def _op_add_device(self, op: AddDevice) -> None:
        part = self.df_part(op.view)
        if self.ws.device_type(op.device_type) is None:
            raise OperationError("unknown_reference", f"no device type {op.device_type!r}")
        name = self._name(part.dataflow, op.name, op.device_type.rpartition(".")[2])
        dev = DeviceNode(
            id=self.new_id("d"), name=name, device_type=op.device_type, attributes=op.attributes
        )
        part.dataflow.nodes.append(dev)
        part.controlflow.uses.append(dev.id)

    def _op_add_variable(self, op: AddVariable) -> None:
        part = self.df_part(op.view)
        name = self._name(part.dataflow, op.name, "") if op.name is not None else None
        part.dataflow.nodes.append(
            VariableNode(id=self.new_id("v"), name=name, type=op.type, initial=op.initial)
        )

    def _op_add_constant(self, op: AddConstant) -> None:
        part = self.df_part(op.view)
        part.dataflow.nodes.append(ConstantNode(id=self.new_id("k"), type=op.type, value=op.value))

    def _op_add_port_node(self, op: AddPortNode) -> None:
        part = self.df_part(op.view)
        if part.decl is None:
            raise OperationError("not_allowed", "a program has no interface ports")
        if isinstance(part.decl, FunctionDecl):
            names = [p.name for p in [*part.decl.inputs, *part.decl.outputs]]
        else:
            names = [f.name for f in part.decl.fields]
        if op.port not in names:
            raise OperationError(
                "unknown_reference", f"{part.name!r} has no port {op.port!r}", part.decl.id
            )
        part.dataflow.nodes.append(PortNode(id=self.new_id("p"), port=op.port))

    def _op_update_variable(self, op: UpdateVariable) -> None:
        part = self.df_part(op.view)
        node = self.df_node(part, op.node)
        if not isinstance(node, VariableNode):
            raise OperationError("wrong_kind", f"{op.node!r} is not a variable", op.node)
        if op.type is not None:
            node.type = op.type
        if "initial" in op.model_fields_set:
            node.initial = op.initial

    def _op_update_constant(self, op: UpdateConstant) -> None:
        part = self.df_part(op.view)
        node = self.df_node(part, op.node)
        if not isinstance(node, ConstantNode):
            raise OperationError("wrong_kind", f"{op.node!r} is not a constant", op.node)
        if op.type is not None:
            node.type = op.type
        if "value" in op.model_fields_set:
            node.value = op.value

    def _instance_or_device(self, part: Part, ident: str) -> InstanceNode | DeviceNode:
        node = self.df_node(part, ident)
        if not isinstance(node, (InstanceNode, DeviceNode)):
            raise OperationError("wrong_kind", f"{ident!r} is not an instance or device", ident)
        return node

    def _instance(self, part: Part, ident: str) -> InstanceNode:
        node = self.df_node(part, ident)
        if not isinstance(node, InstanceNode):
            raise OperationError("wrong_kind", f"{ident!r} is not a function instance", ident)
        return node

    def _op_set_attribute(self, op: SetAttribute) -> None:
        node = self._instance_or_device(self.df_part(op.view), op.node)
        settings = dict(node.attributes)
        if op.value is None:
            if op.name not in settings:
                raise OperationError(
                    "unknown_element", f"{op.name!r} is not set on this node", op.node
                )
            del settings[op.name]
        else:
            settings[op.name] = op.value
        node.attributes = settings

    def _op_set_array_length(self, op: SetArrayLength) -> None:
        self._instance(self.df_part(op.view), op.node).array_length = op.length

    def _op_set_generic(self, op: SetGeneric) -> None:
        inst = self._instance(self.df_part(op.view), op.node)
        resolved = self.ws.function(inst.function)
        if op.generic is not None and resolved is not None and not resolved.decl.generic:
            raise OperationError("not_allowed", f"{inst.function!r} is not generic", inst.id)
        inst.generic = op.generic

    # -- data flow: connections and the actions that follow them -----------------------

    def _endpoint(self, part: Part, end: Endpoint) -> Any:
        return self.df_node(part, end.node)

    def _op_connect(self, op: Connect) -> None:
        part = self.df_part(op.view)
        self._endpoint(part, op.source)
        seen: list[Endpoint] = []
        for sink in op.sinks:
            self._endpoint(part, sink)
            if sink == op.source:
                raise OperationError("not_allowed", "a connection cannot feed its own source")
            if sink in seen:
                raise OperationError("not_allowed", "a sink is listed twice", sink.node)
            seen.append(sink)
        old = self.sigs(part)
        part.dataflow.connections.append(
            Connection(id=self.new_id("c"), source=op.source, sinks=list(op.sinks))
        )
        self.sync(part, old, prefer=[op.source.node, *(s.node for s in op.sinks)])

    def _connection(self, part: Part, ident: str) -> Connection:
        conn = find_by_id(part.dataflow.connections, ident)
        if conn is None:
            raise OperationError("unknown_element", f"no connection {ident!r}", ident)
        return conn

    def _op_add_sink(self, op: AddSink) -> None:
        part = self.df_part(op.view)
        conn = self._connection(part, op.connection)
        self._endpoint(part, op.sink)
        if op.sink in conn.sinks or op.sink == conn.source:
            raise OperationError("not_allowed", "this sink is already connected", op.connection)
        old = self.sigs(part)
        conn.sinks = [*conn.sinks, op.sink]
        self.sync(part, old, prefer=[conn.source.node, op.sink.node])

    def _op_remove_sink(self, op: RemoveSink) -> None:
        part = self.df_part(op.view)
        conn = self._connection(part, op.connection)
        if op.sink not in conn.sinks:
            raise OperationError("unknown_element", "the connection has no such sink", conn.id)
        old = self.sigs(part)
        rest = [s for s in conn.sinks if s != op.sink]
        if rest:
            conn.sinks = rest
        else:
            self._drop_connections(part, {conn.id})
        self.sync(part, old)

    def _drop_connections(self, part: Part, ids: set[str]) -> None:
        part.dataflow.connections = [c for c in part.dataflow.connections if c.id not in ids]
        self.drop_layout(part.dataflow.id, ids)

    def _op_disconnect(self, op: Disconnect) -> None:
        part = self.df_part(op.view)
        conn = self._connection(part, op.connection)
        old = self.sigs(part)
        self._drop_connections(part, {conn.id})
        self.sync(part, old)

    def _op_insert_variable(self, op: InsertVariable) -> None:
        part = self.df_part(op.view)
        conn = self._connection(part, op.connection)
        for end in [conn.source, *conn.sinks]:
            node = find_by_id(part.dataflow.nodes, end.node)
            if not isinstance(node, (InstanceNode, PortNode)):
                raise OperationError(
                    "not_allowed",
                    "a variable can only be inserted between function instances or interface "
                    "ports (variables, constants and devices are never connected directly)",
                    end.node,
                )
        old = self.sigs(part)
        name = self._name(part.dataflow, op.name, "") if op.name is not None else None
        var = VariableNode(id=self.new_id("v"), name=name, type=op.type, initial=op.initial)
        part.dataflow.nodes.append(var)
        after = Connection(id=self.new_id("c"), source=Endpoint(node=var.id), sinks=conn.sinks)
        conn.sinks = [Endpoint(node=var.id)]
        index = part.dataflow.connections.index(conn)
        part.dataflow.connections.insert(index + 1, after)
        self.sync(part, old)
