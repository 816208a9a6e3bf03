"""The simulated machine, judged from the physics: where axes and object end up."""

from __future__ import annotations

import math
import random
from typing import Any

import pytest

from machine import (
    ACTUATOR_DEAD,
    ACTUATOR_SATURATED,
    END_STOP,
    OK,
    SENSOR_DEAD,
    SENSOR_STUCK,
    STATUS_NAMES,
    Machine,
    Scenario,
    discretise,
    gaussian,
    scenario_from_json,
)

B = 2000.0  # default friction of every axis (N·s/m)
G = 9.81


def scenario(**fields: Any) -> Scenario:
    return scenario_from_json({"name": "test", **fields})


def at_pick(opening: float = 0.06, **fields: Any) -> Scenario:
    """The wrist over the object at P1 with the fingers open around it."""
    machine = fields.pop("machine", {})
    axes = {"x": {"initial": 0.10}, "y": {"initial": 0.20}, "fingers": {"initial": opening}}
    return scenario(machine={"axes": axes, **machine}, **fields)


def run(m: Machine, seconds: float) -> None:
    for _ in range(round(seconds / m.tick)):
        m.step()


# ------------------------------------------------------------------------ axis dynamics


def test_free_axis_reaches_the_velocity_force_over_friction() -> None:
    m = Machine(scenario(object=None))
    m.write_actuator(0, 100.0)
    run(m, 0.05)  # time constant m/b = 1 ms
    assert m.velocity(0) == pytest.approx(100.0 / B, rel=1e-9)
    x0 = m.true_position(0)
    run(m, 0.1)
    assert m.true_position(0) - x0 == pytest.approx(0.1 * 100.0 / B, rel=1e-9)


@pytest.mark.parametrize(("mass", "friction"), [(2.0, 2000.0), (3.0, 30.0), (0.2, 0.0)])
def test_exact_discretisation_equals_the_analytic_solution(mass: float, friction: float) -> None:
    dt, force, x0, v0 = 0.001, 7.0, 0.05, -0.02
    a11, a12, a21, a22, g1, g2 = discretise(mass, friction, dt)
    x, v = x0, v0
    for k in range(1, 301):
        x, v = a11 * x + a12 * v + g1 * force, a21 * x + a22 * v + g2 * force
        t = k * dt
        if friction:
            p = friction / mass
            vinf = force / friction
            xa = x0 + vinf * t + (v0 - vinf) * (1 - math.exp(-p * t)) / p
            va = vinf + (v0 - vinf) * math.exp(-p * t)
        else:
            xa = x0 + v0 * t + 0.5 * force / mass * t * t
            va = v0 + force / mass * t
        assert abs(x - xa) < 1e-12
        assert abs(v - va) < 1e-12


def test_the_machine_steps_with_the_exact_discretisation() -> None:
    m = Machine(scenario(object=None))
    m.write_actuator(1, -40.0)
    m.step()
    a11, _, a21, _, g1, g2 = discretise(3.0, B, 0.001)
    assert m.true_position(1) == a11 * 0.05 + g1 * -40.0
    assert m.velocity(1) == a21 * 0.05 + g2 * -40.0
    assert m.k == 1 and m.t == pytest.approx(0.001)


def test_end_stop_clamps_zeroes_the_velocity_and_flags_the_hit() -> None:
    m = Machine(scenario(object=None, machine={"axes": {"x": {"stop_high": 0.12}}}))
    m.write_actuator(0, 200.0)  # 0.1 m/s toward the stop 20 mm away
    run(m, 0.1)
    assert m.actuator_status(0) == OK
    run(m, 0.2)
    ch = m.channels()
    assert ch["x.pos"] == 0.12 and ch["x.vel"] == 0.0
    assert ch["stop.x"] == 1.0
    assert m.actuator_status(0) == END_STOP
    assert STATUS_NAMES[END_STOP] == "end_stop"
    m.write_actuator(0, 0.0)  # no longer pressed into the stop
    m.step()
    assert m.actuator_status(0) == OK and m.true_position(0) == 0.12
    m.write_actuator(0, -100.0)
    run(m, 0.05)
    assert m.true_position(0) < 0.12


