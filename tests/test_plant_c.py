"""The C plant (machine/c) equals the Python reference machine (machine/_machine.py):
same scenario, same commands, every channel at every tick, exactly (bit for bit; NaN
where the reference has NaN)."""

from __future__ import annotations

import ctypes
import math
import re
from pathlib import Path

import numpy as np
import pytest

from codegen.backends.c import _build
from machine import (
    CHANNEL_NAMES,
    FAULT_KINDS,
    SERVO_KI,
    SERVO_KP,
    STATUS_NAMES,
    Machine,
    Scenario,
    c_files,
    gaussian,
    load_scenario,
    write_plant_params,
)

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((ROOT / "examples" / "scenarios").glob("*.json"))

pytestmark = pytest.mark.usefixtures("c_toolchain")


class CPlant:
    """The C plant behind the interface of machine.Machine."""

    def __init__(self, lib: ctypes.CDLL, scenario: Scenario, tmp: Path) -> None:
        self.lib = lib
        params = write_plant_params(scenario, tmp / f"{scenario.name}.params")
        self._params = ctypes.create_string_buffer(lib.dfp_sizeof_params())
        self._m = ctypes.create_string_buffer(lib.dfp_sizeof_plant())
        err = ctypes.create_string_buffer(256)
        rc = lib.dfp_load(self._params, str(params).encode(), err, 256)
        assert rc == 0, err.value.decode()
        lib.dfp_init(self._m, self._params)
        self._row = (ctypes.c_double * len(CHANNEL_NAMES))()
        self._l = ctypes.c_bool()
        self._r = ctypes.c_bool()

    def read_position(self, ch: int) -> float:
        return self.lib.dfp_read_position(self._m, ch)

    def position_status(self, ch: int) -> int:
        return self.lib.dfp_position_status(self._m, ch)

    def read_touch(self, ch: int) -> tuple[bool, bool]:
        rc = self.lib.dfp_read_touch(self._m, ch, ctypes.byref(self._l), ctypes.byref(self._r))
        if rc:
            raise ValueError(f"no touch sensor on channel {ch}")
        return self._l.value, self._r.value

    def write_actuator(self, ch: int, u: float) -> None:
        if self.lib.dfp_write_actuator(self._m, ch, ctypes.c_double(u)):
            raise ValueError(f"actuator command on channel {ch} is NaN")

    def actuator_status(self, ch: int) -> int:
        return self.lib.dfp_actuator_status(self._m, ch)

    def step(self) -> None:
        self.lib.dfp_step(self._m)

    def channel_values(self) -> list[float]:
        self.lib.dfp_channels(self._m, self._row)
        return list(self._row)

    @property
    def max_push(self) -> float:
        return self.lib.dfp_max_push(self._m)


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    out = tmp_path_factory.mktemp("plant")
    src = out / "src"
    src.mkdir()
    for name, text in c_files().items():
        (src / name).write_text(text, encoding="utf-8")
    b = _build.compile_c([src / "df_plant.c"], out, stem="plant", shared=True, include=[src])
    lib = ctypes.CDLL(str(b.path))
    for name in ("dfp_read_position", "dfp_gaussian", "dfp_hypot", "dfp_max_push"):
        getattr(lib, name).restype = ctypes.c_double
    lib.dfp_read_position.argtypes = [ctypes.c_void_p, ctypes.c_int]
    lib.dfp_gaussian.argtypes = [ctypes.c_uint64] * 3
    lib.dfp_hypot.argtypes = [ctypes.c_double, ctypes.c_double]
    lib.dfp_sizeof_plant.restype = ctypes.c_ulong
    lib.dfp_sizeof_params.restype = ctypes.c_ulong
    return lib


