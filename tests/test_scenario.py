"""Scenario files: the shipped ones load and are rebuilt byte for byte; bad ones are
refused with an error naming the field."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from machine import (
    AXIS_NAMES,
    CHANNEL_FAULTS,
    OBJECT_FAULTS,
    Machine,
    Scenario,
    ScenarioError,
    dumps_scenario,
    load_scenario,
    loads_scenario,
    scenario_from_json,
)

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "examples" / "scenarios"
FILES = sorted(SCENARIOS.glob("*.json"))
REQUIRED = {
    "nominal", "dx_minus10", "dx_minus5", "dx_plus5", "dx_plus10", "no_object",
    "sensor_dead", "sensor_stuck", "actuator_dead", "actuator_saturated", "heavier_load",
    "object_missing", "object_displaced", "three_axis_10s", "end_stop",
}  # fmt: skip


def _tool(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_required_scenarios_exist() -> None:
    assert {p.stem for p in FILES} >= REQUIRED


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_every_scenario_file_loads_and_runs(path: Path) -> None:
    s = load_scenario(path)
    assert s.name == path.stem
    assert s.doc
    assert s.expect is not None
    m = Machine(s)
    for _ in range(100):
        m.step()
    assert len(m.channel_values()) == len(m.channel_names())


def test_every_fault_kind_has_its_scenario() -> None:
    kinds = {f.kind for p in FILES for f in load_scenario(p).faults}
    assert kinds == CHANNEL_FAULTS | OBJECT_FAULTS
    for p in FILES:
        s = load_scenario(p)
        if s.faults:
            assert s.expect is not None and s.expect.event == "error"


def test_every_device_fault_has_a_scenario_during_a_move_and_while_carrying() -> None:
    """docs/machine.md §8: each channel fault mid-move (y, moving to P1) and while the
    object is carried (x), off the Servos' 20 ms grid; each expects its own error."""
    for kind in CHANNEL_FAULTS:
        for when, axis, t0, t1 in (("moving", "y", 1.16, 2.82), ("carrying", "x", 4.82, 7.48)):
            s = load_scenario(SCENARIOS / f"{kind}_{when}.json")
            (f,) = s.faults
            assert (f.kind, AXIS_NAMES[f.channel]) == (kind, axis)
            assert t0 < f.at < t1 and round(f.at * 1000) % 20 != 0
            assert s.expect is not None
            assert (s.expect.event, s.expect.code, s.expect.element) == (
                "error",
                kind,
                f"{axis}Axis",
            )


def test_the_hold_defaults_to_half_a_second() -> None:
    s = loads_scenario('{"name": "h"}')
    assert (s.hold, s.hold_ticks) == (0.5, 500)
    s = loads_scenario('{"name": "h", "tick": 0.002, "hold": 0.1}')
    assert s.hold_ticks == 50
    assert loads_scenario('{"name": "h", "hold": 0}').hold_ticks == 0


def test_displaced_scenarios_put_the_object_where_they_say() -> None:
    for mm in (-10, -5, 5, 10):
        name = f"dx_{'minus' if mm < 0 else 'plus'}{abs(mm)}"
        obj = load_scenario(SCENARIOS / f"{name}.json").object
        assert obj is not None
        assert obj.x == pytest.approx(0.10 + mm / 1000, abs=1e-12)
        assert (obj.y, obj.width) == (0.20, 0.030)


def test_nominal_start_is_clear_of_the_object() -> None:
    s = load_scenario(SCENARIOS / "nominal.json")
    assert s.object is not None and (s.object.x, s.object.y) == (0.10, 0.20)
    assert s.duration >= 20.0
    fingers = s.machine.axes[2]
    assert fingers.initial == 0.020
    m = Machine(s)
    m.write_actuator(2, 100.0)  # open wide: nothing touches
    for _ in range(500):
        m.step()
        assert m.read_touch(0) == (False, False)
    assert m.channels()["collision"] == 0.0


def test_scenarios_are_rebuilt_byte_for_byte(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, str(ROOT / "tools" / "build_scenarios.py"), str(tmp_path)], check=True
    )
    built = sorted(p.name for p in tmp_path.glob("*.json"))
    assert built == sorted(p.name for p in FILES if p.stem in _tool("build_scenarios").scenarios())
    for name in built:
        assert (tmp_path / name).read_bytes() == (SCENARIOS / name).read_bytes(), name


