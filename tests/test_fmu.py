"""The FMU output of the C back end (docs/fmu.md), judged by FMPy as the independent
importer: the model descriptions validate, the PickAndPlace controller co-simulated
against the project's Python machine gives the trace of `dualflow run --lang c` bit for
bit at one tick per step and places the object at ten ticks per step, two instances in
one process do not interfere, the sources build alone with the FMI headers.

Each FMU is built once for the module (four builds, two at a time)."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from codegenlib import P2, PICK, ROOT, SCENARIOS, load_trace, run_json
from fmpy import extract, read_model_description  # the dev extra (pyproject.toml)
from fmpy.fmi2 import FMU2Slave, fmi2Warning
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from needs import need_cc

import blocks
from codegen.backends.c.fmu import FIXED_NOTE, FMI_HEADERS, TUNABLE_NOTE, compile_command
from codegen.fmu import build_fmu
from machine import CHANNEL_NAMES, Machine, load_scenario

pytestmark = pytest.mark.slow  # gcc builds and co-simulations end to end (docs/testing.md)

SERVO = ROOT / "examples" / "three_axis_servo.json"
SCENARIOS_B2B = ["nominal", "dx_plus10"]

# PickAndPlace's HAL (its diagram: xAxis on channel 0, yAxis 1, fingers 2, touch 0)
POSITIONS = {"xAxis": 0, "yAxis": 1, "fingers": 2}


@dataclass
class Built:
    path: Path
    unzipped: Path


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, int], Built]:
    need_cc()
    tmp = tmp_path_factory.mktemp("fmu")

    def cli_build(fmi: int) -> Path:  # `dualflow fmu`, the command
        out = tmp / f"PickAndPlace{fmi}.fmu"
        res = subprocess.run(
            [
                sys.executable,
                "-m",
                "server.cli_run",
                "fmu",
                str(PICK),
                "--mapping",
                "sequential",
                "--fmi",
                str(fmi),
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=600,
        )
        assert res.returncode == 0, res.stdout + res.stderr
        return out

    def api_build(fmi: int) -> Path:  # the same from Python
        out = tmp / f"ThreeAxisServo{fmi}.fmu"
        return build_fmu(blocks.load(SERVO), out, fmi=fmi).path

    jobs: dict[tuple[str, int], Callable[[], Path]] = {
        ("pick", 2): lambda: cli_build(2),
        ("pick", 3): lambda: cli_build(3),
        ("servo", 2): lambda: api_build(2),
        ("servo", 3): lambda: api_build(3),
    }
    with ThreadPoolExecutor(2) as pool:
        futures = {k: pool.submit(fn) for k, fn in jobs.items()}
        paths = {k: f.result() for k, f in futures.items()}
    return {
        k: Built(p, Path(extract(str(p), str(tmp / f"{k[0]}{k[1]}")))) for k, p in paths.items()
    }


@pytest.fixture(scope="module")
def c_traces(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, np.ndarray]]:
    """`dualflow run --lang c` of PickAndPlace on each scenario, with its trace."""
    tmp = tmp_path_factory.mktemp("c-runs")

    def one(name: str) -> dict[str, np.ndarray]:
        trace = tmp / f"{name}.npz"
        outcome = run_json(
            str(PICK),
            "--lang",
            "c",
            "--mapping",
            "sequential",
            "--scenario",
            str(SCENARIOS / f"{name}.json"),
            "--trace",
            str(trace),
        )
        assert outcome["event"] == "done", outcome
        return load_trace(trace)

    with ThreadPoolExecutor(2) as pool:
        return dict(zip(SCENARIOS_B2B, pool.map(one, SCENARIOS_B2B), strict=True))


# ------------------------------------------------------------------ FMPy as the master


class Slave:
    """One FMU instance through FMPy, FMI 2 or 3, by variable name."""

    def __init__(
        self,
        built: Built,
        name: str,
        library: Path | None = None,
        params: dict[str, float] | None = None,
    ) -> None:
        md = read_model_description(str(built.path))
        self.fmi = 2 if md.fmiVersion.startswith("2") else 3
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.tick = float(md.defaultExperiment.stepSize)
        ident = md.coSimulation.modelIdentifier
        extra = {"libraryPath": str(library)} if library is not None else {}
        if self.fmi == 2:
            self.fmu: Any = FMU2Slave(
                guid=md.guid,
                unzipDirectory=str(built.unzipped),
                modelIdentifier=ident,
                instanceName=name,
                **extra,
            )
            self.fmu.instantiate()
            self.fmu.setupExperiment(startTime=0.0)
        else:
            self.fmu = FMU3Slave(
                guid=md.guid,
                unzipDirectory=str(built.unzipped),
                modelIdentifier=ident,
                instanceName=name,
                **extra,
            )
            self.fmu.instantiate()
        if params:  # parameters: set before initialisation (instantiated mode)
            self.set(params, {}, {})
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def set(self, reals: dict[str, float], ints: dict[str, int], bools: dict[str, bool]) -> None:
        f = self.fmu
        vr = self.vr
        if self.fmi == 2:
            f.setReal([vr[n] for n in reals], list(reals.values()))
            f.setInteger([vr[n] for n in ints], list(ints.values()))
            f.setBoolean([vr[n] for n in bools], list(bools.values()))
        else:
            f.setFloat64([vr[n] for n in reals], list(reals.values()))
            f.setInt32([vr[n] for n in ints], list(ints.values()))
            f.setBoolean([vr[n] for n in bools], list(bools.values()))

    def reals(self, names: list[str]) -> list[float]:
        get = self.fmu.getReal if self.fmi == 2 else self.fmu.getFloat64
        return list(get([self.vr[n] for n in names]))

    def ints(self, names: list[str]) -> list[int]:
        get = self.fmu.getInteger if self.fmi == 2 else self.fmu.getInt32
        return list(get([self.vr[n] for n in names]))

    def step(self, ticks: int) -> None:
        h = ticks * self.tick
        self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        self.t += h

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


class Loop:
    """One co-simulation: a Slave and the Python machine on a scenario, `n` ticks per
    communication step, the machine's channels recorded at every tick (after the
    commands, before the machine's step: the row of the C runner's trace)."""

    def __init__(
        self,
        slave: Slave,
        scenario: str,
        n: int,
        positions: dict[str, int] = POSITIONS,
        touch: bool = True,
    ) -> None:
        self.s, self.n = slave, n
        self.positions, self.touch = positions, touch
        self.sc = load_scenario(SCENARIOS / f"{scenario}.json")
        self.m = Machine(self.sc)
        self.rows: list[list[float]] = []
        self.cmds = [f"{dev}.act.u" for dev in positions]
        self.u = [float("nan")] * 3
        self.write()
        self.event = 0

    def write(self) -> None:
        for (_dev, ch), u in zip(self.positions.items(), self.s.reals(self.cmds), strict=True):
            if u != self.u[ch]:  # as the C program: a command is written when it changes
                self.m.write_actuator(ch, u)
                self.u[ch] = u

    def advance(self) -> bool:
        """One communication step; False once the program is done or out of ticks."""
        m, s, pos = self.m, self.s, self.positions
        left, right = m.read_touch(0)
        s.set(
            {f"{d}.sensor.x": m.read_position(ch) for d, ch in pos.items()},
            {
                **{f"{d}.sensor.status": m.position_status(ch) for d, ch in pos.items()},
                **{f"{d}.act.status": m.actuator_status(ch) for d, ch in pos.items()},
            },
            {"touch.left": bool(left), "touch.right": bool(right)} if self.touch else {},
        )
        s.step(self.n)
        self.write()
        self.event = s.ints(["event"])[0]
        for _ in range(self.n):
            self.rows.append(list(m.channel_values()))
            m.step()
        return self.event == 0 and len(self.rows) < self.sc.ticks

    def trace(self) -> dict[str, np.ndarray]:
        a = np.array(self.rows)
        return {name: a[:, i] for i, name in enumerate(CHANNEL_NAMES)}


def run_loops(loops: list[Loop]) -> None:
    """Step every loop in turn, one communication step each, until all are over."""
    live = list(loops)
    while live:
        live = [lp for lp in live if lp.advance()]


def placed(lp: Loop) -> float:
    pose = lp.m.object_pose()
    assert pose is not None
    return float(np.hypot(pose[0] - P2[0], pose[1] - P2[1]))


def same(trace: dict[str, np.ndarray], ref: dict[str, np.ndarray]) -> list[str]:
    """The machine's channels that differ from the C run's, bit for bit."""
    assert len(trace["x.pos"]) == len(ref["x.pos"]), (len(trace["x.pos"]), len(ref["x.pos"]))
    return [n for n in CHANNEL_NAMES if not np.array_equal(trace[n], ref[n], equal_nan=True)]


# ------------------------------------------------------------------------------ tests


@pytest.mark.parametrize("key", [("pick", 2), ("pick", 3), ("servo", 2), ("servo", 3)])
def test_fmpy_validates(fmus: dict[tuple[str, int], Built], key: tuple[str, int]) -> None:
    built = fmus[key]
    assert validate_fmu(str(built.path)) == []
    with zipfile.ZipFile(built.path) as z:
        names = set(z.namelist())
    fmi = key[1]
    ident = "PickAndPlace" if key[0] == "pick" else "ThreeAxisServo"
    binary = f"binaries/{'linux64' if fmi == 2 else 'x86_64-linux'}/{ident}.so"
    assert {"modelDescription.xml", "sources/program.c", binary} <= names
    assert ("sources/buildDescription.xml" in names) == (fmi == 3)
    md = read_model_description(str(built.path))
    assert md.coSimulation.canHandleVariableCommunicationStepSize is False
    by = {v.name: v for v in md.modelVariables}
    axis = "xAxis" if key[0] == "pick" else "axis0"
    assert by[f"{axis}.sensor.x"].causality == "input" and by[f"{axis}.sensor.x"].unit == "m"
    assert by[f"{axis}.act.u"].causality == "output" and by[f"{axis}.act.u"].unit == "N"
    assert by[f"{axis}.Kp"].causality == "parameter" and by[f"{axis}.Kp"].start in (
        "80000.0",
        80000.0,
    )
    assert by["tick"].variability == "fixed"
    # settable before initialisation (FMI's "fixed" parameter) or folded, as described
    assert by[f"{axis}.Kp"].variability == "fixed"
    assert TUNABLE_NOTE in (by[f"{axis}.Kp"].description or "")
    assert FIXED_NOTE in (by[f"{axis}.T_servo"].description or "")


@pytest.mark.parametrize("scenario", SCENARIOS_B2B)
def test_back_to_back_one_tick(
    fmus: dict[tuple[str, int], Built], c_traces: Any, scenario: str
) -> None:
    """FMI 2, one tick per step: the machine's every channel at every tick is the C
    run's (commands and positions included), the object placed at P2."""
    lp = Loop(Slave(fmus[("pick", 2)], "one"), scenario, 1)
    run_loops([lp])
    assert lp.event == 1
    assert same(lp.trace(), c_traces[scenario]) == []
    assert placed(lp) <= 0.001
    lp.s.close()


