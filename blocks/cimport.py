"""Existing C code as function implementations: the mapping rule from a C prototype to a
function interface (docs/language.md §13), and the library it makes.

`parse_header(text)` reads a header (pycparser, after a pre-scan that keeps the
annotations written in comments), `map_function` applies the rule to one prototype and
either returns a `CFunction` (every parameter with its role, port and C type) or refuses
it with coded diagnostics (`CODES`, docs/diagnostics.md "Imported C functions") naming the
function and the parameter. `import_library` makes or updates a library document with one
primitive function per prototype; its symbol `c:<hash>:<name>` references the C source
by the content hash of the header and source (`bundle_hash`), kept beside the library in
`csrc/<hash>/` (`write_bundle`, `find_bundle`). The code generators read the same rule
back from the header through `signature`, so the interface and the call never disagree.
"""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from pycparser import c_ast, c_parser

from ._model import (
    ArrayTypeDecl,
    Document,
    EnumTypeDecl,
    FunctionDecl,
    PortDecl,
    PrimitiveImpl,
    RecordField,
    RecordTypeDecl,
)
from ._types import is_identifier

__all__ = [
    "CODES",
    "C_SCALAR",
    "EXTRA_ROOTS",
    "MAX_HEADER",
    "MAX_SOURCE",
    "CDiagnostic",
    "CField",
    "CFunction",
    "CParam",
    "CStruct",
    "CType",
    "Header",
    "ImportResult",
    "add_source_root",
    "bundle_hash",
    "find_bundle",
    "function_decl",
    "import_library",
    "map_function",
    "parse_header",
    "parse_symbol",
    "signature",
    "source_roots",
    "type_decls",
    "write_bundle",
]

MAX_HEADER = 64_000  # characters: a header of one library, not a system header
MAX_SOURCE = 256_000
HASH_LEN = 32  # hex digits of sha256 in a symbol (128 bits)
SYMBOL_RE = re.compile(r"^c:([0-9a-f]{32}):([A-Za-z_][A-Za-z0-9_]*)$")

CODES: dict[str, str] = {
    "CI001": "the header does not parse",
    "CI002": "no such function in the header",
    "CI003": "the header declares no function",
    "CI010": "a variadic function",
    "CI011": "a function-pointer parameter",
    "CI012": "a union",
    "CI013": "a pointer without a length (unsized pointer)",
    "CI014": "a C type with no Dualflow counterpart",
    "CI015": "open arrays of different lengths",
    "CI016": "a status annotation on a return value that is not an int",
    "CI017": "a name that is no Dualflow identifier",
    "CI018": "an enumeration whose values are not 0, 1, 2, ...",
    "CI019": "a bad annotation",
    "CI020": "hidden state: a writable static or global variable",
    "CI021": "a call outside the C math library",
    "CI022": "an external function the header does not declare",
    "CI023": "the source does not compile",
    "CI024": "an input too large",
}


@dataclass(frozen=True)
class CDiagnostic:
    code: str
    message: str
    function: str = ""
    parameter: str = ""

    def format(self, file: str = "") -> str:
        where = file or "header"
        if self.function:
            where += f":{self.function}"
            if self.parameter:
                where += f"({self.parameter})"
        return f"{self.code} error {where}: {self.message}"


# ---- C types ------------------------------------------------------------------------

Base = Literal["double", "int32", "bool", "enum", "struct"]

_SCALARS: dict[str, Base] = {
    "double": "double",
    "int32_t": "int32",
    "int": "int32",
    "bool": "bool",
    "_Bool": "bool",
}
_DF_SCALAR = {"double": "REAL", "int32": "INTEGER", "bool": "BOOLEAN"}
# what the generated C declares for a base (enums travel as int: gcc's enum is an int)
C_SCALAR = {"double": "double", "int32": "int32_t", "bool": "_Bool", "enum": "int"}


@dataclass(frozen=True)
class CType:
    """A scalar, enum or struct of the header, with `dims` fixed array dimensions."""

    base: Base
    name: str = ""  # the enum's or struct's Dualflow type name
    dims: tuple[int, ...] = ()

    def dualflow(self) -> str:
        inner = self.name if self.base in ("enum", "struct") else _DF_SCALAR[self.base]
        for d in reversed(self.dims):
            inner = f"ARRAY {d} OF {inner}"
        return inner


@dataclass(frozen=True)
class CField:
    name: str
    type: CType


