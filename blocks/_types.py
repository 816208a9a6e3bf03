"""Resolved data types of the language (docs/language.md §2) and the values that inhabit them.

Values are plain Python, exactly as they travel in JSON documents:
BOOLEAN -> bool, INTEGER -> int (32-bit signed), REAL -> float, CHAR -> str of length 1
(an 8-bit character), STRING -> str, enumeration -> str (the constant's name),
RECORD -> dict[str, Value] (in field order), ARRAY -> list[Value].

Types are frozen dataclasses: immutable and hashable, so the checker and the code
generators can use them as dictionary keys. Structured defaults are stored inside the
type but excluded from the hash (they are dicts and lists); ``default`` always returns a
fresh copy so no caller can change a type by mutating a value.
"""

from __future__ import annotations

import copy
import json
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Literal, TypeAlias

Value: TypeAlias = bool | int | float | str | list["Value"] | dict[str, "Value"]
Path: TypeAlias = tuple[str | int, ...]
ScalarKind: TypeAlias = Literal["BOOLEAN", "INTEGER", "REAL", "CHAR", "STRING"]

INT_MIN = -(2**31)
INT_MAX = 2**31 - 1
STRING_CAPACITY = 63
# Upper bound on scalar leaves in one value: a document must not be able to make the
# server build a default of a billion elements (and C state is fixed-size anyway).
MAX_ELEMENTS = 1_000_000
MAX_TYPE_EXPR_LENGTH = 2000
MAX_TYPE_DEPTH = 32

# Words that can never be names of types, fields, enumeration constants or variables.
KEYWORDS = frozenset({"AND", "ARRAY", "DIV", "FALSE", "MOD", "NOT", "OF", "OR", "TRUE"})
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def is_identifier(text: str) -> bool:
    """True if ``text`` can name something usable in an expression (not a keyword)."""
    return _IDENT.fullmatch(text) is not None and text not in KEYWORDS


# --------------------------------------------------------------------------- types


class Type:
    """Base of every resolved type. ``name`` is None only for anonymous array types."""

    name: str | None

    @property
    def default(self) -> Value:
        raise NotImplementedError

    def __str__(self) -> str:
        return format_type(self)


_SCALAR_DEFAULTS: dict[str, Value] = {
    "BOOLEAN": False,
    "INTEGER": 0,
    "REAL": 0.0,
    "CHAR": "\0",
    "STRING": "",
}


@dataclass(frozen=True)
class ScalarType(Type):
    """A predefined type. ``capacity`` (characters) only exists for STRING."""

    kind: ScalarKind
    capacity: int | None = None
    name: str = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in _SCALAR_DEFAULTS:
            raise ValueError(f"unknown scalar type {self.kind!r}")
        if self.kind == "STRING":
            capacity = STRING_CAPACITY if self.capacity is None else self.capacity
            if not 1 <= capacity <= MAX_ELEMENTS:
                raise ValueError(f"STRING capacity must be 1..{MAX_ELEMENTS}, got {capacity}")
            object.__setattr__(self, "capacity", capacity)
        elif self.capacity is not None:
            raise ValueError(f"only STRING has a capacity, not {self.kind}")
        object.__setattr__(self, "name", self.kind)

    @property
    def default(self) -> Value:
        return _SCALAR_DEFAULTS[self.kind]


BOOLEAN = ScalarType("BOOLEAN")
INTEGER = ScalarType("INTEGER")
REAL = ScalarType("REAL")
CHAR = ScalarType("CHAR")
STRING = ScalarType("STRING")
PREDEFINED: Mapping[str, ScalarType] = {t.kind: t for t in (BOOLEAN, INTEGER, REAL, CHAR, STRING)}


def _check_name(name: object, what: str) -> None:
    if not isinstance(name, str) or not name:
        raise ValueError(f"{what} needs a name")


@dataclass(frozen=True)
class EnumType(Type):
    """An enumeration: ordered named constants; the default is the first one."""

    name: str
    values: tuple[str, ...]

    def __post_init__(self) -> None:
        _check_name(self.name, "an enumeration")
        object.__setattr__(self, "values", tuple(self.values))
        if not self.values:
            raise ValueError(f"enumeration {self.name} has no values")
        for v in self.values:
            if not isinstance(v, str) or not is_identifier(v):
                raise ValueError(f"enumeration value {v!r} of {self.name} is not a valid name")
        if len(set(self.values)) != len(self.values):
            raise ValueError(f"enumeration {self.name} has duplicate values")

    @property
    def default(self) -> Value:
        return self.values[0]


