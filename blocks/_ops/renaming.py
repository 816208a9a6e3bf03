"""Renaming nodes and declarations, with every reference to them."""

from __future__ import annotations

from .._model import (
    ActionNode,
    DeviceNode,
    InstanceNode,
    ParallelNode,
    VariableNode,
)
from .core import (
    EditorCore,
    find_by_id,
)
from .errors import OperationError
from .schema import (
    Rename,
    UpdateDeviceType,
    UpdateFunction,
)


class Renaming(EditorCore):
    """The handler of `rename`."""

    def _op_rename(self, op: Rename) -> None:
        if op.view is None:
            self._rename_declaration(op.element, op.name)
            return
        part = self._part(op.view)
        if part.dataflow.id == op.view:
            node = self.df_node(part, op.element)
            if not isinstance(node, (InstanceNode, DeviceNode, VariableNode)):
                raise OperationError("wrong_kind", f"{op.element!r} has no name", op.element)
            # only an instance's name is part of its action's out-ports
            old = self.sigs(part) if isinstance(node, InstanceNode) else {}
            node.name = self._name(part.dataflow, op.name, "", keep=node.id)
            if isinstance(node, InstanceNode):
                self._fix_external(part, old)
                self.remap(part, old, {}, [])
            return
        cf = part.controlflow
        for n in cf.nodes:
            if isinstance(n, ParallelNode):
                path = find_by_id(n.paths, op.element)
                if path is not None:
                    path.name = op.name
                    return
            if isinstance(n, ActionNode):
                ext = find_by_id(n.external, op.element)
                if ext is not None:
                    ports = self.node_ports(part, n)
                    if op.name in ports and op.name != ext.name:
                        raise OperationError(
                            "name_taken", f"the action already has an out-port {op.name!r}", n.id
                        )
                    old = self.sigs(part)
                    ext.name = op.name
                    self.remap(part, old, {}, [])
                    return
        if find_by_id(cf.nodes, op.element) is not None:
            raise OperationError("wrong_kind", f"{op.element!r} has no name", op.element)
        raise OperationError("unknown_element", f"no element {op.element!r}", op.element)

    def _rename_declaration(self, ident: str, name: str) -> None:
        fn = find_by_id(self.doc.functions, ident)
        if fn is not None:
            self._op_update_function(UpdateFunction(function=ident, name=name))
            return
        dt = find_by_id(self.doc.device_types, ident)
        if dt is not None:
            self._op_update_device_type(UpdateDeviceType(device_type=ident, name=name))
            return
        ty = find_by_id(self.doc.types, ident)
        if ty is not None:
            self._check_decl_name(name, keep=ident)
            ty.name = name
            return
        for owner in self._attribute_owners():
            attr = find_by_id(owner.attributes, ident)
            if attr is not None:
                if any(a.name == name and a.id != ident for a in owner.attributes):
                    raise OperationError("name_taken", f"attribute {name!r} already exists")
                attr.name = name
                return
        for fn in self.doc.functions:
            port = find_by_id([*fn.inputs, *fn.outputs], ident)
            if port is not None:
                if any(p.name == name and p.id != ident for p in [*fn.inputs, *fn.outputs]):
                    raise OperationError("name_taken", f"port {name!r} already exists", fn.id)
                old = port.name
                port.name = name
                self._rename_port_refs(fn, {old: name})
                return
        for dt in self.doc.device_types:
            fld = find_by_id(dt.fields, ident)
            if fld is not None:
                if any(f.name == name and f.id != ident for f in dt.fields):
                    raise OperationError("name_taken", f"field {name!r} already exists", dt.id)
                old = fld.name
                fld.name = name
                self._rename_port_refs(dt, {old: name})
                return
        raise OperationError("unknown_element", f"no declaration {ident!r}", ident)
