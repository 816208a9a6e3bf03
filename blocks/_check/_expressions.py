"""E — expressions of the data-flow views (docs/language.md §7,
docs/expressions.md): the formulas of the
expression evaluator (a generic function whose ports and formulas are given per
instance).

A formula sees the instance's inputs and the attributes in scope, nothing else (a
function is side-effect free); its result must fit its output port. Control-flow
expressions (case, wait, interrupt, external events, timer periods) are checked by the
control-flow module with its own codes; `analyse_expr` and `expr_diagnostic` are shared
with it so that every expression is judged the same way.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal

from .. import _expr as ex
from .. import _types as ty
from .._diagnostics import Diagnostic
from .._diagnostics import Severity as _Severity
from .._model import InstanceNode
from .._workspace import Part
from ._context import Context
from ._decls import resolve_type

CODES: dict[str, tuple[_Severity, str]] = {
    "E001": ("error", "expression evaluator without formulas"),
    "E002": ("error", "formulas on a function that is not generic"),
    "E003": ("error", "formula does not parse"),
    "E004": ("error", "formula does not type-check"),
    "E005": ("error", "formula result does not fit its output"),
    "E006": ("error", "bidirectional output of an expression evaluator"),
}

ProblemKind = Literal["syntax", "type", "result"]

# What a name a formula cannot see is, in the part around it.
_KINDS = {
    "variable": "a variable of this view",
    "device": "a device of this view",
    "input": "an input port of this part",
    "output": "an output port of this part",
    "field": "a field of this device type",
}


@dataclass(frozen=True)
class ExprProblem:
    """Why an expression is wrong: it does not parse (`syntax`), does not type-check
    (`type`), or its result does not fit the type expected where it is used (`result`).
    `span` is a character range of the expression text."""

    kind: ProblemKind
    message: str
    span: tuple[int, int]


@dataclass(frozen=True)
class ExprResult:
    """A parsed and type-checked expression, or the problem that stopped it."""

    typed: ex.TypedExpr | None
    problem: ExprProblem | None


def analyse_expr(text: str, lookup: ex.Lookup, expected: ty.Type | None = None) -> ExprResult:
    """Parse and type-check `text` with `lookup`; with `expected`, also require a result
    compatible with it (a known constant must fit it too, e.g. a subrange)."""
    try:
        parsed = ex.parse_expr(text)
    except ex.ExprSyntaxError as err:
        return ExprResult(None, ExprProblem("syntax", err.message, _span(err.span, text)))
    try:
        typed = ex.typecheck(parsed, lookup)
    except ex.ExprError as err:
        return ExprResult(None, ExprProblem("type", err.message, _span(err.span, text)))
    if expected is not None:
        try:
            typed = ex.expect(typed, expected)  # the same tree: not type-checked again
        except ex.ExprError as err:
            return ExprResult(typed, ExprProblem("result", err.message, _span(err.span, text)))
    return ExprResult(typed, None)


def expr_diagnostic(
    ctx: Context,
    codes: dict[ProblemKind, str],
    text: str,
    lookup: ex.Lookup,
    *,
    expected: ty.Type | None = None,
    what: str = "expression",
    view: str | None = None,
    element: str | None = None,
    port: str | None = None,
) -> Diagnostic | None:
    """One diagnostic for a bad expression, with the caller's code for each kind of
    problem (`{"syntax": "F101", "type": "F102", "result": "F103"}`), or None if it is
    fine. `what` starts the message ("condition of branch 'b1'")."""
    problem = analyse_expr(text, lookup, expected).problem
    if problem is None:
        return None
    return ctx.diag(
        codes[problem.kind],
        f"{what}: {problem.message}",
        view=view,
        element=element,
        port=port,
        span=problem.span,
    )


def _span(span: tuple[int, int], text: str) -> tuple[int, int]:
    """A non-empty range inside the text where possible (an error at the end of the
    text points at its last character)."""
    start, end = span
    if end <= start:
        if start >= len(text) and text:
            return (len(text) - 1, len(text))
        return (start, min(start + 1, len(text)) if text else start)
    return span


def check(ctx: Context) -> Iterator[Diagnostic]:
    for part in ctx.parts():
        for node in part.dataflow.nodes:
            if isinstance(node, InstanceNode):
                yield from _instance(ctx, part, node)


def _instance(ctx: Context, part: Part, node: InstanceNode) -> Iterator[Diagnostic]:
    view = part.dataflow.id
    found = ctx.function(node.function, part.document)
    if found is None:
        return  # an unknown function is reported with the declarations (R)
    fn, _owner = found
    if fn.generic and node.generic is None:
        yield ctx.diag(
            "E001",
            f"'{node.name}' is an expression evaluator ({node.function}) but has no "
            "inputs, outputs and formulas",
            view=view,
            element=node.id,
        )
        return
    if not fn.generic:
        if node.generic is not None:
            yield ctx.diag(
                "E002",
                f"'{node.name}' gives formulas, but {node.function} is not an expression "
                "evaluator: its ports and behaviour are fixed by its declaration",
                view=view,
                element=node.id,
            )
        return
    assert node.generic is not None
    tenv = ctx.types(part.document)
    inputs: dict[str, ty.Type] = {}
    for p in node.generic.inputs:
        t = _known(resolve_type(tenv, p.type))
        if t is not None:
            inputs.setdefault(p.name, t)
    lookup = ctx.scope(part, inputs_only=inputs)
    for out in node.generic.outputs:
        p = out.port
        if p.bidirectional:
            yield ctx.diag(
                "E006",
                f"output '{p.name}' of '{node.name}' is bidirectional, but a formula "
                "computes its value from the inputs alone: make it a plain output",
                view=view,
                element=node.id,
                port=p.name,
            )
        prefix = f"formula of output '{p.name}' of '{node.name}'"
        result = analyse_expr(out.formula, lookup, _known(resolve_type(tenv, p.type)))
        problem = result.problem
        if problem is None:
            continue
        outside = _outside_name(out.formula, lookup, ctx.scope(part))
        if problem.kind != "syntax" and outside is not None:
            name, kind = outside
            yield ctx.diag(
                "E004",
                f"{prefix}: '{name}' is {_KINDS.get(kind, 'not visible here')}, but a "
                f"formula sees only the inputs of '{node.name}' and the attributes: add "
                f"an input and connect {name} to it",
                view=view,
                element=node.id,
                port=p.name,
                span=(0, len(out.formula)),
            )
            continue
        code = {"syntax": "E003", "type": "E004", "result": "E005"}[problem.kind]
        yield ctx.diag(
            code,
            f"{prefix}: {problem.message}",
            view=view,
            element=node.id,
            port=p.name,
            span=problem.span,
        )


def _known(t: ty.Type | str) -> ty.Type | None:
    return None if isinstance(t, str) else t


def _outside_name(text: str, lookup: ex.Lookup, wider: ex.Lookup) -> tuple[str, str] | None:
    """The first name of `text` that a formula cannot see but the part can (a variable,
    a device, an interface port), with its kind."""
    try:
        names = ex.free_names(ex.parse_expr(text))
    except ex.ExprError:
        return None
    for name in names:
        if lookup(name) is None:
            sym = wider(name)
            if sym is not None:
                return name, sym.kind
    return None
