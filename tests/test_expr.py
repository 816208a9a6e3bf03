"""Expressions: parsing with positions, type rules, the reference evaluator, printing."""

from __future__ import annotations

import contextlib
import functools
import math
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blocks._expr import (
    FUNCTIONS,
    MAX_DEPTH,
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
    is_constant,
    parse_expr,
    typecheck,
    typecheck_expected,
    uses_now,
)
from blocks.types import (
    BOOLEAN,
    CHAR,
    INT_MAX,
    INT_MIN,
    INTEGER,
    REAL,
    STRING,
    ArrayType,
    EnumType,
    FieldSpec,
    RecordType,
    SubrangeType,
    Type,
    Value,
    base_of,
    redefine,
)

MODE = EnumType("Mode", ("Idle", "Run", "Stop"))
POSE = RecordType("Pose", (FieldSpec("x", REAL), FieldSpec("y", REAL)))
PERCENT = SubrangeType("Percent", INTEGER, 0, 100)
SPEED = redefine(REAL, "Speed", 1.0)
VEC3 = ArrayType(None, 3, REAL)
INTS = ArrayType(None, 3, INTEGER)
POSES = ArrayType(None, 2, POSE)
OPEN = ArrayType(None, None, REAL)

SYMBOLS: dict[str, Symbol] = {
    "i": Symbol("input", INTEGER),
    "j": Symbol("variable", INTEGER),
    "x": Symbol("input", REAL),
    "y": Symbol("variable", REAL),
    "b": Symbol("input", BOOLEAN),
    "done": Symbol("variable", BOOLEAN),
    "c": Symbol("input", CHAR),
    "s": Symbol("input", STRING),
    "t": Symbol("input", STRING),
    "p": Symbol("input", POSE),
    "v": Symbol("input", VEC3),
    "n": Symbol("input", INTS),
    "ps": Symbol("input", POSES),
    "w": Symbol("input", OPEN),
    "m": Symbol("variable", MODE),
    "pct": Symbol("input", PERCENT),
    "spd": Symbol("input", SPEED),
    "Idle": Symbol("constant", MODE, "Idle"),
    "Run": Symbol("constant", MODE, "Run"),
    "Stop": Symbol("constant", MODE, "Stop"),
    "k": Symbol("attribute", INTEGER, 3),
    "gain": Symbol("attribute", REAL, 2),  # JSON wrote 2.0 as 2
    "limit": Symbol("attribute", REAL),  # value not known at check time
    "home": Symbol("attribute", POSE, {"x": 1.0, "y": 2.0}),
    "xAxis": Symbol("device", RecordType("Servo", (FieldSpec("pos", REAL),))),
}

ENV: dict[str, Value] = {
    "i": 7,
    "j": -2,
    "x": 0.5,
    "y": -1.5,
    "b": True,
    "done": False,
    "c": "q",
    "s": "abc",
    "t": "abd",
    "p": {"x": 3.0, "y": 4.0},
    "v": [1.0, 2.0, 3.0],
    "n": [10, 20, 30],
    "ps": [{"x": 1.0, "y": 1.0}, {"x": 2.0, "y": 2.0}],
    "w": [5.0, 6.0],
    "m": "Run",
    "pct": 50,
    "spd": 2.0,
    "limit": 10.0,
    "xAxis": {"pos": 1},  # a REAL that JSON wrote as an int
}


def check(text: str) -> TypedExpr:
    return typecheck(parse_expr(text), SYMBOLS.get)


def run(text: str, now: float = 0.0, **env: Value) -> Value:
    return evaluate(check(text), {**ENV, **env}, now)


def parens(e: Expr) -> str:
    """Fully parenthesised form, to see how the parser grouped things."""
    if isinstance(e, Binary):
        return f"({parens(e.left)} {e.op} {parens(e.right)})"
    if isinstance(e, Unary):
        return f"({e.op} {parens(e.operand)})"
    if isinstance(e, Field):
        return f"{parens(e.obj)}.{e.field}"
    if isinstance(e, Index):
        return f"{parens(e.obj)}[{parens(e.index)}]"
    if isinstance(e, Call):
        return f"{e.func}({', '.join(parens(a) for a in e.args)})"
    return format_expr(e)


# --------------------------------------------------------------------------- literals


@pytest.mark.parametrize(
    ("text", "value", "t"),
    [
        ("42", 42, INTEGER),
        ("007", 7, INTEGER),
        (str(INT_MAX), INT_MAX, INTEGER),
        ("0.5", 0.5, REAL),
        ("1.0E-3", 0.001, REAL),
        ("1.5E+2", 150.0, REAL),
        ("2.", 2.0, REAL),
        ("2.E3", 2000.0, REAL),
        ("TRUE", True, BOOLEAN),
        ("FALSE", False, BOOLEAN),
        ('"it\'s"', "it's", STRING),
        ("'say \"hi\"'", 'say "hi"', STRING),
        ('""', "", STRING),
        ("101C", "A", CHAR),
        ("0C", "\0", CHAR),
        ("377C", "\xff", CHAR),
    ],
)
def test_literals(text: str, value: Value, t: Type) -> None:
    e = parse_expr(text)
    assert e == Literal(value, t)
    assert type(e.value) is type(value)  # type: ignore[union-attr]
    assert e.span == (0, len(text))