def test_closing_the_fingers_fully_is_not_a_fault() -> None:
    m = Machine(scenario(object=None))
    m.write_actuator(2, -100.0)
    run(m, 0.5)
    assert m.fingers_opening() == 0.0
    assert m.channels()["stop.fingers"] == 1.0
    assert m.actuator_status(2) == OK


def test_saturation_limits_the_force() -> None:
    m = Machine(scenario(object=None))
    m.write_actuator(0, 1e6)
    m.step()
    assert m.channels()["x.force"] == 500.0
    run(m, 0.05)
    assert m.velocity(0) == pytest.approx(500.0 / B)


# ------------------------------------------------------------------------------ contact


def test_one_finger_pushes_the_object_against_sliding_friction() -> None:
    obj_mass, mu = 10.0, 0.5
    m = Machine(at_pick(object={"mass": obj_mass, "mu": mu}))
    assert m.read_touch(0) == (False, False)
    m.write_actuator(0, 100.0)  # wrist toward +x: the left finger comes to the object
    run(m, 0.2)  # 15 mm gap at 0.05 m/s: touches after 0.3 s
    assert m.object_pose() == (0.10, 0.20)
    run(m, 0.4)
    ox, oy = m.object_pose() or (0, 0)
    xl = m.true_position(0) - m.fingers_opening() / 2
    assert ox > 0.10 + 0.004  # it moves...
    assert ox - 0.015 == pytest.approx(xl, abs=1e-12)  # ...in front of the left face
    assert oy == 0.20
    ch = m.channels()
    assert (ch["touch.left"], ch["touch.right"]) == (1.0, 0.0)
    assert (ch["contact.left"], ch["contact.right"]) == (1.0, 0.0)
    # Pushing, the axis is slowed by the object's sliding friction μ·m·g.
    assert m.velocity(0) == pytest.approx((100.0 - mu * obj_mass * G) / B, rel=1e-6)
    assert not m.gripped
    assert m.max_push == pytest.approx(ox - 0.10)


def test_the_finger_moving_away_does_not_drag_the_object() -> None:
    m = Machine(at_pick(object={"x": 0.115 - 0.0005}))  # right face 0.5 mm from the finger
    assert m.read_touch(0) == (False, True)  # within the pad
    m.write_actuator(0, 100.0)  # wrist toward +x: the right finger leaves it
    run(m, 0.2)
    assert m.object_pose() == (0.1145, 0.20)
    assert m.read_touch(0) == (False, False)
    m.write_actuator(0, -100.0)  # and back: the right finger comes and pushes it to -x
    run(m, 0.4)
    ox, _ = m.object_pose() or (0, 0)
    xr = m.true_position(0) + m.fingers_opening() / 2
    assert ox < 0.1145 - 0.005
    assert ox + 0.015 == pytest.approx(xr, abs=1e-12)
    assert m.read_touch(0) == (False, True)


