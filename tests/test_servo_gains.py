"""The Servo's PI gains give a stable, well-damped sampled loop on every axis of the
default machine (docs/language.md §10.1; docs/machine.md, "Gains").

The loop as the generated code runs it: the PI runs every T_servo = 20 ms (20 ticks of
1 ms), reads the sensor at t_k, and its command is held (zero-order hold) from t_k until
its next run: u = Kp·e + I, I := I + Ki·T·e, e = desired - measured.
"""

from __future__ import annotations

import cmath
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from machine import (
    AXIS_NAMES,
    SERVO_KI,
    SERVO_KP,
    SERVO_T,
    AxisParams,
    Machine,
    default_axes,
    discretise,
    scenario_from_json,
)

ROOT = Path(__file__).resolve().parent.parent
TICK = 0.001
AXES = default_axes()


def plant(axis: AxisParams, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretisation of m·ẍ = gain·u - b·ẋ over dt (state x, v; input u)."""
    aug = np.zeros((3, 3))
    aug[0, 1] = 1.0
    aug[1, 1] = -axis.friction / axis.mass
    aug[1, 2] = axis.gain / axis.mass
    e = expm(aug * dt)
    return e[:2, :2], e[:2, 2]


def loop_matrix(axis: AxisParams, kp: float, ki: float, order: str = "as_written") -> np.ndarray:
    """Closed loop (reference 0) over one T_servo; state (x, v, I).

    as_written: u = Kp·e + I, then I := I + Ki·T·e.  integral_first: I := I + Ki·T·e,
    then u = Kp·e + I (the other order a code generator might pick)."""
    phi, gam = plant(axis, SERVO_T)
    kit = ki * SERVO_T
    kp_eff = kp + kit if order == "integral_first" else kp
    a = np.zeros((3, 3))
    a[:2, :2] = phi - np.outer(gam, [kp_eff, 0.0])
    a[:2, 2] = gam
    a[2] = [-kit, 0.0, 1.0]
    return a


def loop_matrix_delayed(axis: AxisParams, kp: float, ki: float) -> np.ndarray:
    """The same loop with the command applied one tick late (robustness); state
    (x, v, I, u_old)."""
    phi1, gam1 = plant(axis, TICK)
    n = round(SERVO_T / TICK)
    phi_rest = np.linalg.matrix_power(phi1, n - 1)
    gam_rest = sum(np.linalg.matrix_power(phi1, j) @ gam1 for j in range(n - 1))
    cols = []
    for s in np.eye(4):
        x, i_, u_old = s[:2], s[2], s[3]
        e = -x[0]
        u = kp * e + i_
        x = phi1 @ x + gam1 * u_old
        x = phi_rest @ x + gam_rest * u
        cols.append([x[0], x[1], i_ + ki * SERVO_T * e, u])
    return np.array(cols).T


def damping(z: complex) -> float:
    s = cmath.log(z) / SERVO_T
    return -s.real / abs(s)


def check_poles(poles: np.ndarray) -> None:
    mags = np.abs(poles)
    assert mags.max() < 0.95, poles
    dominant = poles[np.argsort(-mags)][:2]
    assert min(damping(z) for z in dominant) >= 0.5, poles
    # and no lightly damped mode anywhere, not even a fast one
    assert all(damping(z) >= 0.5 for z in poles if abs(z) > 0.05), poles


def test_the_plant_of_the_test_is_the_machines() -> None:
    for axis in AXES:
        phi, gam = plant(axis, TICK)
        a11, a12, a21, a22, g1, g2 = discretise(axis.mass, axis.friction, TICK)
        assert np.allclose(phi, [[a11, a12], [a21, a22]], rtol=1e-14, atol=0)
        assert np.allclose(gam, [g1 * axis.gain, g2 * axis.gain], rtol=1e-14, atol=0)
        # 20 ticks of ZOH are one ZOH over T_servo (the command is held that long)
        phi20, gam20 = plant(axis, SERVO_T)
        p, g = np.eye(2), np.zeros(2)
        for _ in range(20):
            p, g = phi @ p, phi @ g + gam
        assert np.allclose(p, phi20, rtol=1e-12, atol=1e-15)
        assert np.allclose(g, gam20, rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("axis", AXES, ids=AXIS_NAMES)
@pytest.mark.parametrize("order", ["as_written", "integral_first"])
def test_sampled_pi_loop_poles(axis: AxisParams, order: str) -> None:
    check_poles(np.linalg.eigvals(loop_matrix(axis, SERVO_KP, SERVO_KI, order)))


@pytest.mark.parametrize("axis", AXES, ids=AXIS_NAMES)
def test_sampled_pi_loop_poles_with_one_tick_of_delay(axis: AxisParams) -> None:
    poles = np.linalg.eigvals(loop_matrix_delayed(axis, SERVO_KP, SERVO_KI))
    check_poles(poles[np.abs(poles) > 1e-9])


@pytest.mark.parametrize("axis", AXES, ids=AXIS_NAMES)
def test_poles_hold_with_a_gripped_object(axis: AxisParams) -> None:
    heavier = axis.model_copy(update={"mass": axis.mass + 0.5})
    check_poles(np.linalg.eigvals(loop_matrix(heavier, SERVO_KP, SERVO_KI)))


def test_the_old_defaults_would_fail() -> None:
    # Kp 2000, Ki 4000 on this machine: a loop of 1 rad/s, its slow pole too near 1.
    with pytest.raises(AssertionError):
        check_poles(np.linalg.eigvals(loop_matrix(AXES[0], 2000.0, 4000.0)))


@pytest.mark.parametrize("ch", [0, 1, 2], ids=AXIS_NAMES)
@pytest.mark.parametrize("step", [0.005, -0.005])
def test_step_response_on_the_machine(ch: int, step: float) -> None:
    m = Machine(scenario_from_json({"name": "step", "object": None}))
    start = m.true_position(ch)
    goal = start + step
    integ = 0.0
    peak = 0.0
    n = round(SERVO_T / m.tick)
    for k in range(3000):
        if k % n == 0:
            e = goal - m.read_position(ch)
            m.write_actuator(ch, SERVO_KP * e + integ)
            integ += SERVO_KI * SERVO_T * e
        m.step()
        peak = max(peak, (m.true_position(ch) - start) / step)
        if k == 999:
            assert abs(m.true_position(ch) - goal) < 0.001  # settled within 1 mm in 1 s
    assert peak - 1.0 < 0.10  # overshoot under 10 %
    assert abs(m.true_position(ch) - goal) < 2e-6  # and at rest on the goal
    assert abs(m.velocity(ch)) < 1e-5


def test_std_servo_defaults_are_the_recommended_gains() -> None:
    std = json.loads((ROOT / "blocks" / "stdlib" / "std.json").read_text(encoding="utf-8"))
    servo = next(d for d in std["device_types"] if d["name"] == "Servo")
    values = {a["name"]: a["value"] for a in servo["attributes"]}
    assert float(values["T_servo"]) == SERVO_T
    assert (float(values["Kp"]), float(values["Ki"])) == (SERVO_KP, SERVO_KI), (
        f"set Servo Kp = {SERVO_KP}, Ki = {SERVO_KI} in tools/build_std.py"
    )
