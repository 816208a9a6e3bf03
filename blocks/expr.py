"""The expression language, public (defined in `_expr.py`; docs/expressions.md): the
syntax tree (`Expr` is the union of its nodes), the typed expression the type checker
returns, the symbols it looks names up as, its errors, and the reference evaluator.

    from blocks import expr as ex
    te = ex.typecheck("x * 2.0", lambda n: ex.Symbol("variable", ty.REAL) if n == "x" else None)
    ex.evaluate(te, {"x": 1.5})   # 3.0

The evaluator is the reference semantics the generated code is tested against.
"""

from ._expr import (
    Binary,
    Call,
    Expr,
    ExprError,
    ExprRuntimeError,
    ExprSyntaxError,
    ExprTypeError,
    Field,
    Index,
    Literal,
    Name,
    Now,
    Symbol,
    TypedExpr,
    Unary,
    evaluate,
    format_expr,
    free_names,
    parse_expr,
    typecheck,
    typecheck_expected,
)

__all__ = [
    "Binary",
    "Call",
    "Expr",
    "ExprError",
    "ExprRuntimeError",
    "ExprSyntaxError",
    "ExprTypeError",
    "Field",
    "Index",
    "Literal",
    "Name",
    "Now",
    "Symbol",
    "TypedExpr",
    "Unary",
    "evaluate",
    "format_expr",
    "free_names",
    "parse_expr",
    "typecheck",
    "typecheck_expected",
]
