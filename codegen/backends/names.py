"""The identifiers of a function's params and locals in the generated code, the same in
every back end (docs/codegen.md §6, "identifiers").

The IR names a function's locals two ways: the lowering's own control locals (`r`, `e`,
`ev`, `q`, `c`) and, for a leaf of an instance's port, `<instance>.<port>.<leaf>`, made of
user names. Neither reaches the code as it is: each goes into a namespace of its own that
no name of the back end's language or runtime, and no other generated name, is in:

- the tick `k` (the IR's first param of every function) stays `k`, the name the back
  ends give the current tick;
- every other param is `a_<name>`, every local `v_<name>`, with each character outside
  `[A-Za-z0-9_]` as `_`; a name that would repeat one given before in the function gets
  `_` appended until it is new (`a_b.c.0` and `a.b_c.0` are `v_a_b_c_0` and `v_a_b_c_0_`).

No keyword, builtin or runtime helper of Python or C begins with `a_` or `v_`, and the
back ends' own identifiers (`S`, `P`, `pc`, temporaries `t3` and `_p2_e`, labels) do not
either, so a user name can neither shadow nor equal any of them.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

TICK = "k"

_NOT_IDENT = re.compile(r"[^A-Za-z0-9_]")


def ident(name: str) -> str:
    """`name` with every character outside `[A-Za-z0-9_]` as `_` (never empty)."""
    return _NOT_IDENT.sub("_", name) or "_"


def local_names(params: Iterable[str], locals_: Iterable[str]) -> dict[str, str]:
    """IR param or local → its identifier in the generated function (the module doc)."""
    out: dict[str, str] = {}
    used: set[str] = set()

    def give(name: str, prefix: str) -> None:
        c = TICK if prefix == "a_" and name == TICK else prefix + ident(name)
        while c in used:
            c += "_"
        used.add(c)
        out[name] = c

    for p in params:
        give(p, "a_")
    for name in locals_:
        if name not in out:
            give(name, "v_")
    return out
