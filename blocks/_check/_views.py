"""Consistency between the two views of a part (V, docs/language.md §7,
§8, docs/operations.md).

The editing operations keep these rules by construction; a document uploaded whole or
edited by hand is checked against them here:
- every function instance of a data-flow view is in exactly one action of the part's
  control-flow view, and an action names only instances of its own part;
- an action holds exactly one whole data-triggered set;
- the uses-list holds each device of the data-flow view exactly once, and nothing else;
- flow connections join existing nodes, and every node's scope is an existing path.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, Protocol

from .._dataflow import triggered_sets
from .._diagnostics import Diagnostic, Severity, SourceRef
from .._model import (
    ActionNode,
    DataFlowView,
    DeviceNode,
    Document,
    InstanceNode,
    ParallelNode,
)
from .._workspace import Part, parts

if TYPE_CHECKING:
    from ._context import Context

CODES: dict[str, tuple[Severity, str]] = {
    "V001": ("error", "function instance in no action"),
    "V002": ("error", "function instance in several actions"),
    "V003": ("error", "action names a missing element"),
    "V004": ("error", "action names a node that is not a function instance"),
    "V005": ("error", "action holds only part of a data-triggered set"),
    "V006": ("error", "action joins instances of different data-triggered sets"),
    "V007": ("error", "device missing from the uses-list"),
    "V008": ("error", "uses-list names a missing element"),
    "V009": ("error", "uses-list names a node that is not a device"),
    "V010": ("error", "device listed twice in the uses-list"),
    "V011": ("error", "action without function instances"),
    "V012": ("error", "control-flow connection from a missing node"),
    "V013": ("error", "control-flow connection to a missing node"),
    "V014": ("error", "node in a parallel path that does not exist"),
}


class _Ctx(Protocol):
    doc: Document

    def parts(self) -> list[Part]: ...

    def diag(
        self,
        code: str,
        message: str,
        *,
        view: str | None = None,
        element: str | None = None,
        port: str | None = None,
        related: Iterable[SourceRef | str] = (),
    ) -> Diagnostic: ...


def _names(part: Part, ids: Iterable[str]) -> str:
    nodes = {n.id: n for n in part.dataflow.nodes}
    out = []
    for i in ids:
        n = nodes.get(i)
        out.append(getattr(n, "name", None) or i)
    return ", ".join(out)


def _label(part: Part, action: ActionNode) -> str:
    return f"action [{_names(part, action.instances)}]" if action.instances else "action"


def check(ctx: Context | _Ctx) -> Iterator[Diagnostic]:
    for part in ctx.parts():
        yield from _check_part(ctx, part)


def _check_part(ctx: Context | _Ctx, part: Part) -> Iterator[Diagnostic]:
    df, cf = part.dataflow, part.controlflow
    doc = ctx.doc.name
    nodes = {n.id: n for n in df.nodes}
    actions = [n for n in cf.nodes if isinstance(n, ActionNode)]

    def dref(element: str) -> SourceRef:
        return SourceRef(document=doc, view=df.id, element=element)

    def cref(element: str) -> SourceRef:
        return SourceRef(document=doc, view=cf.id, element=element)

    # Instances and the actions holding them.
    holders: dict[str, list[str]] = {}
    for a in actions:
        for i in dict.fromkeys(a.instances):
            holders.setdefault(i, []).append(a.id)
    for n in df.nodes:
        if not isinstance(n, InstanceNode):
            continue
        held = holders.get(n.id, [])
        if not held:
            yield ctx.diag(
                "V001",
                f"instance {n.name!r} is in no action of the control flow: it would never run",
                view=df.id,
                element=n.id,
            )
        elif len(held) > 1:
            yield ctx.diag(
                "V002",
                f"instance {n.name!r} is in {len(held)} actions; an instance belongs to "
                "exactly one action",
                view=df.id,
                element=n.id,
                related=[cref(a) for a in held],
            )

    # What each action names.
    sets = triggered_sets(df)
    set_of = {i: s for s in sets for i in s}
    for a in actions:
        if not a.instances:
            yield ctx.diag(
                "V011",
                "this action runs no function instance",
                view=cf.id,
                element=a.id,
            )
            continue
        real: list[str] = []
        for i in a.instances:
            node = nodes.get(i)
            if node is None:
                yield ctx.diag(
                    "V003",
                    f"{_label(part, a)} names {i!r}, which is not in the data-flow view "
                    f"of {part.name!r}",
                    view=cf.id,
                    element=a.id,
                )
            elif not isinstance(node, InstanceNode):
                yield ctx.diag(
                    "V004",
                    f"{_label(part, a)} names the {node.kind} {i!r}; an action runs "
                    "function instances only",
                    view=cf.id,
                    element=a.id,
                    related=[dref(i)],
                )
            else:
                real.append(i)
        touched = list(dict.fromkeys(set_of[i] for i in real))
        if len(touched) > 1:
            yield ctx.diag(
                "V006",
                f"{_label(part, a)} joins instances that are not connected directly "
                f"({'; '.join(_names(part, _ordered(df, s & set(real))) for s in touched)}); "
                "one action holds one data-triggered set",
                view=cf.id,
                element=a.id,
                related=[dref(i) for i in real],
            )
        for s in touched:
            if not s <= set(real):
                members = _ordered(df, s)
                yield ctx.diag(
                    "V005",
                    f"{_label(part, a)} holds only part of the data-triggered set "
                    f"[{_names(part, members)}]: directly connected instances run as one "
                    "action",
                    view=cf.id,
                    element=a.id,
                    related=[dref(i) for i in members],
                )

    # The uses-list.
    seen: set[str] = set()
    for u in cf.uses:
        node = nodes.get(u)
        if node is None:
            yield ctx.diag(
                "V008",
                f"the uses-list names {u!r}, which is not in the data-flow view",
                view=cf.id,
                element=u,
            )
        elif not isinstance(node, DeviceNode):
            yield ctx.diag(
                "V009",
                f"the uses-list names the {node.kind} {u!r}; it lists devices only",
                view=cf.id,
                element=u,
                related=[dref(u)],
            )
        elif u in seen:
            yield ctx.diag(
                "V010",
                f"device {node.name!r} is listed twice in the uses-list",
                view=cf.id,
                element=u,
                related=[dref(u)],
            )
        seen.add(u)
    for n in df.nodes:
        if isinstance(n, DeviceNode) and n.id not in seen:
            yield ctx.diag(
                "V007",
                f"device {n.name!r} is not in the uses-list of the control flow: it would "
                "never be started",
                view=df.id,
                element=n.id,
            )

    # Control-flow structure that names elements.
    cf_ids = {n.id for n in cf.nodes}
    for c in cf.connections:
        if c.source.node not in cf_ids:
            yield ctx.diag(
                "V012",
                f"the connection starts at {c.source.node!r}, which is not in this view",
                view=cf.id,
                element=c.id,
            )
        if c.target not in cf_ids:
            yield ctx.diag(
                "V013",
                f"the connection leads to {c.target!r}, which is not in this view",
                view=cf.id,
                element=c.id,
            )
    paths = {p.id for n in cf.nodes if isinstance(n, ParallelNode) for p in n.paths}
    for n in cf.nodes:
        if n.scope is not None and n.scope not in paths:
            yield ctx.diag(
                "V014",
                f"this {n.kind} node is placed in path {n.scope!r}, which no parallel block "
                "of this view has",
                view=cf.id,
                element=n.id,
            )


def _ordered(df: DataFlowView, members: Iterable[str]) -> list[str]:
    wanted = set(members)
    return [n.id for n in df.nodes if n.id in wanted]


class _MinimalContext:
    """Just enough of `Context` for this module's rules (no libraries are loaded)."""

    def __init__(self, doc: Document) -> None:
        self.doc = doc
        self._parts = list(parts(doc))

    def parts(self) -> list[Part]:
        return self._parts

    def diag(
        self,
        code: str,
        message: str,
        *,
        view: str | None = None,
        element: str | None = None,
        port: str | None = None,
        related: Iterable[SourceRef | str] = (),
    ) -> Diagnostic:
        name = self.doc.name
        return Diagnostic(
            code=code,
            severity=CODES[code][0],
            message=message,
            ref=SourceRef(document=name, view=view, element=element, port=port),
            related=tuple(
                r if isinstance(r, SourceRef) else SourceRef(document=name, view=view, element=r)
                for r in related
            ),
        )


def views_consistent(doc: Document) -> list[Diagnostic]:
    """The diagnostics of this module's rules alone."""
    return list(check(_MinimalContext(doc)))
