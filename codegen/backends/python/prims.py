"""The Python bodies of the `std` primitive functions, pasted into the generated code.

Each body gets the instance's folded attributes (Python literals), its inputs as Python
expressions (one per leaf, read once when the execution starts), the names of the locals
it must set for its outputs (one per leaf) and for its event (the index into the
function's events), and the error sites it may raise. The C bodies follow the same
contract (docs/codegen.md, "Primitive bodies").
"""

from __future__ import annotations

from collections.abc import Callable

from ...ir.seq import Prim

Body = Callable[[Prim, dict[str, list[str]], Callable[[str], str]], list[str]]


def _attr(p: Prim, name: str) -> str:
    value, _sc = p.attrs[name]
    return repr(float(value)) if isinstance(value, float) else repr(value)


def pi(p: Prim, ins: dict[str, list[str]], tmp: Callable[[str], str]) -> list[str]:
    """u = Kp·e + I; I := I + Ki·T·e with e = desired - actual (I read at the start);
    u is held at u_min when below it, and then I integrates only an e > 0 (anti-windup)."""
    e, i0 = tmp("e"), tmp("i")
    (u,) = p.outputs["u"]
    (integ,) = p.outputs["integ"]
    lo = tmp("lo")
    return [
        f"{e} = {ins['desired'][0]} - {ins['actual'][0]}",
        f"{i0} = {ins['integ'][0]}",
        f"{lo} = {ins['u_min'][0]}",
        f"{u} = {_attr(p, 'Kp')} * {e} + {i0}",
        f"if {u} < {lo}:",
        f"    {u} = {lo}",  # held at the floor: no integration further down
        f"    {integ} = {i0} + {_attr(p, 'Ki')} * {_attr(p, 'T')} * {e} if {e} > 0.0 else {i0}",
        "else:",
        f"    {integ} = {i0} + {_attr(p, 'Ki')} * {_attr(p, 'T')} * {e}",
        f"{p.event} = 0",
    ]


def _plan(
    p: Prim, ins: dict[str, list[str]], tmp: Callable[[str], str], relative: bool
) -> list[str]:
    """Straight line from start to goal; trapezoidal speed profile with v_max, a_max
    (triangular when the distance is too short to reach v_max)."""
    n = p.length or len(ins["start"])
    s = [tmp(f"s{i}") for i in range(n)]
    g = [tmp(f"g{i}") for i in range(n)]
    length, vp, ta, tt = (tmp(x) for x in ("L", "vp", "ta", "tt"))
    vmax, amax = _attr(p, "v_max"), _attr(p, "a_max")
    out = [f"{s[i]} = {ins['start'][i]}" for i in range(n)]
    if relative:
        out += [f"{g[i]} = {s[i]} + {ins['delta'][i]}" for i in range(n)]
    else:
        out += [f"{g[i]} = {ins['goal'][i]}" for i in range(n)]
    squares = " + ".join(f"({g[i]} - {s[i]}) * ({g[i]} - {s[i]})" for i in range(n))
    out += [
        f"{length} = _sqrt({squares}, {p.sites['domain']})",
        f"if {length} > 0.0:",
        f"    if not ({vmax} > 0.0 and {amax} > 0.0):",
        f"        raise DFError({p.sites['domain']})",
        f"    {ta} = {vmax} / {amax}",
        f"    if {length} >= {vmax} * {ta}:",
        f"        {vp} = {vmax}",
        f"        {tt} = {length} / {vmax} + {ta}",
        "    else:",
        f"        {vp} = _sqrt({length} * {amax}, {p.sites['domain']})",
        f"        {ta} = {vp} / {amax}",
        f"        {tt} = 2.0 * {ta}",
        "else:",
        f"    {vp} = {ta} = {tt} = 0.0",
    ]
    origin, target, prof = p.outputs["origin"], p.outputs["target"], p.outputs["profile"]
    out += [f"{origin[i]} = {s[i]}" for i in range(n)]
    out += [f"{target[i]} = {g[i]}" for i in range(n)]
    out += [f"{prof[0]} = {length}", f"{prof[1]} = {vp}", f"{prof[2]} = {ta}", f"{prof[3]} = {tt}"]
    out += [f"{p.outputs['k'][0]} = 0", f"{p.event} = 0"]
    return out