def test_names_fields_indexing_calls_now() -> None:
    assert parse_expr("speed_1") == Name("speed_1")
    assert parse_expr("a.b.c") == Field(Field(Name("a"), "b"), "c")
    assert parse_expr("a[i + 1]") == Index(Name("a"), Binary("+", Name("i"), Literal(1, INTEGER)))
    assert parse_expr("ps[0].x") == Field(Index(Name("ps"), Literal(0, INTEGER)), "x")
    assert parse_expr("NOW()") == Now()
    assert parse_expr("MIN(a, b)") == Call("MIN", (Name("a"), Name("b")))
    assert parse_expr("(p).x") == Field(Name("p"), "x")
    assert parse_expr("NOW") == Name("NOW")  # only NOW() is the function


@pytest.mark.parametrize(
    ("text", "grouped"),
    [
        ("a + b * c", "(a + (b * c))"),
        ("a * b + c", "((a * b) + c)"),
        ("a - b - c", "((a - b) - c)"),
        ("a / b / c", "((a / b) / c)"),
        ("a DIV b MOD c", "((a DIV b) MOD c)"),
        ("a OR b AND c", "(a OR (b AND c))"),
        ("a AND b OR c AND d", "((a AND b) OR (c AND d))"),
        ("NOT a AND b", "((NOT a) AND b)"),
        ("NOT a = b", "((NOT a) = b)"),
        ("-a * b", "((- a) * b)"),
        ("a * -b", "(a * (- b))"),
        ("- - a", "(- (- a))"),
        ("-a.b[1]", "(- a.b[1])"),
        ("a = b + c", "(a = (b + c))"),
        ("a + b < c * d", "((a + b) < (c * d))"),
        ("a < b OR c", "(a < (b OR c))"),  # Modula-2: OR binds tighter than '<'
        ("(a < b) OR (c < d)", "((a < b) OR (c < d))"),
        ("a & b", "(a AND b)"),
        ("~a", "(NOT a)"),
        ("a <> b", "(a # b)"),
        ("a # b", "(a # b)"),
        ("a <= b", "(a <= b)"),
        ("a >= b", "(a >= b)"),
        ("+a - b", "((+ a) - b)"),
    ],
)
def test_precedence(text: str, grouped: str) -> None:
    assert parens(parse_expr(text)) == grouped


def test_spans_are_character_offsets() -> None:
    e = parse_expr("(a + b) * MIN(c, 2)")
    assert isinstance(e, Binary)
    assert e.span == (0, 19)
    assert e.left.span == (0, 7)  # includes the parentheses
    assert isinstance(e.left, Binary) and e.left.right.span == (5, 6)
    assert e.right.span == (10, 19)
    f = parse_expr("  -p.x")
    assert f.span == (2, 6) and isinstance(f, Unary) and f.operand.span == (3, 6)


@pytest.mark.parametrize(
    ("text", "pos", "message"),
    [
        ("", 0, "empty expression"),
        ("   ", 0, "empty expression"),
        ("(1 + 2", 6, "expected ')' at column 7"),
        ("a +", 3, "expected an operand at column 4"),
        ("a + )", 4, "expected an operand, found ')' at column 5"),
        ("a b", 2, "unexpected 'b' at column 3"),
        ("a and b", 2, "unexpected 'and' at column 3 (keywords and functions are upper case: AND)"),
        ("a < b < c", 6, "comparisons cannot be chained at column 7"),
        ("x > 0.0 AND y > 0.0", 14, "AND and OR bind tighter than comparisons"),
        ("a[1", 3, "expected ']' at column 4"),
        ("a.", 2, "expected a field name after '.' at column 3"),
        ("a.DIV", 2, "expected a field name after '.', found 'DIV'"),
        ("MIN(1, 2", 8, "expected ',' or ')' at column 9"),
        ("MIN(1,)", 6, "expected an operand, found ')'"),
        ("FOO(1)", 0, "unknown function 'FOO' at column 1 (functions: ABS(), SQRT()"),
        ("sqrt(x)", 0, "unknown function 'sqrt' at column 1; did you mean SQRT?"),
        ("NOW(1)", 0, "NOW() takes no arguments"),
        ('"abc', 0, "unterminated string"),
        ("'a\nb'", 0, "unterminated string"),
        ("1e3", 0, "invalid number '1e3' at column 1 (a REAL needs a '.' and an upper-case E"),
        ("1.0e3", 0, "invalid number '1.0e3'"),
        ("1.0E", 4, "expected digits after E"),
        ("12abc", 0, "invalid number '12abc'"),
        ("2147483648", 0, "INTEGER literal 2147483648 is out of range"),
        ("1.0E999", 0, "REAL literal 1.0E999 is too large"),
        ("18C", 0, "character code 18C must be octal"),
        ("400C", 0, "character code 400C is not 8-bit"),
        ("x != 1", 2, "unexpected '!=' at column 3 (use # or <> for 'not equal')"),
        ("x == 1", 2, "use a single = to compare"),
        ("a && b", 2, "use AND"),
        ("a || b", 2, "use OR"),
        ("x ^ 2", 2, "there is no power operator"),
        ("x := 1", 2, "assigns"),
        ("x $ 1", 2, "unexpected character '$' at column 3"),
        ("DIV", 0, "expected an operand, found 'DIV'"),
        ("1.5.x", 3, "unexpected '.'"),
        ('"a€"', 2, "is not allowed in a string"),
        ("a +\n  ) ", 6, "expected an operand, found ')' at line 2, column 3"),
    ],
)
def test_syntax_errors_with_positions(text: str, pos: int, message: str) -> None:
    with pytest.raises(ExprSyntaxError) as info:
        parse_expr(text)
    assert message in info.value.message, info.value.message
    assert info.value.pos == pos
    assert isinstance(info.value, ExprError) and info.value.code == "syntax"