def test_a_short_file_gets_the_defaults() -> None:
    s = loads_scenario('{"name": "short"}')
    assert (s.tick, s.duration, s.seed) == (0.001, 20.0, 0)
    assert [a.name for a in s.machine.axes] == list(AXIS_NAMES)
    x, y, f = s.machine.axes
    assert (x.mass, y.mass, f.mass) == (2.0, 3.0, 0.2)
    assert s.object is not None and s.object.width == 0.030
    assert s.faults == [] and s.attributes == {} and s.ticks == 20000


def test_axes_by_name_or_as_a_list() -> None:
    by_name = scenario_from_json({"name": "a", "machine": {"axes": {"y": {"mass": 5.0}}}})
    as_list = scenario_from_json({"name": "a", "machine": {"axes": [{}, {"mass": 5.0}, {}]}})
    assert by_name == as_list
    assert by_name.machine.axes[1].mass == 5.0 and by_name.machine.axes[0].mass == 2.0


def test_attributes_are_kept_as_expression_text() -> None:
    s = scenario_from_json(
        {"name": "a", "attributes": {"Grasp.v_close": "0.005", "tick": 0.001, "n": 3}}
    )
    assert s.attributes == {"Grasp.v_close": "0.005", "tick": "0.001", "n": "3"}


def test_the_name_defaults_to_the_file_stem(tmp_path: Path) -> None:
    p = tmp_path / "my_case.json"
    p.write_text("{}", encoding="utf-8")
    assert load_scenario(p).name == "my_case"


def test_canonical_dump_round_trips() -> None:
    s = load_scenario(SCENARIOS / "end_stop.json")
    assert loads_scenario(dumps_scenario(s)) == s


BAD: list[tuple[str, Any, str]] = [
    ("not_an_object", [], "(root)"),
    ("unknown_field", {"durations": 3}, "durations"),
    ("negative_mass", {"machine": {"axes": {"x": {"mass": -1}}}}, "machine.axes.0.mass"),
    ("unknown_axis", {"machine": {"axes": {"z": {}}}}, "machine.axes"),
    ("two_axes", {"machine": {"axes": [{}, {}]}}, "machine.axes"),
    ("stops_reversed", {"machine": {"axes": {"y": {"stop_low": 0.5}}}}, "machine.axes.1"),
    ("initial_outside", {"machine": {"axes": {"x": {"initial": 0.9}}}}, "machine.axes.0"),
    ("bad_kind", {"faults": [{"kind": "boom"}]}, "faults.0.kind"),
    ("no_channel", {"faults": [{"kind": "sensor_dead"}]}, "faults.0"),
    ("bad_channel", {"faults": [{"kind": "actuator_dead", "channel": 7}]}, "faults.0"),
    ("no_value", {"faults": [{"kind": "object_displaced"}]}, "faults.0"),
    ("negative_time", {"faults": [{"kind": "object_missing", "at": -1}]}, "faults.0.at"),
    ("fault_without_object", {"object": None, "faults": [{"kind": "heavier_load", "value": 2}]},
     "faults.0"),
    ("bad_width", {"object": {"width": 0}}, "object.width"),
    ("bad_tick", {"tick": 0}, "tick"),
    ("short_run", {"tick": 0.01, "duration": 0.001}, "(root)"),
    ("text_duration", {"duration": "long"}, "duration"),
    ("negative_hold", {"hold": -0.1}, "hold"),
]  # fmt: skip


@pytest.mark.parametrize(("case", "data", "where"), BAD, ids=[b[0] for b in BAD])
def test_bad_scenarios_name_the_field(case: str, data: Any, where: str, tmp_path: Path) -> None:
    p = tmp_path / f"{case}.json"
    p.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    assert str(p) in exc.value.message
    assert f"at {where}:" in exc.value.message
    assert exc.value.errors or where == "(root)"


def test_not_json_and_missing_file(tmp_path: Path) -> None:
    p = tmp_path / "broken.json"
    p.write_text("{name: nominal", encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"broken\.json: not valid JSON"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "absent.json")


def test_scenario_is_a_pydantic_model() -> None:
    assert Scenario.model_json_schema()["properties"]["machine"]
