"""Operations on declarations: imports, types, functions, device types, implementations
and attributes."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from pydantic import BaseModel

from .._model import (
    AttributeDecl,
    CompositeImpl,
    ControlFlowView,
    DataFlowView,
    DeviceNode,
    DeviceTypeDecl,
    Document,
    FieldDecl,
    FunctionDecl,
    Import,
    InstanceNode,
    PortDecl,
    PortNode,
    PrimitiveImpl,
    StartNode,
)
from .._workspace import Part, parts
from .core import (
    EditorCore,
    find_by_id,
)
from .errors import OperationError
from .schema import (
    TYPE_DECLS,
    AddAttribute,
    AddDeviceType,
    AddFunction,
    AddImport,
    AddType,
    AttributeSpec,
    CompositeSpec,
    FieldSpec,
    PortSpec,
    PrimitiveSpec,
    RemoveAttribute,
    RemoveDeviceType,
    RemoveFunction,
    RemoveImport,
    RemoveType,
    SetImplementation,
    UpdateAttribute,
    UpdateDeviceType,
    UpdateFunction,
    UpdateType,
)


class Declarations(EditorCore):
    """The handlers of declarations."""

    def _decl_names(self) -> dict[str, str]:
        names: dict[str, str] = {}
        for group in (self.doc.types, self.doc.functions, self.doc.device_types):
            for d in group:
                names[d.name] = d.id
        return names

    def _check_decl_name(self, name: str, keep: str | None = None) -> None:
        owner = self._decl_names().get(name)
        if owner is not None and owner != keep:
            raise OperationError(
                "name_taken", f"a declaration named {name!r} already exists", owner
            )

    def _function(self, ident: str) -> FunctionDecl:
        fn = find_by_id(self.doc.functions, ident)
        if fn is None:
            raise OperationError("unknown_element", f"no function {ident!r}", ident)
        return fn

    def _device_type(self, ident: str) -> DeviceTypeDecl:
        dt = find_by_id(self.doc.device_types, ident)
        if dt is None:
            raise OperationError("unknown_element", f"no device type {ident!r}", ident)
        return dt

    def _op_add_import(self, op: AddImport) -> None:
        if any(i.library == op.library for i in self.doc.imports):
            raise OperationError("name_taken", f"library {op.library!r} is already imported")
        self.doc.imports.append(Import(library=op.library, version=op.version))
        self._ws = None

    def _op_remove_import(self, op: RemoveImport) -> None:
        kept = [i for i in self.doc.imports if i.library != op.library]
        if len(kept) == len(self.doc.imports):
            raise OperationError("unknown_reference", f"library {op.library!r} is not imported")
        self.doc.imports = kept
        self._ws = None

    def _type_decl(self, spec: BaseModel, ident: str) -> Any:
        data = spec.model_dump(exclude={"id"})
        return TYPE_DECLS[data["kind"]].model_validate({**data, "id": ident})

    def _op_add_type(self, op: AddType) -> None:
        self._check_decl_name(op.decl.name)
        self.doc.types.append(self._type_decl(op.decl, self.new_id("ty")))

    def _op_update_type(self, op: UpdateType) -> None:
        index = next((k for k, t in enumerate(self.doc.types) if t.id == op.type), None)
        if index is None:
            raise OperationError("unknown_element", f"no type {op.type!r}", op.type)
        self._check_decl_name(op.decl.name, keep=op.type)
        types = list(self.doc.types)
        types[index] = self._type_decl(op.decl, op.type)
        self.doc.types = types

    def _op_remove_type(self, op: RemoveType) -> None:
        if find_by_id(self.doc.types, op.type) is None:
            raise OperationError("unknown_element", f"no type {op.type!r}", op.type)
        self.doc.types = [t for t in self.doc.types if t.id != op.type]

    def _ports(self, specs: Iterable[PortSpec], existing: list[PortDecl]) -> list[PortDecl]:
        known = {p.id: p for p in existing}
        out: list[PortDecl] = []
        names: set[str] = set()
        for s in specs:
            if s.name in names:
                raise OperationError("name_taken", f"two ports named {s.name!r}", s.id)
            names.add(s.name)
            if s.id is not None and s.id not in known:
                raise OperationError("unknown_element", f"no port {s.id!r}", s.id)
            ident = s.id if s.id is not None else self.new_id("pd")
            out.append(PortDecl(**{**s.model_dump(exclude={"id"}), "id": ident}))
        return out

    def _fields(self, specs: Iterable[FieldSpec], existing: list[FieldDecl]) -> list[FieldDecl]:
        known = {f.id for f in existing}
        out: list[FieldDecl] = []
        names: set[str] = set()
        for s in specs:
            if s.name in names:
                raise OperationError("name_taken", f"two fields named {s.name!r}", s.id)
            names.add(s.name)
            if s.id is not None and s.id not in known:
                raise OperationError("unknown_element", f"no field {s.id!r}", s.id)
            ident = s.id if s.id is not None else self.new_id("fd")
            out.append(FieldDecl(**{**s.model_dump(exclude={"id"}), "id": ident}))
        return out

    def _attributes(self, specs: Iterable[AttributeSpec]) -> list[AttributeDecl]:
        out: list[AttributeDecl] = []
        for s in specs:
            if any(a.name == s.name for a in out):
                raise OperationError("name_taken", f"two attributes named {s.name!r}")
            out.append(AttributeDecl(**{**s.model_dump(exclude={"id"}), "id": self.new_id("at")}))
        return out

    @staticmethod
    def _check_events(events: list[str]) -> None:
        if len(set(events)) != len(events):
            raise OperationError("name_taken", "an event is listed twice")
        if "error" in events:
            raise OperationError("not_allowed", "`error` is implicit; do not list it")
        if not events:
            raise OperationError("not_allowed", "a function needs at least one event")

    def _op_add_function(self, op: AddFunction) -> None:
        self._check_decl_name(op.name)
        self._check_events(op.events)
        ident = self.new_id("fn")
        inputs = self._ports(op.inputs, [])
        outputs = self._ports(op.outputs, [])
        if {p.name for p in inputs} & {p.name for p in outputs}:
            raise OperationError("name_taken", "an input and an output have the same name")
        self.doc.functions.append(
            FunctionDecl(
                id=ident,
                name=op.name,
                doc=op.doc,
                inputs=inputs,
                outputs=outputs,
                events=op.events,
                attributes=self._attributes(op.attributes),
                generic=op.generic,
            )
        )

    def _each_df(self) -> Iterable[Part]:
        return list(parts(self.doc))

    def _rename_function_refs(self, old: str, new: str, device: bool) -> None:
        for part in self._each_df():
            for n in part.dataflow.nodes:
                if not device and isinstance(n, InstanceNode) and n.function == old:
                    n.function = new
                if device and isinstance(n, DeviceNode) and n.device_type == old:
                    n.device_type = new

    def _rename_port_refs(
        self, decl: FunctionDecl | DeviceTypeDecl, renames: dict[str, str]
    ) -> None:
        """Carry port (field) renames into the endpoints of every instance (device) of
        `decl` in this document and into the port nodes of its own implementation."""
        if not renames:
            return
        device = isinstance(decl, DeviceTypeDecl)
        for part in self._each_df():
            users = {
                n.id
                for n in part.dataflow.nodes
                if (not device and isinstance(n, InstanceNode) and n.function == decl.name)
                or (device and isinstance(n, DeviceNode) and n.device_type == decl.name)
            }
            if part.decl is decl:
                for n in part.dataflow.nodes:
                    if isinstance(n, PortNode) and n.port in renames:
                        n.port = renames[n.port]
            if not users:
                continue
            for c in part.dataflow.connections:
                for end in [c.source, *c.sinks]:
                    if end.node in users and end.path and end.path[0] in renames:
                        end.path = [renames[str(end.path[0])], *end.path[1:]]

    def _op_update_function(self, op: UpdateFunction) -> None:
        fn = self._function(op.function)
        old_name = fn.name
        if op.name is not None and op.name != fn.name:
            self._check_decl_name(op.name, keep=fn.id)
        old_ports = {p.id: p.name for p in [*fn.inputs, *fn.outputs]}
        old_sigs = {p.key: self.sigs(p) for p in self._each_df()}
        inputs = self._ports(op.inputs, fn.inputs) if op.inputs is not None else fn.inputs
        outputs = self._ports(op.outputs, fn.outputs) if op.outputs is not None else fn.outputs
        all_ports = [*inputs, *outputs]
        if len({p.name for p in all_ports}) != len(all_ports):
            raise OperationError("name_taken", "two ports of the function have the same name")
        if len({p.id for p in all_ports}) != len(all_ports):
            raise OperationError("not_allowed", "a port is listed twice")
        events = op.events if op.events is not None else fn.events
        if op.events is not None:
            self._check_events(events)
        fn.inputs, fn.outputs, fn.events = inputs, outputs, events
        if op.doc is not None:
            fn.doc = op.doc
        if op.generic is not None:
            fn.generic = op.generic
        renames = {
            old_ports[p.id]: p.name
            for p in all_ports
            if p.id in old_ports and old_ports[p.id] != p.name
        }
        self._rename_port_refs(fn, renames)
        if op.name is not None and op.name != old_name:
            self._rename_function_refs(old_name, op.name, device=False)
            fn.name = op.name
        mapping = dict(op.events_renamed)

        def event_map(inst: InstanceNode, event: str) -> str | None:
            if inst.function != fn.name:
                return event
            return mapping.get(event, event)

        for part in self._each_df():
            if part.key in old_sigs:
                self._fix_external(part, old_sigs[part.key])
                self.remap(part, old_sigs[part.key], {}, [], event_map)

    def _op_remove_function(self, op: RemoveFunction) -> None:
        fn = self._function(op.function)
        for part in self._each_df():
            for n in part.dataflow.nodes:
                if isinstance(n, InstanceNode) and n.function == fn.name:
                    raise OperationError(
                        "in_use", f"function {fn.name!r} is used by instance {n.name!r}", n.id
                    )
        self._drop_impl_layout(fn)
        self.doc.functions = [f for f in self.doc.functions if f.id != fn.id]

    def _op_add_device_type(self, op: AddDeviceType) -> None:
        self._check_decl_name(op.name)
        ident = self.new_id("dt")
        self.doc.device_types.append(
            DeviceTypeDecl(
                id=ident,
                name=op.name,
                doc=op.doc,
                fields=self._fields(op.fields, []),
                attributes=self._attributes(op.attributes),
            )
        )

    def _op_update_device_type(self, op: UpdateDeviceType) -> None:
        dt = self._device_type(op.device_type)
        old_name = dt.name
        if op.name is not None and op.name != dt.name:
            self._check_decl_name(op.name, keep=dt.id)
        if op.fields is not None:
            old = {f.id: f.name for f in dt.fields}
            fields = self._fields(op.fields, dt.fields)
            if len({f.id for f in fields}) != len(fields):
                raise OperationError("not_allowed", "a field is listed twice")
            dt.fields = fields
            self._rename_port_refs(
                dt, {old[f.id]: f.name for f in fields if f.id in old and old[f.id] != f.name}
            )
        if op.doc is not None:
            dt.doc = op.doc
        if op.name is not None and op.name != old_name:
            self._rename_function_refs(old_name, op.name, device=True)
            dt.name = op.name

    def _op_remove_device_type(self, op: RemoveDeviceType) -> None:
        dt = self._device_type(op.device_type)
        for part in self._each_df():
            for n in part.dataflow.nodes:
                if isinstance(n, DeviceNode) and n.device_type == dt.name:
                    raise OperationError(
                        "in_use", f"device type {dt.name!r} is used by device {n.name!r}", n.id
                    )
        self._drop_impl_layout(dt)
        self.doc.device_types = [d for d in self.doc.device_types if d.id != dt.id]

    def _drop_impl_layout(self, decl: FunctionDecl | DeviceTypeDecl) -> None:
        if isinstance(decl.implementation, CompositeImpl):
            for view in (decl.implementation.dataflow.id, decl.implementation.controlflow.id):
                self.doc.layout.pop(view, None)

    def _op_set_implementation(self, op: SetImplementation) -> None:
        decl: FunctionDecl | DeviceTypeDecl | None = find_by_id(self.doc.functions, op.declaration)
        if decl is None:
            decl = find_by_id(self.doc.device_types, op.declaration)
        if decl is None:
            raise OperationError(
                "unknown_element", f"no function or device type {op.declaration!r}", op.declaration
            )
        spec = op.implementation
        if isinstance(spec, CompositeSpec) and isinstance(decl.implementation, CompositeImpl):
            raise OperationError(
                "not_allowed", f"{decl.name!r} already has a composite implementation", decl.id
            )
        self._drop_impl_layout(decl)
        if spec is None:
            decl.implementation = None
        elif isinstance(spec, PrimitiveSpec):
            decl.implementation = PrimitiveImpl(symbol=spec.symbol)
        else:
            df = DataFlowView(id=self.new_id("df"))
            cf = ControlFlowView(id=self.new_id("cf"), nodes=[StartNode(id=self.new_id("s"))])
            decl.implementation = CompositeImpl(dataflow=df, controlflow=cf)

    def _attribute_owners(self) -> list[Document | FunctionDecl | DeviceTypeDecl]:
        return [self.doc, *self.doc.functions, *self.doc.device_types]

    def _find_attribute(self, ident: str) -> tuple[Any, AttributeDecl]:
        for owner in self._attribute_owners():
            found = find_by_id(owner.attributes, ident)
            if found is not None:
                return owner, found
        raise OperationError("unknown_element", f"no attribute {ident!r}", ident)

    def _op_add_attribute(self, op: AddAttribute) -> None:
        owner: Any = self.doc
        if op.owner is not None:
            owner = find_by_id(self.doc.functions, op.owner) or find_by_id(
                self.doc.device_types, op.owner
            )
            if owner is None:
                raise OperationError(
                    "unknown_element", f"no function or device type {op.owner!r}", op.owner
                )
        if any(a.name == op.decl.name for a in owner.attributes):
            raise OperationError("name_taken", f"attribute {op.decl.name!r} already exists")
        owner.attributes.append(self._attributes([op.decl])[0])

    def _op_update_attribute(self, op: UpdateAttribute) -> None:
        owner, attr = self._find_attribute(op.attribute)
        if any(a.name == op.decl.name and a.id != attr.id for a in owner.attributes):
            raise OperationError("name_taken", f"attribute {op.decl.name!r} already exists")
        new = AttributeDecl(**{**op.decl.model_dump(exclude={"id"}), "id": attr.id})
        owner.attributes = [new if a.id == attr.id else a for a in owner.attributes]

    def _op_remove_attribute(self, op: RemoveAttribute) -> None:
        owner, attr = self._find_attribute(op.attribute)
        owner.attributes = [a for a in owner.attributes if a.id != attr.id]