def test_limits_are_syntax_errors_not_crashes() -> None:
    with pytest.raises(ExprSyntaxError, match="too long"):
        parse_expr("1" + " + 1" * 600)
    for deep in (
        "(" * 101 + "1" + ")" * 101,
        "ABS(" * 101 + "1" + ")" * 101,
        "n[" * 101 + "0" + "]" * 101,
        "-" * 101 + "1",
        "1" + " + 1" * 101,
        "(" * 1500,
    ):
        with pytest.raises(ExprSyntaxError, match="nested too deeply"):
            parse_expr(deep)


@pytest.mark.parametrize(
    "text",
    [
        "(" * MAX_DEPTH + "x" + ")" * MAX_DEPTH,
        "ABS(" * MAX_DEPTH + "x" + ")" * MAX_DEPTH,
        "-" * MAX_DEPTH + "x",
        "x" + " + x" * MAX_DEPTH,
        "(x + " * 99 + "x" + ")" * 99,
    ],
)
def test_deep_but_allowed_expressions_work_everywhere(text: str) -> None:
    e = parse_expr(text)
    typed = check(text)
    assert isinstance(evaluate(typed, ENV), float)
    assert parse_expr(format_expr(e)) == e


# --------------------------------------------------------------------------- type rules


@pytest.mark.parametrize(
    ("text", "t"),
    [
        ("i + j * 2", INTEGER),
        ("i DIV 2 MOD 3", INTEGER),
        ("x * 2.0 - y / 4.0", REAL),
        ("-i", INTEGER),
        ("+x", REAL),
        ("pct + 1", INTEGER),  # a subrange computes in its base
        ("spd * 2.0", REAL),  # a re-definition is its base
        ("spd * x", REAL),
        ("b AND NOT done OR FALSE", BOOLEAN),
        ("i < j", BOOLEAN),
        ("x >= y", BOOLEAN),
        ("pct = i", BOOLEAN),
        ("m = Run", BOOLEAN),
        ("m < Stop", BOOLEAN),
        ("c = 'a'", BOOLEAN),  # a one-character string is a CHAR where one is expected
        ('"a" < c', BOOLEAN),
        ("c # 101C", BOOLEAN),
        ("s < t", BOOLEAN),
        ('s = "abc"', BOOLEAN),
        ("b = done", BOOLEAN),
        ("b # TRUE", BOOLEAN),
        ("p.x", REAL),
        ("home.y", REAL),
        ("v[i]", REAL),
        ("ps[1].y", REAL),
        ("w[5]", REAL),  # an open array has no static bound
        ("xAxis.pos", REAL),
        ("NOW()", REAL),
        ("ABS(i)", INTEGER),
        ("ABS(x)", REAL),
        ("ABS(pct)", INTEGER),
        ("SQRT(x) + SIN(x) + COS(x) + TAN(x) + EXP(x) + LN(x)", REAL),
        ("ATAN2(y, x)", REAL),
        ("MIN(i, j)", INTEGER),
        ("MAX(x, 1.0)", REAL),
        ("MIN(pct, 5)", INTEGER),
        ("FLOAT(i)", REAL),
        ("TRUNC(x)", INTEGER),
        ("LIMIT(x, 0.0, 1.0)", REAL),
        ("LIMIT(i, 0, k)", INTEGER),
    ],
)
def test_well_typed(text: str, t: Type) -> None:
    assert check(text).type == t


