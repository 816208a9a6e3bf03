"""Parameters of the C plant (machine/c/df_plant.c) from a scenario.

The C machine does no linear algebra and no Python-style rounding of its own: the
matrix exponentials of the axis models (scipy), the sensor's counts per metre, the tick
of each fault and the trip time are taken from the reference engine itself (a
`Machine` built for the scenario) and written to a small text file (`name value` per
line, floats in `repr`, which C's strtod reads back to the same bits; `dfp_load` in
machine/c/df_plant.c reads it). Both engines then run on the very same constants.
"""

from __future__ import annotations

from pathlib import Path

from ._kinds import FAULT_KINDS, MAX_FAULTS
from ._machine import Machine
from ._scenario import Scenario, load_scenario

MAGIC = "dualflow-plant-1"


def _f(v: float) -> str:
    return repr(float(v))


def _mat(lines: list[str], m: tuple[float, ...]) -> None:
    for name, v in zip(("a11", "a12", "a21", "a22", "g1", "g2"), m, strict=True):
        lines.append(f"{name} {_f(v)}")


def plant_params_text(scenario: Scenario) -> str:
    """The parameter file of the C plant for `scenario`."""
    mp = scenario.machine
    tick = scenario.tick
    ref = Machine(scenario)  # the reference computes every derived constant
    lines = [MAGIC, f"tick {_f(tick)}", f"ticks {scenario.ticks}"]
    for i, a in enumerate(mp.axes):
        lines += [
            f"axis {i}",
            f"initial {_f(a.initial)}",
            f"stop_low {_f(a.stop_low)}",
            f"stop_high {_f(a.stop_high)}",
            f"mass {_f(a.mass)}",
            f"gain {_f(a.gain)}",
            f"u_max {_f(a.u_max)}",
            f"stop_fault {1 if a.stop_fault else 0}",
        ]
        _mat(lines, ref._free[i])
    obj = scenario.object
    lines += [
        f"cpm {_f(ref._cpm)}",
        f"noise {_f(mp.noise)}",
        f"stuck_threshold {_f(mp.stuck_threshold)}",
        f"seed {int(scenario.seed) & ((1 << 64) - 1)}",
        f"touch_channel {mp.touch_channel}",
        f"trip_ticks {ref._trip_ticks}",
        f"gravity {_f(mp.gravity)}",
        f"finger_thickness {_f(mp.finger_thickness)}",
        f"finger_depth {_f(mp.finger_depth)}",
        f"pad {_f(mp.pad)}",
        f"object {1 if obj else 0}",
        f"x {_f(obj.x if obj else 0.0)}",
        f"y {_f(obj.y if obj else 0.0)}",
        f"width {_f(obj.width if obj else 0.0)}",
        f"depth {_f(obj.depth if obj else 0.0)}",
        f"mass {_f(obj.mass if obj else 0.0)}",
        f"mu {_f(obj.mu if obj else 0.0)}",
        f"grip_mu {_f(obj.grip_mu if obj else 0.0)}",
    ]
    grips = ref._grip_mats
    lines.append(f"masses {len(grips)}")
    for m, mats in grips.items():
        lines.append(f"load {_f(m)}")
        for i in (0, 1):
            _mat(lines, mats[i])
    if len(ref._faults) > MAX_FAULTS:
        raise ValueError(f"the C plant takes at most {MAX_FAULTS} faults")
    lines.append(f"faults {len(ref._faults)}")
    for at, f in ref._faults:
        lines += [
            f"fault_tick {at}",
            f"kind {FAULT_KINDS.index(f.kind)}",
            f"channel {-1 if f.channel is None else f.channel}",
            f"has_value {0 if f.value is None else 1}",
            f"value {_f(0.0 if f.value is None else f.value)}",
        ]
    return "\n".join(lines) + "\n"


def write_plant_params(scenario: Scenario, path: str | Path) -> Path:
    p = Path(path)
    p.write_text(plant_params_text(scenario), encoding="ascii")
    return p


def plant_params_main(argv: list[str] | None = None) -> int:
    """`python -m dualflow_c.plant_params SCENARIO.json OUT.params` in a generated C
    directory: write the parameter file its simulation runner reads (see its README)."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print(
            "usage: python -m dualflow_c.plant_params SCENARIO.json OUT.params", file=sys.stderr
        )
        return 2
    write_plant_params(load_scenario(args[0]), args[1])
    return 0
