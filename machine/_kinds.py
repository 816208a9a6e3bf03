"""The one list of the machine's channels, statuses and fault kinds (docs/machine.md
§1, §4, §5, §7), used by the Python engine and the scenario format, and given to the C
plant as the generated header `df_plant_kinds.h` (`c_header`; `machine.c_files()` adds
it to the C sources), so that neither engine has a list of its own."""

from __future__ import annotations

AXIS_NAMES: tuple[str, str, str] = ("x", "y", "fingers")
"""Axis names in channel order: channel k is the sensor and actuator of AXIS_NAMES[k]."""

# Statuses of position sensors (`position_status`) and drives (`actuator_status`).
# 0 is fine; every other code is a device fault, raised by the generated code as the
# program error named STATUS_NAMES[code] on the device element (docs/language.md §9.5).
OK = 0
SENSOR_DEAD = 1
SENSOR_STUCK = 2
ACTUATOR_DEAD = 3
ACTUATOR_SATURATED = 4
END_STOP = 5
STATUS_NAMES: dict[int, str] = {
    SENSOR_DEAD: "sensor_dead",
    SENSOR_STUCK: "sensor_stuck",
    ACTUATOR_DEAD: "actuator_dead",
    ACTUATOR_SATURATED: "actuator_saturated",
    END_STOP: "end_stop",
}

# The kinds of fault a scenario can inject and what each acts on: one axis channel
# (sensor or actuator) or the object. The order numbers them for the C plant (the
# `kind` of a fault in its parameter file).
_FAULTS: dict[str, str] = {
    "sensor_dead": "channel",
    "sensor_stuck": "channel",
    "actuator_dead": "channel",
    "actuator_saturated": "channel",
    "object_missing": "object",
    "object_displaced": "object",
    "heavier_load": "object",
}
FAULT_KINDS: tuple[str, ...] = tuple(_FAULTS)
CHANNEL_FAULTS = frozenset(k for k, on in _FAULTS.items() if on == "channel")
OBJECT_FAULTS = frozenset(k for k, on in _FAULTS.items() if on == "object")
MAX_FAULTS = 32
"""The most faults in one scenario that the C plant takes (a fixed-size table)."""


def _channel_names() -> list[str]:
    names: list[str] = []
    for a in AXIS_NAMES:
        names += [f"{a}.{q}" for q in ("pos", "vel", "u", "force", "meas")]
        names += [f"{a}.sensor_status", f"{a}.drive_status"]
    names += [f"stop.{a}" for a in AXIS_NAMES]
    names += ["object.present", "object.x", "object.y", "object.gripped"]
    names += ["touch.left", "touch.right", "contact.left", "contact.right", "collision"]
    names += ["grip.force", "grip.slip"]
    return names


CHANNEL_NAMES: tuple[str, ...] = tuple(_channel_names())
"""The trace channels, in the order of `Machine.channel_values` (and of the C plant's
`dfp_channels`)."""


def c_header() -> str:
    """`df_plant_kinds.h`: the lists above as C constants (df_plant.h includes it)."""
    lines = [
        "/* df_plant_kinds.h - generated from machine/_kinds.py (machine.c_files()); do not",
        " * edit. The channels, statuses and fault kinds of the simulated machine: the one",
        " * list the Python engine (machine/_machine.py) uses too. */",
        "#ifndef DF_PLANT_KINDS_H",
        "#define DF_PLANT_KINDS_H",
        "",
        "/* axis channels: " + ", ".join(f"{i} {a}" for i, a in enumerate(AXIS_NAMES)) + " */",
        f"#define DFP_AXES {len(AXIS_NAMES)}",
        "",
        "/* statuses (STATUS_NAMES) */",
        f"#define DFP_OK {OK}",
    ]
    lines += [f"#define DFP_{name.upper()} {code}" for code, name in sorted(STATUS_NAMES.items())]
    lines += ["", "/* fault kinds, numbered in the order of FAULT_KINDS */"]
    lines += [f"#define DFP_F_{kind.upper()} {i}" for i, kind in enumerate(FAULT_KINDS)]
    lines += [
        f"#define DFP_N_FAULT_KINDS {len(FAULT_KINDS)}",
        "/* the kinds that act on the object (OBJECT_FAULTS) */",
        "#define DFP_F_IS_OBJECT(k) \\",
        "    ("
        + " || ".join(f"(k) == DFP_F_{k.upper()}" for k in FAULT_KINDS if k in OBJECT_FAULTS)
        + ")",
        f"#define DFP_MAX_FAULTS {MAX_FAULTS}",
        "",
        "/* trace channels, in the order of dfp_channels (CHANNEL_NAMES) */",
        f"#define DFP_NCHANNELS {len(CHANNEL_NAMES)}",
        "#define DFP_CHANNEL_NAMES \\",
    ]
    rows: list[str] = []
    row = ""
    for name in CHANNEL_NAMES:
        item = f'"{name}",'
        if row and len(row) + 1 + len(item) > 88:
            rows.append(row)
            row = ""
        row = f"{row} {item}" if row else item
    rows.append(row)
    lines += [f"    {r} \\" for r in rows[:-1]] + [f"    {rows[-1]}"]
    lines += ["", "#endif", ""]
    return "\n".join(lines)