@pytest.mark.parametrize(
    ("text", "span", "message"),
    [
        ("spd2 + 1.0", (0, 4), "unknown name 'spd2'"),
        ("true", (0, 4), "unknown name 'true'; did you mean TRUE?"),
        ("2 * x", (0, 5), "'*' cannot mix INTEGER and REAL"),
        ("2 * x", (0, 5), "write 2.0 instead of 2, or convert with FLOAT(...)"),
        ("x + i", (0, 5), "convert with FLOAT(...) or TRUNC(...)"),
        ("x < 1", (0, 5), "cannot compare INTEGER with REAL"),
        ("x AND b", (0, 1), "'AND' needs BOOLEAN operands, got REAL"),
        ("b OR i", (5, 6), "'OR' needs BOOLEAN operands, got INTEGER"),
        ("NOT x", (0, 5), "'NOT' needs a BOOLEAN operand, got REAL"),
        ("-b", (1, 2), "unary '-' needs a number (INTEGER or REAL), got BOOLEAN"),
        ("s + t", (0, 1), "needs a number (INTEGER or REAL), got STRING"),
        ("m + 1", (0, 1), "got Mode"),
        ("i / j", (0, 5), "'/' divides REALs; for INTEGER division use DIV"),
        ("x DIV y", (0, 7), "'DIV' needs INTEGER operands, got REAL; use '/'"),
        ("x MOD 2.0", (0, 9), "'MOD' needs INTEGER operands"),
        ("b < done", (0, 8), "BOOLEAN values can only be compared with = or #"),
        ("c = 'ab'", (0, 8), "cannot compare CHAR with STRING"),
        ("s = c", (0, 5), "cannot compare STRING with CHAR"),
        ("m = 1", (0, 5), "cannot compare Mode with INTEGER"),
        ("p = home", (0, 8), "compares single values, not records or arrays"),
        ("v = v", (0, 5), "not records or arrays"),
        ("pct < x", (0, 7), "cannot compare INTEGER with REAL"),
        ("pct AND b", (0, 3), "got Percent (INTEGER)"),
        ("p.z", (0, 3), "Pose has no field 'z' (fields: x, y)"),
        ("x.y", (0, 3), "REAL is not a record; it has no field 'y'"),
        ("x[0]", (0, 4), "only arrays can be indexed, not REAL"),
        ("v[1.0]", (2, 5), "an array index must be an INTEGER, got REAL"),
        ("v[3]", (2, 3), "index 3 is outside 0..2"),
        ("v[k]", (2, 3), "index 3 is outside 0..2"),
        ("w[-1]", (2, 4), "index -1 is negative"),
        ("SQRT(2)", (5, 6), "SQRT needs REAL arguments, got INTEGER (write 2.0 instead of 2"),
        ("LN(i)", (3, 4), "LN needs REAL arguments, got INTEGER"),
        ("ATAN2(x, 1)", (9, 10), "ATAN2 needs REAL arguments"),
        ("TRUNC(i)", (6, 7), "TRUNC needs REAL arguments, got INTEGER"),
        ("FLOAT(x)", (0, 8), "FLOAT needs an INTEGER argument, got REAL"),
        ("ABS(b)", (4, 5), "ABS needs a number"),
        ("MIN(i, x)", (0, 9), "MIN cannot mix INTEGER and REAL"),
        ("MAX(1, x)", (0, 9), "write 1.0 instead of 1"),
        ("LIMIT(x, 0, 1.0)", (0, 16), "LIMIT cannot mix INTEGER and REAL"),
        ("MIN(i)", (0, 6), "MIN takes 2 arguments, got 1"),
        ("ABS(i, j)", (0, 9), "ABS takes 1 argument, got 2"),
        ("LIMIT(x, 1.0)", (0, 13), "LIMIT takes 3 arguments, got 2"),
    ],
)
def test_type_errors(text: str, span: tuple[int, int], message: str) -> None:
    with pytest.raises(ExprTypeError) as info:
        check(text)
    assert message in info.value.message, info.value.message
    assert info.value.span == span
    assert info.value.code == "type" or "index" in message


def test_typecheck_accepts_text() -> None:
    assert typecheck("i + 1", SYMBOLS.get).type == INTEGER
    with pytest.raises(ExprSyntaxError):
        typecheck("i +", SYMBOLS.get)


def test_typed_tree_resolves_names_and_keeps_source_nodes() -> None:
    typed = check("p.x * gain")
    assert typed.type == REAL and isinstance(typed.expr, Binary)
    left, right = typed.args
    assert left.type == REAL and left.args[0].symbol == SYMBOLS["p"]
    assert right.symbol is SYMBOLS["gain"] and right.value == 2.0
    assert isinstance(right.value, float)  # attribute values are canonical


def test_one_character_string_becomes_char_where_a_char_is_expected() -> None:
    typed = check("c = 'a'")
    assert typed.args[1].type == CHAR and typed.args[1].value == "a"
    assert check("'a' = 'b'").args[0].type == STRING  # no CHAR expected: a STRING
    assert typecheck_expected("'a'", SYMBOLS.get, CHAR).type == CHAR
    with pytest.raises(ExprTypeError, match="must be CHAR, got STRING"):
        typecheck_expected("'ab'", SYMBOLS.get, CHAR)