@pytest.mark.parametrize("fmi", [2, 3])
def test_ten_ticks_per_step(fmus: dict[tuple[str, int], Built], fmi: int) -> None:
    """Ten ticks per communication step (the inputs held over them): still done, the
    object within 1 mm of P2, on both scenarios."""
    loops = [Loop(Slave(fmus[("pick", fmi)], sc), sc, 10) for sc in SCENARIOS_B2B]
    run_loops(loops)
    for lp in loops:
        assert lp.event == 1
        assert placed(lp) <= 0.001
        lp.s.close()


# PickAndPlace's moves at half their speed (the attributes' default is 0.1 m/s)
SLOW = {"MoveP1.v_max": 0.05, "MoveP2.v_max": 0.05}


def peak_speed(trace: dict[str, np.ndarray], tick: float) -> float:
    """The highest path speed of the arm (x, y), m/s."""
    return float(np.max(np.hypot(np.diff(trace["x.pos"]), np.diff(trace["y.pos"]))) / tick)


def test_two_instances_one_process(
    fmus: dict[tuple[str, int], Built], c_traces: Any, tmp_path: Path
) -> None:
    """FMI 3: two instances of the same library in one process, stepped in turn on
    different scenarios, one with its moves' v_max set to half before initialisation:
    each gives the C run of its scenario and attributes bit for bit (`dualflow run --lang
    c`, the attributes in the scenario); the slow arm peaks at half the speed and still
    places the object at P2; the parameters read back what was set."""
    built = fmus[("pick", 3)]
    data = json.loads((SCENARIOS / "dx_plus10.json").read_text())
    data["attributes"] = {k: repr(v) for k, v in SLOW.items()}
    scenario = tmp_path / "dx_plus10_slow.json"
    scenario.write_text(json.dumps(data))
    trace = tmp_path / "slow.npz"
    with ThreadPoolExecutor(1) as pool:  # the C run builds while the FMUs co-simulate
        ref = pool.submit(
            run_json, str(PICK), "--lang", "c", "--scenario", str(scenario), "--trace", str(trace)
        )
        fast, slow = Slave(built, "fast"), Slave(built, "slow", params=SLOW)
        assert slow.reals(list(SLOW)) == list(SLOW.values())
        assert fast.reals(list(SLOW)) == [0.1, 0.1]
        loops = [Loop(fast, "nominal", 1), Loop(slow, "dx_plus10", 1)]
        run_loops(loops)
        assert ref.result()["event"] == "done"
    for lp in loops:
        assert lp.event == 1 and placed(lp) <= 0.001
    assert same(loops[0].trace(), c_traces["nominal"]) == []
    assert same(loops[1].trace(), load_trace(trace)) == []
    v_fast, v_slow = (peak_speed(lp.trace(), fast.tick) for lp in loops)
    assert 0.09 < v_fast < 0.12 and 0.045 < v_slow < 0.06, (v_fast, v_slow)
    assert len(loops[1].rows) > len(loops[0].rows) + 1000  # 0.45 m at half speed: > 1 s longer
    for lp in loops:
        lp.s.close()


