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
discrete ports are copied in when the execution starts and out when it ends (docs/language.md §9.3).

Every element carries its `SourceRef` (document, view, element, port).

The pass is one class, `_Elaborator`, composed of one mixin per concern over one state
(`state.ResolveState`: the attributes, typed); `_Elaborator.run` starts at the program:

    _state.py       ResolveState
    _attributes.py  attributes folded per instance, the run configuration's overrides
    _parts.py       composite instances: datums, port types, their data-flow views
    _instances.py   device and function instances
    _ports.py       a child's ports bound to leaves; the names its expressions see
    _flow.py        control-flow views resolved to nodes
"""

from __future__ import annotations

from blocks import Context, Document, LibraryLoader, SourceRef, package_libraries
from blocks import Part as DefPart

from .._common import CodegenError
from ..ir.res import ResPart, ResProgram
from ._attributes import Attributes
from ._flow import Flows
from ._instances import Instances
from ._parts import Composites
from ._ports import Ports


def doc2res(
    doc: Document,
    loader: LibraryLoader = package_libraries,
    overrides: dict[str, str] | None = None,
    ctx: Context | None = None,
    tunable: bool = False,
) -> ResProgram:
    """The elaborated program. `ctx`: the checker's context of `doc` (with `loader`), when
        the caller checked it: what it resolved (types, interfaces, out-ports) is not
        resolved again. `tunable`: track the program's parameters (its own attributes and those of
    the parts its diagram draws) to the primitives that read them unchanged, for the FMU
    (docs/fmu.md, "Parameters"); the program is the same, `ResProgram.tunable` names them."""
    if doc.kind != "program" or doc.body is None:
        raise CodegenError(f"{doc.name} is a library: only a program can be generated")
    return _Elaborator(doc, loader, dict(overrides or {}), ctx, tunable).run()


class _Elaborator(Attributes, Composites, Instances, Ports, Flows):
    """The elaboration of one program: the parts of the pass over one state; `run` starts
    at the program and recurses through `_composite`."""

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
        out = ResProgram(doc.name, doc.name, self.tick, self.parts, self.datums, self.overrides)
        if self.tunable:
            used = {q for part in self.parts.values() for q in part.params.values()}
            out.tunable = used - self.param_folded
        return out