def test_typecheck_expected() -> None:
    assert typecheck_expected("i > 3 ", SYMBOLS.get, BOOLEAN).type == BOOLEAN
    assert typecheck_expected("pct", SYMBOLS.get, INTEGER).type == PERCENT
    assert typecheck_expected("i + 1", SYMBOLS.get, PERCENT).type == INTEGER  # run-time check
    assert typecheck_expected("x", SYMBOLS.get, SPEED).type == REAL
    assert typecheck_expected("v", SYMBOLS.get, OPEN).type == VEC3
    with pytest.raises(ExprTypeError, match="must be BOOLEAN, got REAL") as info:
        typecheck_expected("x * 2.0", SYMBOLS.get, BOOLEAN)
    assert info.value.span == (0, 7)
    with pytest.raises(ExprTypeError, match=r"must be REAL, got INTEGER \(write 2.0 instead"):
        typecheck_expected("2", SYMBOLS.get, REAL)
    with pytest.raises(ExprTypeError, match="convert with TRUNC"):
        typecheck_expected("x", SYMBOLS.get, INTEGER)
    with pytest.raises(ExprTypeError, match="must be Percent \\(INTEGER\\), got REAL"):
        typecheck_expected("x", SYMBOLS.get, PERCENT)
    with pytest.raises(ExprTypeError, match=re.escape("120 is outside 0..100")) as info:
        typecheck_expected("k * 40", SYMBOLS.get, PERCENT)
    assert info.value.code == "range"


def test_constant_folding_and_is_constant() -> None:
    typed = check("k * 2 + 1")
    assert typed.value == 7 and is_constant(typed)
    assert check("home.x + gain").value == 3.0
    assert check("m = Run").value is None
    assert check("Run < Stop").value is True
    assert check("FALSE").value is False
    assert is_constant(check("limit * 2.0")) and check("limit * 2.0").value is None
    assert not is_constant(check("k + i"))
    assert not is_constant(check("NOW() > 1.0"))
    assert not is_constant(check("xAxis.pos"))


@pytest.mark.parametrize(
    ("text", "code", "message"),
    [
        ("1 DIV 0", "div_by_zero", "division by zero"),
        ("i MOD (k - 3)", "div_by_zero", "division by zero"),
        ("x / 0.0", "div_by_zero", "division by zero"),
        (f"{INT_MAX} + k", "overflow", "INTEGER overflow in '+'"),
        ("SQRT(-gain)", "domain", "SQRT of a negative number (-2.0)"),
        ("TRUNC(1.0E10)", "overflow", "does not fit in an INTEGER"),
    ],
)
def test_constant_parts_that_must_fail_are_reported_when_checking(
    text: str, code: str, message: str
) -> None:
    with pytest.raises(ExprTypeError) as info:
        check(text)
    assert message in info.value.message
    assert info.value.code == code


def test_free_names_and_uses_now() -> None:
    e = parse_expr("LIMIT(x + p.y * x, k, v[i]) > NOW() OR b")
    assert free_names(e) == ["x", "p", "k", "v", "i", "b"]
    assert uses_now(e)
    assert free_names(parse_expr("1 + 2")) == []
    assert not uses_now(parse_expr("NOW"))


def test_function_table() -> None:
    assert set(FUNCTIONS) == {
        "ABS", "SQRT", "SIN", "COS", "TAN", "EXP", "LN", "ATAN2",
        "MIN", "MAX", "FLOAT", "TRUNC", "LIMIT", "NOW",
    }  # fmt: skip


# --------------------------------------------------------------------------- evaluation