def test_both_fingers_closing_grip_it_and_it_follows_the_wrist_until_released() -> None:
    m = Machine(at_pick(object={"x": 0.1003}))  # 0.3 mm off centre: less than a pad
    m.write_actuator(2, -40.0)  # close at 20 mm/s: 10 mm/s per finger
    while not m.gripped:
        assert m.t < 1.5
        m.step()
    assert m.read_touch(0) == (True, True)
    # the left pad is the second to meet it, at the gap (o - w)/2 + 0.3 mm = 1 mm
    assert m.fingers_opening() == pytest.approx(0.0314, abs=2e-5)
    assert m.object_pose() == (0.1003, 0.20)  # not pushed
    run(m, 0.2)  # squeezed on: the rigid faces centre it
    assert m.fingers_opening() == 0.030
    ox0, oy0 = m.object_pose() or (0, 0)
    assert ox0 == pytest.approx(0.10, abs=1e-12)
    # carry it: x +30 mm, y -40 mm
    m.write_actuator(0, 100.0)
    m.write_actuator(1, -100.0)
    run(m, 0.3)
    m.write_actuator(0, 0.0)
    m.write_actuator(1, 0.0)
    run(m, 0.5)
    xw, yw = m.true_position(0), m.true_position(1)
    ox, oy = m.object_pose() or (0, 0)
    assert xw - 0.10 > 0.01 and 0.20 - yw > 0.01
    assert ox - xw == pytest.approx(ox0 - 0.10, abs=1e-12)
    assert oy - yw == pytest.approx(oy0 - 0.20, abs=1e-12)
    assert m.channels()["object.gripped"] == 1.0
    # open: the object is released and stays when the wrist moves on
    m.write_actuator(2, 100.0)
    run(m, 0.2)
    assert not m.gripped
    assert m.read_touch(0) == (False, False)
    assert m.fingers_opening() > 0.035
    pose = m.object_pose()
    m.write_actuator(0, -40.0)  # 1 mm: less than the gaps
    m.write_actuator(1, -200.0)  # and out of the fingers' reach in y
    run(m, 0.05)
    m.write_actuator(0, 0.0)
    run(m, 0.3)
    assert m.true_position(1) < oy - 0.03
    assert m.object_pose() == pose


def _squeeze_and_drag_in_y(grip_mu: float, squeeze: float, mass: float = 0.1) -> Machine:
    """Grip the object at P1, press with `squeeze` newtons, then drive y at -100 N."""
    m = Machine(at_pick(opening=0.032, object={"mass": mass, "grip_mu": grip_mu}))
    m.write_actuator(2, -40.0)
    while not m.gripped:
        assert m.t < 1.0
        m.step()
    m.write_actuator(2, -squeeze)
    run(m, 0.5)  # the pads closed onto the rigid faces: they press with the drive force
    ch = m.channels()
    assert m.fingers_opening() == 0.030 and ch["grip.force"] == squeeze
    m.write_actuator(1, -100.0)  # y at about 0.05 m/s
    return m


def test_the_pads_hold_what_their_friction_covers() -> None:
    """Held: 2·μ_g·N = 16 N against a sliding friction of 0.49 N; the object follows."""
    m = _squeeze_and_drag_in_y(0.8, 10.0)
    slip = 0.0
    for _ in range(300):
        m.step()
        slip = max(slip, m.channels()["grip.slip"])
    pose = m.object_pose()
    assert pose is not None and slip == 0.0 and m.gripped
    assert 0.20 - m.true_position(1) > 0.01
    assert pose[1] - m.true_position(1) == pytest.approx(0.0, abs=1e-12)


def test_a_grip_too_weak_slips_and_loses_the_object() -> None:
    """2·μ_g·N = 0.2 N < 0.49 N of sliding friction: the pads cannot drag it; it stays
    behind, slips out of the fingers' band and is lost (touch off)."""
    m = _squeeze_and_drag_in_y(0.01, 10.0)
    seen_slip = False
    for _ in range(1500):
        m.step()
        ch = m.channels()
        seen_slip = seen_slip or (ch["grip.slip"] == 1.0 and ch["grip.force"] == 10.0)
    pose = m.object_pose()
    assert seen_slip and not m.gripped and pose is not None
    assert m.read_touch(0) == (False, False)
    assert pose[1] - m.true_position(1) > 0.02  # out of the band, left behind
    assert pose[1] > 0.19  # the pads moved it a little only (0.2 N against 0.49 N)


