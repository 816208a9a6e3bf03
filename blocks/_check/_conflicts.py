"""Write conflicts (W): two writers of the same datum in the same tick (docs/language.md §9.3),
where the checker can prove it.

An instance writes a datum when a data-flow connection runs from one of its outputs to a
variable, a device field or an output of the part's own interface (or a part of one:
`pos` and `pos[1]` overlap, `pos.x` and `pos.y` do not). Two writers are provably
concurrent when
- their actions lie in two different paths of one parallel block (with join `all` or
  `first`, both paths run at the same time), or
- they belong to one data-triggered set (the set runs as one action, in one tick).
Writes inside nested composite functions are not followed: only the part's own view.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass

from .._dataflow import triggered_sets
from .._diagnostics import Diagnostic, Severity
from .._model import (
    ActionNode,
    ControlFlowNode,
    DeviceNode,
    InstanceNode,
    ParallelNode,
    PathStep,
    PortNode,
    VariableNode,
)
from .._workspace import Part
from ._context import Context
from ._flow import describe

CODES: dict[str, tuple[Severity, str]] = {
    "W001": ("error", "write conflict between parallel paths"),
    "W002": ("error", "write conflict inside a data-triggered set"),
}


@dataclass(frozen=True)
class Write:
    instance: str
    connection: str
    sink: str  # the data-flow node written (variable, device, port node)
    root: str  # what is written: a variable or device id, or `port:<name>`
    path: tuple[PathStep, ...]
    text: str  # the datum as the user reads it (`xAxis.pos`, `integ`, `pos[1]`)


def writes(ctx: Context, part: Part) -> dict[str, list[Write]]:
    """instance id -> the data it writes, in connection order."""
    nodes = ctx.nodes(part)
    out: dict[str, list[Write]] = defaultdict(list)
    for conn in part.dataflow.connections:
        if not isinstance(nodes.get(conn.source.node), InstanceNode):
            continue
        for sink in conn.sinks:
            node = nodes.get(sink.node)
            path = tuple(sink.path)
            if isinstance(node, VariableNode):
                root, name = node.id, node.name or f"an unnamed {node.type} variable"
            elif isinstance(node, DeviceNode):
                root, name = node.id, node.name
            elif isinstance(node, PortNode):
                root, name = f"port:{node.port}", node.port
            else:
                continue
            text = name + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)
            out[conn.source.node].append(
                Write(conn.source.node, conn.id, node.id, root, path, text)
            )
    return dict(out)


def overlap(a: Write, b: Write) -> bool:
    if a.root != b.root:
        return False
    n = min(len(a.path), len(b.path))
    return a.path[:n] == b.path[:n]


def check(ctx: Context) -> Iterator[Diagnostic]:
    for part in ctx.parts():
        w = writes(ctx, part)
        if not w:
            continue
        yield from _parallel_paths(ctx, part, w)
        yield from _triggered_sets(ctx, part, w)


def _contained(part: Part) -> dict[str | None, list[ControlFlowNode]]:
    """scope -> every node inside it, nested parallel paths included."""
    direct: dict[str | None, list[ControlFlowNode]] = defaultdict(list)
    for n in part.controlflow.nodes:
        direct[n.scope].append(n)
    memo: dict[str | None, list[ControlFlowNode]] = {}

    def inside(scope: str | None, visiting: frozenset[str | None]) -> list[ControlFlowNode]:
        if scope in memo:
            return memo[scope]
        got: list[ControlFlowNode] = []
        for n in direct.get(scope, []):
            got.append(n)
            if isinstance(n, ParallelNode):
                for p in n.paths:
                    if p.id not in visiting:
                        got += inside(p.id, visiting | {p.id})
        memo[scope] = got
        return got

    return {s: inside(s, frozenset({s})) for s in direct}


def _parallel_paths(ctx: Context, part: Part, w: dict[str, list[Write]]) -> Iterator[Diagnostic]:
    cf, df = part.controlflow.id, part.dataflow.id
    inside = _contained(part)
    reported: set[tuple[str, str, str, str]] = set()
    for par in part.controlflow.nodes:
        if not isinstance(par, ParallelNode):
            continue
        per_path = [
            [n for n in inside.get(p.id, []) if isinstance(n, ActionNode)] for p in par.paths
        ]
        for i, left in enumerate(per_path):
            for right in per_path[i + 1 :]:
                for a in left:
                    for b in right:
                        for wa, wb in _clashes(a, b, w):
                            key = (a.id, b.id, wa.connection, wb.connection)
                            if key in reported:
                                continue
                            reported.add(key)
                            yield ctx.diag(
                                "W001",
                                f"{describe(ctx, part, a)} and {describe(ctx, part, b)} run "
                                f"in parallel paths of {describe(ctx, part, par)} and both "
                                "write "
                                f"{_both(wa, wb)}: a write conflict when they write in the "
                                "same tick. Let one path write, or write to different "
                                "variables and combine them afterwards",
                                view=cf,
                                element=a.id,
                                related=[
                                    ctx.ref(cf, b.id),
                                    ctx.ref(df, wa.connection),
                                    ctx.ref(df, wb.connection),
                                    ctx.ref(df, wa.sink),
                                ],
                            )


def _clashes(
    a: ActionNode, b: ActionNode, w: dict[str, list[Write]]
) -> Iterator[tuple[Write, Write]]:
    for ia in a.instances:
        for ib in b.instances:
            for wa in w.get(ia, []):
                for wb in w.get(ib, []):
                    if overlap(wa, wb):
                        yield wa, wb


def _both(a: Write, b: Write) -> str:
    return a.text if a.text == b.text else f"{a.text} and {b.text}"


def _triggered_sets(ctx: Context, part: Part, w: dict[str, list[Write]]) -> Iterator[Diagnostic]:
    df = part.dataflow.id
    nodes = ctx.nodes(part)
    order = {n.id: k for k, n in enumerate(part.dataflow.nodes)}
    for members in triggered_sets(part.dataflow):
        if len(members) < 2:
            continue
        insts = sorted(members, key=order.__getitem__)
        for i, ia in enumerate(insts):
            for ib in insts[i + 1 :]:
                for wa in w.get(ia, []):
                    for wb in w.get(ib, []):
                        if not overlap(wa, wb):
                            continue
                        na, nb = nodes[ia], nodes[ib]
                        yield ctx.diag(
                            "W002",
                            f"{getattr(na, 'name', ia)} and {getattr(nb, 'name', ib)} are "
                            f"data-triggered together (they run in the same tick) and both "
                            f"write {_both(wa, wb)}: a write conflict. Let only one of them "
                            "write it",
                            view=df,
                            element=ia,
                            related=[ib, wa.connection, wb.connection, wa.sink],
                        )