@pytest.mark.parametrize(
    ("a", "b", "div", "mod"),
    [
        (7, 2, 3, 1),
        (-7, 2, -3, -1),
        (7, -2, -3, 1),
        (-7, -2, 3, -1),
        (6, 3, 2, 0),
        (-6, 3, -2, 0),
        (1, 5, 0, 1),
        (-1, 5, 0, -1),
        (INT_MIN, 1, INT_MIN, 0),
        (INT_MIN, -1, None, 0),  # the quotient overflows; the remainder is 0
        (INT_MAX, -1, -INT_MAX, 0),
    ],
)
def test_div_and_mod_are_c99(a: int, b: int, div: int | None, mod: int) -> None:
    env = {"i": a, "j": b}
    assert run("i MOD j", **env) == mod
    if div is None:
        with pytest.raises(ExprRuntimeError) as info:
            run("i DIV j", **env)
        assert info.value.code == "overflow"
    else:
        assert run("i DIV j", **env) == div
    assert run("-7 DIV 2") == -3 and run("-7 MOD 2") == -1  # (-7) DIV 2


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("1 + 2 * 3", 7),
        ("(1 + 2) * 3", 9),
        ("i - j", 9),
        ("-i", -7),
        ("x * 4.0 + y", 0.5),
        ("x / 4.0", 0.125),
        ("p.x * p.x + p.y * p.y", 25.0),
        ("v[i - 6]", 2.0),
        ("n[2]", 30),
        ("ps[1].y", 2.0),
        ("w[1]", 6.0),
        ("xAxis.pos", 1.0),
        ("gain", 2.0),
        ("limit", 10.0),
        ("b AND NOT done", True),
        ("done OR b", True),
        ("i > j", True),
        ("i # 7", False),
        ("x <= y", False),
        ("m = Run", True),
        ("m < Stop", True),
        ("Idle > m", False),
        ("c > 'p'", True),
        ("c = 161C", True),
        ("s < t", True),
        ("s >= 'abcd'", False),
        ('"" < s', True),
        ("b = TRUE", True),
        ("pct + 1", 51),
        ("ABS(j)", 2),
        ("ABS(y)", 1.5),
        ("SQRT(4.0)", 2.0),
        ("EXP(0.0) + LN(1.0)", 1.0),
        ("SIN(0.0) + COS(0.0) + TAN(0.0)", 1.0),
        ("ATAN2(1.0, 1.0) * 4.0", math.pi),
        ("MIN(i, j)", -2),
        ("MAX(x, y)", 0.5),
        ("FLOAT(i) / 2.0", 3.5),
        ("TRUNC(2.9)", 2),
        ("TRUNC(-2.9)", -2),
        ("LIMIT(i, 0, 5)", 5),
        ("LIMIT(j, 0, 5)", 0),
        ("LIMIT(x, 0.0, 1.0)", 0.5),
        ("LIMIT(x, 1.0, 0.0)", 0.0),  # lo > hi: the upper bound wins
        ("NOW() + 1.0", 3.5),
    ],
)
def test_evaluate(text: str, value: Value) -> None:
    result = run(text, now=2.5)
    assert result == value or (isinstance(value, float) and math.isclose(result, value))  # type: ignore[arg-type]
    assert type(result) is type(value)


@pytest.mark.parametrize(
    ("text", "env", "code", "message", "span"),
    [
        ("i DIV j", {"j": 0}, "div_by_zero", "division by zero in 'DIV'", (0, 7)),
        ("i MOD j", {"j": 0}, "div_by_zero", "division by zero in 'MOD'", (0, 7)),
        ("x / y", {"y": 0.0}, "div_by_zero", "division by zero in '/'", (0, 5)),
        ("x / y", {"y": -0.0}, "div_by_zero", "division by zero", (0, 5)),
        ("i + 1", {"i": INT_MAX}, "overflow", "INTEGER overflow in '+'", (0, 5)),
        ("i - 1", {"i": INT_MIN}, "overflow", "INTEGER overflow in '-'", (0, 5)),
        ("i * j", {"i": 65536, "j": 32768}, "overflow", "INTEGER overflow in '*'", (0, 5)),
        ("-i", {"i": INT_MIN}, "overflow", "INTEGER overflow in unary '-'", (0, 2)),
        ("ABS(i)", {"i": INT_MIN}, "overflow", "INTEGER overflow in ABS", (0, 6)),
        ("TRUNC(x)", {"x": 3e9}, "overflow", "TRUNC(3000000000.0) does not fit", (0, 8)),
        ("TRUNC(x)", {"x": math.nan}, "overflow", "does not fit in an INTEGER", (0, 8)),
        ("v[i]", {"i": 3}, "range", "index 3 is outside 0..2", (2, 3)),
        ("w[i]", {"i": 2}, "range", "index 2 is outside 0..1", (2, 3)),
        ("n[i]", {"i": -1}, "range", "index -1 is outside 0..2", (2, 3)),
        ("SQRT(x)", {"x": -1.0}, "domain", "SQRT of a negative number (-1.0)", (0, 7)),
        ("LN(x)", {"x": 0.0}, "domain", "LN needs a positive argument, got 0.0", (0, 5)),
        ("LN(x)", {"x": -2.0}, "domain", "LN needs a positive argument", (0, 5)),
    ],
)
def test_runtime_errors(
    text: str, env: dict[str, Value], code: str, message: str, span: tuple[int, int]
) -> None:
    with pytest.raises(ExprRuntimeError) as info:
        run(text, **env)
    assert info.value.code == code
    assert message in info.value.message
    assert info.value.span == span


def test_real_arithmetic_follows_ieee() -> None:
    assert run("x * y", x=1e308, y=10.0) == math.inf
    assert run("EXP(x)", x=1000.0) == math.inf
    assert math.isnan(run("x - y", x=math.inf, y=math.inf))  # type: ignore[arg-type]
    assert math.isnan(run("SIN(x)", x=math.inf))  # type: ignore[arg-type]
    assert run("SQRT(x)", x=-0.0) == 0.0
    assert run("x = y", x=math.nan, y=math.nan) is False
    assert run("x # y", x=math.nan, y=math.nan) is True


def test_and_or_evaluate_the_right_operand_only_when_needed() -> None:
    assert run("(j # 0) AND (i DIV j > 1)", j=0) is False
    assert run("(j = 0) OR (i DIV j > 1)", j=0) is True
    with pytest.raises(ExprRuntimeError):
        run("(j = 0) AND (i DIV j > 1)", j=0)