@dataclass(frozen=True)
class SubrangeType(Type):
    """``low..high`` of INTEGER, REAL, CHAR or an enumeration (its *base*).

    Given a subrange or a re-definition as base, the base becomes the type underneath.
    """

    name: str
    base: ScalarType | EnumType
    low: int | float | str
    high: int | float | str

    def __post_init__(self) -> None:
        _check_name(self.name, "a subrange")
        # A subrange of a subrange (or of a re-definition) has the same host type; its
        # bounds must lie within the declared base.
        declared: Type = self.base
        base = base_of(declared)
        if not (
            isinstance(base, EnumType)
            or (isinstance(base, ScalarType) and base.kind in ("INTEGER", "REAL", "CHAR"))
        ):
            raise ValueError(
                f"subrange {self.name}: the base must be INTEGER, REAL, CHAR or an "
                f"enumeration, not {format_type(base)}"
            )
        object.__setattr__(self, "base", base)
        for bound in ("low", "high"):
            v = getattr(self, bound)
            msg = check_value(declared, v)
            if msg is not None:
                raise ValueError(f"subrange {self.name}: {bound} bound: {msg}")
            object.__setattr__(self, bound, coerce_value(base, v))
        if _order(base, self.low) > _order(base, self.high):
            raise ValueError(
                f"subrange {self.name}: low {format_value(base, self.low)} is greater "
                f"than high {format_value(base, self.high)}"
            )

    def contains(self, value: Value) -> bool:
        """True if ``value`` (already a value of the base) lies within the bounds."""
        key = _order(self.base, value)
        return _order(self.base, self.low) <= key <= _order(self.base, self.high)

    @property
    def default(self) -> Value:
        d = self.base.default
        return d if self.contains(d) else self.low


@dataclass(frozen=True)
class FieldSpec:
    """One record field. ``default=None`` means the default of the field's type."""

    name: str
    type: Type
    default: Value | None = field(default=None, hash=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not is_identifier(self.name):
            raise ValueError(f"field name {self.name!r} is not a valid name")
        if is_open(self.type):
            raise ValueError(f"field '{self.name}' cannot be an open array")
        if self.default is None:
            value = self.type.default
        else:
            msg = check_value(self.type, self.default)
            if msg is not None:
                raise ValueError(f"default of field '{self.name}': {msg}")
            value = coerce_value(self.type, self.default)
        # Store the effective default so that equal records compare equal.
        object.__setattr__(self, "default", value)


@dataclass(frozen=True)
class RecordType(Type):
    """A RECORD: fixed, ordered, named fields, each with its default."""

    name: str
    fields: tuple[FieldSpec, ...]

    def __post_init__(self) -> None:
        _check_name(self.name, "a record")
        object.__setattr__(self, "fields", tuple(self.fields))
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"record {self.name} has duplicate field names")
        size = _size(self)
        if size > MAX_ELEMENTS:
            raise ValueError(f"record {self.name} is too large ({size} values)")

    def field(self, name: str) -> FieldSpec | None:
        for f in self.fields:
            if f.name == name:
                return f
        return None

    @property
    def default(self) -> Value:
        return {f.name: copy.deepcopy(f.default) for f in self.fields}


@dataclass(frozen=True)
class ArrayType(Type):
    """``ARRAY length OF element``; ``length=None`` is an open array ``ARRAY OF T``."""

    name: str | None
    length: int | None
    element: Type

    def __post_init__(self) -> None:
        if self.length is not None and (
            isinstance(self.length, bool) or not isinstance(self.length, int) or self.length < 1
        ):
            raise ValueError(f"array length must be a positive integer, got {self.length!r}")
        if is_open(self.element):
            raise ValueError("an open array (ARRAY OF ...) can only be the outermost type")
        size = _size(self)
        if size > MAX_ELEMENTS:
            raise ValueError(f"array is too large ({size} values, at most {MAX_ELEMENTS})")

    @property
    def default(self) -> Value:
        # An open array has no length until an instance fixes it: see default_value().
        return [self.element.default for _ in range(self.length or 0)]


