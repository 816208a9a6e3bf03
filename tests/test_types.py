"""Resolved data types: defaults, compatibility, value checks, type expressions."""

from __future__ import annotations

import math
import re

import pytest

from blocks._types import (
    BOOLEAN,
    CHAR,
    INT_MAX,
    INT_MIN,
    INTEGER,
    PREDEFINED,
    REAL,
    STRING,
    ArrayOf,
    ArrayType,
    EnumType,
    FieldSpec,
    RecordType,
    RedefinedType,
    ScalarType,
    SubrangeType,
    Type,
    TypeExprError,
    TypeRef,
    base_of,
    check_value,
    coerce_value,
    compatible,
    default_value,
    element_type,
    field_type,
    format_type,
    format_value,
    is_identifier,
    is_numeric,
    is_open,
    leaf_paths,
    parse_type_expr,
    redefine,
    resolve_type_expr,
    subpath_type,
)

MODE = EnumType("Mode", ("Idle", "Run", "Stop"))
PERCENT = SubrangeType("Percent", INTEGER, 0, 100)
SMALL = SubrangeType("Small", INTEGER, 0, 5)
POSITIVE = SubrangeType("Positive", INTEGER, 1, 10)
FRACTION = SubrangeType("Fraction", REAL, 0, 1)
LETTER = SubrangeType("Letter", CHAR, "a", "z")
ACTIVE = SubrangeType("Active", MODE, "Run", "Stop")
POINT = RecordType("Point", (FieldSpec("x", REAL), FieldSpec("y", REAL, 2)))
SAME_SHAPE = RecordType("Other", (FieldSpec("x", REAL), FieldSpec("y", REAL, 2)))
VEC3 = ArrayType(None, 3, REAL)
NAMED_VEC3 = ArrayType("Vec3", 3, REAL)
OTHER_VEC3 = ArrayType("Triple", 3, REAL)
OPEN_REAL = ArrayType(None, None, REAL)
PATH = RecordType("Path", (FieldSpec("pts", ArrayType(None, 2, POINT)), FieldSpec("n", INTEGER)))


def lookup(name: str) -> Type | None:
    return {"Mode": MODE, "Point": POINT, "Vec3": NAMED_VEC3, "std.Mode": MODE}.get(name)


# --------------------------------------------------------------------------- defaults


def test_predefined_defaults() -> None:
    assert [t.default for t in (BOOLEAN, INTEGER, REAL, CHAR, STRING)] == [
        False,
        0,
        0.0,
        "\0",
        "",
    ]
    assert isinstance(REAL.default, float)
    assert STRING.capacity == 63 and INTEGER.capacity is None
    assert PREDEFINED["REAL"] is REAL
    assert ScalarType("STRING") == STRING and ScalarType("STRING", 10) != STRING


def test_enum_default_is_first_value() -> None:
    assert MODE.default == "Idle"


def test_subrange_default_is_base_default_if_in_range_else_low() -> None:
    assert PERCENT.default == 0
    assert POSITIVE.default == 1
    assert LETTER.default == "a"
    assert ACTIVE.default == "Run"
    assert FRACTION.default == 0.0 and isinstance(FRACTION.low, float)


def test_record_and_array_defaults() -> None:
    assert POINT.default == {"x": 0.0, "y": 2.0}
    assert isinstance(POINT.default["y"], float)  # type: ignore[index]
    assert VEC3.default == [0.0, 0.0, 0.0]
    assert ArrayType(None, 2, POINT).default == [{"x": 0.0, "y": 2.0}] * 2
    assert PATH.default == {"pts": [{"x": 0.0, "y": 2.0}, {"x": 0.0, "y": 2.0}], "n": 0}


def test_open_array_default_needs_a_length() -> None:
    assert default_value(OPEN_REAL) == []
    assert default_value(OPEN_REAL, length=3) == [0.0, 0.0, 0.0]
    assert default_value(POINT) == POINT.default


def test_defaults_are_fresh_copies() -> None:
    d = PATH.default
    d["pts"][0]["x"] = 99.0  # type: ignore[index]
    assert PATH.default["pts"][0]["x"] == 0.0  # type: ignore[index]
    home = redefine(POINT, "Home", {"x": 1, "y": 1})
    home.default["x"] = 5.0  # type: ignore[index]
    assert home.default == {"x": 1.0, "y": 1.0}