@pytest.mark.parametrize("fmi", [2, 3])
def test_parameters_fixed_after_initialisation(
    fmus: dict[tuple[str, int], Built], fmi: int
) -> None:
    """Setting a parameter after initialisation is an error (its value stays); a period
    (folded into the schedule) takes only its own value even before; reset restores the
    start values."""
    s = Slave(fmus[("pick", fmi)], "late")
    with pytest.raises(Exception, match=r"status 3 \(error\)"):
        s.set({"MoveP2.v_max": 0.05}, {}, {})
    assert s.reals(["MoveP2.v_max"]) == [0.1]
    s.close()
    s = Slave(fmus[("pick", fmi)], "early", params={"xAxis.Kp": 50000.0, "xAxis.T_servo": 0.02})
    assert s.reals(["xAxis.Kp"]) == [50000.0]
    s.fmu.reset()
    assert s.reals(["xAxis.Kp"]) == [80000.0]
    with pytest.raises(Exception, match=r"status 3 \(error\)"):
        s.set({"xAxis.T_servo": 0.01}, {}, {})
    s.fmu.freeInstance()


def test_error_safe_state_and_reset(fmus: dict[tuple[str, int], Built]) -> None:
    """A dead x sensor: the step that sees the error returns fmi2Warning with a message
    naming the element, every command is 0 from then on; reset starts afresh."""
    built = fmus[("pick", 2)]
    s = Slave(built, "fault")
    messages: list[str] = []
    inputs_ok = {f"{d}.sensor.x": 0.0 for d in POSITIONS}
    s.set(inputs_ok, {}, {})
    for _ in range(50):
        s.step(1)
    assert s.ints(["event", "error"]) == [0, 0]
    s.set({}, {"xAxis.sensor.status": 1}, {})  # sensor_dead
    status = None
    for _ in range(100):
        status = s.fmu.fmi2DoStep(s.fmu.component, s.t, s.tick, 1)
        s.t += s.tick
        if status == fmi2Warning:
            break
    assert status == fmi2Warning
    assert s.ints(["event"]) == [2] and s.ints(["error"])[0] > 0
    code, element = s.fmu.getString([s.vr["errorCode"], s.vr["errorElement"]])
    assert code == b"sensor_dead" or code == "sensor_dead", code
    assert "PickAndPlace/xAxis" in str(element)
    for _ in range(30):
        s.step(1)
    assert s.reals([f"{d}.act.u" for d in POSITIONS]) == [0.0, 0.0, 0.0]
    del messages
    s.fmu.reset()
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    s.t = 0.0
    assert s.ints(["event", "error", "ticks"]) == [0, 0, 0]
    s.close()


