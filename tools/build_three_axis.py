"""Build the benchmark program ThreeAxisServo through editing operations only.

    python tools/build_three_axis.py [OUT]            (default: examples/three_axis_servo.json)
    python tools/build_three_axis.py --axes 100 OUT   (a 100-axis variant, not committed)

N `std.Servo` devices (axis k on machine channel k mod 3: the machine has three axes, x,
y and fingers, so with more than three Servos several controllers share a channel; they
get the same set point, so they command the same force) and one expression evaluator
`Ramp`, run every 20 ms by a timer, writing `pos_k := LIMIT(x0_k + rate_k * NOW(), 0.0, top_k)`
to each axis. The control flow: a timer source drives `Ramp`; `start → wait NOW() >= END
→ terminal done` ends the program (the devices then finish: every Servo sets its
actuator to 0). Used by bench/servo_loop.py with examples/scenarios/three_axis_10s.json.
The output is deterministic.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from blocks import Document, dumps  # noqa: E402
from blocks.build import Editing  # noqa: E402

NAME = "ThreeAxisServo"
DOC = "Benchmark: Servo axes following ramp set points, updated every 20 ms (bench/servo_loop.py)."
# Per machine channel (x, y, fingers): the machine's initial position (m), the ramp rate
# (m/s) and the set point's upper limit (m), inside the end stops.
STARTS = (0.10, 0.05, 0.02)
RATES = (0.01, 0.01, 0.002)
TOPS = (0.35, 0.25, 0.07)
PERIOD = "0.02"  # the set points' update period (s)
END = 9.99  # s: the program ends (scenario: 10 s simulated)


def channel_of(k: int) -> int:
    return k % 3


def formula(k: int) -> str:
    c = channel_of(k)
    return f"LIMIT({STARTS[c]!r} + {RATES[c]!r} * NOW(), 0.0, {TOPS[c]!r})"


FILTERED = "ThreeAxisFiltered"
FILTERED_DOC = (
    "ThreeAxisServo with its ramp set points smoothed on their way to the Servos by an "
    "imported C function, filters.sp_filter (examples/libraries/filters.json: a critically "
    "damped second-order filter), its state in the variables y and v."
)


def build(axes: int = 3, filtered: bool = False) -> Document:
    """`filtered`: the variant ThreeAxisFiltered, the ramps through `filters.sp_filter`
    (docs/language.md §13) in the same action, every 20 ms."""
    name = FILTERED if filtered else NAME if axes == 3 else f"Servo{axes}Axes"
    b = Editing(name, FILTERED_DOC if filtered else DOC)
    df, cf = b.df, b.cf
    b.gesture({"op": "add_import", "library": "std", "version": "1.0"})
    if filtered:
        b.gesture({"op": "add_import", "library": "filters", "version": "1.0"})
    devices = []
    for k in range(axes):
        (dev,) = b.gesture(
            {
                "op": "add_device",
                "view": df,
                "device_type": "std.Servo",
                "name": f"axis{k}",
                "attributes": {"channel": str(channel_of(k))},
            }
        )
        devices.append(dev)
    outputs = [
        {
            "port": {"id": f"Ramp.port.p{k}", "name": f"p{k}", "type": "REAL"},
            "formula": formula(k),
        }
        for k in range(axes)
    ]
    ramp = b.gesture(
        {
            "op": "add_instance",
            "view": df,
            "function": "std.Expr",
            "name": "Ramp",
            "generic": {"inputs": [], "outputs": outputs},
        }
    )[0]
    filt = None
    if filtered:
        filt = b.gesture(
            {
                "op": "add_instance",
                "view": df,
                "function": "filters.sp_filter",
                "name": "Filter",
                "array_length": axes,
            }
        )[0]  # the instance, then its action
        for var, initial in (
            ("y", [STARTS[channel_of(k)] for k in range(axes)]),
            ("v", [0.0] * axes),
        ):
            node = b.gesture(
                {
                    "op": "add_variable",
                    "view": df,
                    "type": f"ARRAY {axes} OF REAL",
                    "name": var,
                    "initial": initial,
                }
            )[0]
            b.gesture(
                {
                    "op": "connect",
                    "view": df,
                    "source": {"node": filt, "path": [var]},
                    "sinks": [{"node": node, "path": []}],
                }
            )
    for k, dev in enumerate(devices):
        if filt is None:
            b.gesture(
                {
                    "op": "connect",
                    "view": df,
                    "source": {"node": ramp, "path": [f"p{k}"]},
                    "sinks": [{"node": dev, "path": ["pos"]}],
                }
            )
            continue
        for source, sink in (
            ((ramp, [f"p{k}"]), (filt, ["u", k])),
            ((filt, ["out", k]), (dev, ["pos"])),
        ):
            b.gesture(
                {
                    "op": "connect",
                    "view": df,
                    "source": {"node": source[0], "path": source[1]},
                    "sinks": [{"node": sink[0], "path": sink[1]}],
                }
            )
    action = b.action_of(ramp)
    # The action was joined into the flow from start: take it out, drive it by a timer.
    assert b.doc.body is not None
    for conn in list(b.doc.body.controlflow.connections):
        b.gesture({"op": "disconnect_flow", "view": cf, "connection": conn.id})
    (timer,) = b.gesture(
        {
            "op": "add_flow_node",
            "view": cf,
            "node": {"kind": "source", "trigger": {"kind": "timer", "period": PERIOD}},
        }
    )
    wait = b.gesture(
        {
            "op": "add_flow_node",
            "view": cf,
            "node": {"kind": "wait", "conditions": [{"condition": f"NOW() >= {END!r}"}]},
        }
    )[0]
    (done,) = b.gesture(
        {"op": "add_flow_node", "view": cf, "node": {"kind": "terminal", "event": "done"}}
    )
    (wait_port,) = (c.id for c in b.flow_node(wait).conditions)
    for source, port, target in (
        (timer, "event", action),
        (b.start, "out", wait),
        (wait, wait_port, done),
    ):
        b.gesture(
            {
                "op": "connect_flow",
                "view": cf,
                "source": {"node": source, "port": port},
                "target": target,
            }
        )
    return b.doc


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?", type=Path, default=None)
    ap.add_argument("--axes", type=int, default=3)
    ap.add_argument(
        "--filtered", action="store_true", help="the variant ThreeAxisFiltered (C filter)"
    )
    args = ap.parse_args(argv)
    if args.out is None:
        if args.axes != 3:
            ap.error("give the output path of a variant with --axes")
        stem = "three_axis_filtered" if args.filtered else "three_axis_servo"
        args.out = ROOT / "examples" / f"{stem}.json"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(dumps(build(args.axes, args.filtered)), encoding="utf-8")


if __name__ == "__main__":
    main()
