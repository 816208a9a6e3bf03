"""E: expressions of the data-flow views (blocks/_check/_expressions.py)."""

from __future__ import annotations

from checkerlib import (
    attribute,
    context,
    generic_spec,
    instance,
    one,
    port,
    program,
    run,
    variable,
)

from blocks import Diagnostic
from blocks import types as ty
from blocks._check import _codes, _expressions
from blocks._check._expressions import ProblemKind
from blocks.expr import Symbol
from blocks.model import Document


def check(doc: Document) -> list[Diagnostic]:
    return run(_expressions, doc)


def expr_diagnostic(
    text: str,
    *,
    names: dict[str, ty.Type] | None = None,
    expected: ty.Type | None = None,
    codes: dict[ProblemKind, str] | None = None,
    element: str = "e1",
) -> Diagnostic | None:
    """What `blocks._check._expressions.expr_diagnostic` (the helper the checker modules
    share for every expression) says about `text`, with `names` as variables in scope.
    By default the codes are `X-syntax`, `X-type`, `X-result` (test-only codes)."""
    codes = codes or {"syntax": "X-syntax", "type": "X-type", "result": "X-result"}
    _codes.register("checkerlib", {c: ("error", f"test {k}") for k, c in codes.items()})
    symbols = {n: Symbol(kind="variable", type=t) for n, t in (names or {}).items()}
    return _expressions.expr_diagnostic(
        context(program()), codes, text, symbols.get, expected=expected, element=element
    )


def evaluator(doc: Document, *outputs: tuple[str, str, str], bidirectional: bool = False) -> None:
    """An expression evaluator `ev` with REAL inputs a, b and the given outputs
    (name, type, formula)."""
    spec = generic_spec(
        inputs=[port("ev.a", "a"), port("ev.b", "b")],
        outputs=[
            (port(f"ev.{name}", name, typ, bidirectional=bidirectional), formula)
            for name, typ, formula in outputs
        ],
    )
    instance(doc, "ev", "Eval", "Calc", generic=spec)


def test_a_small_correct_program_is_clean() -> None:
    doc = program()
    doc.attributes.append(attribute("a.gain", "gain", "REAL", "2.0"))
    evaluator(
        doc,
        ("y", "REAL", "a * gain + b"),
        ("z", "BOOLEAN", "(a > b) AND (NOW() > 1.0)"),
        ("n", "INTEGER", "TRUNC(LIMIT(a, 0.0, 10.0))"),
    )
    instance(doc, "s1", "Scale")
    assert check(doc) == []


def test_E001_evaluator_without_formulas() -> None:
    doc = program()
    instance(doc, "ev", "Eval", "Calc")
    d = one(check(doc), "E001")
    assert (d.ref.view, d.ref.element) == ("df", "ev")


def test_E002_formulas_on_a_function_that_is_not_generic() -> None:
    doc = program()
    instance(doc, "s1", "Scale", generic=generic_spec([port("s1.a", "a")]))
    d = one(check(doc), "E002")
    assert (d.ref.view, d.ref.element) == ("df", "s1")


def test_E003_formula_that_does_not_parse() -> None:
    doc = program()
    evaluator(doc, ("y", "REAL", "a +"))
    d = one(check(doc), "E003")
    assert (d.ref.element, d.ref.port) == ("ev", "y")
    assert d.ref.span is not None


def test_E004_formula_that_does_not_type_check() -> None:
    doc = program()
    variable(doc, "v1", "REAL", "level")
    evaluator(doc, ("y", "BOOLEAN", "a AND b"), ("w", "REAL", "level * a"))
    ds = [d for d in check(doc) if d.code == "E004"]
    # a formula sees the instance's inputs and the attributes only, not the view's data
    assert [(d.ref.element, d.ref.port) for d in ds] == [("ev", "y"), ("ev", "w")]
    assert ds[1].ref.span is not None


def test_E005_result_that_does_not_fit_the_output() -> None:
    doc = program()
    evaluator(doc, ("y", "REAL", "a > b"), ("n", "INTEGER", "1"), ("m", "INTEGER", "2.0"))
    ds = [d for d in check(doc) if d.code == "E005"]
    assert [(d.ref.element, d.ref.port) for d in ds] == [("ev", "y"), ("ev", "m")]


def test_E006_bidirectional_output_of_an_evaluator() -> None:
    doc = program()
    evaluator(doc, ("y", "REAL", "a + b"), bidirectional=True)
    d = one(check(doc), "E006")
    assert (d.ref.element, d.ref.port) == ("ev", "y")


def test_expr_diagnostic_for_other_modules() -> None:
    def code(text: str, expected: ty.Type | None = ty.BOOLEAN) -> str | None:
        d = expr_diagnostic(text, names={"x": ty.REAL}, expected=expected)
        return None if d is None else d.code

    assert code("x > 1.0") is None
    assert code("x >") == "X-syntax"
    assert code("y > 1.0") == "X-type"
    assert code("x") == "X-result"
    assert code("x", expected=None) is None
    d = expr_diagnostic("x AND TRUE", names={"x": ty.REAL}, element="b7")
    assert d is not None and (d.code, d.ref.element, d.ref.span) == ("X-type", "b7", (0, 1))