def test_bad_steps_are_errors(fmus: dict[tuple[str, int], Built]) -> None:
    s = Slave(fmus[("pick", 3)], "bad")
    with pytest.raises(Exception, match=r"status 3 \(error\)"):
        s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.0015)
    s.close()
    s = Slave(fmus[("pick", 2)], "bad2")
    s.fmu.terminate()
    s.fmu.freeInstance()


def test_builds_from_its_sources_alone(fmus: dict[tuple[str, int], Built], tmp_path: Path) -> None:
    """The unpacked `sources/` and the FMI headers (FMPy's copy, not the project's) are
    all a build needs: gcc with the strict flags, then FMPy runs that library."""
    import fmpy as fp

    headers = Path(fp.__file__).parent / "c-code"
    assert (headers / "fmi3Functions.h").is_file()
    src = tmp_path / "sources"
    with zipfile.ZipFile(fmus[("servo", 3)].path) as z:  # the smaller program
        for name in z.namelist():
            if name.startswith("sources/"):
                z.extract(name, tmp_path)
    lib = tmp_path / "alone.so"
    cmd = compile_command(src, lib, 3, headers=headers)
    assert str(FMI_HEADERS) not in " ".join(cmd)
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert lib.stat().st_size > 10_000
    s = Slave(fmus[("servo", 3)], "alone", library=lib)  # FMPy runs this library
    s.step(5)
    assert s.ints(["ticks"]) == [5]
    s.close()


