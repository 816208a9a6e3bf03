"""Pass `resolve` (doc2res): the checked document and its libraries → the resolved
program (`ResProgram`).

Elaboration makes every instance of every composite function and device type its own
part instance, recursively, with a path by names (`PickAndPlace/Grasp/Close`): open arrays
fixed per instance, attributes folded per instance (with the run configuration's
overrides), every connection resolved down to scalar leaves. Storage is described by
**datums** (a variable, a device field, a port of a composite instance that keeps its
own copy, a wire between two directly connected instances, a private leaf); every scalar
leaf of a datum is a `Loc`. A composite instance's continuous ports are *aliases* of the
leaves they are connected to outside (a Move's continuous `pos[1]` is `yAxis.pos`);
discrete ports are copied in when the execution starts and out when it ends (§2.5).

Every element carries its `SourceRef` (document, view, element, port).
"""

from __future__ import annotations

import re
from typing import Any

from blocks import (
    TICK,
    AttrInfo,
    Context,
    DataTriggering,
    Document,
    LibraryLoader,
    SourceRef,
    Workspace,
    function_events,
    out_ports,
    package_libraries,
    specialise,
)
from blocks import Part as DefPart
from blocks import expr as ex
from blocks import types as ty
from blocks.model import (
    ActionNode,
    AttributeDecl,
    BodyNode,
    CaseNode,
    CompositeImpl,
    ConstantNode,
    DeviceNode,
    DeviceTypeDecl,
    EndNode,
    Endpoint,
    FunctionDecl,
    InstanceNode,
    InterruptTrigger,
    ParallelNode,
    PortNode,
    PrimitiveImpl,
    SourceNode,
    StartNode,
    TerminalNode,
    TimerTrigger,
    VariableNode,
    WaitNode,
)

from ._common import CodegenError, Scalar, leaf_span, leaf_values, leaves, scalar_of
from .ir.res import (
    Const,
    Copy,
    Datum,
    DatumKind,
    External,
    HalField,
    ImplKind,
    Loc,
    Name,
    PortIO,
    ResFlow,
    ResNode,
    ResPart,
    ResProgram,
    Src,
    path_text,
)

# ---------------------------------------------------------------------------- the pass

_PATH_SAFE = re.compile(r"[^A-Za-z0-9_]")


def doc2res(
    doc: Document,
    loader: LibraryLoader = package_libraries,
    overrides: dict[str, str] | None = None,
) -> ResProgram:
    if doc.kind != "program" or doc.body is None:
        raise CodegenError(f"{doc.name} is a library: only a program can be generated")
    return _Elaborator(doc, loader, dict(overrides or {})).run()