@dataclass(frozen=True)
class RedefinedType(Type):
    """A copy of ``base`` under another name with another default (``value``).

    It is the same type as its base for every purpose except the default.
    """

    name: str
    base: Type
    value: Value = field(hash=False)

    def __post_init__(self) -> None:
        _check_name(self.name, "a re-definition")
        if is_open(self.base):
            raise ValueError(f"{self.name}: an open array has no default to redefine")
        msg = check_value(self.base, self.value)
        if msg is not None:
            raise ValueError(f"default of {self.name}: {msg}")
        object.__setattr__(self, "value", coerce_value(self.base, self.value))

    @property
    def default(self) -> Value:
        return copy.deepcopy(self.value)


def redefine(base: Type, name: str, default: Value) -> RedefinedType:
    """The re-definition ``name`` of ``base`` whose only difference is ``default``."""
    return RedefinedType(name, base, default)


def default_value(t: Type, length: int | None = None) -> Value:
    """The default of ``t``; ``length`` fixes the length of an open array."""
    b = base_of(t)
    if isinstance(b, ArrayType) and b.length is None:
        return [b.element.default for _ in range(length or 0)]
    return t.default


# --------------------------------------------------------------------------- helpers


def base_of(t: Type) -> Type:
    """Strip re-definitions and subranges: the scalar, enum, record or array underneath."""
    while isinstance(t, RedefinedType | SubrangeType):
        t = t.base
    return t


def is_numeric(t: Type) -> bool:
    b = base_of(t)
    return isinstance(b, ScalarType) and b.kind in ("INTEGER", "REAL")


def is_open(t: Type) -> bool:
    """True for an open array ``ARRAY OF T`` (allowed only in function interfaces)."""
    b = base_of(t)
    return isinstance(b, ArrayType) and b.length is None


def field_type(t: Type, name: str) -> Type | None:
    """The type of field ``name`` of a record type, None if there is no such field."""
    b = base_of(t)
    if isinstance(b, RecordType):
        f = b.field(name)
        return f.type if f is not None else None
    return None


def element_type(t: Type) -> Type | None:
    b = base_of(t)
    return b.element if isinstance(b, ArrayType) else None


def leaf_paths(t: Type) -> list[Path]:
    """Paths of all scalar leaves of ``t`` in order; ``[()]`` for a scalar type."""
    b = base_of(t)
    if isinstance(b, RecordType):
        return [(f.name, *p) for f in b.fields for p in leaf_paths(f.type)]
    if isinstance(b, ArrayType):
        if b.length is None:
            raise ValueError("the leaves of an open array depend on its length")
        inner = leaf_paths(b.element)
        return [(i, *p) for i in range(b.length) for p in inner]
    return [()]


def subpath_type(t: Type, path: Path) -> Type | None:
    """The type reached from ``t`` by ``path`` (field names and indices), None if invalid."""
    for step in path:
        b = base_of(t)
        if isinstance(step, str) and isinstance(b, RecordType):
            f = b.field(step)
            if f is None:
                return None
            t = f.type
        elif (
            isinstance(step, int)
            and not isinstance(step, bool)
            and isinstance(b, ArrayType)
            and 0 <= step < (b.length if b.length is not None else INT_MAX)
        ):
            t = b.element
        else:
            return None
    return t


def _size(t: Type) -> int:
    """Number of scalar leaves (an open array counts one element)."""
    b = base_of(t)
    if isinstance(b, RecordType):
        return sum(_size(f.type) for f in b.fields)
    if isinstance(b, ArrayType):
        return (b.length or 1) * _size(b.element)
    return 1


def _order(base: Type, value: Value) -> int | float:
    """Ordering key of a scalar value: enum position, character code or the number."""
    b = base_of(base)
    if isinstance(b, EnumType):
        return b.values.index(str(value))
    if isinstance(value, str):
        return ord(value)
    return value  # type: ignore[return-value]


# --------------------------------------------------------------------------- compatibility