def test_evaluate_needs_every_free_name() -> None:
    with pytest.raises(KeyError, match="'i'"):
        evaluate(check("i + 1"), {})
    assert evaluate(check("k * 2"), {}) == 6  # attributes with a known value are folded


# --------------------------------------------------------------------------- printing


@pytest.mark.parametrize(
    ("text", "canonical"),
    [
        ("a+b*c", "a + b * c"),
        ("(a + b) * c", "(a + b) * c"),
        ("a - (b - c)", "a - (b - c)"),
        ("(a - b) - c", "a - b - c"),
        ("a <> b", "a # b"),
        ("a & ~b", "a AND NOT b"),
        ("NOT (a AND b)", "NOT (a AND b)"),
        ("- (-a)", "-(-a)"),
        ("-(a * b)", "-(a * b)"),
        ("(a < b) = (c < d)", "(a < b) = (c < d)"),
        ("(a = b) AND c", "(a = b) AND c"),
        ("(p).x", "p.x"),
        ("(a + b)[1]", "(a + b)[1]"),
        ("(1).x", "(1).x"),
        ("MIN( a ,b )", "MIN(a, b)"),
        ("NOW ( )", "NOW()"),
        ("1.0E-3", "0.001"),
        ("1.5E300", "1.5E300"),
        ("2.", "2.0"),
        ("'a'", '"a"'),
        ("'say \"hi\"'", "'say \"hi\"'"),
        ("101C", "101C"),
        ("TRUE", "TRUE"),
    ],
)
def test_format_expr_is_canonical_and_round_trips(text: str, canonical: str) -> None:
    e = parse_expr(text)
    assert format_expr(e) == canonical
    assert parse_expr(canonical) == e


def test_format_expr_of_hand_built_trees() -> None:
    assert format_expr(Binary("*", Literal(-2, INTEGER), Name("i"))) == "(-2) * i"
    assert format_expr(Literal(1e-7, REAL)) == "1.0E-7"
    with pytest.raises(ValueError):
        format_expr(Literal(math.inf, REAL))
    with pytest.raises(ValueError):
        format_expr(Literal("'\"", STRING))


# --------------------------------------------------------------------------- properties

INT_NAMES = ("i", "j", "k", "pct")
REAL_NAMES = ("x", "y", "gain", "spd")


def _int_lit(v: int) -> Expr:
    return Literal(v, INTEGER)


def _real_lit(v: float) -> Expr:
    return Literal(v, REAL)


def _call(func: str, *parts: st.SearchStrategy[Expr]) -> st.SearchStrategy[Expr]:
    return st.tuples(*parts).map(lambda args: Call(func, tuple(args)))


def _binary(
    ops: list[str], left: st.SearchStrategy[Expr], right: st.SearchStrategy[Expr]
) -> st.SearchStrategy[Expr]:
    return st.tuples(st.sampled_from(ops), left, right).map(lambda t: Binary(*t))


@functools.cache
def exprs(kind: str, depth: int) -> st.SearchStrategy[Expr]:
    """Well-typed expressions of one kind ("I", "R", "B", "C", "S", "E")."""
    leaves: dict[str, st.SearchStrategy[Expr]] = {
        "I": st.integers(0, INT_MAX).map(_int_lit) | st.sampled_from(INT_NAMES).map(Name),
        "R": st.floats(0.0, 1e300).map(abs).map(_real_lit)
        | st.sampled_from(REAL_NAMES).map(Name)
        | st.just(Now())
        | st.sampled_from(["x", "y"]).map(lambda f: Field(Name("p"), f)),
        "B": st.booleans().map(lambda v: Literal(v, BOOLEAN)) | st.just(Name("b")),
        "C": st.characters(min_codepoint=0, max_codepoint=255).map(lambda c: Literal(c, CHAR))
        | st.just(Name("c")),
        "S": st.text(
            st.characters(min_codepoint=32, max_codepoint=255, exclude_characters='"')
        ).map(lambda v: Literal(v, STRING))
        | st.just(Name("s")),
        "E": st.sampled_from(["m", "Idle", "Run", "Stop"]).map(Name),
    }
    if depth == 0 or kind in ("C", "S", "E"):
        return leaves[kind]
    i, r, b = exprs("I", depth - 1), exprs("R", depth - 1), exprs("B", depth - 1)
    same = {"I": i, "R": r}
    if kind in same:
        sub = same[kind]
        arith = ["+", "-", "*", "DIV", "MOD"] if kind == "I" else ["+", "-", "*", "/"]
        options = [
            leaves[kind],
            _binary(arith, sub, sub),
            st.tuples(st.sampled_from(["-", "+"]), sub).map(lambda t: Unary(*t)),
            _call("ABS", sub),
            _call("MIN", sub, sub),
            _call("MAX", sub, sub),
            _call("LIMIT", sub, sub, sub),
        ]
        if kind == "I":
            options += [_call("TRUNC", r), st.builds(Index, st.just(Name("n")), i)]
        else:
            funcs = ["SQRT", "SIN", "COS", "TAN", "EXP", "LN"]
            options += [
                st.sampled_from(funcs).flatmap(lambda f: _call(f, r)),
                _call("ATAN2", r, r),
                _call("FLOAT", i),
                st.builds(Index, st.just(Name("v")), i),
            ]
        return st.one_of(options)
    relations = ["=", "#", "<", "<=", ">", ">="]
    return st.one_of(
        leaves["B"],
        _binary(["AND", "OR"], b, b),
        _binary(["=", "#"], b, b),
        st.builds(Unary, st.just("NOT"), b),
        *(_binary(relations, exprs(k, depth - 1), exprs(k, depth - 1)) for k in "IRCSE"),
    )