def test_api_endpoint(tmp_path: Path) -> None:
    """GET /api/programs/{name}/generate.fmu: the FMU of a stored program (FMPy validates
    it); bad input is a 4xx naming the rule, never a 500."""
    from serverlib import client, error_of, make_valid_program

    need_cc()
    with client(tmp_path) as api:
        make_valid_program(api, "P")
        r = api.get("/api/programs/P/generate.fmu", params={"fmi": 3})
        assert r.status_code == 200, r.text
        assert 'filename="P-r3-fmi3.fmu"' in r.headers["content-disposition"]
        fmu = tmp_path / "P.fmu"
        fmu.write_bytes(r.content)
        assert validate_fmu(str(fmu)) == []
        assert read_model_description(str(fmu)).fmiVersion == "3.0"
        assert api.get("/api/programs/P/generate.fmu", params={"fmi": 4}).status_code == 422
        bad = api.get("/api/programs/P/generate.fmu", params={"mapping": "multi:9999"})
        assert bad.status_code == 422 and error_of(bad)["code"] == "invalid_mapping"
        assert api.get("/api/programs/Nope/generate.fmu").status_code == 404
        assert api.post("/api/programs", json={"name": "Open"}).status_code == 201
        open_ = api.get("/api/programs/Open/generate.fmu")  # its control flow never ends
        assert open_.status_code == 422 and error_of(open_)["code"] == "check_failed"