class Script:
    """A scripted pick and place driving a machine through its sensors alone (PI every
    20 ticks, commands held): open, go to P1, close (stepping the wrist toward a finger
    that touches alone), carry to P2, open. It drives both engines, each from its own
    sensors, so equal sensor readings mean equal commands."""

    def __init__(self, centre: bool = True, squeeze: float | None = None) -> None:
        self.centre = centre
        self.squeeze = squeeze  # a floor of the fingers' command (N) once both touch
        self.squeezing = False
        self.phase = 0
        self.sp = [0.0, 0.0, 0.0]
        self.integ = [0.0, 0.0, 0.0]
        self.u = [0.0, 0.0, 0.0]
        self.started = False
        self.hold = 0

    def react(self, m: Machine | CPlant, k: int) -> None:
        meas = [m.read_position(ch) for ch in range(3)]
        status = [(m.position_status(ch), m.actuator_status(ch)) for ch in range(3)]
        left, right = m.read_touch(0)
        del status
        if not self.started:
            self.sp = list(meas)
            self.started = True
        v = 0.00005  # m per tick
        goal = {0: [0.10, 0.20, 0.06], 2: [0.30, 0.05, None], 3: [None, None, 0.06]}
        if self.phase in goal:
            done = True
            for ch, g in enumerate(goal[self.phase]):
                if g is None:
                    continue
                d = g - self.sp[ch]
                self.sp[ch] += max(-v, min(v, d))
                done = done and abs(d) < 1e-12
            if done:
                self.hold += 1
                if self.hold > 300:
                    self.phase += 1
                    self.hold = 0
        elif self.phase == 1:  # close, centring
            if left and right:
                self.hold += 1
                self.squeezing = self.squeeze is not None
                if self.squeezing:
                    self.sp[2] = 0.0  # close onto the object, pressing with the floor
                if self.hold > (1500 if self.squeezing else 200):
                    self.phase = 2
                    self.hold = 0
            else:
                self.sp[2] = max(0.0, self.sp[2] - 0.00002)
                if not self.centre:
                    pass
                elif left and not right:
                    self.sp[0] -= 0.00001
                elif right and not left:
                    self.sp[0] += 0.00001
                if self.sp[2] == 0.0:
                    self.hold += 1
                    if self.hold > 500:
                        self.phase = 3
                        self.hold = 0
        if k % 20 == 0:
            for ch in range(3):
                e = self.sp[ch] - meas[ch]
                self.u[ch] = SERVO_KP * e + self.integ[ch]
                if ch == 2 and self.squeezing and self.u[ch] < -self.squeeze:  # type: ignore[operator]
                    self.u[ch] = -self.squeeze
                    continue
                self.integ[ch] = self.integ[ch] + SERVO_KI * 0.02 * e
        for ch in range(3):
            m.write_actuator(ch, self.u[ch])


def _same(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a == b) | (np.isnan(a) & np.isnan(b))


CASES = [(p, True, None) for p in SCENARIOS] + [
    (p, False, None) for p in SCENARIOS if p.stem in ("dx_plus10", "dx_minus5", "heavier_load")
]
# With a squeeze limit the grip holds by force and may slip (docs/machine.md §2).
SLIPS = ("slippery", "heavy_weak_squeeze")
SQUEEZE = {"slippery": 10.0, "heavy_weak_squeeze": 3.0, "heavy_2kg": 10.0, "nominal": 10.0}
CASES += [(p, True, SQUEEZE[p.stem]) for p in SCENARIOS if p.stem in SQUEEZE]


@pytest.mark.parametrize(
    ("path", "centre", "squeeze"),
    CASES,
    ids=[
        f"{p.stem}-{'centre' if c else 'push'}{'' if q is None else f'-squeeze{q:g}'}"
        for p, c, q in CASES
    ],
)
def test_c_plant_equals_python_machine(
    lib: ctypes.CDLL, path: Path, centre: bool, squeeze: float | None, tmp_path: Path
) -> None:
    sc = load_scenario(path)
    ticks = min(sc.ticks, 12000)
    py, c = Machine(sc), CPlant(lib, sc, tmp_path)
    sp, scr = Script(centre, squeeze), Script(centre, squeeze)
    rows_py = np.empty((ticks, len(CHANNEL_NAMES)))
    rows_c = np.empty_like(rows_py)
    for k in range(ticks):
        sp.react(py, k)
        scr.react(c, k)
        rows_py[k] = py.channel_values()
        rows_c[k] = c.channel_values()
        py.step()
        c.step()
    same = _same(rows_py, rows_c)
    if not same.all():
        k, j = map(int, np.argwhere(~same)[0])
        pytest.fail(
            f"{path.stem}: channel {CHANNEL_NAMES[j]} differs first at tick {k}: "
            f"python {rows_py[k, j]!r}, C {rows_c[k, j]!r}"
        )
    assert py.max_push == c.max_push


