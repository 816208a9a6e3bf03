"""What every IR of the code generator shares: scalar types and values as the generated
code holds them, source references, and the error type of the passes.

Values in every IR are *machine values*, the same in Python and C:

| language type | machine value | C type |
|---|---|---|
| REAL | float | double |
| INTEGER | int (32-bit range, checked) | int32_t |
| BOOLEAN | bool | bool (stdbool) |
| CHAR | int, the character code 0..255 | uint8_t |
| enumeration | int, the value's position | int32_t |
| STRING | str (at most `capacity` 8-bit characters) | char[capacity + 1] |

A subrange is its base with bounds; a store into a subrange-typed slot is checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from blocks import SourceRef
from blocks import types as ty

ScalarKind = Literal["REAL", "INTEGER", "BOOLEAN", "CHAR", "STRING", "ENUM"]

NEVER = 2**62  # a tick that never comes (wake-up tick of an idle thread)


class CodegenError(Exception):
    """A program the code generator cannot translate (it should have been rejected by
    the checker, or it uses something the generator does not support yet). Carries the
    diagram element it is about."""

    def __init__(self, message: str, ref: SourceRef | None = None) -> None:
        super().__init__(message if ref is None else f"{ref}: {message}")
        self.message = message
        self.ref = ref


@dataclass(frozen=True)
class Scalar:
    """The type of one scalar leaf (one slot)."""

    kind: ScalarKind
    name: str = ""  # the language type's name, for comments
    low: Any = None  # subrange bounds (machine values), None when unbounded
    high: Any = None
    values: tuple[str, ...] = ()  # enumeration values
    capacity: int = 0  # STRING capacity

    @property
    def checked(self) -> bool:
        return self.low is not None

    def describe(self) -> str:
        text = self.name or self.kind
        if self.checked:
            text += f"[{format_value(self, self.low)}..{format_value(self, self.high)}]"
        return text


def scalar_of(t: ty.Type) -> Scalar:
    """The scalar leaf type of a scalar language type."""
    name = t.name or ""
    low = high = None
    if isinstance(t, ty.RedefinedType):
        return _with_name(scalar_of(t.base), name)
    if isinstance(t, ty.SubrangeType):
        inner = scalar_of(t.base)
        low, high = machine_value(inner, t.low), machine_value(inner, t.high)
        return Scalar(inner.kind, name, low, high, inner.values, inner.capacity)
    if isinstance(t, ty.EnumType):
        return Scalar("ENUM", name, values=t.values)
    if isinstance(t, ty.ScalarType):
        if t.kind == "STRING":
            return Scalar("STRING", name, capacity=t.capacity or ty.STRING_CAPACITY)
        return Scalar(t.kind, name)  # type: ignore[arg-type]
    raise CodegenError(f"not a scalar type: {ty.format_type(t)}")


def _with_name(s: Scalar, name: str) -> Scalar:
    return Scalar(s.kind, name or s.name, s.low, s.high, s.values, s.capacity)


def leaves(t: ty.Type) -> list[tuple[tuple[str | int, ...], Scalar]]:
    """The scalar leaves of a (fixed) type in order, with their paths."""
    out: list[tuple[tuple[str | int, ...], Scalar]] = []
    for path in ty.leaf_paths(t):
        sub = ty.subpath_type(t, path)
        assert sub is not None
        out.append((tuple(path), scalar_of(sub)))
    return out


def leaf_span(t: ty.Type, path: tuple[str | int, ...]) -> tuple[int, int]:
    """(first leaf, number of leaves) of the part of `t` reached by `path`: the leaves
    of a sub-value are contiguous in leaf order."""
    paths = ty.leaf_paths(t)
    n = len(path)
    idx = [i for i, p in enumerate(paths) if tuple(p[:n]) == tuple(path)]
    if not idx:
        raise CodegenError(f"no element {path!r} in {ty.format_type(t)}")
    return idx[0], len(idx)


def machine_value(s: Scalar, v: Any) -> Any:
    """A reference value (as blocks._expr.evaluate gives it) as a machine value."""
    if s.kind == "REAL":
        return float(v)
    if s.kind == "INTEGER":
        return int(v)
    if s.kind == "BOOLEAN":
        return bool(v)
    if s.kind == "CHAR":
        return ord(v) if isinstance(v, str) else int(v)
    if s.kind == "ENUM":
        return s.values.index(v) if isinstance(v, str) else int(v)
    return str(v)


def leaf_values(t: ty.Type, value: Any) -> list[Any]:
    """A reference value of type `t` flattened to machine values in leaf order."""
    out = []
    for path, s in leaves(t):
        v = value
        for step in path:
            v = v[step]
        out.append(machine_value(s, v))
    return out


def format_value(s: Scalar, v: Any) -> str:
    """A machine value as the language writes it (for printers and comments)."""
    if s.kind == "REAL":
        if isinstance(v, float) and not math.isfinite(v):
            return repr(v)
        return ty.format_real(float(v))
    if s.kind == "BOOLEAN":
        return "TRUE" if v else "FALSE"
    if s.kind == "CHAR":
        return f"{int(v):o}C"
    if s.kind == "ENUM":
        return s.values[int(v)] if 0 <= int(v) < len(s.values) else str(v)
    if s.kind == "STRING":
        return repr(v)
    return str(v)


def ref_text(ref: SourceRef | None) -> str:
    return "-" if ref is None else str(ref)


def ref_dict(ref: SourceRef | None) -> dict[str, Any] | None:
    if ref is None:
        return None
    return {k: v for k, v in ref.model_dump().items() if v is not None}
