"""What the language's rules make of one document's ports, as a table for the browser
editor: the out-ports of every control-flow node (blocks/_rules.py) and the length of
every instance's open arrays (`Context.open_length`), and the types of the texts the
document writes (blocks/_check/_typetable.py). The server sends it with every
document it answers (docs/api.md, "Ports"), so that the editor draws and connects from
the same rules as the checker instead of deriving them again in TypeScript.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from .._model import Document, InstanceNode
from .._rules import PortRole
from .._workspace import LibraryLoader, Workspace, package_libraries, parts
from ._context import Context
from ._flow import out_ports
from ._typetable import DocumentTypes, document_types


class FlowOutPort(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(description="The port's name: a flow connection's source.port.")
    role: PortRole = Field(
        description="out (start, body), event, error, external (an action's external"
        " event), branch and else (case), condition (wait), done (parallel)."
    )


class DocumentPorts(BaseModel):
    """Per view of the document (by view id; every part of it, composite implementations
    included): each control-flow node's out-ports in order, null when they cannot be
    known (an action whose instance or function does not resolve: the checker says why);
    each function instance's open-array length where it is known (its `array_length`,
    or inferred from its connections); the types of the texts it writes or uses."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    out_ports: dict[str, dict[str, list[FlowOutPort] | None]] = Field(
        description="control-flow view id -> node id -> its out-ports in order (null:"
        " not known)."
    )
    open_lengths: dict[str, dict[str, int]] = Field(
        description="data-flow view id -> instance id -> the length its open arrays"
        " take (docs/language.md §2.3); absent: not known (or no open arrays)."
    )
    types: DocumentTypes = Field(
        description="Type texts -> keys, and per key its structure and the keys it flows"
        " into, as the checker resolves and matches them (docs/api.md, Types)."
    )


def document_ports(
    doc: Document, loader: LibraryLoader = package_libraries, *, ctx: Context | None = None
) -> DocumentPorts:
    """The table of `doc` (`ctx`: a context of the same document, to reuse what it has
    resolved already)."""
    ctx = ctx or Context(Workspace(doc, loader))
    flows: dict[str, dict[str, list[FlowOutPort] | None]] = {}
    lengths: dict[str, dict[str, int]] = {}
    for part in parts(doc):
        nodes: dict[str, list[FlowOutPort] | None] = {}
        for node in part.controlflow.nodes:
            got = out_ports(ctx, part, node)
            nodes[node.id] = (
                None if got is None else [FlowOutPort(name=p.name, role=p.role) for p in got]
            )
        flows[part.controlflow.id] = nodes
        view: dict[str, int] = {}
        for inst in part.dataflow.nodes:
            if isinstance(inst, InstanceNode):
                n = ctx.open_length(part, inst)
                if n is not None:
                    view[inst.id] = n
        if view:
            lengths[part.dataflow.id] = view
    return DocumentPorts(out_ports=flows, open_lengths=lengths, types=document_types(ctx))
