"""The C body of a call of an imported C function (codegen/backends/cfun.py): the
arguments as block-local arrays, the call of the renamed function (declared in
csrc/dfc_decls.h), the outputs read back, the status and NaN checks. The same steps as
the Python body (codegen/backends/python/cprims.py)."""

from __future__ import annotations

from ..cfun import Used, call
from ._prims import PrimCtx


def body(c: PrimCtx, out: list[str], ind: str, u: Used) -> None:
    p = c.p
    named = type(p)(**{**p.__dict__, "outputs": c.outs})
    cl = call(named, u, lambda k: f"dfc_a{k}")
    inner = ind + "    "
    out.append(f"{ind}{{")
    out += [f"{inner}{ctype} {name}[{count}];" for name, ctype, count in cl.arrays]
    out += [f"{inner}{target} = {c.ins[port][int(i)][0]};" for target, port, i in cl.stores]
    expr = f"{cl.function}({', '.join(cl.args)})"
    if cl.status is not None:
        out.append(f"{inner}int dfc_r = {expr};")
        out.append(f"{inner}if (dfc_r == 0) {{")
        out.append(f"{inner}    {c.event} = 0;")
        for k, (code, _ev) in enumerate(cl.status, start=1):
            out.append(f"{inner}}} else if (dfc_r == {code}) {{")
            out.append(f"{inner}    {c.event} = {k};")
        out.append(f"{inner}}} else")
        c.fail(p.site, out, inner + "    ")
    else:
        if cl.ret_local is not None:
            out.append(f"{inner}{cl.ret_local} = {expr};")
        else:
            out.append(f"{inner}{expr};")
        out.append(f"{inner}{c.event} = 0;")
    for local, acc, _base in cl.reads:
        out.append(f"{inner}{local} = {acc};")
    reals = [local for local, _a, base in cl.reads if base == "double"]
    if cl.ret_local is not None and cl.ret_base == "double":
        reals.append(cl.ret_local)
    for local in reals:
        out.append(f"{inner}if (isnan({local}))")
        c.fail(p.sites["domain"], out, inner + "    ")
    out.append(f"{ind}}}")
