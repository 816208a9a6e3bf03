"""Large generated programs for the server benchmarks (bench/api_load.py), built with the
one document builder, `blocks.build` (docs/testing.md, "Building documents").

`big_program(n)` has n data-flow blocks: n/2 expression evaluators `E_k: y := x + 1.0`
and n/2 variables in a chain (e_k.y → v_k → e_k+1.x, a constant into the first), run
one after the other by n/2 actions (start → a_0 → … → terminal done), each block with a
layout box, as bench/editor_bench.py and bench/check_generate.py draw theirs.
`edit_batch(doc, n)` is n editing operations on it that each touch one block (set_box,
update_variable and rename in turn), valid in any order."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from blocks import Document  # noqa: E402
from blocks.build import Drawing, program  # noqa: E402
from blocks.model import Box  # noqa: E402


def big_program(blocks: int, name: str = "Big") -> Document:
    """A program of `blocks` data-flow blocks (rounded down to an even number, at least 2)."""
    half = max(1, blocks // 2)
    p = Drawing()
    prev_var: str | None = None
    prev_action: tuple[str, str] | None = None
    start = p.start()
    first_in: str | None = None
    for k in range(half):
        e = p.expr(f"E{k}", [("x", "REAL")], [("y", "REAL", "x + 1.0")])
        v = p.var(f"v{k}", "REAL")
        p.conn((e, "y"), (v,))
        if prev_var is not None:
            p.conn((prev_var,), (e, "x"))
        else:
            first_in = e
        prev_var = v
        a = p.action(e)
        src = prev_action if prev_action is not None else (start, "out")
        p.flow(src[0], src[1], a)
        prev_action = (a, "done")
    assert first_in is not None and prev_action is not None
    k0 = p.const("REAL", 0.0)
    p.conn((k0,), (first_in, "x"))
    p.flow(prev_action[0], prev_action[1], p.terminal("done"))
    doc = program(name, p)
    df, cf = doc.body.dataflow, doc.body.controlflow
    doc.layout = {
        view.id: {
            n.id: Box(x=(i % 100) * 200.0, y=(i // 100) * 120.0) for i, n in enumerate(view.nodes)
        }
        for view in (df, cf)
    }
    return doc


def edit_batch(doc: Document, count: int, *, salt: int = 0) -> list[dict[str, Any]]:
    """`count` operations (wire form), each touching one block of `doc`'s data-flow view,
    cycling over its variables."""
    df = doc.body.dataflow
    variables = [n.id for n in df.nodes if n.kind == "variable"]
    ops: list[dict[str, Any]] = []
    for i in range(count):
        v = variables[i % len(variables)]
        turn = i % 3
        if turn == 0:
            ops.append(
                {
                    "op": "set_box",
                    "view": df.id,
                    "element": v,
                    "box": {"x": float(i + salt), "y": 7.0},
                }
            )
        elif turn == 1:
            ops.append(
                {"op": "update_variable", "view": df.id, "node": v, "initial": float(i + salt)}
            )
        else:
            ops.append({"op": "rename", "view": df.id, "element": v, "name": f"w{i}_{salt}"})
    return ops
