"""The C bodies of the `std` primitive functions, pasted into the generated code.

The same contract as the Python bodies (codegen/backends/python/prims.py; docs/codegen.md,
"Primitive bodies"): a body gets the instance's folded attributes, its inputs as C
expressions (one per leaf, read when the execution starts), the C locals it must set for
its outputs (one per leaf) and for its event (the index into the function's events), and
the error sites it may raise. Every body does the very same floating-point operations in
the very same order as its Python twin, so both give the same bits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..._common import CodegenError
from ...ir.seq import Prim

Fail = Callable[[int, list[str], str], None]


@dataclass
class PrimCtx:
    p: Prim
    ins: dict[str, list[tuple[str, str]]]  # port -> (C expression, type code) per leaf
    outs: dict[str, list[str]]  # port -> C local per leaf
    event: str  # C local of the event index
    fn: Any  # the function being written (for temporaries)
    fail: Fail  # fail(site, out, indent): raise an error site
    slot: Callable[[int], str] | None = None  # a "param" slot's C lvalue (tunable lowering)

    def attr(self, name: str) -> str:
        """The attribute's folded value, or (tunable lowering, Prim.params) the read of its
        parameter's slot in the instance's state, which holds the same value unless the
        FMU set it before initialisation (docs/fmu.md, "Parameters")."""
        from ._emit import c_int, c_real

        got = self.p.params.get(name)
        if got is not None and self.slot is not None:
            return self.slot(got)
        value, _sc = self.p.attrs[name]
        if isinstance(value, bool):
            return "true" if value else "false"
        if isinstance(value, float):
            return c_real(value)
        if isinstance(value, int):
            return c_int(value)
        raise CodegenError(f"attribute {name} of {self.p.instance} is not a number")

    def real(self, port: str, i: int) -> str:
        from ._emit import CTYPE

        code, ty = self.ins[port][i]
        return code if ty == "d" else f"({CTYPE['d']}){code}"

    def tmp(self, ty: str) -> str:
        return self.fn.temp(ty)

    def site(self, code: str) -> int:
        return self.p.sites[code]


Body = Callable[[PrimCtx, list[str], str], None]


def pi(c: PrimCtx, out: list[str], ind: str) -> None:
    """u = Kp·e + I; I := I + Ki·T·e with e = desired - actual (I read at the start);
    u is held at u_min when below it, and then I integrates only an e > 0 (anti-windup)."""
    e, i0, lo = c.tmp("d"), c.tmp("d"), c.tmp("d")
    (u,) = c.outs["u"]
    (integ,) = c.outs["integ"]
    out += [
        f"{ind}{e} = {c.real('desired', 0)} - {c.real('actual', 0)};",
        f"{ind}{i0} = {c.real('integ', 0)};",
        f"{ind}{lo} = {c.real('u_min', 0)};",
        f"{ind}{u} = {c.attr('Kp')} * {e} + {i0};",
        f"{ind}if ({u} < {lo}) {{",
        f"{ind}    {u} = {lo};",
        f"{ind}    {integ} = {e} > 0.0 ? {i0} + {c.attr('Ki')} * {c.attr('T')} * {e} : {i0};",
        f"{ind}}} else {{",
        f"{ind}    {integ} = {i0} + {c.attr('Ki')} * {c.attr('T')} * {e};",
        f"{ind}}}",
        f"{ind}{c.event} = 0;",
    ]


def _plan(c: PrimCtx, out: list[str], ind: str, relative: bool) -> None:
    """Straight line from start to goal; trapezoidal speed profile with v_max, a_max
    (triangular when the distance is too short to reach v_max)."""
    p = c.p
    n = p.length or len(c.ins["start"])
    s = [c.tmp("d") for _ in range(n)]
    g = [c.tmp("d") for _ in range(n)]
    length, vp, ta, tt, sq = (c.tmp("d") for _ in range(5))
    vmax, amax = c.attr("v_max"), c.attr("a_max")
    dom = c.site("domain")
    out += [f"{ind}{s[i]} = {c.real('start', i)};" for i in range(n)]
    if relative:
        out += [f"{ind}{g[i]} = {s[i]} + {c.real('delta', i)};" for i in range(n)]
    else:
        out += [f"{ind}{g[i]} = {c.real('goal', i)};" for i in range(n)]
    squares = " + ".join(f"({g[i]} - {s[i]}) * ({g[i]} - {s[i]})" for i in range(n))
    out.append(f"{ind}if (!df_sqrt(&{length}, {squares}))")
    c.fail(dom, out, ind + "    ")
    out.append(f"{ind}if ({length} > 0.0) {{")
    out.append(f"{ind}    if (!({vmax} > 0.0 && {amax} > 0.0))")
    c.fail(dom, out, ind + "        ")
    out += [
        f"{ind}    {ta} = {vmax} / {amax};",
        f"{ind}    if ({length} >= {vmax} * {ta}) {{",
        f"{ind}        {vp} = {vmax};",
        f"{ind}        {tt} = {length} / {vmax} + {ta};",
        f"{ind}    }} else {{",
        f"{ind}        if (!df_sqrt(&{sq}, {length} * {amax}))",
    ]
    c.fail(dom, out, ind + "            ")
    out += [
        f"{ind}        {vp} = {sq};",
        f"{ind}        {ta} = {vp} / {amax};",
        f"{ind}        {tt} = 2.0 * {ta};",
        f"{ind}    }}",
        f"{ind}}} else {{",
        f"{ind}    {vp} = {ta} = {tt} = 0.0;",
        f"{ind}}}",
    ]
    origin, target, prof = c.outs["origin"], c.outs["target"], c.outs["profile"]
    out += [f"{ind}{origin[i]} = {s[i]};" for i in range(n)]
    out += [f"{ind}{target[i]} = {g[i]};" for i in range(n)]
    out += [
        f"{ind}{prof[0]} = {length};",
        f"{ind}{prof[1]} = {vp};",
        f"{ind}{prof[2]} = {ta};",
        f"{ind}{prof[3]} = {tt};",
        f"{ind}{c.outs['k'][0]} = 0;",
        f"{ind}{c.event} = 0;",
    ]


def plan(c: PrimCtx, out: list[str], ind: str) -> None:
    _plan(c, out, ind, relative=False)


def plan_by(c: PrimCtx, out: list[str], ind: str) -> None:
    _plan(c, out, ind, relative=True)


def set_point(c: PrimCtx, out: list[str], ind: str) -> None:
    """The desired positions at t = (k+1)·T along the profile; once t reaches the
    profile's total time the positions are exactly the target, and the event is
    `finished` (1) once the target has been held `settle` seconds (an in-position dwell),
    `done` (0) before."""
    p = c.p
    n = p.length or len(c.ins["origin"])
    k1 = c.tmp("i")
    t, s, length, vp, ta, tt, a, r = (c.tmp("d") for _ in range(8))
    o = [c.tmp("d") for _ in range(n)]
    g = [c.tmp("d") for _ in range(n)]
    pos = c.outs["pos"]
    settle = c.attr("settle") if "settle" in p.attrs else "0.0"
    kin, kty = c.ins["k"][0]
    kin = kin if kty == "i" else f"(int32_t){kin}"
    out.append(f"{ind}if (!df_add_i32(&{k1}, {kin}, 1))")
    c.fail(c.site("overflow"), out, ind + "    ")
    out += [
        f"{ind}{t} = (double){k1} * {c.attr('T')};",
        f"{ind}{length} = {c.real('profile', 0)};",
        f"{ind}{vp} = {c.real('profile', 1)};",
        f"{ind}{ta} = {c.real('profile', 2)};",
        f"{ind}{tt} = {c.real('profile', 3)};",
    ]
    out += [f"{ind}{o[i]} = {c.real('origin', i)};" for i in range(n)]
    out += [f"{ind}{g[i]} = {c.real('target', i)};" for i in range(n)]
    out += [
        f"{ind}if ({t} >= {tt} || {length} <= 0.0) {{",
        *[f"{ind}    {pos[i]} = {g[i]};" for i in range(n)],
        f"{ind}    {c.event} = {t} >= {tt} + {settle} ? 1 : 0; /* the goal held `settle` s */",
        f"{ind}}} else {{",
        f"{ind}    {a} = {ta} > 0.0 ? {vp} / {ta} : 0.0;",
        f"{ind}    if ({t} < {ta}) {{",
        f"{ind}        {s} = 0.5 * {a} * {t} * {t};",
        f"{ind}    }} else if ({t} <= {tt} - {ta}) {{",
        f"{ind}        {s} = 0.5 * {vp} * {ta} + {vp} * ({t} - {ta});",
        f"{ind}    }} else {{",
        f"{ind}        {r} = {tt} - {t};",
        f"{ind}        {s} = {length} - 0.5 * {a} * {r} * {r};",
        f"{ind}    }}",
        f"{ind}    {s} = {s} / {length};",
        *[f"{ind}    {pos[i]} = {o[i]} + ({g[i]} - {o[i]}) * {s};" for i in range(n)],
        f"{ind}    {c.event} = 0;",
        f"{ind}}}",
        f"{ind}{c.outs['k'][0]} = {k1};",
    ]


def centre(c: PrimCtx, out: list[str], ind: str) -> None:
    """Move the wrist by `step` toward the finger that touches alone (left alone: toward
    lower x)."""
    w = c.tmp("d")
    left, right = c.tmp("b"), c.tmp("b")
    step = c.attr("step")
    (wrist,) = c.outs["wrist"]
    out += [
        f"{ind}{left} = {c.ins['left'][0][0]};",
        f"{ind}{right} = {c.ins['right'][0][0]};",
        f"{ind}{w} = {c.real('wrist', 0)};",
        f"{ind}if ({left} && !{right}) {{",
        f"{ind}    {w} = {w} - {step};",
        f"{ind}}} else if ({right} && !{left}) {{",
        f"{ind}    {w} = {w} + {step};",
        f"{ind}}}",
        f"{ind}{wrist} = {w};",
        f"{ind}{c.event} = 0;",
    ]


BODIES: dict[str, Body] = {
    "std.PI": pi,
    "std.Plan": plan,
    "std.PlanBy": plan_by,
    "std.SetPoint": set_point,
    "std.Centre": centre,
}
