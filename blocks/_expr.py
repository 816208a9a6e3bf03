"""Expressions (docs/expressions.md): parser with positions, type checker, reference evaluator.

One small Modula-2 flavoured grammar serves the expression evaluator, CASE, WAIT and
conditions. The parser is hand-written recursive descent with hard limits on length and
nesting, so no user text can exhaust the stack; nothing here ever calls ``eval``/``exec``.
The evaluator is the reference semantics: the Python and C code generators are tested
against it, so every corner (C99 DIV/MOD, overflow, IEEE REAL) is decided here.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Literal as _Lit
from typing import TypeAlias

from ._types import (
    BOOLEAN,
    CHAR,
    INT_MAX,
    INT_MIN,
    INTEGER,
    KEYWORDS,
    REAL,
    STRING,
    ArrayType,
    EnumType,
    RecordType,
    ScalarType,
    Type,
    Value,
    base_of,
    check_value,
    coerce_value,
    compatible,
    format_real,
    format_type,
)

Span: TypeAlias = tuple[int, int]

MAX_LENGTH = 2000
MAX_DEPTH = 100

# Name -> number of arguments. NOW() is parsed into its own node.
FUNCTIONS: Mapping[str, int] = {
    "ABS": 1,
    "SQRT": 1,
    "SIN": 1,
    "COS": 1,
    "TAN": 1,
    "EXP": 1,
    "LN": 1,
    "ATAN2": 2,
    "MIN": 2,
    "MAX": 2,
    "FLOAT": 1,
    "TRUNC": 1,
    "LIMIT": 3,
    "NOW": 0,
}

# --------------------------------------------------------------------------- errors


class ExprError(Exception):
    """Base of all expression errors: ``message``, ``span`` (character offsets), ``code``."""

    code: str = "error"

    def __init__(self, message: str, span: Span) -> None:
        super().__init__(message)
        self.message = message
        self.span = span

    @property
    def pos(self) -> int:
        return self.span[0]


class ExprSyntaxError(ExprError):
    code = "syntax"

    def __init__(self, message: str, pos: int, end: int | None = None) -> None:
        super().__init__(message, (pos, pos if end is None else end))


class ExprTypeError(ExprError):
    """A type error. ``code`` is "type", or the run-time code ("div_by_zero", "range", ...)
    when a constant part of the expression is certain to fail at run time."""

    def __init__(self, message: str, span: Span, code: str = "type") -> None:
        super().__init__(message, span)
        self.code = code


RuntimeCode: TypeAlias = _Lit["div_by_zero", "overflow", "range", "domain"]


class ExprRuntimeError(ExprError):
    def __init__(self, code: RuntimeCode, message: str, span: Span) -> None:
        super().__init__(message, span)
        self.code = code


# --------------------------------------------------------------------------- AST
# Spans never take part in equality, so two parses of the same text at different
# offsets (or a printed and re-parsed tree) compare equal.

_NOSPAN: Span = (0, 0)


@dataclass(frozen=True)
class Literal:
    value: Value
    type: Type
    span: Span = dataclasses.field(default=_NOSPAN, compare=False)


@dataclass(frozen=True)
class Name:
    ident: str
    span: Span = dataclasses.field(default=_NOSPAN, compare=False)


@dataclass(frozen=True)
class Now:
    span: Span = dataclasses.field(default=_NOSPAN, compare=False)


@dataclass(frozen=True)
class Field:
    obj: Expr
    field: str
    span: Span = dataclasses.field(default=_NOSPAN, compare=False)


@dataclass(frozen=True)
class Index:
    obj: Expr
    index: Expr
    span: Span = dataclasses.field(default=_NOSPAN, compare=False)


@dataclass(frozen=True)
class Unary:
    op: str  # "NOT", "-", "+"
    operand: Expr
    span: Span = dataclasses.field(default=_NOSPAN, compare=False)


@dataclass(frozen=True)
class Binary:
    op: str  # canonical spelling: "AND" for "&", "#" for "<>"
    left: Expr
    right: Expr
    span: Span = dataclasses.field(default=_NOSPAN, compare=False)


@dataclass(frozen=True)
class Call:
    func: str
    args: tuple[Expr, ...]
    span: Span = dataclasses.field(default=_NOSPAN, compare=False)


Expr: TypeAlias = Literal | Name | Now | Field | Index | Unary | Binary | Call


def _children(e: Expr) -> tuple[Expr, ...]:
    if isinstance(e, Field):
        return (e.obj,)
    if isinstance(e, Index):
        return (e.obj, e.index)
    if isinstance(e, Unary):
        return (e.operand,)
    if isinstance(e, Binary):
        return (e.left, e.right)
    if isinstance(e, Call):
        return e.args
    return ()


# --------------------------------------------------------------------------- lexer

_DIGITS = "0123456789"
_IDENT_START = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz_"
_IDENT_CHARS = _IDENT_START + _DIGITS
_RELATIONS = {"=": "=", "#": "#", "<>": "#", "<": "<", "<=": "<=", ">": ">", ">=": ">="}
_ADD_OPS = {"+": "+", "-": "-", "OR": "OR"}
_MUL_OPS = {"*": "*", "/": "/", "DIV": "DIV", "MOD": "MOD", "AND": "AND", "&": "AND"}
_PREC = {
    **{op: 1 for op in ("=", "#", "<", "<=", ">", ">=")},
    **{op: 2 for op in ("+", "-", "OR")},
    **{op: 3 for op in ("*", "/", "DIV", "MOD", "AND")},
}
_UNARY_PREC = 4
_ATOM_PREC = 5
_BINARY_OPS = {**_RELATIONS, **_ADD_OPS, **_MUL_OPS}
_UNARY_OPS = {"NOT": "NOT", "~": "NOT", "-": "-", "+": "+"}
# Common habits from other languages, answered with the spelling used here.
_HINTS = {
    "!=": "use # or <> for 'not equal'",
    "==": "use a single = to compare",
    ":=": "':=' assigns; use = to compare",
    "&&": "use AND",
    "||": "use OR",
    "|": "use OR",
    "!": "use NOT (or #, <> for 'not equal')",
    "^": "there is no power operator; multiply (x * x) or use EXP and LN",
    "%": "use MOD",
}


@dataclass(frozen=True)
class _Token:
    kind: str  # "int", "real", "char", "string", "ident", "op", "end"
    text: str
    pos: int
    end: int
    value: Value = 0


def _where(text: str, pos: int) -> str:
    line = text.count("\n", 0, pos)
    col = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return f"column {col}" if line == 0 else f"line {line + 1}, column {col}"


def _lex(text: str) -> list[_Token]:
    out: list[_Token] = []
    i, n = 0, len(text)

    def fail(msg: str, pos: int, end: int | None = None, note: str = "") -> ExprSyntaxError:
        return ExprSyntaxError(f"{msg} at {_where(text, pos)}{note}", pos, end)

    while i < n:
        ch = text[i]
        if ch in " \t\r\n":
            i += 1
        elif ch in _DIGITS:
            j = i
            while j < n and text[j] in _DIGITS:
                j += 1
            if j < n and text[j] == ".":
                j += 1
                while j < n and text[j] in _DIGITS:
                    j += 1
                if j < n and text[j] == "E":
                    k = j + 1
                    if k < n and text[k] in "+-":
                        k += 1
                    if k >= n or text[k] not in _DIGITS:
                        raise fail("expected digits after E in the REAL literal", k)
                    while k < n and text[k] in _DIGITS:
                        k += 1
                    j = k
                value: Value = float(text[i:j])
                if math.isinf(value):
                    raise fail(f"REAL literal {text[i:j]} is too large", i, j)
                kind = "real"
            elif j < n and text[j] == "C" and (j + 1 >= n or text[j + 1] not in _IDENT_CHARS):
                digits = text[i:j]
                if any(d in "89" for d in digits):
                    raise fail(f"character code {digits}C must be octal (digits 0-7)", i, j + 1)
                code = int(digits, 8)
                if code > 255:
                    raise fail(f"character code {digits}C is not 8-bit (at most 377C)", i, j + 1)
                value, kind = chr(code), "char"
                j += 1
            else:
                value = int(text[i:j])
                if value > INT_MAX:
                    raise fail(
                        f"INTEGER literal {text[i:j]} is out of range (at most {INT_MAX})", i, j
                    )
                kind = "int"
            if j < n and text[j] in _IDENT_CHARS:
                k = j
                while k < n and text[k] in _IDENT_CHARS:
                    k += 1
                note = ""
                if text[j] in "eE":
                    note = " (a REAL needs a '.' and an upper-case E, e.g. 1.0E3)"
                raise fail(f"invalid number '{text[i:k]}'", i, k, note)
            out.append(_Token(kind, text[i:j], i, j, value))
            i = j
        elif ch in _IDENT_START:
            j = i
            while j < n and text[j] in _IDENT_CHARS:
                j += 1
            out.append(_Token("ident", text[i:j], i, j))
            i = j
        elif ch in "\"'":
            j = i + 1
            while j < n and text[j] != ch and text[j] not in "\r\n":
                j += 1
            if j >= n or text[j] != ch:
                raise fail("unterminated string (it must end on the same line)", i, j)
            body = text[i + 1 : j]
            bad = next((c for c in body if ord(c) > 255 or c == "\0"), None)
            if bad is not None:
                at = i + 1 + body.index(bad)
                raise fail(f"character {bad!r} is not allowed in a string", at, at + 1)
            out.append(_Token("string", text[i : j + 1], i, j + 1, body))
            i = j + 1
        else:
            two = text[i : i + 2]
            if two in _HINTS:
                raise fail(f"unexpected '{two}'", i, i + 2, f" ({_HINTS[two]})")
            if two in ("<=", ">=", "<>"):
                out.append(_Token("op", two, i, i + 2))
                i += 2
            elif ch in "+-*/=#<>()[].,~&":
                out.append(_Token("op", ch, i, i + 1))
                i += 1
            elif ch in _HINTS:
                raise fail(f"unexpected '{ch}'", i, i + 1, f" ({_HINTS[ch]})")
            else:
                raise fail(f"unexpected character {ch!r}", i, i + 1)
    out.append(_Token("end", "", n, n))
    return out


# --------------------------------------------------------------------------- parser


def parse_expr(text: str) -> Expr:
    """Parse one expression; raises ExprSyntaxError (with a character position).

    The trees are immutable, so a text parsed lately gives the same tree again: the
    checker, the resolve pass and the lowering each parse every formula, and a program
    writes the same formula on many elements (a bad text is parsed again each time, to
    raise its error)."""
    if len(text) > MAX_LENGTH:
        raise ExprSyntaxError(
            f"expression is too long ({len(text)} characters, at most {MAX_LENGTH})", 0
        )
    return _parsed(text)


@functools.lru_cache(maxsize=8192)
def _parsed(text: str) -> Expr:
    return _Parser(text).parse()


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.toks = _lex(text)
        self.i = 0
        self.nesting = 0

    # -- helpers
    def peek(self) -> _Token:
        return self.toks[self.i]

    def next(self) -> _Token:
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def is_op(self, *texts: str) -> bool:
        tok = self.toks[self.i]
        return tok.kind in ("op", "ident") and tok.text in texts

    def error(self, msg: str, tok: _Token, note: str = "") -> ExprSyntaxError:
        where = _where(self.text, tok.pos)
        return ExprSyntaxError(f"{msg} at {where}{note}", tok.pos, tok.end)

    def unexpected(self, tok: _Token, expected: str | None = None) -> ExprSyntaxError:
        found = "the end of the expression" if tok.kind == "end" else f"'{tok.text}'"
        hint = ""
        if tok.kind == "ident" and tok.text != tok.text.upper():
            up = tok.text.upper()
            if up in KEYWORDS or up in FUNCTIONS:
                hint = f" (keywords and functions are upper case: {up})"
        if expected is None:
            return self.error(f"unexpected {found}", tok, hint)
        if tok.kind == "end":
            return self.error(f"expected {expected}", tok)
        return self.error(f"expected {expected}, found {found}", tok, hint)

    def expect(self, text: str) -> _Token:
        if not self.is_op(text):
            raise self.unexpected(self.peek(), f"'{text}'")
        return self.next()

    def enter(self, tok: _Token) -> None:
        self.nesting += 1
        if self.nesting > MAX_DEPTH:
            raise self.error(f"expression is nested too deeply (more than {MAX_DEPTH} levels)", tok)

    # -- grammar
    def parse(self) -> Expr:
        if self.peek().kind == "end":
            raise ExprSyntaxError("empty expression", 0)
        e = self.expression()
        if self.peek().kind != "end":
            raise self.unexpected(self.peek())
        _check_depth(self.text, e)
        return e

    def expression(self) -> Expr:
        # Binary operators by precedence climbing over explicit stacks: one Python frame
        # per nesting level instead of one per precedence level (see MAX_DEPTH).
        operands = [self.factor()]
        ops: list[str] = []
        relation: _Token | None = None
        while True:
            tok = self.peek()
            if tok.kind not in ("op", "ident") or tok.text not in _BINARY_OPS:
                break
            op = _BINARY_OPS[tok.text]
            if _PREC[op] == 1:
                if relation is not None:
                    raise self.error(
                        "comparisons cannot be chained",
                        tok,
                        ": AND and OR bind tighter than comparisons, so write "
                        "(a < b) AND (c < d) with parentheses",
                    )
                relation = tok
            self.next()
            while ops and _PREC[ops[-1]] >= _PREC[op]:
                _reduce(operands, ops)
            ops.append(op)
            operands.append(self.factor())
        while ops:
            _reduce(operands, ops)
        return operands[0]

    def factor(self) -> Expr:
        """Prefix operators, an operand, then selectors. One function on purpose: every
        nesting level (parenthesis, argument, index) costs two frames, expression() and
        this one. Prefix operators are collected in a loop, so "- - - x" costs none."""
        prefix: list[_Token] = []
        while self.is_op(*_UNARY_OPS):
            prefix.append(self.next())
        tok = self.next()
        e: Expr
        selectable = True  # selectors follow names, calls and (...), not bare literals
        if tok.kind in ("int", "real", "char", "string"):
            t = {"int": INTEGER, "real": REAL, "char": CHAR, "string": STRING}[tok.kind]
            e, selectable = Literal(tok.value, t, (tok.pos, tok.end)), False
        elif tok.kind == "ident" and tok.text in ("TRUE", "FALSE"):
            e, selectable = Literal(tok.text == "TRUE", BOOLEAN, (tok.pos, tok.end)), False
        elif tok.kind == "ident" and tok.text not in KEYWORDS and self.is_op("("):
            self.check_function(tok)
            self.enter(self.next())
            args: list[Expr] = []
            if not self.is_op(")"):
                args.append(self.expression())
                while self.is_op(","):
                    self.next()
                    args.append(self.expression())
            if not self.is_op(")"):
                raise self.unexpected(self.peek(), "',' or ')'")
            close = self.next()
            self.nesting -= 1
            if tok.text == "NOW":
                if args:
                    raise self.error("NOW() takes no arguments", tok)
                e = Now((tok.pos, close.end))
            else:
                e = Call(tok.text, tuple(args), (tok.pos, close.end))
        elif tok.kind == "ident" and tok.text not in KEYWORDS:
            e = Name(tok.text, (tok.pos, tok.end))
        elif tok.kind == "op" and tok.text == "(":
            self.enter(tok)
            inner = self.expression()
            close = self.expect(")")
            self.nesting -= 1
            e = dataclasses.replace(inner, span=(tok.pos, close.end))
        else:
            raise self.unexpected(tok, "an operand")
        while selectable and self.is_op(".", "["):
            sel = self.next()
            if sel.text == ".":
                name = self.next()
                if name.kind != "ident" or name.text in KEYWORDS:
                    raise self.unexpected(name, "a field name after '.'")
                e = Field(e, name.text, (e.span[0], name.end))
            else:
                self.enter(sel)
                index = self.expression()
                close = self.expect("]")
                self.nesting -= 1
                e = Index(e, index, (e.span[0], close.end))
        for op in reversed(prefix):
            e = Unary(_UNARY_OPS[op.text], e, (op.pos, e.span[1]))
        return e

    def check_function(self, name: _Token) -> None:
        func = name.text
        if func not in FUNCTIONS:
            if func.upper() in FUNCTIONS:
                note = f"; did you mean {func.upper()}?"
            else:
                note = f" (functions: {', '.join(f'{f}()' for f in FUNCTIONS)})"
            raise self.error(f"unknown function '{func}'", name, note)


def _reduce(operands: list[Expr], ops: list[str]) -> None:
    right, left = operands.pop(), operands.pop()
    operands.append(Binary(ops.pop(), left, right, (left.span[0], right.span[1])))


def _check_depth(text: str, e: Expr) -> None:
    """Reject trees deeper than MAX_DEPTH (e.g. a long chain of '+'), iteratively, so
    that every recursive walk over a parsed tree (checker, evaluator, printers, code
    generators) stays far from Python's recursion limit."""
    stack: list[tuple[Expr, int]] = [(e, 0)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ExprSyntaxError(
                f"expression is nested too deeply (more than {MAX_DEPTH} levels) "
                f"at {_where(text, node.span[0])}",
                node.span[0],
                node.span[1],
            )
        stack.extend((c, depth + 1) for c in _children(node))


# --------------------------------------------------------------------------- printer


def _prec(e: Expr) -> int:
    if isinstance(e, Binary):
        return _PREC[e.op]
    if isinstance(e, Unary):
        return _UNARY_PREC
    return _ATOM_PREC


def format_expr(expr: Expr) -> str:
    """Canonical source text; parse_expr(format_expr(e)) == e (spans aside)."""
    if isinstance(expr, Literal):
        return _format_literal(expr)
    if isinstance(expr, Name):
        return expr.ident
    if isinstance(expr, Now):
        return "NOW()"
    if isinstance(expr, Field | Index):
        obj = format_expr(expr.obj)
        if not isinstance(expr.obj, Name | Field | Index | Call | Now):
            obj = f"({obj})"
        if isinstance(expr, Field):
            return f"{obj}.{expr.field}"
        return f"{obj}[{format_expr(expr.index)}]"
    if isinstance(expr, Call):
        args: list[str] = []
        for a in expr.args:  # a loop, not a generator: one frame less per level
            args.append(format_expr(a))
        return f"{expr.func}({', '.join(args)})"
    if isinstance(expr, Unary):
        inner = format_expr(expr.operand)
        if isinstance(expr.operand, Binary | Unary):
            inner = f"({inner})"
        return f"NOT {inner}" if expr.op == "NOT" else f"{expr.op}{inner}"
    if isinstance(expr, Binary):
        p = _PREC[expr.op]
        left, right = format_expr(expr.left), format_expr(expr.right)
        # Left-associative levels; relations do not associate at all.
        if _prec(expr.left) < p or (p == 1 and _prec(expr.left) == 1):
            left = f"({left})"
        if _prec(expr.right) <= p:
            right = f"({right})"
        return f"{left} {expr.op} {right}"
    raise TypeError(f"not an expression: {expr!r}")


def _format_literal(lit: Literal) -> str:
    b = base_of(lit.type)
    v = lit.value
    if isinstance(b, ScalarType):
        if b.kind == "BOOLEAN":
            return "TRUE" if v else "FALSE"
        if b.kind == "CHAR" and isinstance(v, str):
            return f"{ord(v):o}C"  # octal: the only CHAR literal that is not a STRING
        if b.kind == "STRING" and isinstance(v, str):
            if '"' not in v:
                return f'"{v}"'
            if "'" not in v:
                return f"'{v}'"
            raise ValueError("a string literal cannot contain both kinds of quote")
        if isinstance(v, int | float) and not isinstance(v, bool):
            if b.kind == "REAL" and not math.isfinite(v):
                raise ValueError(f"no literal denotes the REAL {v!r}")
            text = format_real(float(v)) if b.kind == "REAL" else str(v)
            # A negative literal is written as a negation, so keep it one operand.
            return f"({text})" if math.copysign(1.0, v) < 0 else text
    return str(v)


# --------------------------------------------------------------------------- names


def _walk(e: Expr) -> Iterator[Expr]:
    """Nodes in source order (pre-order, left to right)."""
    yield e
    for c in _children(e):
        yield from _walk(c)


def free_names(expr: Expr) -> list[str]:
    """Root names the expression refers to, in order of appearance, without duplicates."""
    seen: dict[str, None] = {}
    for node in _walk(expr):
        if isinstance(node, Name):
            seen.setdefault(node.ident)
    return list(seen)


def uses_now(expr: Expr) -> bool:
    return any(isinstance(node, Now) for node in _walk(expr))


# --------------------------------------------------------------------------- type checker

SymbolKind: TypeAlias = _Lit[
    "input", "output", "variable", "device", "attribute", "field", "constant"
]


@dataclass(frozen=True)
class Symbol:
    """What a name denotes. ``value`` is known for attributes and constants (folding)."""

    kind: SymbolKind
    type: Type
    value: Value | None = dataclasses.field(default=None, hash=False)


Lookup: TypeAlias = Callable[[str], Symbol | None]


@dataclass(frozen=True, eq=False)
class TypedExpr:
    """A type-checked node: the source node, its result type, its typed operands (in
    source order), the Symbol of a Name, and its value when known at check time."""

    expr: Expr
    type: Type
    args: tuple[TypedExpr, ...] = ()
    symbol: Symbol | None = None
    value: Value | None = None


_CONSTANT_KINDS = ("attribute", "constant")


def typecheck(expr: Expr | str, lookup: Lookup) -> TypedExpr:
    """Type-check (parsing first if given text). Raises ExprSyntaxError/ExprTypeError."""
    if isinstance(expr, str):
        expr = parse_expr(expr)
    return _Checker(lookup).check(expr)


def typecheck_expected(expr: Expr | str, lookup: Lookup, expected: Type) -> TypedExpr:
    """Type-check and require a result compatible with ``expected`` (e.g. BOOLEAN for a
    condition). A known constant value must also fit (a subrange, a STRING capacity)."""
    return expect(typecheck(expr, lookup), expected)


def expect(typed: TypedExpr, expected: Type) -> TypedExpr:
    """`typecheck_expected`'s rule on an expression already type-checked."""
    if _is_kind(expected, "CHAR"):
        typed = _as_char(typed)
    span = typed.expr.span
    if not compatible(expected, typed.type):
        msg = f"the expression must be {_tname(expected)}, got {_tname(typed.type)}"
        if _is_kind(expected, "REAL") and _is_kind(typed.type, "INTEGER"):
            msg += f" ({_int_hint(typed)})"
        elif _is_kind(expected, "INTEGER") and _is_kind(typed.type, "REAL"):
            msg += " (convert with TRUNC(...))"
        raise ExprTypeError(msg, span)
    if typed.value is not None:
        problem = check_value(expected, typed.value)
        if problem is not None:
            raise ExprTypeError(problem, span, "range")
    return typed


def is_constant(typed: TypedExpr) -> bool:
    """True if only literals, attributes and constants are involved (no NOW(), no
    inputs, variables, devices)."""
    e = typed.expr
    if isinstance(e, Now):
        return False
    if isinstance(e, Name):
        return typed.symbol is not None and typed.symbol.kind in _CONSTANT_KINDS
    for a in typed.args:  # noqa: SIM110 - a loop, not all(...): one frame less per level
        if not is_constant(a):
            return False
    return True


def _is_kind(t: Type, kind: str) -> bool:
    b = base_of(t)
    return isinstance(b, ScalarType) and b.kind == kind


def _tname(t: Type) -> str:
    """A type for a message, with what it stands for when that is not obvious."""
    b = base_of(t)
    return format_type(t) if b is t else f"{format_type(t)} ({format_type(b)})"


def _int_literal(t: TypedExpr) -> int | None:
    e = t.expr
    if isinstance(e, Unary) and e.op == "-":
        inner = _int_literal(t.args[0])
        return None if inner is None else -inner
    if isinstance(e, Literal) and _is_kind(e.type, "INTEGER") and isinstance(e.value, int):
        return e.value
    return None


def _int_hint(*operands: TypedExpr) -> str:
    for o in operands:
        v = _int_literal(o)
        if v is not None:
            return f"write {v}.0 instead of {v}, or convert with FLOAT(...)"
    return "convert with FLOAT(...) or TRUNC(...)"


def _as_char(t: TypedExpr) -> TypedExpr:
    """A one-character string literal where a CHAR is expected is that CHAR."""
    e = t.expr
    if (
        isinstance(e, Literal)
        and _is_kind(e.type, "STRING")
        and isinstance(e.value, str)
        and len(e.value) == 1
    ):
        return dataclasses.replace(t, type=CHAR)
    return t


class _Checker:
    def __init__(self, lookup: Lookup) -> None:
        self.lookup = lookup

    def check(self, e: Expr) -> TypedExpr:
        typed: TypedExpr
        if isinstance(e, Literal):
            return TypedExpr(e, e.type, value=e.value)
        if isinstance(e, Name):
            return self._name(e)
        if isinstance(e, Now):
            return TypedExpr(e, REAL)
        if isinstance(e, Field):
            typed = self._field(e)
        elif isinstance(e, Index):
            typed = self._index(e)
        elif isinstance(e, Unary):
            typed = self._unary(e)
        elif isinstance(e, Binary):
            typed = self._binary(e)
        elif isinstance(e, Call):
            typed = self._call(e)
        else:
            raise TypeError(f"not an expression: {e!r}")
        # Fold what is known now (literals, attributes): the code generators emit the
        # value, and a constant part that must fail is reported before the program runs.
        values: list[Value] = []
        for a in typed.args:
            if a.value is None:
                return typed
            values.append(a.value)
        try:
            value = _apply(typed, values)
        except ExprRuntimeError as err:
            raise ExprTypeError(err.message, err.span, err.code) from None
        return dataclasses.replace(typed, value=value)

    def _name(self, e: Name) -> TypedExpr:
        sym = self.lookup(e.ident)
        if sym is None:
            msg = f"unknown name '{e.ident}'"
            up = e.ident.upper()
            if up != e.ident and (up in KEYWORDS or up in FUNCTIONS):
                msg += f"; did you mean {up}?"
            raise ExprTypeError(msg, e.span)
        value = None
        if sym.kind in _CONSTANT_KINDS and sym.value is not None:
            try:
                value = coerce_value(sym.type, sym.value)
            except ValueError as err:
                raise ExprTypeError(f"'{e.ident}' has an invalid value: {err}", e.span) from None
        return TypedExpr(e, sym.type, symbol=sym, value=value)

    def _field(self, e: Field) -> TypedExpr:
        obj = self.check(e.obj)
        rec = base_of(obj.type)
        if not isinstance(rec, RecordType):
            raise ExprTypeError(
                f"{_tname(obj.type)} is not a record; it has no field '{e.field}'", e.span
            )
        spec = rec.field(e.field)
        if spec is None:
            names = ", ".join(f.name for f in rec.fields)
            raise ExprTypeError(
                f"{format_type(obj.type)} has no field '{e.field}' (fields: {names})", e.span
            )
        return TypedExpr(e, spec.type, (obj,))

    def _index(self, e: Index) -> TypedExpr:
        obj, index = self.check(e.obj), self.check(e.index)
        arr = base_of(obj.type)
        if not isinstance(arr, ArrayType):
            raise ExprTypeError(f"only arrays can be indexed, not {_tname(obj.type)}", e.span)
        if not _is_kind(index.type, "INTEGER"):
            raise ExprTypeError(
                f"an array index must be an INTEGER, got {_tname(index.type)}", e.index.span
            )
        i = index.value
        if isinstance(i, int) and (i < 0 or (arr.length is not None and i >= arr.length)):
            raise ExprTypeError(_index_message(i, arr.length), e.index.span, "range")
        return TypedExpr(e, arr.element, (obj, index))

    def _unary(self, e: Unary) -> TypedExpr:
        operand = self.check(e.operand)
        if e.op == "NOT":
            if not _is_kind(operand.type, "BOOLEAN"):
                raise ExprTypeError(
                    f"'NOT' needs a BOOLEAN operand, got {_tname(operand.type)}", e.span
                )
            return TypedExpr(e, BOOLEAN, (operand,))
        kind = self._numeric(f"unary '{e.op}'", operand)
        return TypedExpr(e, kind, (operand,))

    def _numeric(self, what: str, t: TypedExpr) -> ScalarType:
        b = base_of(t.type)
        if isinstance(b, ScalarType) and b.kind in ("INTEGER", "REAL"):
            return INTEGER if b.kind == "INTEGER" else REAL
        raise ExprTypeError(
            f"{what} needs a number (INTEGER or REAL), got {_tname(t.type)}", t.expr.span
        )

    def _same_numeric(self, what: str, e: Expr, args: tuple[TypedExpr, ...]) -> ScalarType:
        kinds = [self._numeric(what, a) for a in args]
        if any(k != kinds[0] for k in kinds):
            raise ExprTypeError(
                f"{what} cannot mix INTEGER and REAL (there is no implicit conversion): "
                + _int_hint(*(a for a, k in zip(args, kinds, strict=True) if k == INTEGER)),
                e.span,
            )
        return kinds[0]

    def _binary(self, e: Binary) -> TypedExpr:
        left, right = self.check(e.left), self.check(e.right)
        op = e.op
        if op in ("AND", "OR"):
            for side in (left, right):
                if not _is_kind(side.type, "BOOLEAN"):
                    raise ExprTypeError(
                        f"'{op}' needs BOOLEAN operands, got {_tname(side.type)} "
                        f"({op} binds tighter than comparisons: put comparisons in "
                        "parentheses)",
                        side.expr.span,
                    )
            return TypedExpr(e, BOOLEAN, (left, right))
        if op in _RELATIONS.values():
            return self._relation(e, left, right)
        what = f"'{op}'"
        kind = self._same_numeric(what, e, (left, right))
        if op == "/" and kind == INTEGER:
            raise ExprTypeError(
                "'/' divides REALs; for INTEGER division use DIV (and MOD for the remainder)",
                e.span,
            )
        if op in ("DIV", "MOD") and kind == REAL:
            raise ExprTypeError(f"'{op}' needs INTEGER operands, got REAL; use '/'", e.span)
        if op in ("/", "DIV", "MOD") and right.value is not None and right.value == 0:
            raise ExprTypeError("division by zero", e.right.span, "div_by_zero")
        return TypedExpr(e, kind, (left, right))

    def _relation(self, e: Binary, left: TypedExpr, right: TypedExpr) -> TypedExpr:
        if _is_kind(left.type, "CHAR"):
            right = _as_char(right)
        elif _is_kind(right.type, "CHAR"):
            left = _as_char(left)
        lb, rb = base_of(left.type), base_of(right.type)
        ok = False
        if isinstance(lb, ScalarType) and isinstance(rb, ScalarType):
            if lb.kind == rb.kind:
                if lb.kind == "BOOLEAN" and e.op not in ("=", "#"):
                    raise ExprTypeError(
                        f"BOOLEAN values can only be compared with = or #, not '{e.op}'", e.span
                    )
                ok = True
            elif {lb.kind, rb.kind} == {"INTEGER", "REAL"}:
                ints = (s for s, b in ((left, lb), (right, rb)) if b.kind == "INTEGER")
                raise ExprTypeError(
                    "cannot compare INTEGER with REAL (there is no implicit conversion): "
                    + _int_hint(*ints),
                    e.span,
                )
        elif isinstance(lb, EnumType) and isinstance(rb, EnumType):
            ok = lb == rb
        elif isinstance(lb, RecordType | ArrayType) or isinstance(rb, RecordType | ArrayType):
            raise ExprTypeError(
                f"'{e.op}' compares single values, not records or arrays "
                f"({_tname(left.type)}, {_tname(right.type)})",
                e.span,
            )
        if not ok:
            raise ExprTypeError(
                f"cannot compare {_tname(left.type)} with {_tname(right.type)}", e.span
            )
        return TypedExpr(e, BOOLEAN, (left, right))

    def _call(self, e: Call) -> TypedExpr:
        f = e.func
        if f not in FUNCTIONS or f == "NOW":
            raise ExprTypeError(f"unknown function '{f}'", e.span)
        arity = FUNCTIONS[f]
        if len(e.args) != arity:
            plural = "argument" if arity == 1 else "arguments"
            raise ExprTypeError(f"{f} takes {arity} {plural}, got {len(e.args)}", e.span)
        checked: list[TypedExpr] = []
        for a in e.args:  # a loop, not a generator: one frame less per nesting level
            checked.append(self.check(a))
        args = tuple(checked)
        if f in ("ABS", "MIN", "MAX", "LIMIT"):
            result = self._same_numeric(f, e, args)
        elif f == "FLOAT":
            if not _is_kind(args[0].type, "INTEGER"):
                raise ExprTypeError(
                    f"FLOAT needs an INTEGER argument, got {_tname(args[0].type)}", e.span
                )
            result = REAL
        else:  # SQRT SIN COS TAN EXP LN ATAN2 TRUNC: REAL arguments
            for a in args:
                if not _is_kind(a.type, "REAL"):
                    hint = f" ({_int_hint(a)})" if _is_kind(a.type, "INTEGER") else ""
                    raise ExprTypeError(
                        f"{f} needs REAL arguments, got {_tname(a.type)}{hint}", a.expr.span
                    )
            result = INTEGER if f == "TRUNC" else REAL
        return TypedExpr(e, result, args)


# --------------------------------------------------------------------------- evaluator


def evaluate(typed: TypedExpr, env: Mapping[str, Value], now: float = 0.0) -> Value:
    """The reference value of a checked expression.

    ``env`` maps root names (inputs, variables, devices, attributes without a known
    value) to values; ``now`` is the value of NOW() in seconds. AND and OR evaluate
    their right operand only when needed. Raises ExprRuntimeError.
    """
    if typed.value is not None:
        return typed.value
    e = typed.expr
    if isinstance(e, Name):
        if e.ident not in env:
            raise KeyError(f"no value for '{e.ident}'")
        return _as_real(typed, env[e.ident])
    if isinstance(e, Now):
        return float(now)
    if isinstance(e, Binary) and e.op in ("AND", "OR"):
        left = evaluate(typed.args[0], env, now)
        if bool(left) == (e.op == "OR"):
            return left
        return evaluate(typed.args[1], env, now)
    values: list[Value] = []
    for a in typed.args:  # a loop, not a comprehension: one frame less per level
        values.append(evaluate(a, env, now))
    return _apply(typed, values)


def _as_real(typed: TypedExpr, v: Value) -> Value:
    """JSON writes 1.0 as 1: a REAL value from outside may arrive as an int."""
    if isinstance(v, int) and not isinstance(v, bool) and _is_kind(typed.type, "REAL"):
        return float(v)
    return v


def _int(v: int, span: Span, what: str) -> int:
    if not INT_MIN <= v <= INT_MAX:
        raise ExprRuntimeError(
            "overflow", f"INTEGER overflow in {what} (result {v} does not fit in 32 bits)", span
        )
    return v


def _index_message(i: int, length: int | None) -> str:
    if length is None:
        return f"index {i} is negative"
    return f"index {i} is outside 0..{length - 1}"


def _cdiv(a: int, b: int) -> int:
    """C99 integer division: the quotient truncated toward zero."""
    q = abs(a) // abs(b)
    return q if (a < 0) == (b < 0) else -q


def _min(a: Value, b: Value) -> Value:
    return b if b < a else a  # type: ignore[operator]


def _max(a: Value, b: Value) -> Value:
    return b if b > a else a  # type: ignore[operator]


def _apply(typed: TypedExpr, vals: list[Value]) -> Value:
    """One operation on already evaluated operands (shared by evaluator and folding)."""
    e = typed.expr
    span = e.span
    if isinstance(e, Field):
        return _as_real(typed, vals[0][e.field])  # type: ignore[index,call-overload]
    if isinstance(e, Index):
        arr, i = vals
        if not isinstance(arr, list) or not isinstance(i, int):
            raise TypeError(f"cannot index {arr!r} by {i!r}")
        if not 0 <= i < len(arr):
            raise ExprRuntimeError("range", _index_message(i, len(arr)), e.index.span)
        return _as_real(typed, arr[i])
    if isinstance(e, Unary):
        v = vals[0]
        if e.op == "NOT":
            return not v
        if e.op == "+":
            return v
        if typed.type == INTEGER:
            return _int(-int(v), span, "unary '-'")  # type: ignore[arg-type]
        return -float(v)  # type: ignore[arg-type]
    if isinstance(e, Binary):
        return _binary_op(typed, e, vals[0], vals[1])
    if isinstance(e, Call):
        return _call_op(typed, e, vals)
    raise TypeError(f"cannot evaluate {e!r}")


def _binary_op(typed: TypedExpr, e: Binary, a: Value, b: Value) -> Value:
    op, span = e.op, e.span
    if op == "AND":
        return bool(a) and bool(b)
    if op == "OR":
        return bool(a) or bool(b)
    if op in _PREC and _PREC[op] == 1:
        enum = base_of(typed.args[0].type)
        if isinstance(enum, EnumType):
            a, b = enum.values.index(str(a)), enum.values.index(str(b))
        if op == "=":
            return a == b
        if op == "#":
            return a != b
        if op == "<":
            return a < b  # type: ignore[operator]
        if op == "<=":
            return a <= b  # type: ignore[operator]
        if op == ">":
            return a > b  # type: ignore[operator]
        return a >= b  # type: ignore[operator]
    if typed.type == INTEGER:
        x, y = int(a), int(b)  # type: ignore[arg-type]
        if op == "+":
            return _int(x + y, span, "'+'")
        if op == "-":
            return _int(x - y, span, "'-'")
        if op == "*":
            return _int(x * y, span, "'*'")
        if y == 0:
            raise ExprRuntimeError("div_by_zero", f"division by zero in '{op}'", span)
        q = _cdiv(x, y)
        if op == "DIV":
            return _int(q, span, "'DIV'")
        return x - y * q  # MOD: the sign of the dividend; INT_MIN MOD -1 = 0
    x, y = float(a), float(b)  # type: ignore[arg-type]
    if op == "+":
        return x + y
    if op == "-":
        return x - y
    if op == "*":
        return x * y
    if y == 0.0:
        raise ExprRuntimeError("div_by_zero", "division by zero in '/'", span)
    return x / y


def _call_op(typed: TypedExpr, e: Call, vals: list[Value]) -> Value:
    f, span = e.func, e.span
    if f == "ABS":
        if typed.type == INTEGER:
            return _int(abs(int(vals[0])), span, "ABS")  # type: ignore[arg-type]
        return abs(float(vals[0]))  # type: ignore[arg-type]
    if f == "MIN":
        return _min(vals[0], vals[1])
    if f == "MAX":
        return _max(vals[0], vals[1])
    if f == "LIMIT":
        return _min(_max(vals[0], vals[1]), vals[2])
    if f == "FLOAT":
        return float(vals[0])  # type: ignore[arg-type]
    x = float(vals[0])  # type: ignore[arg-type]
    if f == "TRUNC":
        if not math.isfinite(x) or not INT_MIN <= math.trunc(x) <= INT_MAX:
            raise ExprRuntimeError(
                "overflow", f"TRUNC({format_real(x)}) does not fit in an INTEGER", span
            )
        return math.trunc(x)
    if f == "SQRT":
        if x < 0.0:
            raise ExprRuntimeError("domain", f"SQRT of a negative number ({format_real(x)})", span)
        return math.sqrt(x)
    if f == "LN":
        if x <= 0.0:
            raise ExprRuntimeError(
                "domain", f"LN needs a positive argument, got {format_real(x)}", span
            )
        return math.log(x)
    if f == "EXP":
        try:
            return math.exp(x)
        except OverflowError:
            return math.inf  # IEEE, as C's exp()
    if f == "ATAN2":
        return math.atan2(x, float(vals[1]))  # type: ignore[arg-type]
    fn = {"SIN": math.sin, "COS": math.cos, "TAN": math.tan}[f]
    try:
        return fn(x)
    except ValueError:
        return math.nan  # sin(inf) is NaN in IEEE/C; Python raises instead
