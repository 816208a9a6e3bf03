"""The Python body of a call of an imported C function (codegen/backends/cfun.py): the
arguments as cffi arrays, the call into the shared library built from the same object
as the C back end's, the outputs read back, the status and NaN checks."""

from __future__ import annotations

from collections.abc import Callable

from ...ir.seq import Prim
from ..cfun import Used, call


def body(p: Prim, ins: dict[str, list[str]], tmp: Callable[[str], str], u: Used) -> list[str]:
    c = call(p, u, lambda k: tmp(f"a{k}"))
    out = [f"{name} = _cffi.new('{ctype}[{count}]')" for name, ctype, count in c.arrays]
    out += [f"{target} = {ins[port][int(i)]}" for target, port, i in c.stores]
    expr = f"_CFL.{c.function}({', '.join(c.args)})"
    r = tmp("r")
    if c.status is not None:
        out.append(f"{r} = {expr}")
    elif c.ret_local is not None:
        out.append(f"{c.ret_local} = {expr}")
    else:
        out.append(expr)
    if c.status is not None:
        out.append(f"if {r} == 0:")
        out.append(f"    {p.event} = 0")
        for k, (code, _ev) in enumerate(c.status, start=1):
            out.append(f"elif {r} == {code}:")
            out.append(f"    {p.event} = {k}")
        out.append("else:")
        out.append(f"    raise DFError({p.site})")
    else:
        out.append(f"{p.event} = 0")
    for local, acc, _base in c.reads:
        out.append(f"{local} = {acc}")
    reals = [local for local, _a, base in c.reads if base == "double"]
    if c.ret_local is not None and c.ret_base == "double":
        reals.append(c.ret_local)
    for local in reals:
        out.append(f"if {local} != {local}:  # NaN")
        out.append(f"    raise DFError({p.sites['domain']})")
    return out