def compatible(target: Type, source: Type) -> bool:
    """May a value of ``source`` be assigned/connected to ``target``?

    Re-definitions are their base; a subrange is its base (both ways, values checked at
    run time); named types are equal only by name (and definition); anonymous arrays
    are structural; an open array on either side accepts any length. No implicit
    INTEGER <-> REAL conversion.
    """
    t, s = base_of(target), base_of(source)
    if isinstance(t, ScalarType) and isinstance(s, ScalarType):
        # STRINGs of different capacity are compatible; the length is checked at run time.
        return t.kind == s.kind
    if isinstance(t, ArrayType) and isinstance(s, ArrayType):
        if t.name is not None and s.name is not None:
            return t == s
        if t.length is not None and s.length is not None and t.length != s.length:
            return False
        return compatible(t.element, s.element)
    return t == s


# --------------------------------------------------------------------------- values


def check_value(t: Type, value: object) -> str | None:
    """None if the JSON value conforms to ``t``, else a short message saying why not."""
    return _check(t, value, ())


def coerce_value(t: Type, value: object) -> Value:
    """The canonical Python value of a conforming JSON value (int -> float for REAL).

    Raises ValueError with the check_value() message if it does not conform.
    """
    msg = check_value(t, value)
    if msg is not None:
        raise ValueError(msg)
    return _coerce(t, value)


def _coerce(t: Type, value: object) -> Value:
    b = base_of(t)
    if isinstance(b, ScalarType):
        if b.kind == "REAL":
            return float(value)  # type: ignore[arg-type]
        if b.kind == "INTEGER":
            return int(value)  # type: ignore[call-overload]
        if b.kind == "BOOLEAN":
            return bool(value)
        return str(value)
    if isinstance(b, EnumType):
        return str(value)
    if isinstance(b, RecordType):
        d: dict[str, object] = value  # type: ignore[assignment]
        return {f.name: _coerce(f.type, d[f.name]) for f in b.fields}
    if isinstance(b, ArrayType):
        return [_coerce(b.element, v) for v in value]  # type: ignore[attr-defined]
    raise TypeError(f"unknown type {t!r}")


def _path_text(path: Path) -> str:
    out = ""
    for step in path:
        out += f"[{step}]" if isinstance(step, int) else (f".{step}" if out else step)
    return out


def _at(path: Path, msg: str) -> str:
    return f"{_path_text(path)}: {msg}" if path else msg


def _show(value: object) -> str:
    """A JSON value as a user sees it in a message."""
    if isinstance(value, bool):
        return "TRUE" if value else "FALSE"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int | str | list | dict) or value is None:
        try:
            text = json.dumps(value, ensure_ascii=False)
        except (TypeError, ValueError):
            text = repr(value)
        return text if len(text) <= 40 else text[:37] + "..."
    return repr(value)


def _article(name: str) -> str:
    return "an" if name[:1].upper() in "AEIOU" else "a"


def _check(t: Type, value: object, path: Path) -> str | None:
    if isinstance(t, RedefinedType):
        return _check(t.base, value, path)
    if isinstance(t, SubrangeType):
        msg = _check(t.base, value, path)
        if msg is not None:
            return msg
        v = _coerce(t.base, value)
        if not t.contains(v):
            return _at(
                path,
                f"{format_value(t.base, v)} is outside "
                f"{format_value(t.base, t.low)}..{format_value(t.base, t.high)}",
            )
        return None
    if isinstance(t, ScalarType):
        return _check_scalar(t, value, path)
    if isinstance(t, EnumType):
        if isinstance(value, str) and value in t.values:
            return None
        shown = ", ".join(t.values[:8]) + (", ..." if len(t.values) > 8 else "")
        return _at(path, f"{_show(value)} is not a value of {t.name} ({shown})")
    if isinstance(t, RecordType):
        if not isinstance(value, dict):
            return _at(path, f"value {_show(value)} is not a {t.name} record")
        for f in t.fields:
            if f.name not in value:
                return f"field '{_path_text((*path, f.name))}' is missing"
            msg = _check(f.type, value[f.name], (*path, f.name))
            if msg is not None:
                return msg
        for key in value:
            if t.field(str(key)) is None:
                names = ", ".join(f.name for f in t.fields)
                return _at(path, f"unknown field '{key}' ({t.name} has {names})")
        return None
    if isinstance(t, ArrayType):
        if not isinstance(value, list):
            name = format_type(t)
            return _at(path, f"value {_show(value)} is not {_article(name)} {name}")
        if t.length is not None and len(value) != t.length:
            return _at(path, f"expected {t.length} elements, got {len(value)}")
        for i, v in enumerate(value):
            msg = _check(t.element, v, (*path, i))
            if msg is not None:
                return msg
        return None
    raise TypeError(f"unknown type {t!r}")