def test_a_slipping_object_is_dragged_by_the_pads_friction() -> None:
    """2 kg, μ_g·N such that the pads give 8 N < 9.8 N of sliding friction at rest: it
    barely moves. At 12 N the start (inertia: the drive's 100 N step) makes it slip,
    but once the pads have brought it to the wrist's speed it is held again."""
    weak = _squeeze_and_drag_in_y(0.4, 10.0, mass=2.0)  # cap 8 N
    strong = _squeeze_and_drag_in_y(0.6, 10.0, mass=2.0)  # cap 12 N
    run(weak, 0.3)
    run(strong, 0.1)
    wp, sp = weak.object_pose(), strong.object_pose()
    assert wp is not None and sp is not None
    assert wp[1] == pytest.approx(0.20, abs=2e-4)  # it barely moved: friction holds it
    off = sp[1] - strong.true_position(1)
    assert 0.0 < off < 0.01  # it slipped a little at the start
    run(strong, 0.2)
    sp = strong.object_pose()
    assert sp is not None and strong.gripped and strong.channels()["grip.slip"] == 0.0
    assert sp[1] - strong.true_position(1) == pytest.approx(off, abs=1e-12)  # held again
    assert 0.20 - strong.true_position(1) > 0.01


def test_the_fingers_cannot_pass_through_the_object() -> None:
    m = Machine(at_pick())
    m.write_actuator(2, -200.0)  # squeeze hard
    run(m, 1.0)
    assert m.fingers_opening() == 0.030  # its width
    assert m.object_pose() == (0.10, 0.20)
    ch = m.channels()
    assert (ch["contact.left"], ch["contact.right"]) == (1.0, 1.0)


def test_an_object_outside_the_fingers_band_is_not_touched() -> None:
    m = Machine(at_pick(object={"y": 0.25}))
    m.write_actuator(2, -100.0)
    run(m, 1.5)
    assert m.fingers_opening() == 0.0
    assert m.object_pose() == (0.10, 0.25)
    assert m.read_touch(0) == (False, False)


def test_a_finger_crashing_into_the_object_from_the_side_is_flagged() -> None:
    # approach in y with the right finger where the object is
    m = Machine(at_pick(machine={"axes": {"y": {"initial": 0.10}}}, object={"x": 0.13}))
    m.write_actuator(1, 200.0)
    run(m, 1.2)
    assert m.channels()["collision"] == 1.0


def test_heavier_load_slows_the_gripped_motion() -> None:
    def speed(faults: list[dict[str, Any]]) -> float:
        m = Machine(at_pick(opening=0.0315, faults=faults))
        m.write_actuator(2, -20.0)
        run(m, 0.1)
        assert m.gripped
        m.write_actuator(0, 400.0)
        run(m, 0.3)
        return m.velocity(0)

    light = speed([])
    heavy = speed([{"kind": "heavier_load", "value": 40.0}])
    assert light == pytest.approx((400.0 - 0.5 * 0.1 * G) / B, rel=1e-6)
    assert heavy == pytest.approx((400.0 - 0.5 * 40.0 * G) / B, rel=1e-6)
    assert heavy < 0.6 * light


def test_static_friction_holds_a_gripped_object_against_a_small_force() -> None:
    m = Machine(at_pick(opening=0.0315, faults=[{"kind": "heavier_load", "value": 40.0}]))
    m.write_actuator(2, -20.0)
    run(m, 0.1)
    m.write_actuator(0, 150.0)  # less than μ·m·g = 196 N
    run(m, 0.2)
    assert m.velocity(0) == 0.0
    assert m.true_position(0) == pytest.approx(0.10, abs=1e-6)


# ------------------------------------------------------------------------------ sensors


def test_position_readings_are_quantised() -> None:
    m = Machine(scenario(object=None, machine={"quantum": 1e-4}))
    m.write_actuator(0, 37.0)
    for _ in range(50):
        m.step()
        r = m.read_position(0)
        assert abs(r - m.true_position(0)) <= 0.5e-4 + 1e-15
        assert abs(r / 1e-4 - round(r / 1e-4)) < 1e-9


