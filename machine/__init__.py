"""The simulated machine (docs/machine.md): an X-Y table with a two-finger gripper that
generated programs run against, and the scenario files that describe its world.

This is the front door; the modules behind it are private. It imports nothing of
Dualflow's other packages (pydantic, numpy and scipy only), so that a generated
directory can carry a copy of it (`python_files()`; there it is the package
`dualflow_sim`).

Public API:

- the machine: `Machine` (one tick: sensors, actuators, `step`, the trace row),
  `CHANNEL_NAMES` (the trace channels), the statuses `OK`, `SENSOR_DEAD`,
  `SENSOR_STUCK`, `ACTUATOR_DEAD`, `ACTUATOR_SATURATED`, `END_STOP` and `STATUS_NAMES`
  (the program error each one raises), the recommended Servo gains `SERVO_KP`,
  `SERVO_KI`, `SERVO_T`, and the two functions a C engine reproduces, `discretise`
  and `gaussian`;
- the scenario format: `Scenario` and its parts `MachineParams`, `AxisParams`,
  `ObjectParams`, `Fault`, `Expectation`; `AXIS_NAMES` (axis channels in order),
  `default_axes`, the fault kinds `FAULT_KINDS` (in the C plant's numbering),
  `CHANNEL_FAULTS` and `OBJECT_FAULTS`; reading and writing: `load_scenario`,
  `loads_scenario`, `scenario_from_json`, `dumps_scenario`, `ScenarioError`;
- the C plant (`c/df_plant.c`, `c/df_plant.h`: the same machine in C99, bit for bit):
  `c_files()`, its sources with the generated header `df_plant_kinds.h`, in which the
  channels, statuses and fault kinds above reach C (one list, `_kinds.py`);
  `plant_params_text`, `write_plant_params`, the parameter file it reads for a
  scenario, and `plant_params_main`, the command that writes one;
- for a generated directory: `python_files()`, the modules of this package to copy.
"""

from pathlib import Path

from ._kinds import (
    ACTUATOR_DEAD,
    ACTUATOR_SATURATED,
    AXIS_NAMES,
    CHANNEL_FAULTS,
    CHANNEL_NAMES,
    END_STOP,
    FAULT_KINDS,
    OBJECT_FAULTS,
    OK,
    SENSOR_DEAD,
    SENSOR_STUCK,
    STATUS_NAMES,
    c_header,
)
from ._machine import SERVO_KI, SERVO_KP, SERVO_T, Machine, discretise, gaussian
from ._plant import plant_params_main, plant_params_text, write_plant_params
from ._scenario import (
    AxisParams,
    Expectation,
    Fault,
    MachineParams,
    ObjectParams,
    Scenario,
    ScenarioError,
    default_axes,
    dumps_scenario,
    load_scenario,
    loads_scenario,
    scenario_from_json,
)

_HERE = Path(__file__).resolve().parent


def python_files() -> dict[str, str]:
    """The modules of this package by file name, to be copied as one package of any
    name (they import one another relatively and nothing else of Dualflow)."""
    return {p.name: p.read_text(encoding="utf-8") for p in sorted(_HERE.glob("*.py"))}


def c_files() -> dict[str, str]:
    """The C plant's sources by file name, to be compiled together in one directory:
    those of `c/` and the generated header `df_plant_kinds.h` (the lists of `_kinds.py`)."""
    files = {p.name: p.read_text(encoding="utf-8") for p in sorted((_HERE / "c").glob("*.[ch]"))}
    files["df_plant_kinds.h"] = c_header()
    return files


__all__ = [
    "ACTUATOR_DEAD",
    "ACTUATOR_SATURATED",
    "AXIS_NAMES",
    "CHANNEL_FAULTS",
    "CHANNEL_NAMES",
    "END_STOP",
    "FAULT_KINDS",
    "OBJECT_FAULTS",
    "OK",
    "SENSOR_DEAD",
    "SENSOR_STUCK",
    "SERVO_KI",
    "SERVO_KP",
    "SERVO_T",
    "STATUS_NAMES",
    "AxisParams",
    "Expectation",
    "Fault",
    "Machine",
    "MachineParams",
    "ObjectParams",
    "Scenario",
    "ScenarioError",
    "c_files",
    "default_axes",
    "discretise",
    "dumps_scenario",
    "gaussian",
    "load_scenario",
    "loads_scenario",
    "plant_params_main",
    "plant_params_text",
    "python_files",
    "scenario_from_json",
    "write_plant_params",
]
