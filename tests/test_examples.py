"""The shipped documents: the standard library and every example pass the checker, and
their build scripts reproduce them byte for byte."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

import blocks
from blocks.model import CompositeImpl

ROOT = Path(__file__).resolve().parent.parent
STD = ROOT / "blocks" / "stdlib" / "std.json"
EXAMPLES = sorted((ROOT / "examples").glob("*.json"))


def _tool(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_std_is_reproduced_byte_for_byte(tmp_path: Path) -> None:
    out = tmp_path / "std.json"
    subprocess.run([sys.executable, str(ROOT / "tools" / "build_std.py"), str(out)], check=True)
    assert out.read_bytes() == STD.read_bytes()


def test_pick_and_place_is_reproduced_byte_for_byte(tmp_path: Path) -> None:
    out = tmp_path / "pp.json"
    script = ROOT / "tools" / "build_pick_and_place.py"
    subprocess.run([sys.executable, str(script), str(out)], check=True)
    assert out.read_bytes() == (ROOT / "examples" / "pick_and_place.json").read_bytes()


def test_pick_and_place_is_built_by_operations_only() -> None:
    # Replaying the wire-form gestures on an empty program gives the example.
    from blocks import apply_ops, new_program, parse_operations

    mod = _tool("build_pick_and_place")
    doc = new_program(mod.NAME, mod.DOC)
    for gesture in mod.operations():
        doc = apply_ops(doc, parse_operations(gesture)).document
    assert blocks.dumps(doc) == (ROOT / "examples" / "pick_and_place.json").read_text()


def test_std_has_no_diagnostics() -> None:
    assert [d.format() for d in blocks.check(blocks.load(STD))] == []


def test_std_composites_are_drawn_in_the_language() -> None:
    std = blocks.load(STD)
    composites = {
        d.name
        for d in (*std.functions, *std.device_types)
        if isinstance(d.implementation, CompositeImpl)
    }
    assert {"Servo", "Move", "DMove", "Grasp"} <= composites


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_every_example_has_no_diagnostics(path: Path) -> None:
    assert [d.format() for d in blocks.check(blocks.load(path))] == []


def test_pick_and_place_has_the_devices_of_the_design() -> None:
    doc = blocks.load(ROOT / "examples" / "pick_and_place.json")
    assert doc.body is not None
    nodes = {n.id: n for n in doc.body.dataflow.nodes}
    devices = {n.name: n for n in nodes.values() if n.kind == "device"}
    assert {k: (v.device_type, v.attributes.get("channel")) for k, v in devices.items()} == {
        "xAxis": ("std.Servo", "0"),
        "yAxis": ("std.Servo", "1"),
        "fingers": ("std.Servo", "2"),
        "touch": ("std.LRSensor", "0"),
    }
    # The gripper's servo is outermost, then x, then y (docs/language.md §8.2).
    uses = [nodes[i].name for i in doc.body.controlflow.uses]
    assert uses[:3] == ["fingers", "xAxis", "yAxis"]