class _Elaborator:
    def __init__(self, doc: Document, loader: LibraryLoader, overrides: dict[str, str]) -> None:
        self.doc = doc
        self.ctx = Context(Workspace(doc, loader))
        self.overrides = overrides
        self.used: set[str] = set()
        self.parts: dict[str, ResPart] = {}
        self.datums: list[Datum] = []
        self.tick = 0.001
        self.depth = 0
        self._defs: dict[str, tuple[DefPart, dict[str, AttrInfo], int | None]] = {}
        # overrides: "name" (every global attribute of that name) or "path.name"
        self.plain: dict[str, str] = {}
        self.qualified: dict[tuple[str, str], str] = {}
        self.qualified_key: dict[tuple[str, str], str] = {}
        for key, text in overrides.items():
            if "." in key:
                where, _, name = key.rpartition(".")
                where = where.strip("/")
                if where != doc.name and not where.startswith(doc.name + "/"):
                    where = f"{doc.name}/{where}"
                self.qualified[(where, name)] = text
                self.qualified_key[(where, name)] = key
            else:
                self.plain[key] = text

    # ---- attributes ---------------------------------------------------------------

    def _fold(
        self,
        decls: list[tuple[AttributeDecl, str, Any]],
        owner_doc: Document,
        outer: dict[str, AttrInfo],
        where: str,
    ) -> dict[str, AttrInfo]:
        """Fold attributes: `decls` = (declaration, text, lookup scope for the text:
        None = this environment itself); later declarations shadow earlier ones."""
        tenv = self.ctx.types(owner_doc)
        pending: dict[str, tuple[AttributeDecl, str | None, Any]] = {}
        for a, text, scope in decls:
            pending[a.name] = (a, text, scope)
        done: dict[str, AttrInfo] = {}
        visiting: set[str] = set()

        def get(name: str) -> AttrInfo | None:
            if name in done:
                return done[name]
            if name not in pending:
                return outer.get(name)
            if name in visiting:
                raise CodegenError(f"attribute {name!r} of {where} is defined in terms of itself")
            visiting.add(name)
            a, text, scope = pending[name]
            t = tenv.resolve(a.type)
            if isinstance(t, str):
                raise CodegenError(f"attribute {name!r} of {where}: {t}")
            value = None
            if text is not None:
                lookup = get if scope is None else scope
                value = self.ctx.fold_constant(text, t, lookup)
                if value is None:
                    raise CodegenError(
                        f"attribute {name!r} of {where}: cannot fold {text!r} to a constant "
                        f"{ty.format_type(t)}"
                    )
            info = AttrInfo(a, where, t, value)
            visiting.discard(name)
            done[name] = info
            return info

        for name in pending:
            get(name)
        return {**outer, **done}

    def _override(self, path: str, a: AttributeDecl) -> str | None:
        key = (path, a.name)
        if key in self.qualified:
            if a.mode == "local":
                raise CodegenError(f"attribute {a.name!r} of {path} is local: it cannot be set")
            self.used.add(self.qualified_key[key])
            return self.qualified[key]
        if a.name in self.plain and a.mode == "global":
            self.used.add(a.name)
            return self.plain[a.name]
        return None

    def _doc_attrs(self, owner: Document, path: str) -> dict[str, AttrInfo]:
        decls: list[tuple[AttributeDecl, str, Any]] = []
        prog_tick = owner is self.doc and any(a.name == "tick" for a in owner.attributes)
        if owner is self.doc and not prog_tick:
            text = self._override(path, TICK) or TICK.value
            decls.append((TICK, text or "0.001", None))
        for a in owner.attributes:
            text = self._override(path, a) if owner is self.doc else None
            decls.append((a, text if text is not None else a.value, None))  # type: ignore[arg-type]
        env = self._fold(decls, owner, {}, path)
        if owner is not self.doc:
            env.pop("tick", None)
        return env

    # ---- elaboration --------------------------------------------------------------

    def run(self) -> ResProgram:
        doc = self.doc
        assert doc.body is not None
        env = self._doc_attrs(doc, doc.name)
        tick = env.get("tick")
        if tick is None or not isinstance(tick.value, float) or tick.value <= 0:
            raise CodegenError("the tick must be a positive REAL")
        self.tick = tick.value
        self.prog_env = env
        root = ResPart(
            path=doc.name,
            name=doc.name,
            kind="program",
            impl="composite",
            decl=doc.name,
            symbol="",
            document=doc.name,
            ref=SourceRef(document=doc.name),
            parent=None,
            attrs=self._attr_values(env),
            events=["done", "error"],
        )
        self.parts[root.path] = root
        defpart = DefPart("program", doc.name, doc, None, doc.body.dataflow, doc.body.controlflow)
        self._composite(root, defpart, env, None, {})
        unused = [k for k in self.overrides if k not in self.used]
        if unused:
            raise CodegenError(
                "the run configuration sets attributes that no part of the program has "
                f"(or that are local): {', '.join(sorted(unused))}"
            )
        return ResProgram(doc.name, doc.name, self.tick, self.parts, self.datums, self.overrides)

    def _attr_values(self, env: dict[str, AttrInfo]) -> dict[str, tuple[Any, Scalar | None]]:
        out: dict[str, tuple[Any, Scalar | None]] = {}
        for name, a in env.items():
            if a.type is None or a.value is None:
                continue
            try:
                vals = leaf_values(a.type, a.value)
                sc = scalar_of(a.type) if len(vals) == 1 else None
                out[name] = (vals[0] if sc is not None else a.value, sc)
            except (CodegenError, ValueError):
                out[name] = (a.value, None)
        return out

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
        return self._fold(decls, owner, base, path)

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

    def _bind_ports(self, child: ResPart) -> dict[str, list[list[Src]]]:
        """A composite function instance's ports as seen from inside: continuous ports
        alias the leaves outside; discrete ones are datums of their own, copied in at
        start (inputs, bidirectional outputs) and out at the end (outputs)."""
        out: dict[str, list[list[Src]]] = {}
        for port in child.ports.values():
            n = len(port.scalars)
            if port.direction == "input":
                if port.flow == "continuous":
                    locs: list[list[Src]] = []
                    for i, s in enumerate(port.srcs):
                        if s is None:
                            d = self._private(child, port, i)
                            locs.append([Loc(d.id, 0)])
                        else:
                            locs.append([s])
                    out[port.name] = locs
                else:
                    d = self._datum(
                        f"{child.path}.{port.name}", "port", port.type, child.ref, child.path
                    )
                    for i, s in enumerate(port.srcs):
                        if s is not None:
                            child.copy_in.append(Copy([Loc(d.id, i)], s))
                    out[port.name] = [[Loc(d.id, i)] for i in range(n)]
            else:
                if port.flow == "continuous":
                    locs = []
                    for i, dsts in enumerate(port.dsts):
                        if dsts:
                            locs.append(list(dsts))
                        else:
                            d = self._private(child, port, i)
                            locs.append([Loc(d.id, 0)])
                    out[port.name] = locs
                else:
                    d = self._datum(
                        f"{child.path}.{port.name}", "port", port.type, child.ref, child.path
                    )
                    for i, dsts in enumerate(port.dsts):
                        if dsts:
                            if port.bidirectional:
                                child.copy_in.append(Copy([Loc(d.id, i)], dsts[0]))
                            child.copy_out.append(Copy(list(dsts), Loc(d.id, i)))
                    out[port.name] = [[Loc(d.id, i)] for i in range(n)]
        return out

    def _private(self, child: ResPart, port: PortIO, i: int) -> Datum:
        t = port.type
        sub = ty.leaf_paths(t)[i]
        st = ty.subpath_type(t, tuple(sub))
        assert st is not None
        name = f"{child.path}.{port.name}" + "".join(
            f"[{p}]" if isinstance(p, int) else f".{p}" for p in sub
        )
        return self._datum(name, "private", st, child.ref, child.path)

    def _names(
        self,
        me: ResPart,
        dp: DefPart,
        local: dict[str, list[list[Src]]],
        node_types: dict[str, ty.Type],
        children: dict[str, ResPart],
    ) -> dict[str, Name]:
        names: dict[str, Name] = {}
        for n in dp.dataflow.nodes:
            if isinstance(n, VariableNode) and n.name:
                names[n.name] = Name(node_types[n.id], [locs[0] for locs in local[n.id]])
            elif isinstance(n, DeviceNode):
                child = children[n.id]
                fields = []
                srcs: list[Src] = []
                for fname, did in child.fields.items():
                    d = self.datums[did]
                    fields.append(ty.FieldSpec(fname, d.type))
                    srcs += [Loc(did, i) for i in range(len(d.leaves))]
                names[n.name] = Name(ty.RecordType(name=n.device_type, fields=tuple(fields)), srcs)
        if me.kind == "device":
            for fname, did in me.fields.items():
                d = self.datums[did]
                names[fname] = Name(d.type, [Loc(did, i) for i in range(len(d.leaves))])
        elif me.kind == "function":
            for pnode in dp.dataflow.nodes:
                if isinstance(pnode, PortNode) and pnode.id in local:
                    t = node_types[pnode.id]
                    names[pnode.port] = Name(t, [locs[0] for locs in local[pnode.id]])
        return names

    # ---- control flow -------------------------------------------------------------

    def _lookup(self, me: ResPart, env: dict[str, AttrInfo], dp: DefPart) -> Any:
        base = self.ctx.scope(dp)

        def lookup(name: str) -> ex.Symbol | None:
            # Variables, devices and ports shadow attributes (as in the checker's scope).
            if name in me.names:
                sym = base(name)
                kind = sym.kind if sym is not None and sym.kind != "attribute" else "variable"
                return ex.Symbol(kind=kind, type=me.names[name].type)
            a = env.get(name)
            if a is not None and a.type is not None:
                return ex.Symbol(kind="attribute", type=a.type, value=a.value)
            return None

        return lookup

    def _flow(
        self,
        me: ResPart,
        dp: DefPart,
        env: dict[str, AttrInfo],
        view: str,
        children: dict[str, ResPart],
    ) -> ResFlow:
        doc = dp.document
        lookup = self._lookup(me, env, dp)
        conns = {(c.source.node, c.source.port): c.target for c in dp.controlflow.connections}
        nodes: dict[str, ResNode] = {}
        starts: dict[str | None, str] = {}
        path_names: dict[str, str] = {}
        path_block: dict[str, str] = {}

        def cond(text: str, where: SourceRef) -> ex.TypedExpr:
            try:
                return ex.typecheck_expected(text, lookup, ty.BOOLEAN)
            except ex.ExprError as exc:
                raise CodegenError(f"condition {text!r}: {exc.message}", where) from None

        def ticks(text: str, where: SourceRef, what: str) -> int:
            value = self.ctx.fold_constant(text, ty.REAL, env.get)
            if value is None:
                raise CodegenError(f"timer {what} {text!r} is not a constant", where)
            k = round(float(value) / self.tick)
            if abs(k * self.tick - float(value)) > 1e-9 * max(abs(float(value)), self.tick):
                raise CodegenError(
                    f"timer {what} {text!r} = {value:g} s is not a whole multiple of the tick "
                    f"({self.tick:g} s)",
                    where,
                )
            return k

        triggering: DataTriggering | None = None
        for n in dp.controlflow.nodes:
            r = SourceRef(document=doc.name, view=view, element=n.id)
            ports = out_ports(self.ctx, dp, n)
            if ports is None:
                raise CodegenError("the out-ports of this node cannot be known", r)
            rn = ResNode(
                id=n.id,
                kind=n.kind,
                scope=n.scope,
                ref=r,
                out={p.name: conns.get((n.id, p.name)) for p in ports},
                roles={p.name: p.role for p in ports},
            )
            if isinstance(n, StartNode):
                starts[n.scope] = n.id
            elif isinstance(n, ActionNode):
                if triggering is None:
                    triggering = DataTriggering(dp.dataflow)
                order = triggering.order(frozenset(n.instances))
                if order and isinstance(order[0], list):
                    raise CodegenError("cycle of data triggering", r)
                rn.instances = [children[i].path for i in order]  # type: ignore[index]
                for e in n.external:
                    c = cond(e.condition, r) if e.condition is not None else None
                    rn.external.append(External(e.name, c, e.source, e.condition or ""))
            elif isinstance(n, CaseNode):
                rn.branches = [(b.id, cond(b.condition, r), b.condition) for b in n.branches]
            elif isinstance(n, WaitNode):
                rn.conditions = [
                    (
                        c.id,
                        cond(c.condition, r) if c.condition is not None else None,
                        c.source,
                        c.condition or "",
                    )
                    for c in n.conditions
                ]
            elif isinstance(n, ParallelNode):
                rn.join = n.join
                for p in n.paths:
                    rn.paths.append((p.id, p.name or p.id))
                    path_names[p.id] = p.name or p.id
                    path_block[p.id] = n.id
            elif isinstance(n, SourceNode):
                if isinstance(n.trigger, TimerTrigger):
                    rn.period = ticks(n.trigger.period, r, "period")
                    rn.phase = ticks(n.trigger.phase, r, "phase")
                    if rn.period <= 0 or rn.phase < 0:
                        raise CodegenError("timer period must be positive, phase not negative", r)
                    rn.trigger_text = f"timer({n.trigger.period}, {n.trigger.phase})"
                else:
                    assert isinstance(n.trigger, InterruptTrigger)
                    rn.interrupt = cond(n.trigger.condition, r)
                    rn.trigger_text = f"interrupt({n.trigger.condition})"
            elif isinstance(n, TerminalNode):
                rn.event = n.event
            elif isinstance(n, EndNode | BodyNode):
                pass
            nodes[n.id] = rn
        scopes: list[str | None] = [None, *path_names]
        for s in scopes:
            if s not in starts:
                raise CodegenError(
                    f"scope {s or 'of the view'} has no start",
                    SourceRef(document=doc.name, view=view, element=s),
                )
        return ResFlow(view, nodes, starts, scopes, path_names, path_block)
