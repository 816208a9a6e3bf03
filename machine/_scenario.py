"""Scenario files for the simulated machine (docs/machine.md): the machine's parameters, the
object's pose and size, the faults to inject, the run length and overrides of global
attributes.

A scenario file is JSON; every field has a default except where a default would be
meaningless, so a file states only what differs from the nominal machine::

    {"name": "end_stop", "doc": "x cannot reach P2",
     "machine": {"axes": {"x": {"stop_high": 0.25}}}}

`machine.axes` is either the full list of three axes in channel order (x = 0, y = 1,
fingers = 2) or a mapping from axis name to the fields that differ from that axis's
defaults. `object` left out is the nominal object at P1; `"object": null` is no object.
Units are SI throughout: metres, seconds, kilograms, newtons. docs/machine.md describes
every field.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from ._kinds import AXIS_NAMES, CHANNEL_FAULTS, FAULT_KINDS, OBJECT_FAULTS

# Per-axis defaults (SI units). All three drives are the same strongly damped drive
# (friction = viscous + electrical damping, 2000 N·s/m), so that each axis behaves
# nearly as a first-order velocity system and one set of Servo gains fits all three
# (docs/machine.md, "Gains"). The fingers' position is the opening between the inner
# faces; closing fully against the low stop is normal operation, not a fault.
AXIS_DEFAULTS: dict[str, dict[str, Any]] = {
    "x": {"mass": 2.0, "stop_low": 0.0, "stop_high": 0.40, "initial": 0.10},
    "y": {"mass": 3.0, "stop_low": 0.0, "stop_high": 0.30, "initial": 0.05},
    "fingers": {
        "mass": 0.2,
        "stop_low": 0.0,
        "stop_high": 0.08,
        "initial": 0.02,
        "stop_fault": False,
    },
}

# The fault kinds (machine/_kinds.py): CHANNEL_FAULTS act on one axis channel (sensor or
# actuator), OBJECT_FAULTS on the object.
FaultKind = Literal[FAULT_KINDS]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class AxisParams(_Model):
    """One axis: m·ẍ = gain·sat(u) - friction·ẋ (+ contact forces), between end stops."""

    name: Literal[AXIS_NAMES]
    mass: float = Field(gt=0, description="moving mass (kg)")
    friction: float = Field(2000.0, ge=0, description="viscous friction (N·s/m)")
    gain: float = Field(1.0, gt=0, description="actuator gain (N per unit of command)")
    u_max: float = Field(500.0, gt=0, description="saturation of the command (units)")
    stop_low: float = Field(description="low end stop (m)")
    stop_high: float = Field(description="high end stop (m)")
    initial: float = Field(description="initial position (m)")
    stop_fault: bool = Field(True, description="pressing into an end stop is reported as END_STOP")

    @model_validator(mode="before")
    @classmethod
    def _axis_defaults(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("name") in AXIS_DEFAULTS:
            return {**AXIS_DEFAULTS[data["name"]], **data}
        return data

    @model_validator(mode="after")
    def _check_stops(self) -> AxisParams:
        if not self.stop_low < self.stop_high:
            raise ValueError(
                f"stop_low ({self.stop_low}) must be below stop_high ({self.stop_high})"
            )
        if not self.stop_low <= self.initial <= self.stop_high:
            raise ValueError(
                f"initial ({self.initial}) must lie between the end stops "
                f"[{self.stop_low}, {self.stop_high}]"
            )
        return self


def default_axes() -> list[AxisParams]:
    return [AxisParams.model_validate({"name": n}) for n in AXIS_NAMES]


class MachineParams(_Model):
    """The X-Y table with its two-finger gripper: three axes, fingers, sensors."""

    axes: list[AxisParams] = Field(default_factory=default_axes)
    finger_thickness: float = Field(0.010, gt=0, description="finger width along x (m)")
    finger_depth: float = Field(0.010, gt=0, description="finger extent along y (m)")
    pad: float = Field(
        0.001,
        ge=0,
        description="thickness of the soft touch pad on each inner face (m): a touch "
        "sensor closes when its pad meets the object",
    )
    touch_channel: int = Field(0, ge=0, description="channel of the LRSensor pair")
    quantum: float = Field(1e-6, ge=0, description="position sensor resolution (m); 0: none")
    noise: float = Field(0.0, ge=0, description="position sensor noise, std dev (m)")
    stuck_threshold: float = Field(
        0.001, gt=0, description="a stuck sensor is detected once the axis moved this far (m)"
    )
    overload_time: float = Field(0.2, gt=0, description="a drive saturated this long trips (s)")
    gravity: float = Field(9.81, ge=0, description="for the object's sliding friction (m/s²)")

    @field_validator("axes", mode="before")
    @classmethod
    def _axes_shorthand(cls, value: Any) -> Any:
        if isinstance(value, dict):
            unknown = sorted(set(value) - set(AXIS_NAMES))
            if unknown:
                raise ValueError(f"unknown axis {unknown[0]!r}; the axes are x, y, fingers")
            return [{**(value.get(n) or {}), "name": n} for n in AXIS_NAMES]
        if isinstance(value, list):
            return [
                {"name": AXIS_NAMES[i], **a} if isinstance(a, dict) and i < 3 else a
                for i, a in enumerate(value)
            ]
        return value

    @field_validator("axes")
    @classmethod
    def _three_axes(cls, axes: list[AxisParams]) -> list[AxisParams]:
        names = tuple(a.name for a in axes)
        if names != AXIS_NAMES:
            raise ValueError(f"axes must be x, y, fingers in channel order, got {list(names)}")
        return axes


class ObjectParams(_Model):
    """The rectangular object on the work surface (axis-aligned)."""

    x: float = Field(0.10, description="centre x (m)")
    y: float = Field(0.20, description="centre y (m)")
    width: float = Field(0.030, gt=0, description="extent along x, between the fingers (m)")
    depth: float = Field(0.030, gt=0, description="extent along y (m)")
    mass: float = Field(0.1, gt=0, description="kg")
    mu: float = Field(0.5, ge=0, description="sliding friction coefficient on the surface")
    grip_mu: float = Field(
        0.8, ge=0, description="friction coefficient between the fingers' pads and the object"
    )


class Fault(_Model):
    """A fault injected from time `at` on. `channel` names the axis channel for sensor
    and actuator faults (and the direction, 0 = x or 1 = y, of object_displaced);
    `value` is the stuck reading (m), the reduced saturation (command units), the
    displacement (m) or the new load mass (kg), depending on the kind."""

    kind: FaultKind
    channel: int | None = None
    at: float = Field(0.0, ge=0, description="time the fault appears (s)")
    value: float | None = None

    @model_validator(mode="after")
    def _check_kind(self) -> Fault:
        k = self.kind
        if k in CHANNEL_FAULTS:
            if self.channel is None:
                raise ValueError(f"a {k} fault needs a channel (0 x, 1 y, 2 fingers)")
            if not 0 <= self.channel < len(AXIS_NAMES):
                raise ValueError(f"channel {self.channel} is not an axis (0 x, 1 y, 2 fingers)")
            if k == "actuator_saturated" and self.value is not None and self.value < 0:
                raise ValueError("value (the reduced saturation) must be >= 0")
            if k in ("sensor_dead", "actuator_dead") and self.value is not None:
                raise ValueError(f"a {k} fault takes no value")
        elif k == "object_missing":
            if self.channel is not None or self.value is not None:
                raise ValueError("an object_missing fault takes neither channel nor value")
        elif k == "object_displaced":
            if self.value is None:
                raise ValueError("an object_displaced fault needs value (displacement, m)")
            if self.channel not in (None, 0, 1):
                raise ValueError("channel of object_displaced is the direction: 0 x or 1 y")
        elif k == "heavier_load":
            if self.value is None or self.value <= 0:
                raise ValueError("a heavier_load fault needs value > 0 (the load's mass, kg)")
            if self.channel is not None:
                raise ValueError("a heavier_load fault takes no channel")
        return self


class Expectation(_Model):
    """What the reference program should do in this scenario (docs/machine.md): advisory,
    for tests and people; the machine ignores it."""

    event: Literal["done", "error"]
    code: str | None = Field(None, description="the error's code, e.g. sensor_dead, missed")
    element: str | None = Field(None, description="the element raising it, e.g. xAxis")


class Scenario(_Model):
    """A run's world: machine, object, faults, run length, attribute overrides."""

    name: str = Field(min_length=1, max_length=64)
    doc: str = ""
    tick: float = Field(0.001, gt=0, description="plant step = the program's tick (s)")
    duration: float = Field(20.0, gt=0, description="run length (s)")
    seed: int = Field(0, ge=0, description="seed of the sensor noise")
    hold: float = Field(
        0.5,
        ge=0,
        description="after an error the program does not handle: how long the run goes on "
        "with every actuator command held at zero (s)",
    )
    machine: MachineParams = Field(default_factory=MachineParams)
    object: ObjectParams | None = Field(default_factory=ObjectParams)
    faults: list[Fault] = Field(default_factory=list)
    attributes: dict[str, str] = Field(
        default_factory=dict,
        description="overrides of global attributes, as expression text; applied by the "
        "code generator",
    )
    expect: Expectation | None = None

    @field_validator("attributes", mode="before")
    @classmethod
    def _numbers_as_text(cls, value: Any) -> Any:
        if isinstance(value, dict):
            return {
                k: repr(v) if isinstance(v, int | float) and not isinstance(v, bool) else v
                for k, v in value.items()
            }
        return value

    @model_validator(mode="after")
    def _check(self) -> Scenario:
        if self.duration < self.tick:
            raise ValueError(f"duration ({self.duration}) is shorter than one tick ({self.tick})")
        for i, f in enumerate(self.faults):
            if f.kind in OBJECT_FAULTS and self.object is None:
                raise ValueError(f"faults.{i}: a {f.kind} fault needs an object")
        return self

    @property
    def ticks(self) -> int:
        """Number of plant steps in the run."""
        return round(self.duration / self.tick)

    @property
    def hold_ticks(self) -> int:
        """Ticks of the hold after an unhandled error."""
        return round(self.hold / self.tick)


