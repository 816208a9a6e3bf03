"""Out-ports of actions (docs/operations.md "Out-ports of an action"): the rule is
blocks/_rules.py; here what it depends on, and what each port stands for, so that a
connection follows its event when actions merge or split."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .._model import (
    ActionNode,
)
from .._rules import Member, OutPort, action_out_ports, function_events
from .._rules import out_ports as node_out_ports


@dataclass(frozen=True)
class ActionSig:
    """What the out-ports of an action depend on."""

    instances: tuple[str, ...]
    names: dict[str, str]
    events: dict[str, list[str]]
    external: tuple[tuple[str, str], ...]  # (external event id, name)


# A logical event: ("ev", instance, event), ("done",), ("error",), ("ext", id),
# ("unknown", port).
_Logical = tuple[str, ...]


def _members(sig: ActionSig) -> list[Member]:
    """The instances of the action that are function instances (an id that is not is left
    out: the checker reports it), with their events; a function that does not resolve
    counts as ending with `done`, so that an edit in progress keeps its connections."""
    return [
        Member(i, sig.names[i], function_events(sig.events[i]))
        for i in sig.instances
        if i in sig.events
    ]


def _ports(sig: ActionSig) -> list[OutPort]:
    return action_out_ports(_members(sig), sig.external)


def action_ports(sig: ActionSig) -> list[str]:
    return list(dict.fromkeys(p.name for p in _ports(sig)))


def decode_port(sig: ActionSig, port: str) -> _Logical:
    """What an out-port of the action stands for (the inverse of `encode_port`)."""
    ports = _ports(sig)
    for p in ports:
        if p.external is not None and p.name == port:  # an external event's name wins
            return ("ext", p.external)
    for p in ports:
        if p.name == port:
            if p.role == "error":
                return ("error",)
            if p.instance is None or p.event is None:
                return ("done",)  # a data-triggered set's `done`
            return ("ev", p.instance, p.event)
    return ("unknown", port)


def encode_port(sig: ActionSig, logical: _Logical) -> str | None:
    """The out-port of the action that stands for `logical`, None when it has none."""
    ports = _ports(sig)
    kind = logical[0]
    if kind == "unknown":
        return logical[1]
    if kind == "ext":
        return next((p.name for p in ports if p.external == logical[1]), None)
    if kind == "error":
        return next((p.name for p in ports if p.role == "error"), None)
    # The normal end is the first out-port (a set's `done`, one instance's first event).
    normal = ports[0].name if ports and ports[0].role == "event" else None
    if kind == "done":
        return normal
    inst, event = logical[1], logical[2]
    named = next((p.name for p in ports if p.instance == inst and p.event == event), None)
    if named is not None:
        return named
    members = _members(sig)
    # A member of a set ending normally (its first event; `error` never is) is the set
    # ending normally.
    set_end = len(members) > 1 and event != "error"
    if set_end and any(m.id == inst and m.events[0] == event for m in members):
        return normal
    return None


def flow_node_ports(node: Any, sig: ActionSig | None) -> list[str]:
    if isinstance(node, ActionNode):
        return action_ports(sig) if sig is not None else []
    return [p.name for p in node_out_ports(node) or []]


def without_external(sig: ActionSig) -> ActionSig:
    return ActionSig(sig.instances, sig.names, sig.events, ())