def _kind(t: Type) -> str:
    return {"INTEGER": "I", "REAL": "R", "BOOLEAN": "B"}[base_of(t).name]  # type: ignore[index]


ENV_VALUES = st.fixed_dictionaries(
    {
        "i": st.integers(INT_MIN, INT_MAX),
        "j": st.integers(-5, 5),
        "pct": st.integers(0, 100),
        "x": st.floats(allow_nan=True, allow_infinity=True),
        "y": st.floats(-10.0, 10.0),
        "spd": st.floats(0.0, 5.0),
        "b": st.booleans(),
        "c": st.characters(max_codepoint=255),
        "s": st.text(st.characters(min_codepoint=1, max_codepoint=255), max_size=5),
        "m": st.sampled_from(MODE.values),
        "p": st.fixed_dictionaries({"x": st.floats(-1e3, 1e3), "y": st.floats(-1e3, 1e3)}),
        "v": st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3),
        "n": st.lists(st.integers(-3, 3), min_size=3, max_size=3),
    }
)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from("IRB").flatmap(lambda k: st.tuples(st.just(k), exprs(k, 3))))
def test_random_expressions_round_trip_through_the_printer(case: tuple[str, Expr]) -> None:
    kind, e = case
    text = format_expr(e)
    assert parse_expr(text) == e, text
    assert format_expr(parse_expr(text)) == text
    try:
        typed = typecheck(e, SYMBOLS.get)
    except ExprTypeError as err:
        # Only a constant part that is certain to fail at run time may be refused.
        assert err.code != "type", err.message
        return
    assert _kind(typed.type) == kind


@settings(max_examples=200, deadline=None)
@given(exprs("B", 3) | exprs("I", 3) | exprs("R", 3), ENV_VALUES, st.floats(0.0, 1e6))
def test_evaluation_fails_only_with_runtime_errors(
    e: Expr, env: dict[str, Value], now: float
) -> None:
    try:
        typed = typecheck(e, SYMBOLS.get)
    except ExprTypeError:
        return
    try:
        value = evaluate(typed, env, now)
    except ExprRuntimeError as err:
        assert err.code in ("div_by_zero", "overflow", "range", "domain")
        return
    kind = _kind(typed.type)
    if kind == "I":
        assert type(value) is int and INT_MIN <= value <= INT_MAX
    elif kind == "R":
        assert type(value) is float
    else:
        assert type(value) is bool


TOKENS = [
    "a", "x", "p", "v", "1", "2.5", "1.0E3", "101C", "'s'", '"t"', "TRUE", "NOT", "AND",
    "OR", "DIV", "MOD", "+", "-", "*", "/", "=", "#", "<>", "<", "<=", ">", ">=", "(", ")",
    "[", "]", ".", ",", "~", "&", "ABS", "MIN", "NOW", "LIMIT", " ", "!", "e", "C",
]  # fmt: skip


@settings(max_examples=200, deadline=None)
@given(
    st.text(max_size=60)
    | st.lists(st.sampled_from(TOKENS), max_size=40).map("".join)
    | st.lists(st.sampled_from(TOKENS), max_size=40).map(" ".join)
)
def test_parser_raises_only_syntax_errors(text: str) -> None:
    try:
        e = parse_expr(text)
    except ExprSyntaxError as err:
        assert 0 <= err.pos <= len(text)
        return
    assert parse_expr(format_expr(e)) == e
    with contextlib.suppress(ExprTypeError):
        typecheck(e, SYMBOLS.get)


@settings(max_examples=200, deadline=None)
@given(st.integers(INT_MIN, INT_MAX), st.integers(INT_MIN, INT_MAX).filter(lambda b: b != 0))
def test_div_mod_identity(a: int, b: int) -> None:
    mod = run("i MOD j", i=a, j=b)
    assert isinstance(mod, int)
    assert abs(mod) < abs(b) and (mod == 0 or (mod < 0) == (a < 0))
    if not (a == INT_MIN and b == -1):
        div = run("i DIV j", i=a, j=b)
        assert isinstance(div, int) and div * b + mod == a
        assert div == int(a / b) or abs(a) > 2**52  # truncation toward zero