@dataclass(frozen=True)
class CStruct:
    name: str  # the Dualflow record name (typedef name, else tag)
    tag: str
    fields: tuple[CField, ...]


Role = Literal["input", "array_input", "output", "array_output", "inout", "array_inout", "length"]


@dataclass(frozen=True)
class CParam:
    """One C parameter: `role` says what it becomes. `pointer`: passed by address;
    `open`: its length is the instance's (the `length` parameter)."""

    name: str
    role: Role
    type: CType
    pointer: bool = False
    open: bool = False

    @property
    def port(self) -> str:
        return self.name


@dataclass(frozen=True)
class CFunction:
    name: str
    params: tuple[CParam, ...]
    ret: CType | None  # None: void or a status
    ret_port: str = ""
    status: tuple[tuple[int, str], ...] | None = None  # (code, event) of a status int
    doc: str = ""
    length: str = ""  # the parameter giving the open arrays' length

    @property
    def events(self) -> list[str]:
        return ["done", *(ev for _c, ev in self.status or ())]


@dataclass
class Header:
    """A parsed header: its functions (by name, in order), structs and enums, and the
    annotations found in comments."""

    text: str
    ast: c_ast.FileAST | None
    structs: dict[str, CStruct] = field(default_factory=dict)  # by typedef and tag name
    enums: dict[str, tuple[str, ...]] = field(default_factory=dict)
    functions: dict[str, c_ast.Decl] = field(default_factory=dict)
    unions: set[str] = field(default_factory=set)  # typedef and tag names, refused where used
    bad_enums: set[str] = field(default_factory=set)  # not numbered 0, 1, 2, ...
    diagnostics: list[CDiagnostic] = field(default_factory=list)
    blanked: str = ""
    comments: list[tuple[int, int, str]] = field(default_factory=list)  # start, end, text


# ---- the pre-scan: comments out (kept as annotations), directives out ----------------

_PRELUDE = (
    "typedef int int32_t;\ntypedef _Bool bool;\ntypedef unsigned long size_t;\n"
    "typedef long int64_t;\ntypedef unsigned int uint32_t;\ntypedef short int16_t;\n"
    "typedef unsigned char uint8_t;\ntypedef signed char int8_t;\n"
    "typedef unsigned short uint16_t;\ntypedef unsigned long uint64_t;\n"
)
_PRELUDE_LINES = _PRELUDE.count("\n")


def _prescan(text: str) -> tuple[str, list[tuple[int, int, str]]]:
    """The header with every comment and preprocessor line replaced by spaces (so that
    offsets stay those of the file), and the comments with their spans. pycparser reads
    preprocessed C, which has no comments: the annotations would be lost."""
    out = list(text)
    comments: list[tuple[int, int, str]] = []
    i, n = 0, len(text)
    line_start = True
    skip_cplusplus = 0
    while i < n:
        ch = text[i]
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            comments.append((i, j, text[i + 2 : j - 2] if j <= n else text[i + 2 :]))
            for k in range(i, j):
                if out[k] != "\n":
                    out[k] = " "
            i = j
            continue
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            comments.append((i, j, text[i + 2 : j]))
            for k in range(i, j):
                out[k] = " "
            i = j
            continue
        if skip_cplusplus and not (line_start and ch == "#"):
            if ch == "\n":
                line_start = True
            else:
                out[i] = " "
                line_start = line_start and ch.isspace()
            i += 1
            continue
        if ch in "\"'":
            j = i + 1
            while j < n and text[j] != ch and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            i = j + 1
            line_start = False
            continue
        if line_start and ch == "#":
            j = i
            while True:  # a directive with its continuation lines
                e = text.find("\n", j)
                e = n if e < 0 else e
                if e > 0 and text[e - 1] == "\\" and e < n:
                    j = e + 1
                    continue
                break
            directive = "".join(out[i:e]).strip()
            if re.match(r"#\s*if(def)?\s+(defined\s*\(?\s*)?__cplusplus", directive):
                skip_cplusplus = 1
            elif skip_cplusplus and re.match(r"#\s*endif", directive):
                skip_cplusplus = 0
            for k in range(i, e):
                out[k] = " "
            i = e
            continue
        if ch == "\n":
            line_start = True
        elif not ch.isspace():
            line_start = False
        i += 1
    return "".join(out), comments


