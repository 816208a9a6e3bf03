"""Build the reference program PickAndPlace (docs/language.md §11) through editing operations only.

    python tools/build_pick_and_place.py [OUT]    (default: examples/pick_and_place.json)

`operations()` gives the same operations in wire form (one list per user gesture), as the
editor would send them; the server tests replay them over HTTP. The output is
deterministic: a test rebuilds it and compares byte for byte.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from blocks import dumps  # noqa: E402
from blocks.build import Editing  # noqa: E402

NAME = "PickAndPlace"
P1 = [0.10, 0.20]  # pick point (m)
P2 = [0.30, 0.05]  # place point (m)
OPEN = 0.06  # finger opening (m)
DOC = (
    "Pick and place with an X-Y table and a two-finger gripper: open the fingers, move to "
    "P1, grasp (centring), move to P2, release."
)


def ep(node: str, *path: str | int) -> dict[str, Any]:
    return {"node": node, "path": list(path)}


def build() -> Editing:
    b = Editing(NAME, DOC)
    df, cf = b.df, b.cf
    b.gesture({"op": "add_import", "library": "std", "version": "1.0"})

    # Devices, in uses-list order: the gripper's servo outermost, then x, then y
    # (docs/language.md §8.2).
    devices: dict[str, str] = {}
    for name, dtype, attrs in (
        ("fingers", "std.Servo", {"channel": "2"}),
        ("xAxis", "std.Servo", {"channel": "0"}),
        ("yAxis", "std.Servo", {"channel": "1"}),
        ("touch", "std.LRSensor", {"channel": "0"}),
    ):
        (devices[name],) = b.gesture(
            {
                "op": "add_device",
                "view": df,
                "device_type": dtype,
                "name": name,
                "attributes": attrs,
            }
        )
    fingers, x_axis, y_axis, touch = (devices[n] for n in ("fingers", "xAxis", "yAxis", "touch"))

    def move(name: str, goal: list[float], axes: list[str]) -> str:
        inst = b.gesture({"op": "add_instance", "view": df, "function": "std.Move", "name": name})[
            0
        ]
        (const,) = b.gesture(
            {"op": "add_constant", "view": df, "type": f"ARRAY {len(goal)} OF REAL", "value": goal}
        )
        b.gesture({"op": "connect", "view": df, "source": ep(const), "sinks": [ep(inst, "goal")]})
        for k, axis in enumerate(axes):
            b.gesture(
                {
                    "op": "connect",
                    "view": df,
                    "source": ep(inst, "pos", k),
                    "sinks": [ep(axis, "pos")],
                }
            )
        return inst

    open_f = move("OpenF", [OPEN], [fingers])
    to_p1 = move("MoveP1", P1, [x_axis, y_axis])
    grasp = b.gesture({"op": "add_instance", "view": df, "function": "std.Grasp", "name": "Grasp"})[
        0
    ]
    b.gesture(
        {"op": "connect", "view": df, "source": ep(grasp, "fingers"), "sinks": [ep(fingers, "pos")]}
    )
    b.gesture(
        {"op": "connect", "view": df, "source": ep(grasp, "wrist"), "sinks": [ep(x_axis, "pos")]}
    )
    b.gesture(
        {"op": "connect", "view": df, "source": ep(touch, "left"), "sinks": [ep(grasp, "left")]}
    )
    b.gesture(
        {"op": "connect", "view": df, "source": ep(touch, "right"), "sinks": [ep(grasp, "right")]}
    )
    to_p2 = move("MoveP2", P2, [x_axis, y_axis])
    release = b.gesture(
        {"op": "add_instance", "view": df, "function": "std.Release", "name": "Release"}
    )[0]
    (opening,) = b.gesture(
        {"op": "add_constant", "view": df, "type": "ARRAY 1 OF REAL", "value": [OPEN]}
    )
    b.gesture({"op": "connect", "view": df, "source": ep(opening), "sinks": [ep(release, "goal")]})
    b.gesture(
        {
            "op": "connect",
            "view": df,
            "source": ep(release, "fingers"),
            "sinks": [ep(fingers, "pos")],
        }
    )

    # Control flow: start → OpenF → MoveP1 → Grasp —grasped→ MoveP2 → Release → done;
    # Grasp —missed→ error; MoveP2 —lost→ error.
    (done,) = b.gesture(
        {"op": "add_flow_node", "view": cf, "node": {"kind": "terminal", "event": "done"}}
    )
    (failed,) = b.gesture(
        {"op": "add_flow_node", "view": cf, "node": {"kind": "terminal", "event": "error"}}
    )
    chain = [
        (b.start, "out", b.action_of(open_f)),
        (b.action_of(open_f), "done", b.action_of(to_p1)),
        (b.action_of(to_p1), "done", b.action_of(grasp)),
        (b.action_of(grasp), "grasped", b.action_of(to_p2)),
        (b.action_of(to_p2), "done", b.action_of(release)),
        (b.action_of(release), "done", done),
        (b.action_of(grasp), "missed", failed),
    ]
    for source, port, target in chain:
        b.gesture(
            {
                "op": "connect_flow",
                "view": cf,
                "source": {"node": source, "port": port},
                "target": target,
            }
        )
    # The carry watches the grip: a touch sensor that loses the object aborts MoveP2 with
    # the external event `lost`, and the program ends with that error.
    b.gesture(
        {
            "op": "add_external_event",
            "view": cf,
            "action": b.action_of(to_p2),
            "name": "lost",
            "condition": "NOT (touch.left AND touch.right)",
        }
    )
    b.gesture(
        {
            "op": "connect_flow",
            "view": cf,
            "source": {"node": b.action_of(to_p2), "port": "lost"},
            "target": failed,
        }
    )
    # The squeeze limit of the fingers' Servo: set by the Grasp, lifted by the Release
    # (docs/language.md §10.3, §10.4).
    for inst in (grasp, release):
        b.gesture(
            {
                "op": "connect",
                "view": df,
                "source": ep(inst, "u_min"),
                "sinks": [ep(fingers, "u_min")],
            }
        )

    # Layout: the data flow left to right by stage, the control flow top to bottom.
    for k, dev in enumerate((fingers, x_axis, y_axis, touch)):
        b.box(df, dev, 640.0, 40.0 + 120.0 * k)
    assert b.doc.body is not None
    stage_x = {open_f: 0, to_p1: 1, grasp: 2, to_p2: 3, release: 4}
    for node in b.doc.body.dataflow.nodes:
        if node.id in stage_x:
            b.box(df, node.id, 300.0, 40.0 + 110.0 * stage_x[node.id])
        elif node.kind == "constant":
            owner = next(
                c.sinks[0].node for c in b.doc.body.dataflow.connections if c.source.node == node.id
            )
            b.box(df, node.id, 60.0, 40.0 + 110.0 * stage_x[owner])
    order = [b.start, *(b.action_of(i) for i in (open_f, to_p1, grasp, to_p2, release)), done]
    for k, node_id in enumerate(order):
        b.box(cf, node_id, 200.0, 40.0 + 90.0 * k)
    b.box(cf, failed, 420.0, 40.0 + 90.0 * 3)
    return b


def operations() -> list[list[dict[str, Any]]]:
    """The gestures that build PickAndPlace from `new_program("PickAndPlace", DOC)`."""
    return build().gestures


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "examples" / "pick_and_place.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(dumps(build().doc), encoding="utf-8")


if __name__ == "__main__":
    main()