def _check_scalar(t: ScalarType, value: object, path: Path) -> str | None:
    kind = t.kind
    wrong = _at(path, f"value {_show(value)} is not {_article(kind)} {kind}")
    if kind == "BOOLEAN":
        return None if isinstance(value, bool) else wrong
    if kind == "INTEGER":
        if isinstance(value, bool) or not isinstance(value, int):
            return wrong
        if not INT_MIN <= value <= INT_MAX:
            return _at(path, f"{value} is outside the INTEGER range {INT_MIN}..{INT_MAX}")
        return None
    if kind == "REAL":
        if isinstance(value, bool) or not isinstance(value, int | float):
            return wrong
        try:
            finite = math.isfinite(float(value))
        except OverflowError:
            finite = False
        return None if finite else _at(path, f"value {_show(value)} is not a finite REAL")
    if not isinstance(value, str):
        return wrong
    bad = next((c for c in value if ord(c) > 255), None)
    if bad is not None:
        return _at(path, f"character {bad!r} is not an 8-bit character")
    if kind == "CHAR":
        return None if len(value) == 1 else _at(path, f"{_show(value)} is not one CHAR")
    if "\0" in value:
        return _at(path, "a STRING cannot contain the character 0C")
    if t.capacity is not None and len(value) > t.capacity:
        return _at(path, f"string of {len(value)} characters exceeds the capacity {t.capacity}")
    return None


def format_real(x: float) -> str:
    """A REAL as the language writes it: always with a '.', exponent as ``E``."""
    r = repr(float(x))
    if not math.isfinite(x):
        return r  # only ever shown in messages: no literal denotes it
    mantissa, sep, exponent = r.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return f"{mantissa}E{int(exponent)}" if sep else mantissa


def format_value(t: Type, value: Value) -> str:
    """A value of ``t`` as a user reads it (TRUE, 0.5, "text", Idle, {x: 1.0}, [1, 2])."""
    b = base_of(t)
    if isinstance(b, ScalarType):
        if b.kind == "BOOLEAN":
            return "TRUE" if value else "FALSE"
        if b.kind == "REAL" and isinstance(value, int | float):
            return format_real(float(value))
        if b.kind in ("CHAR", "STRING") and isinstance(value, str):
            if b.kind == "CHAR" and not value.isprintable():
                return f"{ord(value):o}C"
            return f"'{value}'" if '"' in value else f'"{value}"'
        return str(value)
    if isinstance(b, RecordType) and isinstance(value, dict):
        inner = ", ".join(
            f"{f.name}: {format_value(f.type, value[f.name])}" for f in b.fields if f.name in value
        )
        return "{" + inner + "}"
    if isinstance(b, ArrayType) and isinstance(value, list):
        return "[" + ", ".join(format_value(b.element, v) for v in value) + "]"
    return str(value)


# --------------------------------------------------------------------------- type expressions


class TypeExprError(ValueError):
    """A malformed or unresolvable type expression; ``pos`` is a character offset."""

    def __init__(self, message: str, pos: int) -> None:
        super().__init__(message)
        self.message = message
        self.pos = pos


@dataclass(frozen=True)
class TypeRef:
    """A type name (possibly qualified, e.g. ``std.Pose``). Positions never compare."""

    name: str
    pos: int = field(default=0, compare=False)


@dataclass(frozen=True)
class ArrayOf:
    """``ARRAY length OF element``; ``length=None`` for ``ARRAY OF element``."""

    length: int | None
    element: TypeExpr
    pos: int = field(default=0, compare=False)


TypeExpr: TypeAlias = TypeRef | ArrayOf

_TYPE_TOKEN = re.compile(
    r"\s*(?:(?P<name>[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)"
    r"|(?P<int>[0-9]+)|(?P<op>[\[\]]))"
)


