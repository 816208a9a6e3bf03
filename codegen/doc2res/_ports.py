"""Pass `resolve`: a child's ports bound to leaves (aliases, copies, wires,
private leaves) and the names an instance's expressions see.
"""

from __future__ import annotations

from blocks import Part as DefPart
from blocks import types as ty
from blocks.model import DeviceNode, PortNode, VariableNode

from ..ir.res import Copy, Datum, Loc, Name, PortIO, ResPart, Src
from ._state import ResolveState


class Ports(ResolveState):
    """Binding the ports of an instance and naming what it sees."""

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