def test_noise_is_seeded_reproducible_and_of_the_given_size() -> None:
    def readings(seed: int) -> list[float]:
        m = Machine(scenario(object=None, seed=seed, machine={"noise": 1e-5, "quantum": 0}))
        out = []
        for _ in range(2000):
            out.append(m.read_position(1))
            assert m.read_position(1) == out[-1]  # one sample per tick
            m.step()
        return out

    a, b, c = readings(3), readings(3), readings(4)
    assert a == b
    assert a != c
    err = [r - 0.05 for r in a]
    mean = sum(err) / len(err)
    std = math.sqrt(sum((e - mean) ** 2 for e in err) / len(err))
    assert abs(mean) < 1e-6
    assert std == pytest.approx(1e-5, rel=0.1)


def test_gaussian_is_a_pure_function_of_seed_channel_tick() -> None:
    assert gaussian(1, 2, 3) == gaussian(1, 2, 3)
    assert len({gaussian(1, ch, k) for ch in range(3) for k in range(100)}) == 300


def test_a_run_is_deterministic() -> None:
    def trace() -> list[list[float]]:
        m = Machine(at_pick(seed=5, machine={"noise": 2e-6}))
        rng = random.Random(1)
        rows = []
        for _ in range(3000):
            for ch in range(3):
                m.write_actuator(ch, rng.uniform(-60, 60))
            rows.append(m.channel_values())
            m.step()
        return rows

    assert trace() == trace()


def test_channels_have_stable_names_and_float_values() -> None:
    m = Machine(scenario())
    names = m.channel_names()
    assert names[:3] == ["x.pos", "x.vel", "x.u"]
    for name in (
        "y.pos", "fingers.pos", "fingers.u", "object.x", "object.y", "object.gripped",
        "touch.left", "touch.right", "contact.left", "contact.right",
        "stop.x", "stop.y", "stop.fingers", "collision",
    ):  # fmt: skip
        assert name in names
    ch = m.channels()
    assert list(ch) == names
    assert all(isinstance(v, float) for v in ch.values())
    assert ch["x.pos"] == 0.10 and ch["object.x"] == 0.10
    none = Machine(scenario(object=None)).channels()
    assert none["object.present"] == 0.0 and math.isnan(none["object.x"])


def test_touch_sensor_is_on_its_channel_only() -> None:
    m = Machine(scenario(machine={"touch_channel": 3}))
    assert m.read_touch(3) == (False, False)
    with pytest.raises(ValueError, match="no touch sensor on channel 0"):
        m.read_touch(0)


# ------------------------------------------------------------------------------- faults


def test_dead_sensor() -> None:
    m = Machine(scenario(faults=[{"kind": "sensor_dead", "channel": 0, "at": 0.01}]))
    run(m, 0.009)
    assert m.position_status(0) == OK and m.read_position(0) == 0.10
    m.step()
    assert m.position_status(0) == SENSOR_DEAD
    assert m.read_position(0) == 0.0
    assert m.position_status(1) == OK
    assert m.channels()["x.sensor_status"] == float(SENSOR_DEAD)


def test_stuck_sensor_reads_its_frozen_value_and_is_found_once_the_axis_moved() -> None:
    m = Machine(scenario(faults=[{"kind": "sensor_stuck", "channel": 1, "at": 0.0}]))
    m.write_actuator(1, 20.0)  # 10 mm/s
    run(m, 0.05)
    assert m.read_position(1) == 0.05
    assert m.true_position(1) > 0.05 + 3e-4
    assert m.position_status(1) == OK  # not yet 1 mm away
    run(m, 0.1)
    assert m.read_position(1) == 0.05
    assert m.position_status(1) == SENSOR_STUCK
    m2 = Machine(scenario(faults=[{"kind": "sensor_stuck", "channel": 0, "value": 0.2}]))
    assert m2.read_position(0) == 0.2