def parse_header(text: str) -> Header:
    if len(text) > MAX_HEADER:
        h = Header(text, None)
        h.diagnostics.append(
            CDiagnostic("CI024", f"the header has {len(text)} characters, at most {MAX_HEADER}")
        )
        return h
    blanked, comments = _prescan(text)
    try:
        ast = c_parser.CParser().parse(_PRELUDE + blanked, filename="header")
    except Exception as exc:  # pycparser raises ParseError, and plain errors on odd input
        msg = str(exc)
        m = re.match(r"header:(\d+):(\d+): (.*)", msg)
        if m:
            msg = f"line {int(m.group(1)) - _PRELUDE_LINES}, column {m.group(2)}: {m.group(3)}"
        h = Header(text, None, blanked=blanked, comments=comments)
        h.diagnostics.append(
            CDiagnostic(
                "CI001",
                f"{msg} (macros are not expanded: only #include, include guards and "
                '`extern "C"` blocks are understood)',
            )
        )
        return h
    h = Header(text, ast, blanked=blanked, comments=comments)
    for ext in ast.ext[_prelude_count() :]:
        _collect(h, ext)
    return h


_PRELUDE_AST: int | None = None


def _prelude_count() -> int:
    global _PRELUDE_AST
    if _PRELUDE_AST is None:
        _PRELUDE_AST = len(c_parser.CParser().parse(_PRELUDE).ext)
    return _PRELUDE_AST


def _collect(h: Header, ext: c_ast.Node) -> None:
    if isinstance(ext, c_ast.Typedef):
        t = ext.type
        if isinstance(t, c_ast.TypeDecl):
            _declare_tag(h, t.type, ext.name)
        return
    if isinstance(ext, c_ast.Decl):
        if isinstance(ext.type, c_ast.FuncDecl):
            if ext.name not in h.functions:
                h.functions[ext.name] = ext
            return
        _declare_tag(h, ext.type, None)
    if isinstance(ext, c_ast.FuncDef):
        decl = ext.decl
        if decl.name not in h.functions:
            h.functions[decl.name] = decl


def _declare_tag(h: Header, node: c_ast.Node, typedef: str | None) -> None:
    if isinstance(node, c_ast.Struct) and node.decls is not None:
        s = _struct(h, node, typedef or node.name or "")
        if s is not None:
            if typedef:
                h.structs[typedef] = s
            if node.name:
                h.structs[f"struct {node.name}"] = s
    elif isinstance(node, c_ast.Enum) and node.values is not None:
        names: list[str] = []
        ok = True
        for k, e in enumerate(node.values.enumerators):
            if e.value is not None and not (
                isinstance(e.value, c_ast.Constant) and _int(e.value.value) == k
            ):
                ok = False
            names.append(e.name)
        name = typedef or node.name or ""
        if not ok:  # refused where it is used (CI018)
            h.unions.discard(name)
            h.bad_enums.update(x for x in (typedef, node.name and f"enum {node.name}") if x)
            return
        if typedef:
            h.enums[typedef] = tuple(names)
        if node.name:
            h.enums[f"enum {node.name}"] = tuple(names)
            h.enums[node.name] = h.enums.get(node.name, tuple(names))
    elif isinstance(node, c_ast.Struct) and typedef and node.name:
        pass  # a typedef of a struct declared elsewhere: resolved through its tag
    elif isinstance(node, c_ast.Union):  # refused where it is used (CI012)
        if typedef:
            h.unions.add(typedef)
        if node.name:
            h.unions.add(f"union {node.name}")


def _int(text: str) -> int | None:
    try:
        return int(text.rstrip("uUlL"), 0)
    except ValueError:
        return None


class _Refused(Exception):
    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message


def _struct(h: Header, node: c_ast.Struct, name: str) -> CStruct | None:
    fields: list[CField] = []
    try:
        for d in node.decls or []:
            t = _field_type(h, d.type, d.name)
            fields.append(CField(d.name, t))
    except _Refused as r:
        h.diagnostics.append(CDiagnostic(r.code, f"struct {name}: {r.message}"))
        return None
    return CStruct(name, node.name or "", tuple(fields))


def _field_type(h: Header, t: c_ast.Node, where: str) -> CType:
    dims: list[int] = []
    while isinstance(t, c_ast.ArrayDecl):
        size = _int(t.dim.value) if isinstance(t.dim, c_ast.Constant) else None
        if size is None or size <= 0:
            raise _Refused("CI013", f"{where}: an array needs a literal length")
        dims.append(size)
        t = t.type
    if isinstance(t, c_ast.PtrDecl):
        raise _Refused("CI013", f"{where}: a pointer in a struct has no length")
    base = _base(h, t, where)
    return CType(base.base, base.name, tuple(dims) + base.dims)


