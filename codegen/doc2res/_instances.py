"""Pass `resolve`: device and function instances: their attributes, their
definitions and their part instances.
"""

from __future__ import annotations

from typing import Any

from blocks import AttrInfo, Document, SourceRef, function_events
from blocks import Part as DefPart
from blocks import expr as ex
from blocks import types as ty
from blocks.cimport import parse_symbol
from blocks.model import (
    AttributeDecl,
    CompositeImpl,
    DeviceNode,
    DeviceTypeDecl,
    FunctionDecl,
    InstanceNode,
    PrimitiveImpl,
)

from .._common import CodegenError, leaves
from ..ir.res import HalField, ImplKind, PortIO, ResPart
from ._state import ResolveState


class Instances(ResolveState):
    """Elaborating device and function instances."""

    def _device(
        self, me: ResPart, dp: DefPart, n: DeviceNode, env: dict[str, AttrInfo], where: SourceRef
    ) -> ResPart:
        found = self.ctx.device_type(n.device_type, dp.document)
        if found is None:
            raise CodegenError(f"unknown device type {n.device_type!r}", where)
        dt, owner = found
        path = f"{me.path}/{n.name}"
        cenv = self._instance_env(path, dt, owner, n.attributes, env)
        impl = dt.implementation
        if impl is None:
            raise CodegenError(f"device type {dt.name} has no implementation", where)
        qual = (
            n.device_type
            if "." in n.device_type or owner is self.doc
            else f"{owner.name}.{n.device_type}"
        )
        child = ResPart(
            path=path,
            name=n.name,
            kind="device",
            impl="composite" if isinstance(impl, CompositeImpl) else "primitive",
            decl=qual,
            symbol=impl.symbol if isinstance(impl, PrimitiveImpl) else "",
            document=owner.name,
            ref=where,
            parent=me.path,
            attrs=self._attr_values(cenv),
        )
        self.parts[path] = child
        tenv = self.ctx.types(owner)
        channel = None
        if isinstance(impl, PrimitiveImpl):
            ch = cenv.get("channel")
            channel = int(ch.value) if ch is not None and isinstance(ch.value, int) else 0
        for f in dt.fields:
            t = tenv.resolve(f.type)
            if isinstance(t, str):
                raise CodegenError(f"field {f.name}: {t}", where)
            hal = None
            if isinstance(impl, PrimitiveImpl):
                hal = HalField(
                    impl.symbol, channel or 0, f.name, "in" if f.direction == "in" else "out"
                )
            fref = SourceRef(document=owner.name, view=None, element=f.id)
            d = self._datum(f"{path}.{f.name}", "field", t, fref, path, hal=hal)
            child.fields[f.name] = d.id
        if isinstance(impl, CompositeImpl):
            sub = DefPart("device_type", dt.name, owner, dt, impl.dataflow, impl.controlflow)
            self._defs[path] = (sub, cenv, None)
        return child

    def _instance_env(
        self,
        path: str,
        decl: FunctionDecl | DeviceTypeDecl,
        owner: Document,
        settings: dict[str, str],
        outer: dict[str, AttrInfo],
    ) -> dict[str, AttrInfo]:
        base = self.prog_env if owner is self.doc else self._doc_attrs(owner, path)
        base = dict(base)
        base["tick"] = self.prog_env["tick"]
        outer_lookup = outer.get
        decls: list[tuple[AttributeDecl, str, Any]] = []
        for a in decl.attributes:
            text = self._override(path, a)
            scope: Any = None
            if text is not None:
                scope = self.prog_env.get
            elif a.name in settings:
                text, scope = settings[a.name], outer_lookup
            else:
                text = a.value  # type: ignore[assignment]
            if text is None:
                raise CodegenError(f"{path}: attribute {a.name!r} has no value: set it")
            decls.append((a, text, scope))
        return self._fold(decls, owner, base, path, self._param_track(path, decl))

    def _instance(
        self,
        me: ResPart,
        dp: DefPart,
        n: InstanceNode,
        env: dict[str, AttrInfo],
        outer_length: int | None,
        node_types: dict[str, ty.Type],
        where: SourceRef,
    ) -> ResPart:
        found = self.ctx.function(n.function, dp.document)
        if found is None:
            raise CodegenError(f"unknown function {n.function!r}", where)
        fn, owner = found
        path = f"{me.path}/{n.name}"
        cenv = self._instance_env(path, fn, owner, n.attributes, env)
        impl = fn.implementation
        if impl is None:
            raise CodegenError(f"function {fn.name} has no implementation", where)
        # The checker's rule, with the types this elaboration knows better (a composite's
        # interface ports as its instance fixed them).
        length = self.ctx.open_length(dp, n, node_types)
        generic = fn.generic and n.generic is not None
        kind: ImplKind = (
            "generic"
            if generic
            else "composite"
            if isinstance(impl, CompositeImpl)
            else "primitive"
        )
        qual = (
            n.function if "." in n.function or owner is self.doc else f"{owner.name}.{n.function}"
        )
        child = ResPart(
            path=path,
            name=n.name,
            kind="function",
            impl=kind,
            decl=qual,
            symbol=impl.symbol if isinstance(impl, PrimitiveImpl) else "",
            document=owner.name,
            ref=where,
            parent=me.path,
            attrs=self._attr_values(cenv),
            length=length,
            events=function_events(fn.events),
        )
        if self.tunable and kind == "primitive" and parse_symbol(child.symbol) is None:
            # the std bodies read their attributes (an imported C function has none)
            child.params = self._attr_params(cenv, child.attrs)
        self.parts[path] = child
        in_ports = list(fn.inputs)
        out_ports_ = list(fn.outputs)
        tdoc = owner
        if generic:
            assert n.generic is not None
            in_ports = list(n.generic.inputs)
            out_ports_ = [o.port for o in n.generic.outputs]
            tdoc = dp.document
        for decls, direction in ((in_ports, "input"), (out_ports_, "output")):
            for p in decls:
                t = self._resolve_type(p.type, tdoc, length)
                if ty.is_open(t):
                    raise CodegenError(
                        f"{path}: the length of the open array {p.name!r} is not known: set "
                        "the instance's array length",
                        where,
                    )
                scs = [s for _p, s in leaves(t)]
                io = PortIO(
                    p.name,
                    t,
                    p.flow,
                    direction,  # type: ignore[arg-type]
                    p.bidirectional and direction == "output",
                    scs,
                    srcs=[None] * len(scs) if direction == "input" else [],
                    dsts=[[] for _ in scs] if direction == "output" else [],
                )
                child.ports[p.name] = io
        if generic:
            assert n.generic is not None
            child.input_types = {p.name: child.ports[p.name].type for p in n.generic.inputs}
            attrs = env  # a formula sees its inputs and the attributes where it is drawn

            def lookup(name: str) -> ex.Symbol | None:
                if name in child.input_types:
                    return ex.Symbol(kind="input", type=child.input_types[name])
                a = attrs.get(name)
                if a is not None and a.type is not None:
                    return ex.Symbol(kind="attribute", type=a.type, value=a.value)
                return None

            for o in n.generic.outputs:
                t = child.ports[o.port.name].type
                try:
                    child.formulas[o.port.name] = ex.typecheck_expected(o.formula, lookup, t)
                except ex.ExprError as exc:
                    raise CodegenError(f"formula of {o.port.name}: {exc.message}", where) from None
                child.formula_text[o.port.name] = o.formula
        if isinstance(impl, CompositeImpl):
            sub = DefPart("function", fn.name, owner, fn, impl.dataflow, impl.controlflow)
            self._defs[path] = (sub, cenv, length)
        return child
