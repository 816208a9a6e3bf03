"""Helpers for the code generation and run tests: a small program builder over `std`,
in-process and command-line runs, and judges that read the physics from a trace.

The in-process runner (`simulate`) generates the code into a temporary directory and
imports it, for fast tests of the semantics; the acceptance tests go through the real
command (`python -m server.cli_run run ... --json`), which runs the generated code in a
separate process.
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import math
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from blocks.model import (
    ActionNode,
    AttributeDecl,
    Body,
    CaseBranch,
    CaseNode,
    Connection,
    ConstantNode,
    ControlFlowView,
    DataFlowView,
    DeviceNode,
    Document,
    EndNode,
    Endpoint,
    ExternalEvent,
    FlowConnection,
    FlowPort,
    GenericOutput,
    GenericSpec,
    Import,
    InstanceNode,
    InterruptTrigger,
    ParallelNode,
    ParallelPath,
    PortDecl,
    SourceNode,
    StartNode,
    TerminalNode,
    TimerTrigger,
    VariableNode,
    WaitCondition,
    WaitNode,
)
from codegen import compile_program
from codegen.runs import write_files

ROOT = Path(__file__).resolve().parent.parent
PICK = ROOT / "examples" / "pick_and_place.json"
SCENARIOS = ROOT / "examples" / "scenarios"
P2 = (0.30, 0.05)

# Attribute overrides the acceptance runs add to every scenario (none: the std defaults
# place the object; docs/codegen.md, "PickAndPlace on the machine").
GAINS: dict[str, str] = {}


def scenario_file(name: str, tmp: Path, extra: dict[str, str] | None = None) -> Path:
    """A copy of examples/scenarios/NAME.json with GAINS (and `extra`) set."""
    data = json.loads((SCENARIOS / f"{name}.json").read_text(encoding="utf-8"))
    attrs = dict(data.get("attributes") or {})
    for k, v in GAINS.items():
        attrs.setdefault(k, v)
    attrs.update(extra or {})
    data["attributes"] = attrs
    out = tmp / f"{name}.json"
    out.write_text(json.dumps(data), encoding="utf-8")
    return out


# ---------------------------------------------------------------------------- builder


class Prog:
    """A program importing std, built element by element (ids are readable)."""

    def __init__(self, name: str = "T") -> None:
        self.name = name
        self.df = DataFlowView(id="df")
        self.cf = ControlFlowView(id="cf")
        self.attrs: list[AttributeDecl] = []
        self.n = itertools.count(1)

    def _id(self, p: str) -> str:
        return f"{p}{next(self.n)}"

    def attr(self, name: str, type_: str, value: str) -> None:
        self.attrs.append(AttributeDecl(id=self._id("at"), name=name, type=type_, value=value))

    # data flow
    def var(self, name: str, type_: str = "REAL", initial: Any = None) -> str:
        i = self._id("v")
        self.df.nodes.append(VariableNode(id=i, name=name, type=type_, initial=initial))
        return i

    def const(self, type_: str, value: Any) -> str:
        i = self._id("k")
        self.df.nodes.append(ConstantNode(id=i, type=type_, value=value))
        return i

    def expr(
        self, name: str, inputs: list[tuple[str, str]], outputs: list[tuple[str, str, str]]
    ) -> str:
        i = self._id("i")
        spec = GenericSpec(
            inputs=[PortDecl(id=f"{i}.{n}", name=n, type=t) for n, t in inputs],
            outputs=[
                GenericOutput(port=PortDecl(id=f"{i}.{n}", name=n, type=t), formula=f)
                for n, t, f in outputs
            ],
        )
        self.df.nodes.append(InstanceNode(id=i, name=name, function="std.Expr", generic=spec))
        return i

    def inst(self, name: str, fn: str, **attrs: str) -> str:
        i = self._id("i")
        self.df.nodes.append(InstanceNode(id=i, name=name, function=fn, attributes=attrs))
        return i

    def device(self, name: str, dtype: str, **attrs: str) -> str:
        i = self._id("d")
        self.df.nodes.append(DeviceNode(id=i, name=name, device_type=dtype, attributes=attrs))
        self.cf.uses.append(i)
        return i

    def conn(self, src: tuple[Any, ...], *sinks: tuple[Any, ...]) -> str:
        i = self._id("c")

        def ep(t: tuple[Any, ...]) -> Endpoint:
            return Endpoint(node=t[0], path=list(t[1:]))

        self.df.connections.append(Connection(id=i, source=ep(src), sinks=[ep(s) for s in sinks]))
        return i

    # control flow
    def start(self, scope: str | None = None) -> str:
        i = self._id("s")
        self.cf.nodes.append(StartNode(id=i, scope=scope))
        return i

    def action(
        self, *instances: str, scope: str | None = None, external: list[ExternalEvent] | None = None
    ) -> str:
        i = self._id("a")
        self.cf.nodes.append(
            ActionNode(id=i, instances=list(instances), scope=scope, external=external or [])
        )
        return i

    def timer(self, period: str, phase: str = "0.0", scope: str | None = None) -> str:
        i = self._id("t")
        self.cf.nodes.append(
            SourceNode(id=i, scope=scope, trigger=TimerTrigger(period=period, phase=phase))
        )
        return i

    def interrupt(self, condition: str, scope: str | None = None) -> str:
        i = self._id("t")
        self.cf.nodes.append(
            SourceNode(id=i, scope=scope, trigger=InterruptTrigger(condition=condition))
        )
        return i

    def wait(
        self, *conds: tuple[str | None, str | None], scope: str | None = None
    ) -> tuple[str, list[str]]:
        i = self._id("w")
        cs = [WaitCondition(id=f"{i}.{k}", condition=c, source=s) for k, (c, s) in enumerate(conds)]
        self.cf.nodes.append(WaitNode(id=i, conditions=cs, scope=scope))
        return i, [c.id for c in cs]

    def case(self, *conds: str, scope: str | None = None) -> tuple[str, list[str]]:
        i = self._id("q")
        bs = [CaseBranch(id=f"{i}.{k}", condition=c) for k, c in enumerate(conds)]
        self.cf.nodes.append(CaseNode(id=i, branches=bs, scope=scope))
        return i, [b.id for b in bs]

    def parallel(self, join: str, *names: str, scope: str | None = None) -> tuple[str, list[str]]:
        i = self._id("par")
        paths = [ParallelPath(id=f"{i}.{n}", name=n) for n in names]
        self.cf.nodes.append(ParallelNode(id=i, join=join, paths=paths, scope=scope))  # type: ignore[arg-type]
        return i, [p.id for p in paths]

    def terminal(self, event: str, scope: str | None = None) -> str:
        i = self._id("term")
        self.cf.nodes.append(TerminalNode(id=i, event=event, scope=scope))
        return i

    def end(self, scope: str | None = None) -> str:
        i = self._id("e")
        self.cf.nodes.append(EndNode(id=i, scope=scope))
        return i

    def flow(self, node: str, port: str, target: str) -> None:
        self.cf.connections.append(
            FlowConnection(id=self._id("f"), source=FlowPort(node=node, port=port), target=target)
        )

    def doc(self) -> Document:
        return Document(
            kind="program",
            name=self.name,
            imports=[Import(library="std", version="1.0")],
            attributes=self.attrs,
            body=Body(dataflow=self.df, controlflow=self.cf),
        )


# ---------------------------------------------------------------------------- runs


@dataclass
class Sim:
    outcome: dict[str, Any]
    trace: dict[str, np.ndarray]
    module: Any
    prog: Any
    files: dict[str, str]

    def events(self) -> list[tuple[int, str]]:
        names = [f"{el}.{port}" for el, port, _t in self.module.EVENTS]
        return [
            (int(k), names[int(s)])
            for k, s in zip(self.trace["events.tick"], self.trace["events.site"], strict=True)
        ]

    def channel(self, name: str) -> np.ndarray:
        return self.trace[name]


_counter = itertools.count()


_WORK = tempfile.TemporaryDirectory(prefix="dualflow-test-")  # removed at exit


def load_generated(files: dict[str, str]) -> tuple[Any, Any]:
    out = Path(tempfile.mkdtemp(dir=_WORK.name))
    write_files(files, out)
    if str(out) not in sys.path:
        sys.path.insert(0, str(out))
    from dualflow_rt import core  # the runtime is the same in every generated directory

    spec = importlib.util.spec_from_file_location(
        f"dualflow_gen_{next(_counter)}", out / "program.py"
    )
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod, core


def simulate(
    doc: Document,
    scenario: dict[str, Any] | None = None,
    *,
    mapping: str = "sequential",
    ticks: int | None = None,
    overrides: dict[str, str] | None = None,
    check: bool = True,
) -> Sim:
    """Generate, import and run in this process (the semantics tests)."""
    from machine import Machine, scenario_from_json

    sc = scenario_from_json({"name": "test", **(scenario or {})})
    ov = {**sc.attributes, **(overrides or {})}
    compiled = compile_program(doc, mapping=mapping, overrides=ov, check=check)
    mod, core = load_generated(compiled.files)
    from dualflow_rt.trace import Recorder

    m = Machine(sc)
    prog = core.load(mod)
    rec = Recorder(prog, m)
    n = mod.simulate(prog, m, ticks if ticks is not None else sc.ticks, rec)
    out = prog.outcome()
    out["ticks"] = n
    out["errors"] = prog.errors
    return Sim(out, rec.arrays(), mod, prog, compiled.files)


def cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "server.cli_run", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=timeout,
    )


def run_json(*args: str) -> dict[str, Any]:
    res = cli("run", *args, "--json")
    assert res.returncode == 0, res.stdout + res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def load_trace(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


# ---------------------------------------------------------------------------- judges


def max_push(trace: dict[str, np.ndarray]) -> float:
    """The largest displacement of the object from where it lay, before it was first
    gripped (from the trace: object.x/y and object.gripped)."""
    gripped = trace["object.gripped"] > 0.5
    first = int(np.argmax(gripped)) if gripped.any() else len(gripped)
    x, y = trace["object.x"], trace["object.y"]
    if not np.isfinite(x[0]):
        return 0.0
    upto = min(first + 1, len(x))
    d = np.hypot(x[:upto] - x[0], y[:upto] - y[0])
    return float(np.nanmax(d)) if upto else 0.0


def final(trace: dict[str, np.ndarray], name: str) -> float:
    return float(trace[name][-1])


def object_error_to(trace: dict[str, np.ndarray], target: tuple[float, float]) -> float:
    x, y = final(trace, "object.x"), final(trace, "object.y")
    return math.hypot(x - target[0], y - target[1])
