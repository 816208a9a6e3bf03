"""Write the scenario files of the simulated machine (docs/machine.md).

    python tools/build_scenarios.py [OUT_DIR]    (default: examples/scenarios/)

Each file states only what differs from the nominal machine (machine/_scenario.py has the
defaults; docs/machine.md describes every field). The output is deterministic: a test
rebuilds it and compares byte for byte.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from machine import scenario_from_json  # noqa: E402

P1 = (0.10, 0.20)  # pick point of PickAndPlace (m)


def done() -> dict[str, Any]:
    return {"event": "done"}


def error(code: str, element: str) -> dict[str, Any]:
    return {"event": "error", "code": code, "element": element}


def scenarios() -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {
        "nominal": {
            "doc": "The object (30 mm wide) at P1 = (0.10, 0.20) m; nothing goes wrong.",
            "expect": done(),
        },
    }
    for mm in (-10, -5, 5, 10):
        name = f"dx_{'minus' if mm < 0 else 'plus'}{abs(mm)}"
        out[name] = {
            "doc": f"The object displaced by {mm:+d} mm in x from P1: the centring grasp "
            "must take it without pushing it more than 1 mm.",
            "object": {"x": round(P1[0] + mm / 1000, 6)},
            "expect": done(),
        }
    out["no_object"] = {
        "doc": "No object: the fingers close fully without touching; the grasp ends "
        "with missed and the program with error.",
        "object": None,
        "expect": error("missed", "Grasp"),
    }
    out["noisy"] = {
        "doc": "Nominal, with 5 µm of position sensor noise (seeded).",
        "seed": 7,
        "machine": {"noise": 5e-6},
        "expect": done(),
    }
    out["sensor_dead"] = {
        "doc": "The x position sensor dies at 1.0 s, during the move to P1.",
        "faults": [{"kind": "sensor_dead", "channel": 0, "at": 1.0}],
        "expect": error("sensor_dead", "xAxis"),
    }
    out["sensor_stuck"] = {
        "doc": "The y position sensor freezes at 1.0 s while y moves to P1; the axis runs "
        "on and the sensor is found stuck once it has moved 1 mm from the frozen "
        "reading.",
        "faults": [{"kind": "sensor_stuck", "channel": 1, "at": 1.0}],
        "expect": error("sensor_stuck", "yAxis"),
    }
    out["actuator_dead"] = {
        "doc": "The x drive dies at 5.0 s, while the object is carried to P2.",
        "faults": [{"kind": "actuator_dead", "channel": 0, "at": 5.0}],
        "expect": error("actuator_dead", "xAxis"),
    }
    out["actuator_saturated"] = {
        "doc": "The y drive's output is limited to 50 N from the start: the move to P1 "
        "needs about 200 N, the drive stays saturated and trips after overload_time.",
        "faults": [{"kind": "actuator_saturated", "channel": 1, "at": 0.0, "value": 50.0}],
        "expect": error("actuator_saturated", "yAxis"),
    }
    out["heavier_load"] = {
        "doc": "The object weighs 150 kg: once gripped, its sliding friction (736 N) is "
        "more than the drives can give; x stays saturated and trips.",
        "faults": [{"kind": "heavier_load", "at": 0.0, "value": 150.0}],
        "expect": error("actuator_saturated", "xAxis"),
    }
    out["object_missing"] = {
        "doc": "The object is taken away at 1.0 s, before the grasp.",
        "faults": [{"kind": "object_missing", "at": 1.0}],
        "expect": error("missed", "Grasp"),
    }
    out["object_displaced"] = {
        "doc": "The object is moved 60 mm in +x at 0.5 s, beyond the grasp's reach (and "
        "clear of the right finger): the fingers close on nothing.",
        "faults": [{"kind": "object_displaced", "channel": 0, "at": 0.5, "value": 0.06}],
        "expect": error("missed", "Grasp"),
    }
    out["end_stop"] = {
        "doc": "The x axis ends at 0.25 m, short of P2 (x = 0.30 m): the move to P2 "
        "presses it into its end stop.",
        "machine": {"axes": {"x": {"stop_high": 0.25}}},
        "expect": error("end_stop", "xAxis"),
    }
    # The grip holds by force (docs/machine.md §2): the pads hold 2·grip_mu·squeeze in y.
    out["slippery"] = {
        "doc": "An oiled object: pad friction grip_mu = 0.01, so the default squeeze (10 N) "
        "holds 0.2 N, less than its sliding friction on the surface needs on the carry; it "
        "slips out of the fingers and the carry ends with the error lost.",
        "object": {"grip_mu": 0.01},
        "expect": error("lost", "MoveP2"),
    }
    out["heavy_2kg"] = {
        "doc": "An object of 2 kg (sliding friction 9.8 N): the default squeeze holds 16 N.",
        "object": {"mass": 2.0},
        "expect": done(),
    }
    out["heavy_2kg_dx_plus10"] = {
        "doc": "The 2 kg object displaced by +10 mm in x from P1.",
        "object": {"mass": 2.0, "x": round(P1[0] + 0.010, 6)},
        "expect": done(),
    }
    out["heavy_weak_squeeze"] = {
        "doc": "The 2 kg object with a squeeze of 3 N (attribute override; t_squeeze 1.5 s "
        "lets the weaker squeeze close the pads): the pads hold 4.8 N, less than the 5.9 N "
        "the carry needs in y; it slips out and the carry ends with the error lost.",
        "object": {"mass": 2.0},
        "attributes": {"Grasp.squeeze": "3.0", "Grasp.t_squeeze": "1.5"},
        "expect": error("lost", "MoveP2"),
    }
    out.update(mid_move_faults())
    out["three_axis_10s"] = {
        "doc": "Three-axis servo benchmark (examples/three_axis_servo.json): 10 s, no object.",
        "duration": 10.0,
        "object": None,
        "expect": done(),
    }
    return out


# Device faults in the middle of moves, off the Servos' 20 ms grid (faults at any time):
# y during the move to P1 (y moves alone, 1.16-2.82 s in `nominal`), x while the object is
# carried to P2 (4.82-7.48 s). Whatever the fault, the runtime's safe stop holds every
# actuator at zero from the tick after the error (docs/runtime.md, "The safe stop").
MID_MOVE = {
    "moving": ("y", 1, 2.013, "during the move to P1 (y moving)"),
    "carrying": ("x", 0, 6.007, "while the object is carried to P2 (x and y moving)"),
}
DEVICE_FAULTS = {
    "sensor_dead": "the {axis} position sensor dies (reads 0.0)",
    "sensor_stuck": "the {axis} position sensor freezes; it is found stuck once the axis "
    "is 1 mm from the frozen reading",
    "actuator_dead": "the {axis} drive dies (no force)",
    "actuator_saturated": "the {axis} drive's output is limited to 50 N, less than the "
    "move needs; it trips after overload_time",
}


def mid_move_faults() -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for when, (axis, ch, at, phase) in MID_MOVE.items():
        for kind, what in DEVICE_FAULTS.items():
            fault: dict[str, Any] = {"kind": kind, "channel": ch, "at": at}
            if kind == "actuator_saturated":
                fault["value"] = 50.0
            out[f"{kind}_{when}"] = {
                "doc": f"At {at} s, {phase}, {what.format(axis=axis)}: the program ends "
                f"with {kind} on {axis}Axis and every actuator is at zero from the next "
                "tick, for the hold of 0.5 s.",
                "faults": [fault],
                "expect": error(kind, f"{axis}Axis"),
            }
    # The object's faults mid-move: taken out of the fingers while carried (the touch
    # sensors lose it: MoveP2's external event lost), moved away during the move to P1
    # (the fingers close on nothing: Grasp's missed).
    out["object_missing_carrying"] = {
        "doc": "At 6.007 s, while the object is carried to P2, it is taken out of the "
        "fingers: the touch sensors lose it, the carry ends with the error lost and every "
        "actuator is at zero from the next tick, for the hold of 0.5 s.",
        "faults": [{"kind": "object_missing", "at": 6.007}],
        "expect": error("lost", "MoveP2"),
    }
    out["object_displaced_moving"] = {
        "doc": "At 2.013 s, during the move to P1, the object is moved 60 mm in +x, beyond "
        "the grasp's reach: the fingers close on nothing and the program ends with the "
        "error missed.",
        "faults": [{"kind": "object_displaced", "channel": 0, "at": 2.013, "value": 0.06}],
        "expect": error("missed", "Grasp"),
    }
    return out


def render(name: str, body: dict[str, Any]) -> str:
    data = {"name": name, **body}
    scenario_from_json(data)  # every file must load
    return json.dumps(data, indent=2, ensure_ascii=False) + "\n"


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "examples" / "scenarios"
    out.mkdir(parents=True, exist_ok=True)
    for name, body in scenarios().items():
        (out / f"{name}.json").write_text(render(name, body), encoding="utf-8")


if __name__ == "__main__":
    main()