def _base(h: Header, t: c_ast.Node, where: str) -> CType:
    if not isinstance(t, c_ast.TypeDecl):
        raise _Refused("CI014", f"{where}: unsupported declarator")
    inner = t.type
    if isinstance(inner, c_ast.IdentifierType):
        text = " ".join(inner.names)
        if text in _SCALARS:
            return CType(_SCALARS[text])
        if text in h.structs:
            s = h.structs[text]
            return CType("struct", s.name)
        if text in h.enums:
            return CType("enum", _type_name(text))
        if text in h.bad_enums:
            raise _Refused(
                "CI018",
                f"{where}: the enumeration {text} is not numbered 0, 1, 2, ... in the order "
                "of its values, as a Dualflow enumeration is",
            )
        if text in h.unions:
            raise _Refused("CI012", f"{where}: a union has no Dualflow counterpart (use a struct)")
        raise _Refused(
            "CI014",
            f"{where}: the C type `{text}` has no Dualflow counterpart "
            "(double, int32_t or int, bool, and the enums and structs of the header)",
        )
    if isinstance(inner, c_ast.Union):
        raise _Refused("CI012", f"{where}: a union has no Dualflow counterpart (use a struct)")
    if isinstance(inner, c_ast.Struct):
        key = f"struct {inner.name}"
        if inner.name and key in h.structs:
            return CType("struct", h.structs[key].name)
        raise _Refused("CI014", f"{where}: struct {inner.name or ''} is not defined in the header")
    if isinstance(inner, c_ast.Enum):
        key = f"enum {inner.name}"
        if inner.name and key in h.enums:
            return CType("enum", inner.name)
        raise _Refused("CI014", f"{where}: enum {inner.name or ''} is not defined in the header")
    raise _Refused("CI014", f"{where}: unsupported type")


# ---- annotations ----------------------------------------------------------------------

_ANN = re.compile(r"^\s*(inout|length\s*[:=]\s*\w+|status\s*:.*|return\s*:\s*\w+)\s*$", re.S)


def _annotations(text: str) -> list[str]:
    """The annotations of a comment: `inout`, `length: n` or `length: 3`, `status: 1 =
    name, 2 = other`, `return: name`; each on its own (a comment may hold several, one
    per line or separated by `;`)."""
    out: list[str] = []
    for part in re.split(r"[;\n]", text):
        part = part.strip().strip("*").strip()
        if _ANN.match(part):
            out.append(re.sub(r"\s+", " ", part))
    return out


def _prototype_span(h: Header, fn: str) -> tuple[int, int, int] | None:
    """(start of the declaration, the opening parenthesis, the closing one) in the
    blanked text."""
    for m in re.finditer(rf"\b{re.escape(fn)}\s*\(", h.blanked):
        open_ = m.end() - 1
        depth, j = 0, open_
        while j < len(h.blanked):
            c = h.blanked[j]
            if c == "(":
                depth += 1
            elif c == ")":
                depth -= 1
                if depth == 0:
                    break
            j += 1
        start = max(h.blanked.rfind(";", 0, m.start()), h.blanked.rfind("}", 0, m.start()))
        return start + 1, open_, j
    return None


def _param_annotations(h: Header, fn: str, count: int) -> tuple[list[list[str]], list[str], str]:
    """Per parameter its annotations, the function's (in comments before it, from the end
    of the previous declaration), and its doc (that comment's other text)."""
    span = _prototype_span(h, fn)
    per: list[list[str]] = [[] for _ in range(count)]
    if span is None:
        return per, [], ""
    start, open_, close = span
    # top-level commas split the parameters
    cuts = [open_]
    depth = 0
    for j in range(open_ + 1, close):
        c = h.blanked[j]
        if c in "([":
            depth += 1
        elif c in ")]":
            depth -= 1
        elif c == "," and depth == 0:
            cuts.append(j)
    cuts.append(close)
    fn_ann: list[str] = []
    doc = ""
    for a, _b, text in h.comments:
        if open_ < a < close:
            k = next((i for i in range(len(cuts) - 1) if cuts[i] < a < cuts[i + 1]), None)
            if k is not None and k < count:
                per[k] += _annotations(text)
        elif start <= a < open_ or (close < a and h.blanked.find(";", close) > a):
            fn_ann += _annotations(text)
            if a < open_:  # the comment just before the prototype is its doc
                lines = [ln.strip(" *\t") for ln in text.splitlines()]
                doc = " ".join(ln for ln in lines if ln and not _ANN.match(ln))
    return per, fn_ann, doc[:500]


