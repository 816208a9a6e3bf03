"""Checked operations of the expression language, exactly as the reference evaluator
(blocks._expr.evaluate) defines them: 32-bit INTEGER overflow is an error (never wraps),
DIV truncates toward zero and MOD has the dividend's sign (C99), division by zero is an
error (also for REAL), SQRT/LN outside their domain are errors, EXP overflows to +inf,
SIN/COS/TAN of an infinity give NaN. Each failure raises DFError with the error site
chosen by the code generator."""

from __future__ import annotations

import math
from heapq import heappop, heappush  # noqa: F401  (re-exported: the release heaps of program.py)

INT_MIN = -(2**31)
INT_MAX = 2**31 - 1


class DFError(Exception):
    """A run-time error at an error site (the site names the code and the element)."""

    __slots__ = ("site",)

    def __init__(self, site: int) -> None:
        super().__init__(site)
        self.site = site


def _i32(v: int, site: int) -> int:
    if INT_MIN <= v <= INT_MAX:
        return v
    raise DFError(site)


def _idiv(a: int, b: int, site: int) -> int:
    if b == 0:
        raise DFError(site)
    q = abs(a) // abs(b)
    q = q if (a < 0) == (b < 0) else -q
    if q > INT_MAX:
        raise DFError(site)
    return q


def _imod(a: int, b: int, site: int) -> int:
    if b == 0:
        raise DFError(site)
    q = abs(a) // abs(b)
    q = q if (a < 0) == (b < 0) else -q
    return a - b * q


def _rdiv(a: float, b: float, site: int) -> float:
    if b == 0.0:
        raise DFError(site)
    return a / b


def _sqrt(x: float, site: int) -> float:
    if x < 0.0:
        raise DFError(site)
    return math.sqrt(x)


def _ln(x: float, site: int) -> float:
    if x <= 0.0:
        raise DFError(site)
    return math.log(x)


def _exp(x: float) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def _sin(x: float) -> float:
    try:
        return math.sin(x)
    except ValueError:
        return math.nan


def _cos(x: float) -> float:
    try:
        return math.cos(x)
    except ValueError:
        return math.nan


def _tan(x: float) -> float:
    try:
        return math.tan(x)
    except ValueError:
        return math.nan


def _trunc(x: float, site: int) -> int:
    if not math.isfinite(x):
        raise DFError(site)
    v = math.trunc(x)
    if not INT_MIN <= v <= INT_MAX:
        raise DFError(site)
    return v


def _min(a, b):  # type: ignore[no-untyped-def]
    return b if b < a else a


def _max(a, b):  # type: ignore[no-untyped-def]
    return b if b > a else a


def _limit(x, lo, hi):  # type: ignore[no-untyped-def]
    m = lo if lo > x else x
    return hi if hi < m else m


def _ck(i: int, n: int, site: int) -> int:
    """An array index checked against 0..n-1."""
    if 0 <= i < n:
        return i
    raise DFError(site)


def _range(v, lo, hi, site):  # type: ignore[no-untyped-def]
    """A value stored into a subrange."""
    if lo <= v <= hi:
        return v
    raise DFError(site)
