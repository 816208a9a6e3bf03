"""Build the standard library `std` (docs/language.md §10) as a library document.

Primitives are declared here; their Python and C bodies live with the code generators
under the same symbol. The composites (Servo, Move, DMove, Grasp) are drawn in the
language itself, with both views, as a user would draw them.

    python tools/build_std.py [OUT]      (default: blocks/stdlib/std.json)

The output is deterministic: a test rebuilds it and compares byte for byte.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from blocks import dumps  # noqa: E402
from blocks.build import Drawing  # noqa: E402
from blocks.model import (  # noqa: E402
    AttributeDecl,
    CompositeImpl,
    DeviceTypeDecl,
    Document,
    FieldDecl,
    FunctionDecl,
    GenericOutput,
    GenericSpec,
    InstanceNode,
    PortDecl,
    PrimitiveImpl,
    RecordField,
    RecordTypeDecl,
)

VERSION = "1.0"


def part(name: str) -> Drawing:
    """The drawing of one composite: ids are `<part>.<local>` so they stay stable and readable."""
    return Drawing(f"{name}.", dataflow=f"{name}.df", controlflow=f"{name}.cf")


def port(
    name: str, type_: str, flow: str = "discrete", bidir: bool = False, doc: str = ""
) -> PortDecl:
    return PortDecl(
        id=f"port.{name}",
        name=name,
        type=type_,
        flow=flow,
        bidirectional=bidir,
        doc=doc,  # type: ignore[arg-type]
    )


def attr(
    owner: str, name: str, type_: str, value: str | None, doc: str, mode: str = "global"
) -> AttributeDecl:
    return AttributeDecl(
        id=f"{owner}.attr.{name}",
        name=name,
        type=type_,
        value=value,
        doc=doc,
        mode=mode,  # type: ignore[arg-type]
    )


def field(name: str, type_: str, direction: str, doc: str) -> FieldDecl:
    return FieldDecl(id=f"field.{name}", name=name, type=type_, direction=direction, doc=doc)  # type: ignore[arg-type]


def expr_spec(inputs: list[tuple[str, str]], outputs: list[tuple[str, str, str]]) -> GenericSpec:
    return GenericSpec(
        inputs=[port(n, t) for n, t in inputs],
        outputs=[GenericOutput(port=port(n, t), formula=f) for n, t, f in outputs],
    )


# --------------------------------------------------------------------------------------


def servo() -> DeviceTypeDecl:
    """PI position control of one axis (docs/language.md §10.1): hold the measured position on
    start, run the PI loop every T_servo while the user's control flow (the body) runs,
    set the actuator to zero when it ends."""
    p = part("Servo")
    pos = p.port("pos")
    sensor = p.device("sensor", "PositionSensor", channel="channel")
    act = p.device("act", "Actuator", channel="channel")
    integ = p.var("integ", "REAL")
    hold = p.inst(
        "Hold",
        "Expr",
        generic=expr_spec([("x", "REAL")], [("y", "REAL", "x"), ("lo", "REAL", "u_floor")]),
    )
    pi = p.inst("PI", "PI", Kp="Kp", Ki="Ki", T="T_servo")
    stop = p.inst("Stop", "Expr", generic=expr_spec([], [("u", "REAL", "0.0")]))
    p.conn((sensor, "x"), (hold, "x"), (pi, "actual"))
    p.conn((hold, "y"), (pos,))
    p.conn((pos,), (pi, "desired"))
    p.conn((pi, "u"), (act, "u"))
    p.conn((pi, "integ"), (integ,))
    p.conn((stop, "u"), (act, "u"))

    s = p.start()
    a_hold = p.action(hold)
    par, (loop, user) = p.parallel("first", "loop", "body")
    p.start(scope=loop)  # the loop path is driven by its timer alone
    tick = p.timer("T_servo", scope=loop)
    a_pi = p.action(pi, scope=loop)
    s_user = p.start(scope=user)
    b = p.body(scope=user)
    e_user = p.end(scope=user)
    a_stop = p.action(stop)
    e = p.end()
    p.flow(s, "out", a_hold)
    p.flow(a_hold, "done", par)
    p.flow(tick, "event", a_pi)
    p.flow(s_user, "out", b)
    p.flow(b, "out", e_user)
    p.flow(par, "done", a_stop)
    p.flow(a_stop, "done", e)
    # The command floor, drawn last so that the ids above stay those of docs/language.md.
    u_min = p.port("u_min")
    p.conn((hold, "lo"), (u_min,))
    p.conn((u_min,), (pi, "u_min"))
    return DeviceTypeDecl(
        id="dt.Servo",
        name="Servo",
        doc="Position servo: PI control of one axis at the period T_servo.",
        fields=[
            field("pos", "REAL", "inout", "desired position (m)"),
            field(
                "u_min",
                "REAL",
                "inout",
                "lowest command of the PI (N): a gripper's squeeze limit; u_floor from start",
            ),
        ],
        attributes=[
            attr("Servo", "channel", "INTEGER", None, "I/O channel of sensor and actuator"),
            attr(
                "Servo",
                "u_floor",
                "REAL",
                "-1000000000.0",
                "u_min on start (N): no limit",
            ),
            attr("Servo", "T_servo", "REAL", "0.02", "control period (s)"),
            # Tuned on the simulated machine's drives (docs/machine.md: the pole test).
            attr("Servo", "Kp", "REAL", "80000.0", "proportional gain (N/m)"),
            attr("Servo", "Ki", "REAL", "224000.0", "integral gain (N/(m s))"),
        ],
        implementation=p.implementation(),
    )


def move(name: str, relative: bool) -> FunctionDecl:
    """Coordinated straight-line motion of one or several axes (docs/language.md §8 sketch):
    plan once from the positions read at start, then update the desired positions every
    T_move until the trajectory is finished."""
    p = part(name)
    target_port = p.port("delta" if relative else "goal")
    pos = p.port("pos")
    origin = p.var("origin", "ARRAY OF REAL")
    target = p.var("target", "ARRAY OF REAL")
    profile = p.var("profile", "Profile")
    k = p.var("k", "INTEGER")
    plan = p.inst("Plan", "PlanBy" if relative else "Plan", v_max="v_max", a_max="a_max")
    setpoint = p.inst("SetPoint", "SetPoint", T="T_move", settle="t_settle")
    p.conn((pos,), (plan, "start"))
    p.conn((target_port,), (plan, "delta" if relative else "goal"))
    p.conn((plan, "origin"), (origin,))
    p.conn((plan, "target"), (target,))
    p.conn((plan, "profile"), (profile,))
    p.conn((plan, "k"), (k,))
    p.conn((origin,), (setpoint, "origin"))
    p.conn((target,), (setpoint, "target"))
    p.conn((profile,), (setpoint, "profile"))
    p.conn((setpoint, "k"), (k,))
    p.conn((setpoint, "pos"), (pos,))

    s = p.start()
    a_plan = p.action(plan)
    par, (run,) = p.parallel("first", "run")
    p.start(scope=run)
    tick = p.timer("T_move", scope=run)
    a_sp = p.action(setpoint, scope=run)
    e_run = p.end(scope=run)
    done = p.terminal("done")
    p.flow(s, "out", a_plan)
    p.flow(a_plan, "done", par)
    p.flow(tick, "event", a_sp)
    p.flow(a_sp, "finished", e_run)
    p.flow(par, "done", done)
    goal_doc = "increment of each axis (m)" if relative else "goal position of each axis (m)"
    return FunctionDecl(
        id=f"fn.{name}",
        name=name,
        doc=("Straight-line move by an increment" if relative else "Straight-line move to a goal")
        + ", trapezoidal velocity profile, set points every T_move.",
        inputs=[port("delta" if relative else "goal", "ARRAY OF REAL", doc=goal_doc)],
        outputs=[port("pos", "ARRAY OF REAL", "continuous", True, "desired positions (m)")],
        events=["done"],
        attributes=[
            attr(name, "v_max", "REAL", "0.1", "maximum path speed (m/s)"),
            attr(name, "a_max", "REAL", "0.5", "maximum path acceleration (m/s²)"),
            attr(name, "T_move", "REAL", "0.02", "set-point period (s)"),
            attr(
                name,
                "t_settle",
                "REAL",
                "0.5",
                "time the goal is held after the profile ends, for the axes to settle (s)",
            ),
        ],
        implementation=p.implementation(),
    )


def grasp() -> FunctionDecl:
    """Centring grasp (docs/language.md §10.3): close the fingers; while closing, a source-driven
    centring action moves the wrist toward the side that touched first, so the object is
    not pushed; both touching → squeeze: the fingers' Servo's command floor to -squeeze
    while the Close goes on closing, then grasped after t_squeeze (a terminal ends the
    other paths); the fingers closed fully first → the block joins on its first path →
    missed."""
    p = part("Grasp")
    fingers = p.port("fingers")
    wrist = p.port("wrist")
    left = p.port("left")
    right = p.port("right")
    limit = p.port("u_min")
    closed = p.const("ARRAY 1 OF REAL", [0.0])
    close = p.inst("Close", "Move", v_max="2.0 * v_close", a_max="a_close")
    centre = p.inst("Centre", "Centre", step="v_close * T_grasp")
    squeeze = p.inst(
        "Squeeze",
        "Expr",
        generic=expr_spec(
            [],
            [("lo", "REAL", "-squeeze"), ("t", "REAL", "NOW()")],
        ),
    )
    t0 = p.var("t_touch", "REAL")
    p.conn((closed,), (close, "goal"))
    p.conn((close, "pos", 0), (fingers,))
    p.conn((left,), (centre, "left"))
    p.conn((right,), (centre, "right"))
    p.conn((centre, "wrist"), (wrist,))
    p.conn((squeeze, "lo"), (limit,))
    p.conn((squeeze, "t"), (t0,))

    s = p.start()
    par, (closing, centring, watch) = p.parallel("first", "close", "centre", "watch")
    s_close = p.start(scope=closing)
    a_close = p.action(close, scope=closing)
    closed_fully = p.end(scope=closing)
    p.start(scope=centring)
    tick = p.timer("T_grasp", scope=centring)
    a_centre = p.action(centre, scope=centring)
    s_watch = p.start(scope=watch)
    both, (touching,) = p.wait("left AND right", scope=watch)
    a_squeeze = p.action(squeeze, scope=watch)
    dwell, (held,) = p.wait("NOW() >= t_touch + t_squeeze", scope=watch)
    grasped = p.terminal("grasped", scope=watch)
    missed = p.terminal("missed")
    p.flow(s, "out", par)
    p.flow(s_close, "out", a_close)
    p.flow(a_close, "done", closed_fully)
    p.flow(par, "done", missed)
    p.flow(tick, "event", a_centre)
    p.flow(s_watch, "out", both)
    p.flow(both, touching, a_squeeze)
    p.flow(a_squeeze, "done", dwell)
    p.flow(dwell, held, grasped)
    return FunctionDecl(
        id="fn.Grasp",
        name="Grasp",
        doc="Centring grasp with two touch sensors.",
        inputs=[
            port("left", "BOOLEAN", "continuous", doc="left finger touches"),
            port("right", "BOOLEAN", "continuous", doc="right finger touches"),
        ],
        outputs=[
            port("fingers", "REAL", "continuous", True, "desired finger opening (m)"),
            port("wrist", "REAL", "continuous", True, "desired wrist position in x (m)"),
            port(
                "u_min",
                "REAL",
                "continuous",
                doc="the fingers' Servo's lowest command: -squeeze (N)",
            ),
        ],
        events=["grasped", "missed"],
        attributes=[
            attr("Grasp", "v_close", "REAL", "0.01", "closing speed of each finger (m/s)"),
            attr("Grasp", "a_close", "REAL", "0.2", "closing acceleration (m/s²)"),
            attr("Grasp", "T_grasp", "REAL", "0.02", "centring period (s)"),
            attr(
                "Grasp",
                "squeeze",
                "REAL",
                "10.0",
                "closing force held once both fingers touch (N): the pads' grip force",
            ),
            attr(
                "Grasp",
                "t_squeeze",
                "REAL",
                "0.5",
                "time from touch to grasped, for the fingers to close onto the object (s)",
            ),
        ],
        implementation=p.implementation(),
    )


def release() -> FunctionDecl:
    """Open the fingers after a Grasp (docs/language.md §10.4): move them to the opening
    `goal` (still with the squeeze limit, so the closing force falls off smoothly), then
    lift the limit."""
    p = part("Release")
    goal = p.port("goal")
    fingers = p.port("fingers")
    limit = p.port("u_min")
    open_ = p.inst("Open", "Move", v_max="v_open", a_max="a_open")
    free = p.inst("Free", "Expr", generic=expr_spec([], [("lo", "REAL", "u_floor")]))
    p.conn((goal,), (open_, "goal"))
    p.conn((open_, "pos", 0), (fingers,))
    p.conn((free, "lo"), (limit,))
    s = p.start()
    a_open = p.action(open_)
    a_free = p.action(free)
    done = p.terminal("done")
    p.flow(s, "out", a_open)
    p.flow(a_open, "done", a_free)
    p.flow(a_free, "done", done)
    return FunctionDecl(
        id="fn.Release",
        name="Release",
        doc="Open the fingers of a Grasp and lift its squeeze limit.",
        inputs=[port("goal", "ARRAY OF REAL", doc="the opening to reach (m), one element")],
        outputs=[
            port("fingers", "REAL", "continuous", True, "desired finger opening (m)"),
            port(
                "u_min",
                "REAL",
                "continuous",
                doc="the fingers' Servo's lowest command, back to u_floor",
            ),
        ],
        events=["done"],
        attributes=[
            attr("Release", "v_open", "REAL", "0.1", "opening speed (m/s)"),
            attr("Release", "a_open", "REAL", "0.5", "opening acceleration (m/s²)"),
            attr("Release", "u_floor", "REAL", "-1000000000.0", "u_min after the opening (N)"),
        ],
        implementation=p.implementation(),
    )


def primitive(
    name: str,
    doc: str,
    inputs: list[PortDecl],
    outputs: list[PortDecl],
    attributes: list[AttributeDecl] | None = None,
    events: list[str] | None = None,
    generic: bool = False,
) -> FunctionDecl:
    return FunctionDecl(
        id=f"fn.{name}",
        name=name,
        doc=doc,
        inputs=inputs,
        outputs=outputs,
        events=events or ["done"],
        attributes=attributes or [],
        generic=generic,
        implementation=PrimitiveImpl(symbol=f"std.{name}"),
    )


def build() -> Document:
    profile = RecordTypeDecl(
        id="type.Profile",
        name="Profile",
        fields=[
            RecordField(name="length", type="REAL"),
            RecordField(name="v_peak", type="REAL"),
            RecordField(name="t_acc", type="REAL"),
            RecordField(name="t_total", type="REAL"),
        ],
    )
    trajectory_attrs = [
        attr("Plan", "v_max", "REAL", "0.1", "maximum path speed (m/s)"),
        attr("Plan", "a_max", "REAL", "0.5", "maximum path acceleration (m/s²)"),
    ]
    plan_outputs = [
        port("origin", "ARRAY OF REAL", doc="start positions"),
        port("target", "ARRAY OF REAL", doc="goal positions"),
        port("profile", "Profile", doc="trapezoidal velocity profile along the path"),
        port("k", "INTEGER", doc="set-point counter, reset to 0"),
    ]
    functions = [
        primitive(
            "Expr",
            "Expression evaluator: inputs, outputs and one formula per output are given "
            "per instance.",
            [],
            [],
            generic=True,
        ),
        primitive(
            "PI",
            "PI controller: u = Kp·e + I, I := I + Ki·T·e with e = desired - actual; u "
            "is held at u_min when below it, and I then integrates only e > 0 (anti-windup).",
            [
                port("desired", "REAL"),
                port("actual", "REAL"),
                port("u_min", "REAL", doc="lowest command"),
            ],
            [port("u", "REAL", doc="actuator command"), port("integ", "REAL", bidir=True)],
            [
                attr("PI", "Kp", "REAL", "1.0", "proportional gain"),
                attr("PI", "Ki", "REAL", "0.0", "integral gain"),
                attr("PI", "T", "REAL", "0.02", "sample period (s)"),
            ],
        ),
        primitive(
            "Plan",
            "Trajectory planner: straight line from start to goal, trapezoidal profile.",
            [port("start", "ARRAY OF REAL"), port("goal", "ARRAY OF REAL")],
            plan_outputs,
            trajectory_attrs,
        ),
        primitive(
            "PlanBy",
            "Trajectory planner for a move by an increment: goal = start + delta.",
            [port("start", "ARRAY OF REAL"), port("delta", "ARRAY OF REAL")],
            [pd.model_copy() for pd in plan_outputs],
            [
                a.model_copy(update={"id": a.id.replace("Plan.", "PlanBy.")})
                for a in trajectory_attrs
            ],
        ),
        primitive(
            "SetPoint",
            "Set-point generator: the desired positions at time (k+1)·T along a planned "
            "trajectory; ends with `finished` once the goal has been held for `settle` "
            "seconds after the profile ended (an in-position dwell).",
            [
                port("origin", "ARRAY OF REAL"),
                port("target", "ARRAY OF REAL"),
                port("profile", "Profile"),
            ],
            [
                port("pos", "ARRAY OF REAL", "continuous", doc="desired positions"),
                port("k", "INTEGER", bidir=True, doc="set-point counter"),
            ],
            [
                attr("SetPoint", "T", "REAL", "0.02", "set-point period (s)"),
                attr("SetPoint", "settle", "REAL", "0.0", "goal held after the profile (s)"),
            ],
            events=["done", "finished"],
        ),
        primitive(
            "Centre",
            "Centring step of a grasp: move the wrist by `step` toward the finger that "
            "touches alone.",
            [port("left", "BOOLEAN"), port("right", "BOOLEAN")],
            [port("wrist", "REAL", bidir=True, doc="desired wrist position (m)")],
            [attr("Centre", "step", "REAL", "0.0002", "wrist step per execution (m)")],
        ),
        move("Move", relative=False),
        move("DMove", relative=True),
        grasp(),
        release(),
    ]
    channel = attr("channel", "channel", "INTEGER", None, "hardware channel")
    device_types = [
        DeviceTypeDecl(
            id="dt.PositionSensor",
            name="PositionSensor",
            doc="Absolute position sensor of one axis (hardware channel).",
            fields=[field("x", "REAL", "out", "measured position (m)")],
            attributes=[channel.model_copy(update={"id": "PositionSensor.attr.channel"})],
            implementation=PrimitiveImpl(symbol="std.PositionSensor"),
        ),
        DeviceTypeDecl(
            id="dt.Actuator",
            name="Actuator",
            doc="Actuator of one axis (hardware channel): force command.",
            fields=[field("u", "REAL", "in", "actuator command (N)")],
            attributes=[channel.model_copy(update={"id": "Actuator.attr.channel"})],
            implementation=PrimitiveImpl(symbol="std.Actuator"),
        ),
        DeviceTypeDecl(
            id="dt.LRSensor",
            name="LRSensor",
            doc="Two binary touch sensors, on the inner faces of the left and right finger.",
            fields=[
                field("left", "BOOLEAN", "out", "left finger touches"),
                field("right", "BOOLEAN", "out", "right finger touches"),
            ],
            attributes=[
                attr("LRSensor", "channel", "INTEGER", "0", "hardware channel of the pair")
            ],
            implementation=PrimitiveImpl(symbol="std.LRSensor"),
        ),
        servo(),
    ]
    for fn in functions:
        for pd in (*fn.inputs, *fn.outputs):
            pd.id = f"{fn.name}.{pd.id}"
    for dt in device_types:
        for fd in dt.fields:
            fd.id = f"{dt.name}.{fd.id}"
    for owner in (*functions, *device_types):
        impl = owner.implementation
        if isinstance(impl, CompositeImpl):
            for node in impl.dataflow.nodes:
                if isinstance(node, InstanceNode) and node.generic is not None:
                    for pd in (*node.generic.inputs, *(o.port for o in node.generic.outputs)):
                        pd.id = f"{node.id}.{pd.id}"
    return Document(
        kind="library",
        id="std",
        name="std",
        version=VERSION,
        doc="The Dualflow standard library.",
        types=[profile],
        functions=functions,
        device_types=device_types,
    )


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "blocks" / "stdlib" / "std.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(dumps(build()), encoding="utf-8")


if __name__ == "__main__":
    main()