# ---- the rule -------------------------------------------------------------------------

_LENGTH_NAMES = ("n", "len", "length", "count", "size")


def map_function(h: Header, name: str) -> tuple[CFunction | None, list[CDiagnostic]]:
    """The interface of prototype `name` by the rule of docs/language.md §13, or the
    diagnostics that refuse it."""
    decl = h.functions.get(name)
    if decl is None:
        known = ", ".join(h.functions) or "none"
        return None, [CDiagnostic("CI002", f"no prototype `{name}` (the header has: {known})")]
    diags: list[CDiagnostic] = []

    def refuse(code: str, message: str, param: str = "") -> None:
        diags.append(CDiagnostic(code, message, name, param))

    if not is_identifier(name) or len(name) > 64 - HASH_LEN - 3:
        refuse(
            "CI017",
            f"`{name}` cannot name a Dualflow function (an identifier, at most "
            f"{64 - HASH_LEN - 3} characters)",
        )
    fd: c_ast.FuncDecl = decl.type
    args = list(fd.args.params) if fd.args is not None else []
    if len(args) == 1 and _is_void(args[0]):
        args = []
    per, fn_ann, doc = _param_annotations(h, name, len(args))
    raw: list[tuple[str, c_ast.Node, list[str]]] = []
    for k, a in enumerate(args):
        if isinstance(a, c_ast.EllipsisParam):
            refuse("CI010", "a variadic function has no fixed interface", "...")
            continue
        pname = getattr(a, "name", None) or ""
        if not pname:
            refuse("CI017", f"parameter {k + 1} has no name: the port needs one", f"#{k + 1}")
            continue
        raw.append((pname, a.type, per[k]))
    names = {p for p, _t, _a in raw}
    # which parameters give lengths
    lengths: dict[str, str] = {}  # pointer param → its length (a param name or a number)
    for k, (pname, t, anns) in enumerate(raw):
        if not isinstance(t, c_ast.PtrDecl):
            continue
        given = [
            a.split(":", 1)[1].strip() if ":" in a else a.split("=", 1)[1].strip()
            for a in anns
            if a.startswith("length")
        ]
        if given:
            lengths[pname] = given[0]
            continue
        nxt = raw[k + 1] if k + 1 < len(raw) else None
        if nxt is not None and not isinstance(nxt[1], c_ast.PtrDecl):
            nn = nxt[0]
            if nn in _LENGTH_NAMES or nn in (f"n_{pname}", f"{pname}_len", f"{pname}_n"):
                lengths[pname] = nn
    length_params = {v for v in lengths.values() if not v.isdigit()}
    for lp in sorted(length_params):
        if lp not in names:
            refuse("CI019", f"the length `{lp}` names no parameter", lp)
    open_lengths = sorted(length_params & names)
    if len(open_lengths) > 1:
        refuse(
            "CI015",
            "the open arrays take their lengths from "
            + ", ".join(f"`{x}`" for x in open_lengths)
            + ": a Dualflow instance has one length for all its open arrays (language.md §2.3)",
            open_lengths[1],
        )
    params: list[CParam] = []
    for pname, t, anns in raw:
        try:
            params.append(_param(h, pname, t, anns, lengths.get(pname), pname in length_params))
        except _Refused as r:
            refuse(r.code, r.message, pname)
    for pname, _t, anns in raw:
        for a in anns:
            if a.startswith(("status", "return")):
                refuse("CI019", f"`{a}` belongs before the function, not to a parameter", pname)
    # the return value
    ret: CType | None = None
    status: tuple[tuple[int, str], ...] | None = None
    ret_port = "result"
    st = [a for a in fn_ann if a.startswith("status")]
    rn = [a for a in fn_ann if a.startswith("return")]
    if rn:
        ret_port = rn[0].split(":", 1)[1].strip()
    rt = fd.type
    is_void = (
        isinstance(rt, c_ast.TypeDecl)
        and isinstance(rt.type, c_ast.IdentifierType)
        and rt.type.names == ["void"]
    )
    if st:
        if not (
            isinstance(rt, c_ast.TypeDecl)
            and isinstance(rt.type, c_ast.IdentifierType)
            and " ".join(rt.type.names) in ("int", "int32_t")
        ):
            refuse("CI016", "a status is an `int` (0 = done, the listed codes, others = error)")
        else:
            status = _status(st[0], refuse)
    elif not is_void:
        if isinstance(rt, c_ast.PtrDecl):
            refuse("CI013", "a returned pointer has no length and no owner", "return")
        else:
            try:
                ret = _base(h, rt, "return value")
                if ret.base == "struct":
                    ret = None
                    refuse("CI014", "a returned struct: return it through a `T *` output", "return")
            except _Refused as r:
                refuse(r.code, r.message, "return")
    # port names: identifiers, unique
    ports = [p.name for p in params if p.role != "length"] + ([ret_port] if ret else [])
    for p in ports:
        if not is_identifier(p):
            refuse("CI017", f"`{p}` cannot name a port (a Dualflow identifier)", p)
    if ret is not None and ret_port in names:
        refuse(
            "CI017",
            f"the return value's port `{ret_port}` is also a parameter: "
            "name it with `/* return: NAME */`",
            "return",
        )
    if diags:
        return None, diags
    length = open_lengths[0] if open_lengths else ""
    return CFunction(name, tuple(params), ret, ret_port, status, doc, length), []