def test_dead_actuator_does_not_move() -> None:
    m = Machine(scenario(faults=[{"kind": "actuator_dead", "channel": 0, "at": 0.1}]))
    m.write_actuator(0, 100.0)
    run(m, 0.1)
    assert m.true_position(0) > 0.10 + 0.004
    assert m.actuator_status(0) == ACTUATOR_DEAD
    run(m, 0.05)  # coasts to rest in a few ms
    x = m.true_position(0)
    m.write_actuator(0, 300.0)
    run(m, 0.5)
    assert m.true_position(0) == x
    assert m.channels()["x.force"] == 0.0


def test_saturated_actuator_limits_the_force_and_trips_when_held_saturated() -> None:
    faults = [{"kind": "actuator_saturated", "channel": 1, "value": 40.0}]
    m = Machine(scenario(faults=faults))
    m.write_actuator(1, 30.0)  # within the reduced limit
    run(m, 1.0)
    assert m.actuator_status(1) == OK
    assert m.velocity(1) == pytest.approx(30.0 / B)
    m.write_actuator(1, 300.0)
    run(m, 0.1)
    assert m.velocity(1) == pytest.approx(40.0 / B)  # limited
    assert m.actuator_status(1) == OK
    run(m, 0.1)  # saturated for overload_time = 0.2 s: the drive trips
    assert m.actuator_status(1) == ACTUATOR_SATURATED
    run(m, 0.05)
    assert m.velocity(1) == pytest.approx(0.0, abs=1e-12)
    assert STATUS_NAMES[ACTUATOR_SATURATED] == "actuator_saturated"


def test_leaving_saturation_resets_the_overload_timer() -> None:
    m = Machine(scenario())
    for _ in range(10):
        m.write_actuator(0, 600.0)
        run(m, 0.15)
        m.write_actuator(0, -10.0)
        run(m, 0.01)
    assert m.actuator_status(0) == OK


def test_object_missing_means_touch_never_true() -> None:
    m = Machine(at_pick(faults=[{"kind": "object_missing", "at": 0.05}]))
    assert m.object_pose() == (0.10, 0.20)
    m.write_actuator(2, -50.0)
    for _ in range(4000):
        m.step()
        assert m.read_touch(0) == (False, False)
    assert m.object_pose() is None
    assert m.fingers_opening() == 0.0


def test_object_displaced_moves_it_without_counting_as_a_push() -> None:
    faults = [
        {"kind": "object_displaced", "value": 0.004, "at": 0.01},
        {"kind": "object_displaced", "channel": 1, "value": -0.002, "at": 0.02},
    ]
    m = Machine(at_pick(faults=faults))
    run(m, 0.03)
    assert m.object_pose() == pytest.approx((0.104, 0.198))
    assert m.max_push == 0.0


def test_object_displaced_out_of_the_grip_is_not_held() -> None:
    faults = [{"kind": "object_displaced", "channel": 1, "value": 0.05, "at": 0.5}]
    m = Machine(at_pick(opening=0.0315, faults=faults))
    m.write_actuator(2, -20.0)
    run(m, 0.4)
    assert m.gripped
    run(m, 0.2)
    assert not m.gripped and m.read_touch(0) == (False, False)
    assert m.object_pose() == pytest.approx((0.10, 0.25))


def test_status_names_cover_every_fault_status() -> None:
    assert set(STATUS_NAMES) == {
        SENSOR_DEAD, SENSOR_STUCK, ACTUATOR_DEAD, ACTUATOR_SATURATED, END_STOP,
    }  # fmt: skip
    assert OK == 0 and OK not in STATUS_NAMES
    assert len(set(STATUS_NAMES.values())) == len(STATUS_NAMES)


def test_nan_command_is_refused() -> None:
    m = Machine(scenario())
    with pytest.raises(ValueError, match="NaN"):
        m.write_actuator(0, math.nan)
