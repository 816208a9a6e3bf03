"""What the scene is built from: the machine's dimensions and the marked points, all
taken from the scenario (axis stop ranges, initial positions, finger and object sizes)
and the program (its move targets). Nothing here imports viser.

    geometry_from_scenario(scenario, targets) -> Geometry
    targets_from_document(doc_json) -> {"P1": (x, y), "P2": (x, y), ...}
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from machine import Scenario

# Heights (m) of the drawn parts: the machine has no z axis, these are only for the picture.
GANTRY_Z = 0.12  # the carriage beam's centre
FINGER_H = 0.03  # finger height above the surface
OBJECT_H = 0.02  # object height
BASE_MARGIN = 0.05  # base plate beyond the travel


@dataclass(frozen=True)
class AxisRange:
    low: float
    high: float
    initial: float


@dataclass(frozen=True)
class ObjectBox:
    x: float  # initial centre (m)
    y: float
    width: float  # along x
    depth: float  # along y


@dataclass(frozen=True)
class Geometry:
    x: AxisRange
    y: AxisRange
    fingers: AxisRange
    finger_thickness: float
    finger_depth: float
    pad: float
    object: ObjectBox | None
    markers: dict[str, tuple[float, float]] = field(default_factory=dict)  # P1, P2, ...

    @property
    def p1(self) -> tuple[float, float] | None:
        return self.markers.get("P1")

    @property
    def p2(self) -> tuple[float, float] | None:
        return self.markers.get("P2")

    def to_json(self) -> dict[str, Any]:
        return {
            "axes": {
                n: {"low": a.low, "high": a.high, "initial": a.initial}
                for n, a in (("x", self.x), ("y", self.y), ("fingers", self.fingers))
            },
            "finger_thickness": self.finger_thickness,
            "finger_depth": self.finger_depth,
            "pad": self.pad,
            "object": None
            if self.object is None
            else {
                "x": self.object.x,
                "y": self.object.y,
                "width": self.object.width,
                "depth": self.object.depth,
            },
            "markers": {k: list(v) for k, v in self.markers.items()},
        }


def geometry_from_scenario(
    scenario: Scenario, targets: Mapping[str, tuple[float, float]] | None = None
) -> Geometry:
    """P1 is where the object starts (else the program's P1); P2 and any other marker
    come from the program's targets (`targets_from_document`)."""
    axes = {a.name: AxisRange(a.stop_low, a.stop_high, a.initial) for a in scenario.machine.axes}
    ob = scenario.object
    obj = None if ob is None else ObjectBox(ob.x, ob.y, ob.width, ob.depth)
    markers = dict(targets or {})
    if obj is not None:
        markers["P1"] = (obj.x, obj.y)
    mp = scenario.machine
    return Geometry(
        x=axes["x"],
        y=axes["y"],
        fingers=axes["fingers"],
        finger_thickness=mp.finger_thickness,
        finger_depth=mp.finger_depth,
        pad=mp.pad,
        object=obj,
        markers=markers,
    )


def _point(value: Any) -> tuple[float, float] | None:
    if (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        and all(math.isfinite(float(v)) for v in value)
    ):
        return (float(value[0]), float(value[1]))
    return None


def targets_from_document(doc: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
    """The 2-D goals of the program's moves: an instance of a `Move` function whose
    `goal` input is fed by a constant of two reals, named after the instance without its
    `Move` prefix (`MoveP2` → `P2`). A goal computed at run time is not a marker."""
    body = doc.get("body") if isinstance(doc, Mapping) else None
    df = body.get("dataflow") if isinstance(body, Mapping) else None
    if not isinstance(df, Mapping):
        return {}
    nodes = {n.get("id"): n for n in df.get("nodes", []) if isinstance(n, Mapping)}
    out: dict[str, tuple[float, float]] = {}
    for conn in df.get("connections", []):
        if not isinstance(conn, Mapping):
            continue
        src = nodes.get((conn.get("source") or {}).get("node"))
        if src is None or src.get("kind") != "constant":
            continue
        point = _point(src.get("value"))
        if point is None:
            continue
        for sink in conn.get("sinks", []):
            inst = nodes.get((sink or {}).get("node"))
            if (
                inst is None
                or inst.get("kind") != "instance"
                or sink.get("path") != ["goal"]
                or not str(inst.get("function", "")).split(".")[-1].endswith("Move")
            ):
                continue
            name = str(inst.get("name", ""))
            label = name[4:] if name.startswith("Move") and len(name) > 4 else name
            if label:
                out[label] = point
    return out