def _is_void(a: c_ast.Node) -> bool:
    t = getattr(a, "type", None)
    return (
        isinstance(t, c_ast.TypeDecl)
        and isinstance(t.type, c_ast.IdentifierType)
        and t.type.names == ["void"]
        and not getattr(a, "name", None)
    )


def _status(ann: str, refuse: object) -> tuple[tuple[int, str], ...]:
    body = ann.split(":", 1)[1]
    out: list[tuple[int, str]] = []
    for item in [x.strip() for x in body.split(",") if x.strip()]:
        m = re.fullmatch(r"(-?\d+)\s*=\s*([A-Za-z_][A-Za-z0-9_]*)", item)
        if not m or int(m.group(1)) == 0 or m.group(2) in ("done", "error"):
            refuse(  # type: ignore[operator]
                "CI019",
                f"status item `{item}`: write `CODE = event` with CODE ≠ 0 and an event "
                "other than done and error",
            )
            continue
        out.append((int(m.group(1)), m.group(2)))
    return tuple(out)


def _param(
    h: Header, pname: str, t: c_ast.Node, anns: list[str], length: str | None, is_length: bool
) -> CParam:
    inout = "inout" in anns
    if isinstance(t, c_ast.FuncDecl) or (
        isinstance(t, c_ast.PtrDecl) and isinstance(t.type, c_ast.FuncDecl)
    ):
        raise _Refused("CI011", "a function pointer cannot be a port (data flows, code does not)")
    if is_length:
        base = _base(h, t, pname)
        if base.base != "int32" or base.dims:
            raise _Refused("CI014", "a length is an int32_t or int")
        return CParam(pname, "length", base)
    if isinstance(t, c_ast.ArrayDecl):  # `double a[3]`: a pointer to a fixed array
        const = "const" in _quals(t.type)
        ct = _field_type(h, t, pname)
        role: Role = "input" if const else ("inout" if inout else "output")
        return CParam(pname, role, ct, pointer=True)
    if isinstance(t, c_ast.PtrDecl):
        inner = t.type
        if isinstance(inner, c_ast.PtrDecl):
            raise _Refused("CI013", "a pointer to a pointer has no length")
        if (
            isinstance(inner, c_ast.TypeDecl)
            and isinstance(inner.type, c_ast.IdentifierType)
            and inner.type.names in (["void"], ["char"])
        ):
            raise _Refused(
                "CI013", f"`{' '.join(inner.type.names)} *` says neither type nor length"
            )
        const = "const" in _quals(inner)
        base = _base(h, inner, pname)
        if length is None:
            if const and base.base != "struct":
                raise _Refused(
                    "CI013",
                    "a `const T *` needs a length: a parameter after it named n, len, "
                    f"count, n_{pname} or {pname}_len, or `/* length: N */`",
                )
            role = "input" if const else ("inout" if inout else "output")
            return CParam(pname, role, base, pointer=True)
        if length.isdigit():
            if int(length) <= 0:
                raise _Refused("CI019", "a length is at least 1")
            ct = CType(base.base, base.name, (int(length), *base.dims))
            role = "input" if const else ("inout" if inout else "output")
            return CParam(pname, role, ct, pointer=True)
        role = "array_input" if const else ("array_inout" if inout else "array_output")
        return CParam(pname, role, base, pointer=True, open=True)
    if inout:
        raise _Refused(
            "CI019", "`inout` belongs to a pointer (T *): a value cannot be written back"
        )
    base = _base(h, t, pname)
    return CParam(pname, "input", base)


