"""Timing (S): timer periods and phases (docs/language.md §8, docs/language.md §9.1).

A timer's period and phase are constant expressions (attributes and literals) of type
REAL, in seconds; the period is positive, the phase not negative, and both are whole
multiples of the base tick Δ (the attribute `tick`). In a function or device type the
timer may use the part's own attributes: it is checked with their defaults, and again for
every instance (or device) whose settings override an attribute the timer uses; a
failure then is reported on that instance.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

from .. import _expr as ex
from .. import _types as ty
from .._diagnostics import Diagnostic, Severity, SourceRef
from .._model import (
    CompositeImpl,
    DeviceNode,
    DeviceTypeDecl,
    Document,
    FunctionDecl,
    InstanceNode,
    SourceNode,
    TimerTrigger,
)
from .._workspace import Part
from ._context import AttrInfo, Context

CODES: dict[str, tuple[Severity, str]] = {
    "S001": ("error", "syntax error in a timer period or phase"),
    "S002": ("error", "timer period or phase is not a valid REAL expression"),
    "S003": ("error", "timer period or phase is not constant"),
    "S004": ("error", "timer period is not positive"),
    "S005": ("error", "timer phase is negative"),
    "S006": ("error", "timer period is not a whole multiple of the tick"),
    "S007": ("error", "timer phase is not a whole multiple of the tick"),
    "S008": ("error", "tick is not positive"),
}

Lookup = Callable[[str], "ex.Symbol | None"]


@dataclass(frozen=True)
class _Problem:
    code: str
    message: str
    span: tuple[int, int] | None = None


def check(ctx: Context) -> Iterator[Diagnostic]:
    reported: set[str] = set()
    for part in ctx.parts():
        attrs = ctx.attributes(part)
        tick, bad = _tick(ctx, attrs)
        if bad is not None and bad.ref.element not in reported:
            reported.add(bad.ref.element or "")
            yield bad
        for node in part.controlflow.nodes:
            if isinstance(node, SourceNode) and isinstance(node.trigger, TimerTrigger):
                for which, text in (("period", node.trigger.period), ("phase", node.trigger.phase)):
                    for p in _check_value(ctx, part, which, text, attrs, tick):
                        yield ctx.diag(
                            p.code,
                            p.message,
                            view=part.controlflow.id,
                            element=node.id,
                            port=which,
                            span=p.span,
                        )
        yield from _instances(ctx, part, tick)


def _tick(ctx: Context, attrs: dict[str, AttrInfo]) -> tuple[float | None, Diagnostic | None]:
    """Δ in a part: the value of `tick` there (None when unknown or not positive)."""
    info = attrs.get("tick")
    value = _number(info.value) if info is not None else None
    if info is None or value is None:
        return None, None  # the attributes checker reports a tick it cannot fold
    if value <= 0:
        return None, ctx.diag(
            "S008",
            f"the tick is {value:g} s: it must be a positive number of seconds (e.g. 0.001)",
            element=info.decl.id,
        )
    return value, None


def _number(v: object) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    return float(v)


def _attr_lookup(attrs: dict[str, AttrInfo], scope: Lookup | None = None) -> Lookup:
    """Names of a constant expression: the attributes (and, for better messages, the
    part's other names, which then fail as not constant)."""

    def lookup(name: str) -> ex.Symbol | None:
        a = attrs.get(name)
        if a is not None:
            if a.type is None:
                return None
            return ex.Symbol(kind="attribute", type=a.type, value=a.value)
        return scope(name) if scope is not None else None

    return lookup


def _check_value(
    ctx: Context,
    part: Part | None,
    which: str,
    text: str,
    attrs: dict[str, AttrInfo],
    tick: float | None,
) -> list[_Problem]:
    """Problems of one period or phase, evaluated with the given attribute values."""
    try:
        parsed = ex.parse_expr(text)
    except ex.ExprSyntaxError as exc:
        return [_Problem("S001", f"timer {which} '{text}': {exc.message}", exc.span)]
    scope = ctx.scope(part) if part is not None else None
    try:
        typed = ex.typecheck_expected(parsed, _attr_lookup(attrs, scope), ty.REAL)
    except ex.ExprError as exc:
        return [
            _Problem(
                "S002",
                f"timer {which} '{text}' must be a REAL number of seconds (e.g. 0.02): "
                f"{exc.message}",
                exc.span,
            )
        ]
    if not ex.is_constant(typed):
        return [
            _Problem(
                "S003",
                f"timer {which} '{text}' must be constant: use only attributes and "
                "literals (no variables, device fields or NOW())",
            )
        ]
    env: dict[str, ty.Value] = {}
    for name in ex.free_names(parsed):
        a = attrs.get(name)
        if a is None or a.value is None:
            return []  # not known here (e.g. set where the part is used)
        env[name] = a.value
    try:
        value = _number(ex.evaluate(typed, env))
    except (ex.ExprError, ArithmeticError, KeyError, ValueError, TypeError):
        return []  # the expression checker reports evaluation errors of constants
    if value is None:
        return []
    return _rules(which, text, value, tick)


def _rules(which: str, text: str, value: float, tick: float | None) -> list[_Problem]:
    shown = f"'{text}' = {value:g} s" if text.strip() != f"{value:g}" else f"{value:g} s"
    if which == "period" and value <= 0:
        return [_Problem("S004", f"the timer period {shown} must be positive")]
    if which == "phase" and value < 0:
        return [_Problem("S005", f"the timer phase {shown} must not be negative")]
    if tick is not None and not _multiple(value, tick):
        code = "S006" if which == "period" else "S007"
        below = round(value / tick) * tick
        return [
            _Problem(
                code,
                f"the timer {which} {shown} is not a whole multiple of the tick "
                f"({tick:g} s): use e.g. {max(below, tick if which == 'period' else 0.0):g}",
            )
        ]
    return []


def _multiple(value: float, tick: float) -> bool:
    k = round(value / tick)
    return abs(value - k * tick) <= 1e-9 * max(abs(value), tick)


def _instances(ctx: Context, part: Part, tick: float | None) -> Iterator[Diagnostic]:
    """Timers of composite functions and device types, with the settings of each
    instance that overrides an attribute they use."""
    for node in part.dataflow.nodes:
        if not isinstance(node, InstanceNode | DeviceNode) or not node.attributes:
            continue
        found: tuple[FunctionDecl | DeviceTypeDecl, Document] | None
        if isinstance(node, InstanceNode):
            found = ctx.function(node.function, part.document)
        else:
            found = ctx.device_type(node.device_type, part.document)
        if found is None:
            continue
        decl, owner = found
        impl = decl.implementation
        if not isinstance(impl, CompositeImpl):
            continue
        own = ctx.instance_attributes(part, node)
        attrs: dict[str, AttrInfo] = dict(ctx.attributes(None, owner))
        attrs.update(own)
        if "tick" in ctx.attributes(part):
            attrs["tick"] = ctx.attributes(part)["tick"]
        overridden = set(node.attributes) & set(own)
        for src in impl.controlflow.nodes:
            if not isinstance(src, SourceNode) or not isinstance(src.trigger, TimerTrigger):
                continue
            for which, text in (("period", src.trigger.period), ("phase", src.trigger.phase)):
                try:
                    names = set(ex.free_names(ex.parse_expr(text)))
                except ex.ExprError:
                    continue
                if not names & overridden:
                    continue
                for p in _check_value(ctx, None, which, text, attrs, tick):
                    if p.code in ("S001", "S002", "S003"):
                        continue  # reported at the timer itself
                    setting = ", ".join(
                        f"{n} = {node.attributes[n]}" for n in sorted(names & overridden)
                    )
                    yield ctx.diag(
                        p.code,
                        f"{node.name} ({setting}): {p.message}",
                        view=part.dataflow.id,
                        element=node.id,
                        related=[
                            SourceRef(document=owner.name, view=impl.controlflow.id, element=src.id)
                        ],
                    )