class ScenarioError(ValueError):
    """A scenario file that cannot be used. `errors` lists (location, message) pairs, the
    location a dotted path naming the field (``machine.axes.0.mass``)."""

    def __init__(self, message: str, errors: list[tuple[str, str]] | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.errors = errors or []


def _location(loc: tuple[Any, ...]) -> str:
    # pydantic puts the validator's name into the location of a model-level error on a
    # tagged field; keep only the path through the data.
    return ".".join(str(p) for p in loc if not str(p).startswith("function-"))


def _error(loc: tuple[Any, ...], msg: str) -> tuple[str, str]:
    where = _location(loc)
    msg = msg.removeprefix("Value error, ")
    # A check across fields names its field at the start of the message ("faults.0: …").
    m = re.match(r"^([A-Za-z_][\w.]*): (.*)$", msg)
    if not where and m:
        where, msg = m.group(1), m.group(2)
    return where, msg


def scenario_from_json(data: Any, default_name: str | None = None) -> Scenario:
    """Validate parsed JSON as a scenario (`default_name` fills a missing name)."""
    if not isinstance(data, dict):
        raise ScenarioError("invalid scenario at (root): a scenario is a JSON object")
    if default_name and "name" not in data:
        data = {"name": default_name, **data}
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        errors = [_error(e["loc"], e["msg"]) for e in exc.errors()]
        where, msg = errors[0] if errors else ("", "invalid")
        raise ScenarioError(f"invalid scenario at {where or '(root)'}: {msg}", errors) from None


def loads_scenario(text: str | bytes, default_name: str | None = None) -> Scenario:
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"not valid JSON: {exc}") from None
    return scenario_from_json(data, default_name)


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario file; its name defaults to the file's stem. Raises ScenarioError
    naming the file and the offending field."""
    p = Path(path)
    try:
        text = p.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read: {exc.strerror or exc}") from None
    try:
        return loads_scenario(text, default_name=p.stem)
    except ScenarioError as exc:
        raise ScenarioError(f"{p}: {exc.message}", exc.errors) from None


def dumps_scenario(scenario: Scenario) -> str:
    """Canonical JSON of a scenario with every field written out."""
    return json.dumps(scenario.model_dump(mode="json"), indent=2, ensure_ascii=False) + "\n"
