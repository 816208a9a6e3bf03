"""Language rules that several layers need, each written once.

**Out-ports of a control-flow node** (docs/language.md §8.3, docs/operations.md "Out-ports
of an action"): `out_ports`. The editing operations (blocks/_ops/: which ports
`connect_flow` accepts, how connections follow when actions merge or split), the checker
(blocks/_check/_flow.py `out_ports`, which resolves an action's instances), code
generation and the drawings (through the checker's helper) and the browser editor
(through the server's answers, blocks/_check/_ports.py) all take them from here.

The other rule the editor needs, the length an instance's open arrays take, needs the
resolved types of the ends connected to it: it is `Context.open_length` in
blocks/_check/_context.py.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from ._model import (
    ActionNode,
    BodyNode,
    CaseNode,
    ControlFlowNode,
    ParallelNode,
    SourceNode,
    StartNode,
    WaitNode,
)

PortRole = Literal["out", "event", "error", "external", "branch", "else", "condition", "done"]


@dataclass(frozen=True)
class OutPort:
    """One out-port: its name (what a flow connection's `source.port` holds), its role,
    and for an action what it stands for, so that the operations can carry a connection
    over to the port that means the same event after actions merge or split."""

    name: str
    role: PortRole
    # The held instance whose event this port is (None: the whole action's `done` of a
    # data-triggered set, its `error`, an external event, any other node's port).
    instance: str | None = None
    event: str | None = None  # that instance's event
    external: str | None = None  # the id of the external event this port is


@dataclass(frozen=True)
class Member:
    """An instance an action holds, as far as its out-ports depend on it."""

    id: str
    name: str
    events: Sequence[str]  # its function's events, then the implicit `error`: function_events


def function_events(declared: Sequence[str]) -> list[str]:
    """The events an instance of a function ends with: the declared ones (the first is
    the normal end), then `error`, implicit unless declared (docs/language.md §9.5)."""
    return list(declared) if "error" in declared else [*declared, "error"]


def action_out_ports(
    members: Sequence[Member], external: Sequence[tuple[str, str]]
) -> list[OutPort]:
    """The out-ports of an action holding `members` (in the action's order) with the
    external events `external` ((id, name) pairs, in order).

    One instance: its events in order (the implicit `error` last unless declared).
    Several (a data-triggered set): `done` (all ended normally), `error`, then
    `<instance name>.<event>` for every other event of each. Then the external events'
    names. No instance (an action being emptied by an edit): the external events only.
    """
    ports: list[OutPort] = []
    if len(members) == 1:
        m = members[0]
        for ev in m.events:
            if ev == "error":
                ports.append(OutPort(ev, "error"))
            else:
                ports.append(OutPort(ev, "event", m.id, ev))
    elif members:
        ports += [OutPort("done", "event"), OutPort("error", "error")]
        for m in members:
            ports.extend(
                OutPort(f"{m.name}.{ev}", "event", m.id, ev) for ev in m.events[1:] if ev != "error"
            )
    ports.extend(OutPort(name, "external", external=ident) for ident, name in external)
    return ports


def out_ports(
    node: ControlFlowNode, members: Sequence[Member] | None = None
) -> list[OutPort] | None:
    """The out-ports of a control-flow node, in order. For an action, `members` are the
    instances it holds, resolved by the caller; None when one of them cannot be resolved
    (the action's out-ports are not known then: the answer is None)."""
    if isinstance(node, StartNode | BodyNode):
        return [OutPort("out", "out")]
    if isinstance(node, SourceNode):
        return [OutPort("event", "event")]
    if isinstance(node, ParallelNode):
        return [OutPort("done", "done"), OutPort("error", "error")]
    if isinstance(node, CaseNode):
        return [*(OutPort(b.id, "branch") for b in node.branches), OutPort("else", "else")]
    if isinstance(node, WaitNode):
        return [OutPort(c.id, "condition") for c in node.conditions]
    if isinstance(node, ActionNode):
        if members is None:
            return None
        return action_out_ports(members, [(x.id, x.name) for x in node.external])
    return []  # terminal, end