def _column(pos: int) -> str:
    return f"column {pos + 1}"


def parse_type_expr(text: str) -> TypeExpr:
    """Parse ``NAME``, ``ARRAY n OF T`` (also ``ARRAY [n] OF T``) or ``ARRAY OF T``."""
    if len(text) > MAX_TYPE_EXPR_LENGTH:
        raise TypeExprError(
            f"type expression is too long ({len(text)} characters, at most {MAX_TYPE_EXPR_LENGTH})",
            0,
        )
    tokens: list[tuple[str, str, int]] = []
    pos = 0
    while pos < len(text):
        if text[pos:].strip() == "":
            break
        m = _TYPE_TOKEN.match(text, pos)
        if m is None or m.lastgroup is None:
            bad = pos + len(text[pos:]) - len(text[pos:].lstrip())
            raise TypeExprError(f"unexpected character {text[bad]!r} at {_column(bad)}", bad)
        start = m.start(m.lastgroup)
        tokens.append((m.lastgroup, m.group(m.lastgroup), start))
        pos = m.end()
    if not tokens:
        raise TypeExprError("empty type expression", 0)
    tokens.append(("end", "", len(text)))

    def fail(i: int, expected: str) -> TypeExprError:
        kind, tok, p = tokens[i]
        found = "the end" if kind == "end" else f"'{tok}'"
        hint = ""
        if kind == "name" and tok.upper() in ("ARRAY", "OF") and tok != tok.upper():
            hint = f" (keywords are upper case: {tok.upper()})"
        return TypeExprError(f"expected {expected} at {_column(p)}, found {found}{hint}", p)

    # Iterative, so a long chain of ARRAY prefixes cannot exhaust the stack.
    prefixes: list[tuple[int | None, int]] = []
    i = 0
    while tokens[i][:2] == ("name", "ARRAY"):
        start = tokens[i][2]
        if len(prefixes) >= MAX_TYPE_DEPTH:
            raise TypeExprError(
                f"type is nested too deeply (more than {MAX_TYPE_DEPTH} arrays)", start
            )
        i += 1
        length: int | None = None
        bracket = tokens[i][:2] == ("op", "[")
        if bracket:
            i += 1
        if tokens[i][0] == "int":
            length = int(tokens[i][1])
            if length < 1:
                raise TypeExprError(
                    f"array length must be positive, got {length} at {_column(tokens[i][2])}",
                    tokens[i][2],
                )
            i += 1
        elif bracket:
            raise fail(i, "an array length")
        if bracket:
            if tokens[i][:2] != ("op", "]"):
                raise fail(i, "']'")
            i += 1
        if tokens[i][:2] != ("name", "OF"):
            raise fail(i, "'OF'" if length is not None else "an array length or 'OF'")
        i += 1
        prefixes.append((length, start))
    kind, tok, p = tokens[i]
    if kind != "name" or tok in KEYWORDS:
        raise fail(i, "a type name")
    i += 1
    if tokens[i][0] != "end":
        raise fail(i, "the end of the type")
    node: TypeExpr = TypeRef(tok, p)
    for length, start in reversed(prefixes):
        node = ArrayOf(length, node, start)
    return node


def resolve_type_expr(expr: str | TypeExpr, lookup: Callable[[str], Type | None]) -> Type:
    """The Type denoted by a type expression; predefined names cannot be shadowed."""
    node = parse_type_expr(expr) if isinstance(expr, str) else expr
    chain: list[ArrayOf] = []
    while isinstance(node, ArrayOf):
        chain.append(node)
        node = node.element
    t: Type | None = PREDEFINED.get(node.name)
    if t is None:
        t = lookup(node.name)
    if t is None:
        raise TypeExprError(f"unknown type '{node.name}'", node.pos)
    for a in reversed(chain):
        try:
            t = ArrayType(None, a.length, t)
        except ValueError as e:
            raise TypeExprError(str(e), a.pos) from None
    return t


def format_type(t: Type) -> str:
    """A type as the user writes it: its name, or ``ARRAY n OF T`` when anonymous."""
    if t.name is not None:
        return t.name
    if isinstance(t, ArrayType):
        size = "" if t.length is None else f"{t.length} "
        return f"ARRAY {size}OF {format_type(t.element)}"
    return repr(t)
