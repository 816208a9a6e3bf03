"""Machine state → poses and colours of every scene node (pure; no viser).

The state is a mapping from trace channel names (docs/machine.md §7) to floats: a trace
row, or the `state` of a run's progress line. `frame(geometry, state)` gives each node's
position relative to its parent in the tree built by `scene.py`:

    /m/base                         fixed
    /m/x                            (x.pos, 0, 0)           the X carriage (wrist x)
    /m/x/y                          (0, y.pos, 0)           the Y table (wrist y)
    /m/x/y/grip                     (0, 0, 0)               the wrist
    /m/x/y/grip/finger_l|finger_r   (∓(o/2 + thickness/2), 0, h/2)   o = fingers.pos
    /m/object                       (object.x, object.y, h/2); hidden when NaN/absent
    /m/markers/P1, P2, ...          fixed
    /m/stops/x_low|x_high|y_low|y_high   fixed; red while that stop is pressed

The fingers open and close along x, symmetric about the wrist (docs/machine.md §1), so
the carriage carries the whole gripper in x and the table in y.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from ..jobs import PROGRESS_CHANNELS
from .geometry import FINGER_H, OBJECT_H, Geometry

Vec3 = tuple[float, float, float]
Rgb = tuple[int, int, int]

ROOT = "/m"
BASE = "/m/base"
CARRIAGE = "/m/x"
TABLE = "/m/x/y"
GRIP = "/m/x/y/grip"
FINGER_L = "/m/x/y/grip/finger_l"
FINGER_R = "/m/x/y/grip/finger_r"
OBJECT = "/m/object"
STOPS = {
    ("x", "low"): "/m/stops/x_low",
    ("x", "high"): "/m/stops/x_high",
    ("y", "low"): "/m/stops/y_low",
    ("y", "high"): "/m/stops/y_high",
}
MOVING = (CARRIAGE, TABLE, FINGER_L, FINGER_R, OBJECT)

# The channels a frame needs: what a run's progress line carries (one list, in jobs.py).
STATE_CHANNELS: tuple[str, ...] = PROGRESS_CHANNELS

GREY: Rgb = (150, 150, 160)
FINGER: Rgb = (90, 90, 100)
TOUCH: Rgb = (40, 170, 70)  # pad touching the object
CONTACT: Rgb = (240, 150, 30)  # rigid face on the object while not gripped (pushing)
RED: Rgb = (220, 30, 30)  # interference: collision, a pressed end stop
OBJECT_FREE: Rgb = (60, 110, 220)
OBJECT_GRIPPED: Rgb = (30, 150, 130)
STOP_IDLE: Rgb = (230, 200, 80)


@dataclass(frozen=True)
class MachineState:
    x: float
    y: float
    opening: float
    object: tuple[float, float] | None
    gripped: bool
    stop_x: bool
    stop_y: bool
    stop_fingers: bool
    touch: tuple[bool, bool]
    contact: tuple[bool, bool]
    collision: bool

    @classmethod
    def from_channels(cls, ch: Mapping[str, float | None]) -> MachineState:
        def num(name: str, default: float = math.nan) -> float:
            v = ch.get(name)
            return default if v is None else float(v)

        def flag(name: str) -> bool:
            v = num(name, 0.0)
            return bool(v) and not math.isnan(v)

        ox, oy = num("object.x"), num("object.y")
        present = flag("object.present") if "object.present" in ch else True
        obj = (ox, oy) if present and math.isfinite(ox) and math.isfinite(oy) else None
        return cls(
            x=num("x.pos", 0.0),
            y=num("y.pos", 0.0),
            opening=num("fingers.pos", 0.0),
            object=obj,
            gripped=flag("object.gripped"),
            stop_x=flag("stop.x"),
            stop_y=flag("stop.y"),
            stop_fingers=flag("stop.fingers"),
            touch=(flag("touch.left"), flag("touch.right")),
            contact=(flag("contact.left"), flag("contact.right")),
            collision=flag("collision"),
        )


@dataclass
class Frame:
    positions: dict[str, Vec3] = field(default_factory=dict)
    colors: dict[str, Rgb] = field(default_factory=dict)
    visible: dict[str, bool] = field(default_factory=dict)


def finger_offset(geometry: Geometry, opening: float) -> float:
    """|x| of each finger's centre from the wrist: its inner (rigid) face at o/2."""
    return max(0.0, opening) / 2 + geometry.finger_thickness / 2


def stop_side(axis_low: float, axis_high: float, pos: float) -> str:
    return "high" if abs(pos - axis_high) <= abs(pos - axis_low) else "low"


def frame(geometry: Geometry, state: MachineState, *, pushed: bool = False) -> Frame:
    """Poses (relative to the parent node) and colours for one instant. `pushed`: the
    object is being pushed (from the interference intervals, or the live feed)."""
    f = Frame()
    f.positions[CARRIAGE] = (state.x, 0.0, 0.0)
    f.positions[TABLE] = (0.0, state.y, 0.0)
    off = finger_offset(geometry, state.opening)
    f.positions[FINGER_L] = (-off, 0.0, FINGER_H / 2)
    f.positions[FINGER_R] = (off, 0.0, FINGER_H / 2)
    if state.object is not None:
        f.positions[OBJECT] = (state.object[0], state.object[1], OBJECT_H / 2)
        f.visible[OBJECT] = True
        f.colors[OBJECT] = CONTACT if pushed else OBJECT_GRIPPED if state.gripped else OBJECT_FREE
    else:
        f.visible[OBJECT] = False
    for i, name in enumerate((FINGER_L, FINGER_R)):
        if state.collision:
            color = RED
        elif state.contact[i] and not state.gripped:
            color = CONTACT
        elif state.stop_fingers:
            color = RED
        elif state.touch[i]:
            color = TOUCH
        else:
            color = FINGER
        f.colors[name] = color
    for axis, pressed, pos in (("x", state.stop_x, state.x), ("y", state.stop_y, state.y)):
        rng = geometry.x if axis == "x" else geometry.y
        side = stop_side(rng.low, rng.high, pos)
        for s in ("low", "high"):
            f.colors[STOPS[(axis, s)]] = RED if pressed and s == side else STOP_IDLE
    return f