def _quals(t: c_ast.Node) -> list[str]:
    return list(getattr(t, "quals", []) or [])


# ---- from a C function to a Dualflow declaration ---------------------------------------


def _port_type(p: CParam) -> str:
    text = p.type.dualflow()
    return f"ARRAY OF {text}" if p.open else text


def function_decl(f: CFunction, symbol: str) -> FunctionDecl:
    inputs: list[PortDecl] = []
    outputs: list[PortDecl] = []
    for p in f.params:
        pid = f"port.{f.name}.{p.name}"
        if p.role in ("input", "array_input"):
            inputs.append(PortDecl(id=pid, name=p.name, type=_port_type(p)))
        elif p.role != "length":
            outputs.append(
                PortDecl(
                    id=pid,
                    name=p.name,
                    type=_port_type(p),
                    bidirectional=p.role in ("inout", "array_inout"),
                )
            )
    if f.ret is not None:
        outputs.append(
            PortDecl(id=f"port.{f.name}.{f.ret_port}", name=f.ret_port, type=f.ret.dualflow())
        )
    doc = f.doc or f"The C function {f.name}."
    return FunctionDecl(
        id=f"fn.{f.name}",
        name=f.name,
        doc=doc,
        inputs=inputs,
        outputs=outputs,
        events=f.events,
        implementation=PrimitiveImpl(symbol=symbol),
    )


def _used_types(h: Header, f: CFunction) -> list[str]:
    """The enum and struct names the interface needs, dependencies first."""
    out: list[str] = []

    def visit(t: CType) -> None:
        if t.base == "struct":
            s = next(s for s in h.structs.values() if s.name == t.name)
            for fl in s.fields:
                visit(fl.type)
        if t.base in ("struct", "enum") and t.name not in out:
            out.append(t.name)

    for p in f.params:
        visit(p.type)
    if f.ret is not None:
        visit(f.ret)
    return out


def _type_name(name: str) -> str:
    return name.replace("enum ", "").replace("struct ", "")


def type_decls(h: Header, f: CFunction) -> list[RecordTypeDecl | EnumTypeDecl | ArrayTypeDecl]:
    out: list[RecordTypeDecl | EnumTypeDecl | ArrayTypeDecl] = []
    for name in _used_types(h, f):
        if name in h.enums:
            out.append(
                EnumTypeDecl(
                    id=f"type.{_type_name(name)}", name=_type_name(name), values=list(h.enums[name])
                )
            )
        else:
            s = next(s for s in h.structs.values() if s.name == name)
            out.append(
                RecordTypeDecl(
                    id=f"type.{s.name}",
                    name=s.name,
                    fields=[RecordField(name=fl.name, type=_df(fl.type)) for fl in s.fields],
                )
            )
    return out


def _df(t: CType) -> str:
    return CType(t.base, _type_name(t.name), t.dims).dualflow()


# ---- sources by content hash ------------------------------------------------------------


def bundle_hash(header_name: str, header: str, source_name: str, source: str) -> str:
    """The content hash of a header and its source, with their file names (the source
    includes the header by name)."""
    h = hashlib.sha256()
    for part in (header_name, header, source_name, source):
        data = part.encode("utf-8")
        h.update(len(data).to_bytes(8, "big") + data)
    return h.hexdigest()[:HASH_LEN]


_FILE_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}\.[ch]$")


def write_bundle(root: Path, header_name: str, header: str, source_name: str, source: str) -> str:
    for n in (header_name, source_name):
        if not _FILE_NAME.match(n):
            raise ValueError(f"file name {n!r}: letters, digits, _ . - and .h or .c")
    digest = bundle_hash(header_name, header, source_name, source)
    d = root / digest
    d.mkdir(parents=True, exist_ok=True)
    (d / header_name).write_text(header, encoding="utf-8")
    (d / source_name).write_text(source, encoding="utf-8")
    return digest


EXAMPLES_CSRC = Path(__file__).resolve().parent.parent / "examples" / "libraries" / "csrc"


# Directories a process adds (the server: `csrc/` beside its database), after the variables.
EXTRA_ROOTS: list[Path] = []