@pytest.mark.parametrize("name", SLIPS)
def test_the_squeezing_script_exercises_slip_and_loss(name: str) -> None:
    """The squeeze-limited cases above are worth something only if the object, pressed
    by the pads, slips and is lost: left behind, far from P2."""
    m = Machine(load_scenario(ROOT / "examples" / "scenarios" / f"{name}.json"))
    s = Script(True, SQUEEZE[name])
    slipped = gripped = False
    for k in range(12000):
        s.react(m, k)
        ch = m.channels()
        gripped = gripped or ch["object.gripped"] == 1.0
        slipped = slipped or (ch["grip.slip"] == 1.0 and ch["grip.force"] > 0.0)
        m.step()
    pose = m.object_pose()
    assert gripped and slipped and pose is not None
    assert abs(pose[1] - 0.05) > 0.01 and not m.gripped, pose


@pytest.mark.parametrize("centre", [True, False])
def test_the_script_exercises_grip_and_push(centre: bool) -> None:
    """The comparison above is worth something only if the script reaches contact: it
    grips, and without centring it pushes the object first."""
    sc = load_scenario(ROOT / "examples" / "scenarios" / "dx_plus10.json")
    m = Machine(sc)
    s = Script(centre)
    gripped = pushed = False
    for k in range(12000):
        s.react(m, k)
        ch = m.channels()
        gripped = gripped or ch["object.gripped"] == 1.0
        m.step()
        pushed = pushed or m.max_push > 0.0
    assert gripped
    assert pushed == (not centre)


def test_noise_and_hypot_match_python(lib: ctypes.CDLL) -> None:
    rng = np.random.default_rng(7)
    for seed, ch, k in [(0, 0, 0), (12345, 2, 99999), (2**63 + 5, 1, 7)]:
        assert lib.dfp_gaussian(seed, ch, k) == gaussian(seed, ch, k)
    vals = rng.standard_normal((20000, 2)) * (10.0 ** rng.integers(-12, 3, (20000, 2)))
    for a, b in vals:
        assert lib.dfp_hypot(a, b) == math.hypot(a, b)
    assert lib.dfp_hypot(0.0, 0.0) == 0.0
    assert lib.dfp_hypot(3.0, 4.0) == 5.0


# A definition in machine/c of a constant that df_plant_kinds.h provides.
OWN_LIST = re.compile(
    r"#define (DFP_(?:F_\w+|N_FAULT_KINDS|OK|AXES|NCHANNELS|CHANNEL_NAMES|MAX_FAULTS)"
    r"|DFP_(?:SENSOR|ACTUATOR|END)_\w+)\b"
)


def test_the_c_plant_takes_its_lists_from_the_python_one(lib: ctypes.CDLL) -> None:
    """Channels, statuses and fault kinds have one list (machine/_kinds.py): the C
    sources define none of their own, they include the header generated from it."""
    lib.dfp_channel_name.restype = ctypes.c_char_p
    lib.dfp_channel_name.argtypes = [ctypes.c_int]
    names = [lib.dfp_channel_name(i).decode() for i in range(len(CHANNEL_NAMES) + 1)]
    assert names == [*CHANNEL_NAMES, ""]
    header = c_files()["df_plant_kinds.h"]
    for code, name in STATUS_NAMES.items():
        assert f"#define DFP_{name.upper()} {code}\n" in header
    for i, kind in enumerate(FAULT_KINDS):
        assert f"#define DFP_F_{kind.upper()} {i}\n" in header
    for path in sorted((ROOT / "machine" / "c").iterdir()):
        text = path.read_text(encoding="utf-8")
        own = OWN_LIST.findall(text)
        assert own == [], f"{path.name} defines {own}"
        assert '"x.pos"' not in text, f"{path.name} lists channel names"