def test_redefinition_changes_only_the_default() -> None:
    speed = redefine(REAL, "Speed", 1)
    assert isinstance(speed, RedefinedType)
    assert speed.default == 1.0 and isinstance(speed.default, float)
    assert speed.name == "Speed" and base_of(speed) is REAL
    assert format_type(speed) == "Speed"
    running = redefine(MODE, "Mode", "Run")  # same name, other default
    assert running.default == "Run" and compatible(MODE, running)
    with pytest.raises(ValueError, match=re.escape("value 1.5 is not an INTEGER")):
        redefine(INTEGER, "Count", 1.5)
    with pytest.raises(ValueError, match=re.escape("7 is outside 0..5")):
        redefine(SMALL, "Bad", 7)


def test_types_are_hashable_and_frozen() -> None:
    types = {BOOLEAN, MODE, PERCENT, POINT, VEC3, OPEN_REAL, redefine(POINT, "H", POINT.default)}
    assert len(types) == 7
    assert hash(RecordType("Point", (FieldSpec("x", REAL), FieldSpec("y", REAL, 2.0)))) == hash(
        POINT
    )
    with pytest.raises(AttributeError):
        MODE.name = "Other"  # type: ignore[misc]


def test_subrange_of_a_subrange_has_the_same_host() -> None:
    digit = SubrangeType("Digit", SMALL, 0, 3)  # type: ignore[arg-type]
    assert digit.base is INTEGER and compatible(digit, SMALL)
    with pytest.raises(ValueError, match=re.escape("high bound: 9 is outside 0..5")):
        SubrangeType("Bad", SMALL, 0, 9)  # type: ignore[arg-type]
    assert SubrangeType("R", redefine(REAL, "Speed", 1.0), 0, 2).base is REAL  # type: ignore[arg-type]