def add_source_root(root: Path) -> None:
    """Look sources up in `root` too, in this process (once per directory)."""
    if root not in EXTRA_ROOTS:
        EXTRA_ROOTS.append(root)


def source_roots() -> list[Path]:
    """Where sources are looked up by hash: the directories of DUALFLOW_C_SOURCES
    (os.pathsep between them), `csrc/` of each directory of DUALFLOW_LIBRARIES, those
    added by `add_source_root`, then the examples' (examples/libraries/csrc, in a
    checkout)."""
    env = os.environ.get("DUALFLOW_C_SOURCES", "")
    roots = [Path(p) for p in env.split(os.pathsep) if p]
    libs = os.environ.get("DUALFLOW_LIBRARIES", "")
    roots += [Path(p) / "csrc" for p in libs.split(os.pathsep) if p]
    roots += EXTRA_ROOTS
    if EXAMPLES_CSRC.is_dir():
        roots.append(EXAMPLES_CSRC)
    return roots


def find_bundle(digest: str, roots: list[Path] | None = None) -> dict[str, str] | None:
    """The files (name → text) of the bundle with this hash, verified, or None."""
    for root in source_roots() if roots is None else roots:
        d = root / digest
        if not d.is_dir():
            continue
        hs = sorted(d.glob("*.h"))
        cs = sorted(d.glob("*.c"))
        if len(hs) != 1 or len(cs) != 1:
            continue
        files = {p.name: p.read_text(encoding="utf-8") for p in (hs[0], cs[0])}
        if bundle_hash(hs[0].name, files[hs[0].name], cs[0].name, files[cs[0].name]) == digest:
            return files
    return None


def parse_symbol(symbol: str) -> tuple[str, str] | None:
    m = SYMBOL_RE.match(symbol)
    return (m.group(1), m.group(2)) if m else None


def signature(
    symbol: str, roots: list[Path] | None = None
) -> tuple[CFunction, Header, dict[str, str]]:
    """The mapped function behind a `c:` symbol, its header and files (for the code
    generators); raises LookupError when the source is not found or no longer maps."""
    parsed = parse_symbol(symbol)
    if parsed is None:
        raise LookupError(f"{symbol!r} is not a C function's symbol")
    digest, name = parsed
    files = find_bundle(digest, roots)
    if files is None:
        raise LookupError(
            f"the C source {digest} of {name} is not found (DUALFLOW_C_SOURCES: "
            "the csrc directories of the libraries)"
        )
    header = next(t for n, t in files.items() if n.endswith(".h"))
    h = parse_header(header)
    f, diags = map_function(h, name)
    if f is None:
        raise LookupError("; ".join(d.format() for d in diags))
    return f, h, files


# ---- a library ----------------------------------------------------------------------------


@dataclass
class ImportResult:
    document: Document | None
    functions: list[CFunction]
    diagnostics: list[CDiagnostic]
    digest: str


def import_library(
    header_name: str,
    header: str,
    source_name: str,
    source: str,
    *,
    library: Document | str,
    function: str | None = None,
) -> ImportResult:
    """Map every prototype of the header (or only `function`) and put them into
    `library` (a document to update, or the name of a new one). Nothing is written when a
    prototype is refused (all diagnostics are returned)."""
    if len(source) > MAX_SOURCE:
        d = CDiagnostic("CI024", f"the source has {len(source)} characters, at most {MAX_SOURCE}")
        return ImportResult(None, [], [d], "")
    h = parse_header(header)
    diags = list(h.diagnostics)
    if h.ast is None:
        return ImportResult(None, [], diags, "")
    names = [function] if function else list(h.functions)
    if not names:
        diags.append(CDiagnostic("CI003", "the header declares no function"))
    fns: list[CFunction] = []
    for n in names:
        f, ds = map_function(h, n)
        diags += ds
        if f is not None:
            fns.append(f)
    digest = bundle_hash(header_name, header, source_name, source)
    if diags:
        return ImportResult(None, fns, diags, digest)
    if isinstance(library, str):
        doc = Document(
            kind="library",
            id="doc",
            name=library,
            version="1.0",
            doc=f"C functions imported from {header_name}.",
        )
    else:
        doc = library.model_copy(deep=True)
    for f in fns:
        decl = function_decl(f, f"c:{digest}:{f.name}")
        doc.functions = [fn for fn in doc.functions if fn.name != f.name] + [decl]
        for t in type_decls(h, f):
            doc.types = [x for x in doc.types if x.name != t.name] + [t]
    return ImportResult(doc, fns, [], digest)