def test_which_parameters_are_settable() -> None:
    """The rule of docs/fmu.md "Parameters" on PickAndPlace: settable are the attributes
    its primitives read unchanged; the periods (timers: the schedule), the attributes
    folded into expressions or others' values and `tick` are fixed (the resolve pass's
    tracking); `dualflow gen`'s elaboration tracks none."""
    from codegen.doc2res import doc2res

    doc = blocks.load(PICK)
    tunable = doc2res(doc, tunable=True).tunable
    moves = [f"{m}.{a}" for m in ("OpenF", "MoveP1", "MoveP2") for a in ("v_max", "a_max")]
    settles = [f"{m}.t_settle" for m in ("OpenF", "MoveP1", "MoveP2")]
    gains = [f"{d}.{k}" for d in POSITIONS for k in ("Kp", "Ki")]
    opening = ["Grasp.a_close", "Release.v_open", "Release.a_open"]
    assert sorted(tunable) == sorted([*moves, *settles, *gains, *opening])
    assert doc2res(doc).tunable == set()


FILTERED = ROOT / "examples" / "three_axis_filtered.json"
AXES = {"axis0": 0, "axis1": 1, "axis2": 2}  # ThreeAxisServo's HAL channels


def test_imported_c_function(tmp_path: Path) -> None:
    """ThreeAxisFiltered (its set points through the imported C function
    `filters.sp_filter`, docs/language.md §13): the FMU carries the C source, compiled apart
    with the imported sources' flags (a source file set of its own in
    buildDescription.xml), validates, and co-simulated in FMPy for 1.2 s gives the trace
    of `dualflow run --lang c` bit for bit."""
    need_cc()
    ticks = 1200  # the ramps and the filter's lag behind them
    path = build_fmu(blocks.load(FILTERED), tmp_path / "ThreeAxisFiltered.fmu", fmi=3).path
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        bd = z.read("sources/buildDescription.xml").decode()
    wrappers = [n.removeprefix("sources/") for n in names if n.startswith("sources/csrc/dfc_")]
    wrappers = [n for n in wrappers if n.endswith(".c")]
    assert wrappers and all(f'<SourceFile name="{w}"/>' in bd for w in wrappers)
    built = Built(path, Path(extract(str(path), str(tmp_path / "unzipped"))))
    trace = tmp_path / "c.npz"
    scenario = str(SCENARIOS / "three_axis_10s.json")
    with ThreadPoolExecutor(1) as pool:  # the C run builds while the FMU co-simulates
        ref = pool.submit(
            run_json,
            str(FILTERED),
            "--lang",
            "c",
            "--scenario",
            scenario,
            "--trace",
            str(trace),
            "--ticks",
            str(ticks),
        )
        lp = Loop(Slave(built, "filtered"), "three_axis_10s", 1, positions=AXES, touch=False)
        while len(lp.rows) < ticks and lp.advance():
            pass
        assert ref.result()["event"] == "stopped"
    assert lp.event == 0
    c_trace = load_trace(trace)
    assert same(lp.trace(), c_trace) == []
    assert np.ptp(lp.trace()["x.pos"]) > 0.005  # the x axis followed its ramp (7 mm)
    lp.s.close()


def test_no_user_text_unescaped() -> None:
    """Names and descriptions reach modelDescription.xml escaped (it parses, and reads
    back the same text) and the C table only as escaped string literals."""
    import xml.etree.ElementTree as ET

    from codegen import compile_program
    from codegen.backends.c import c_string
    from codegen.backends.c.fmu import FmuParameter, fmu_files

    hostile = 'x"</ScalarVariable><!-- */ #include <y> ??/ \\ & é'
    mapped = compile_program(blocks.load(SERVO), language="c").mapped
    params = [FmuParameter(hostile, "Real", 1.5, "s", hostile + "\x01\n")]
    for fmi in (2, 3):
        files = fmu_files(mapped, fmi, params)
        root = ET.fromstring(files["modelDescription.xml"])
        names = [v.get("name") for v in root.iter() if v.get("name") == hostile]
        assert names == [hostile]
        descs = [v.get("description") for v in root.iter() if v.get("name") == hostile]
        assert descs == [f"{hostile}\n; {FIXED_NOTE}"]  # the control character dropped
        table = files["sources/df_fmu_model.c"]
        assert c_string(hostile) in table  # every quote, backslash, ? and non-ASCII byte
        assert 'x"<' not in table and "??/" not in table and "\\ &" not in table