def test_field_default_none_means_type_default() -> None:
    assert FieldSpec("m", MODE) == FieldSpec("m", MODE, "Idle")


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: EnumType("E", ()), "no values"),
        (lambda: EnumType("E", ("A", "A")), "duplicate"),
        (lambda: EnumType("E", ("A", "NOT")), "not a valid name"),
        (lambda: SubrangeType("S", INTEGER, 5, 1), "low 5 is greater than high 1"),
        (lambda: SubrangeType("S", STRING, "a", "b"), "base must be INTEGER, REAL, CHAR"),
        (lambda: SubrangeType("S", INTEGER, 0, 1.5), "high bound: value 1.5 is not an INTEGER"),
        (lambda: SubrangeType("S", MODE, "Stop", "Idle"), "greater than high Idle"),
        (lambda: FieldSpec("x", INTEGER, "a"), "default of field 'x'"),
        (lambda: FieldSpec("1x", INTEGER), "not a valid name"),
        (lambda: FieldSpec("v", OPEN_REAL), "cannot be an open array"),
        (lambda: RecordType("R", (FieldSpec("a", REAL), FieldSpec("a", REAL))), "duplicate"),
        (lambda: ArrayType(None, 0, REAL), "positive"),
        (lambda: ArrayType(None, 3, OPEN_REAL), "outermost"),
        (lambda: ArrayType(None, 10**9, REAL), "too large"),
        (lambda: ArrayType(None, 2000, ArrayType(None, 2000, REAL)), "too large"),
        (lambda: ScalarType("INTEGER", 10), "only STRING has a capacity"),
        (lambda: ScalarType("FLOAT"), "unknown scalar type"),  # type: ignore[arg-type]
        (lambda: redefine(OPEN_REAL, "O", []), "open array"),
    ],
)
def test_invalid_definitions_are_rejected(make: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make()  # type: ignore[operator]


# --------------------------------------------------------------------------- compatibility


def test_scalars_need_the_same_kind_no_integer_real_conversion() -> None:
    assert compatible(REAL, REAL)
    assert not compatible(REAL, INTEGER)
    assert not compatible(INTEGER, REAL)
    assert not compatible(CHAR, STRING)
    assert not compatible(STRING, CHAR)
    assert compatible(ScalarType("STRING", 10), STRING)  # length checked at run time


def test_subrange_and_base_are_compatible_both_ways() -> None:
    assert compatible(PERCENT, INTEGER) and compatible(INTEGER, PERCENT)
    assert compatible(PERCENT, SMALL)  # same base: checked at run time
    assert compatible(ACTIVE, MODE) and compatible(MODE, ACTIVE)
    assert compatible(LETTER, CHAR)
    assert not compatible(FRACTION, INTEGER)
    assert not compatible(PERCENT, REAL)


def test_redefinition_is_compatible_with_its_base() -> None:
    speed = redefine(REAL, "Speed", 1.0)
    accel = redefine(REAL, "Accel", 2.0)
    assert compatible(speed, REAL) and compatible(REAL, speed)
    assert compatible(speed, accel)  # both are REAL
    assert not compatible(speed, INTEGER)
    home = redefine(POINT, "Home", {"x": 1.0, "y": 1.0})
    assert compatible(POINT, home) and compatible(home, POINT)
    assert not compatible(SAME_SHAPE, home)


def test_named_types_use_name_equivalence() -> None:
    assert compatible(POINT, POINT)
    assert not compatible(POINT, SAME_SHAPE)  # same fields, other name
    assert not compatible(MODE, EnumType("Mode2", ("Idle", "Run", "Stop")))
    assert not compatible(NAMED_VEC3, OTHER_VEC3)
    assert compatible(NAMED_VEC3, ArrayType("Vec3", 3, REAL))


def test_anonymous_arrays_are_structural() -> None:
    assert compatible(VEC3, ArrayType(None, 3, REAL))
    assert compatible(VEC3, NAMED_VEC3) and compatible(NAMED_VEC3, VEC3)
    assert not compatible(VEC3, ArrayType(None, 4, REAL))
    assert not compatible(VEC3, ArrayType(None, 3, INTEGER))
    assert compatible(ArrayType(None, 2, PERCENT), ArrayType(None, 2, INTEGER))


def test_open_arrays_accept_any_length_of_a_compatible_element() -> None:
    assert compatible(OPEN_REAL, VEC3)
    assert compatible(OPEN_REAL, ArrayType(None, 1, REAL))
    assert compatible(OPEN_REAL, NAMED_VEC3)
    assert compatible(VEC3, OPEN_REAL)
    assert not compatible(OPEN_REAL, ArrayType(None, 3, INTEGER))
    assert not compatible(OPEN_REAL, REAL)


def test_structured_and_scalar_never_mix() -> None:
    assert not compatible(POINT, REAL)
    assert not compatible(VEC3, POINT)
    assert not compatible(MODE, STRING)


# --------------------------------------------------------------------------- values


@pytest.mark.parametrize(
    ("t", "value", "message"),
    [
        (INTEGER, 1.5, "value 1.5 is not an INTEGER"),
        (INTEGER, True, "value TRUE is not an INTEGER"),
        (INTEGER, 1.0, "value 1.0 is not an INTEGER"),
        (INTEGER, INT_MAX + 1, "2147483648 is outside the INTEGER range"),
        (INTEGER, "3", 'value "3" is not an INTEGER'),
        (REAL, "x", 'value "x" is not a REAL'),
        (REAL, False, "value FALSE is not a REAL"),
        (REAL, math.inf, "value inf is not a finite REAL"),
        (REAL, 10**400, "is not a finite REAL"),
        (BOOLEAN, 1, "value 1 is not a BOOLEAN"),
        (CHAR, "ab", '"ab" is not one CHAR'),
        (CHAR, "", '"" is not one CHAR'),
        (CHAR, "\u20ac", "is not an 8-bit character"),
        (STRING, "x" * 64, "string of 64 characters exceeds the capacity 63"),
        (STRING, "a\0b", "cannot contain the character 0C"),
        (MODE, "Walk", '"Walk" is not a value of Mode (Idle, Run, Stop)'),
        (SMALL, 7, "7 is outside 0..5"),
        (FRACTION, 1.5, "1.5 is outside 0.0..1.0"),
        (LETTER, "A", '"A" is outside "a".."z"'),
        (ACTIVE, "Idle", "Idle is outside Run..Stop"),
        (POINT, {"x": 1.0}, "field 'y' is missing"),
        (POINT, {"x": 1.0, "y": 2.0, "z": 3.0}, "unknown field 'z' (Point has x, y)"),
        (POINT, {"x": 1.0, "y": "a"}, 'y: value "a" is not a REAL'),
        (POINT, [1.0, 2.0], "value [1.0, 2.0] is not a Point record"),
        (VEC3, [1.0, 2.0], "expected 3 elements, got 2"),
        (VEC3, 1.0, "value 1.0 is not an ARRAY 3 OF REAL"),
        (VEC3, [1.0, 2.0, True], "[2]: value TRUE is not a REAL"),
        (PATH, {"pts": [{"x": 0, "y": 0}, {"x": 0}], "n": 1}, "field 'pts[1].y' is missing"),
        (PATH, {"pts": [{"x": 0, "y": 0}] * 2, "n": 1.5}, "n: value 1.5 is not an INTEGER"),
    ],
)
def test_check_value_messages(t: Type, value: object, message: str) -> None:
    found = check_value(t, value)
    assert found is not None and message in found, found


@pytest.mark.parametrize(
    ("t", "value"),
    [
        (INTEGER, INT_MIN),
        (INTEGER, INT_MAX),
        (REAL, 1),  # JSON writes 1.0 as 1
        (REAL, -2.5),
        (BOOLEAN, False),
        (CHAR, "\0"),
        (CHAR, "\xff"),
        (STRING, ""),
        (STRING, "x" * 63),
        (MODE, "Stop"),
        (SMALL, 5),
        (FRACTION, 1),
        (POINT, {"y": 1, "x": 2}),
        (OPEN_REAL, []),
        (OPEN_REAL, [1, 2, 3, 4]),
        (PATH, {"pts": [{"x": 0, "y": 0}] * 2, "n": 1}),
        (redefine(SMALL, "Three", 3), 4),
    ],
)
def test_check_value_accepts(t: Type, value: object) -> None:
    assert check_value(t, value) is None


def test_coerce_value_gives_canonical_values() -> None:
    v = coerce_value(POINT, {"y": 1, "x": 2})
    assert v == {"x": 2.0, "y": 1.0} and list(v) == ["x", "y"]  # type: ignore[arg-type]
    assert all(isinstance(x, float) for x in v.values())  # type: ignore[union-attr]
    assert coerce_value(VEC3, [1, 2, 3]) == [1.0, 2.0, 3.0]
    assert isinstance(coerce_value(FRACTION, 1), float)
    with pytest.raises(ValueError, match="field 'y' is missing"):
        coerce_value(POINT, {"x": 1.0})


def test_format_value() -> None:
    assert format_value(BOOLEAN, True) == "TRUE"
    assert format_value(REAL, 1) == "1.0"
    assert format_value(REAL, 1e-5) == "1.0E-5"
    assert format_value(STRING, 'say "hi"') == "'say \"hi\"'"
    assert format_value(CHAR, "\0") == "0C"
    assert format_value(MODE, "Run") == "Run"
    assert format_value(POINT, {"x": 1.0, "y": 2.0}) == "{x: 1.0, y: 2.0}"
    assert format_value(VEC3, [1.0, 2.0, 3.0]) == "[1.0, 2.0, 3.0]"


def test_is_identifier() -> None:
    assert is_identifier("x_1") and is_identifier("_t")
    assert not is_identifier("1x") and not is_identifier("OF") and not is_identifier("")
    assert not is_identifier("a.b") and not is_identifier("é")


# --------------------------------------------------------------------------- type expressions


def test_parse_type_expr() -> None:
    assert parse_type_expr("REAL") == TypeRef("REAL")
    assert parse_type_expr("  ARRAY 3 OF REAL ") == ArrayOf(3, TypeRef("REAL"))
    assert parse_type_expr("ARRAY [3] OF REAL") == ArrayOf(3, TypeRef("REAL"))
    assert parse_type_expr("ARRAY OF ARRAY 2 OF std.Pose") == ArrayOf(
        None, ArrayOf(2, TypeRef("std.Pose"))
    )
    inner = parse_type_expr("ARRAY 2 OF Point")
    assert isinstance(inner, ArrayOf) and inner.element == TypeRef("Point", 11)
    assert inner.element.pos == 11  # type: ignore[union-attr]


@pytest.mark.parametrize(
    ("text", "pos", "message"),
    [
        ("", 0, "empty type expression"),
        ("   ", 0, "empty type expression"),
        ("ARRAY 3 REAL", 8, "expected 'OF' at column 9, found 'REAL'"),
        ("ARRAY x OF REAL", 6, "expected an array length or 'OF' at column 7, found 'x'"),
        ("ARRAY 0 OF REAL", 6, "array length must be positive, got 0"),
        ("ARRAY 3 OF", 10, "expected a type name at column 11, found the end"),
        ("REAL REAL", 5, "expected the end of the type at column 6"),
        ("array 3 of REAL", 6, "expected the end of the type at column 7"),
        ("ARRAY 3 of REAL", 8, "(keywords are upper case: OF)"),
        ("ARRAY [3 OF REAL", 9, "expected ']' at column 10"),
        ("REAL!", 4, "unexpected character '!' at column 5"),
        ("ARRAY 3 OF OF", 11, "expected a type name"),
        ("ARRAY OF " * 40 + "REAL", 288, "nested too deeply"),
        ("x" * 3000, 0, "too long"),
    ],
)
def test_parse_type_expr_errors(text: str, pos: int, message: str) -> None:
    with pytest.raises(TypeExprError) as info:
        parse_type_expr(text)
    assert message in info.value.message
    assert info.value.pos == pos


def test_resolve_type_expr() -> None:
    assert resolve_type_expr("REAL", lookup) is REAL
    assert resolve_type_expr("Point", lookup) is POINT
    assert resolve_type_expr("std.Mode", lookup) is MODE
    assert resolve_type_expr("ARRAY 3 OF REAL", lookup) == VEC3
    assert resolve_type_expr(ArrayOf(None, TypeRef("Point")), lookup) == ArrayType(
        None, None, POINT
    )
    nested = resolve_type_expr("ARRAY 2 OF ARRAY 3 OF INTEGER", lookup)
    assert nested == ArrayType(None, 2, ArrayType(None, 3, INTEGER))
    # Predefined names cannot be shadowed by a document's types.
    assert resolve_type_expr("INTEGER", lambda name: REAL) is INTEGER


def test_resolve_type_expr_errors_name_the_problem() -> None:
    with pytest.raises(TypeExprError, match="unknown type 'Pos'") as info:
        resolve_type_expr("ARRAY 3 OF Pos", lookup)
    assert info.value.pos == 11
    with pytest.raises(TypeExprError, match="outermost") as info:
        resolve_type_expr("ARRAY 3 OF ARRAY OF REAL", lookup)
    assert info.value.pos == 0
    with pytest.raises(TypeExprError, match="too large"):
        resolve_type_expr("ARRAY 100000 OF ARRAY 100000 OF REAL", lookup)


@pytest.mark.parametrize(
    "text",
    ["REAL", "Point", "ARRAY 3 OF REAL", "ARRAY OF Point", "ARRAY 2 OF ARRAY 3 OF Mode"],
)
def test_format_type_round_trips(text: str) -> None:
    assert format_type(resolve_type_expr(text, lookup)) == text


def test_format_type_prints_names() -> None:
    assert format_type(NAMED_VEC3) == "Vec3"
    assert format_type(PERCENT) == "Percent"
    assert str(ArrayType(None, 2, POINT)) == "ARRAY 2 OF Point"


# --------------------------------------------------------------------------- helpers


def test_is_numeric_and_base_of() -> None:
    assert is_numeric(INTEGER) and is_numeric(REAL) and is_numeric(PERCENT)
    assert is_numeric(redefine(PERCENT, "P50", 50))
    assert not is_numeric(BOOLEAN) and not is_numeric(MODE) and not is_numeric(LETTER)
    assert base_of(redefine(PERCENT, "P50", 50)) is INTEGER
    assert base_of(ACTIVE) is MODE
    assert base_of(POINT) is POINT


def test_field_and_element_types() -> None:
    home = redefine(POINT, "Home", {"x": 1.0, "y": 1.0})
    assert field_type(home, "x") is REAL
    assert field_type(POINT, "z") is None
    assert field_type(REAL, "x") is None
    assert element_type(VEC3) is REAL and element_type(OPEN_REAL) is REAL
    assert element_type(POINT) is None
    assert is_open(OPEN_REAL) and not is_open(VEC3) and not is_open(REAL)


def test_leaf_paths() -> None:
    assert leaf_paths(REAL) == [()]
    assert leaf_paths(POINT) == [("x",), ("y",)]
    assert leaf_paths(VEC3) == [(0,), (1,), (2,)]
    assert leaf_paths(PATH) == [
        ("pts", 0, "x"),
        ("pts", 0, "y"),
        ("pts", 1, "x"),
        ("pts", 1, "y"),
        ("n",),
    ]
    assert leaf_paths(RecordType("Empty", ())) == []
    with pytest.raises(ValueError, match="open array"):
        leaf_paths(OPEN_REAL)


def test_subpath_type() -> None:
    assert subpath_type(PATH, ()) is PATH
    assert subpath_type(PATH, ("pts",)) == ArrayType(None, 2, POINT)
    assert subpath_type(PATH, ("pts", 1)) is POINT
    assert subpath_type(PATH, ("pts", 1, "y")) is REAL
    assert subpath_type(PATH, ("pts", 2)) is None
    assert subpath_type(PATH, ("pts", -1)) is None
    assert subpath_type(PATH, ("q",)) is None
    assert subpath_type(PATH, ("n", "x")) is None
    assert subpath_type(OPEN_REAL, (7,)) is REAL
    assert subpath_type(VEC3, (True,)) is None