def plan(p: Prim, ins: dict[str, list[str]], tmp: Callable[[str], str]) -> list[str]:
    return _plan(p, ins, tmp, relative=False)


def plan_by(p: Prim, ins: dict[str, list[str]], tmp: Callable[[str], str]) -> list[str]:
    return _plan(p, ins, tmp, relative=True)


def set_point(p: Prim, ins: dict[str, list[str]], tmp: Callable[[str], str]) -> list[str]:
    """The desired positions at t = (k+1)·T along the profile; once t reaches the
    profile's total time the positions are exactly the target, and the event is
    `finished` (1) once the target has been held `settle` seconds (an in-position dwell),
    `done` (0) before."""
    n = p.length or len(ins["origin"])
    k1, t, s, length, vp, ta, tt, a, r = (
        tmp(x) for x in ("k1", "t", "s", "L", "vp", "ta", "tt", "a", "r")
    )
    pos = p.outputs["pos"]
    prof = ins["profile"]
    out = [
        f"{k1} = _i32({ins['k'][0]} + 1, {p.sites['overflow']})",
        f"{t} = {k1} * {_attr(p, 'T')}",
        f"{length} = {prof[0]}",
        f"{vp} = {prof[1]}",
        f"{ta} = {prof[2]}",
        f"{tt} = {prof[3]}",
    ]
    o = [tmp(f"o{i}") for i in range(n)]
    g = [tmp(f"g{i}") for i in range(n)]
    out += [f"{o[i]} = {ins['origin'][i]}" for i in range(n)]
    out += [f"{g[i]} = {ins['target'][i]}" for i in range(n)]
    settle = _attr(p, "settle") if "settle" in p.attrs else "0.0"
    out += [
        f"if {t} >= {tt} or {length} <= 0.0:",
        *[f"    {pos[i]} = {g[i]}" for i in range(n)],
        f"    {p.event} = 1 if {t} >= {tt} + {settle} else 0  # the goal held `settle` s",
        "else:",
        f"    {a} = {vp} / {ta} if {ta} > 0.0 else 0.0",
        f"    if {t} < {ta}:",
        f"        {s} = 0.5 * {a} * {t} * {t}",
        f"    elif {t} <= {tt} - {ta}:",
        f"        {s} = 0.5 * {vp} * {ta} + {vp} * ({t} - {ta})",
        "    else:",
        f"        {r} = {tt} - {t}",
        f"        {s} = {length} - 0.5 * {a} * {r} * {r}",
        f"    {s} = {s} / {length}",
        *[f"    {pos[i]} = {o[i]} + ({g[i]} - {o[i]}) * {s}" for i in range(n)],
        f"    {p.event} = 0",
        f"{p.outputs['k'][0]} = {k1}",
    ]
    return out


def centre(p: Prim, ins: dict[str, list[str]], tmp: Callable[[str], str]) -> list[str]:
    """Move the wrist by `step` toward the finger that touches alone (left alone: toward
    lower x)."""
    w, left, right = tmp("w"), tmp("l"), tmp("r")
    step = _attr(p, "step")
    (out,) = p.outputs["wrist"]
    return [
        f"{left} = {ins['left'][0]}",
        f"{right} = {ins['right'][0]}",
        f"{w} = {ins['wrist'][0]}",
        f"if {left} and not {right}:",
        f"    {w} = {w} - {step}",
        f"elif {right} and not {left}:",
        f"    {w} = {w} + {step}",
        f"{out} = {w}",
        f"{p.event} = 0",
    ]


BODIES: dict[str, Body] = {
    "std.PI": pi,
    "std.Plan": plan,
    "std.PlanBy": plan_by,
    "std.SetPoint": set_point,
    "std.Centre": centre,
}
