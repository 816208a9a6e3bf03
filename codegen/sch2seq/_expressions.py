"""Pass `lower`: the expression compiler, typed expressions → IR expressions over slots."""

from __future__ import annotations

from typing import TYPE_CHECKING

from blocks import SourceRef
from blocks import expr as ex
from blocks import types as ty

from .._common import CodegenError, scalar_of
from ..ir.res import Const as RConst
from ..ir.res import ResPart, Src
from ..ir.seq import Bin, Call, CheckIndex, Const, Expr, Now, Table, Un, stamp_expr
from ._state import INT

if TYPE_CHECKING:
    from . import _Lower


class _Compiler:
    """Typed expressions (blocks._expr.TypedExpr) → IR expressions over slots."""

    def __init__(
        self,
        low: _Lower,
        part: ResPart,
        thread: int,
        env: dict[str, list[Expr]] | None = None,
        types: dict[str, ty.Type] | None = None,
        ref: SourceRef | None = None,
        element: str | None = None,
    ) -> None:
        self.low = low
        self.part = part
        self.thread = thread
        self.env = env  # generic formulas: input name → leaf locals
        self.types = types or {}
        # the diagram element the expression belongs to (default: the instance `part`)
        self.ref: SourceRef | None = ref if ref is not None else part.ref
        self.element = element if element is not None else part.path

    def site(self, code: str, typed: ex.TypedExpr) -> int:
        span = typed.expr.span
        return self.low.site(code, f"{self.element}@{span[0]}-{span[1]}", self.ref, "")

    def _at(self, typed: ex.TypedExpr, e: Expr) -> Expr:
        """`e`, compiled from `typed`: its nodes get the element's reference with the
        span of the subexpression they come from (operands are stamped first)."""
        if self.ref is None:
            return e
        return stamp_expr(e, self.ref.model_copy(update={"span": typed.expr.span}))

    def leaves(self, typed: ex.TypedExpr) -> list[Expr]:
        """The value of an expression as leaf expressions (one for a scalar)."""
        return [self._at(typed, e) for e in self._leaves(typed)]

    def _leaves(self, typed: ex.TypedExpr) -> list[Expr]:
        if typed.value is not None:
            t = typed.type
            from .._common import leaf_values, leaves

            vals = leaf_values(t, typed.value)
            return [Const(v, s) for v, (_p, s) in zip(vals, leaves(t), strict=True)]
        e = typed.expr
        if isinstance(e, ex.Name | ex.Field | ex.Index):
            return self.select(typed)
        return [self.scalar(typed)]

    def select(self, typed: ex.TypedExpr) -> list[Expr]:
        """A name with selectors: static leaves, or table lookups for a run-time index."""
        return [self._at(typed, e) for e in self._select(typed)]

    def _select(self, typed: ex.TypedExpr) -> list[Expr]:
        # Walk down to the root name, collecting the steps.
        steps: list[tuple[str, object]] = []
        node = typed
        while isinstance(node.expr, ex.Field | ex.Index):
            if isinstance(node.expr, ex.Field):
                steps.append(("field", node.expr.field))
            else:
                steps.append(("index", node.args[1]))
            node = node.args[0]
        steps.reverse()
        assert isinstance(node.expr, ex.Name)
        name = node.expr.ident
        if self.env is not None and name in self.env:
            base_leaves: list[Expr] = list(self.env[name])
            base_type = self.types[name]
            srcs: list[Src] | None = None
        else:
            b = self.part.names.get(name)
            if b is None:
                raise CodegenError(f"name {name!r} has no storage here", self.ref)
            base_type = b.type
            srcs = b.srcs
            base_leaves = [
                self.low.read(sv, self.thread, None if not isinstance(sv, RConst) else sv.scalar)
                for sv in srcs
            ]
        # static offset and dynamic index terms
        t = base_type
        offset = 0
        dyn: list[tuple[Expr, int, int, ex.TypedExpr]] = []  # (index, stride, length, typed)
        for kind, arg in steps:
            bt = ty.base_of(t)
            if kind == "field":
                assert isinstance(bt, ty.RecordType)
                start = 0
                for f in bt.fields:
                    if f.name == arg:
                        break
                    start += len(ty.leaf_paths(f.type))
                offset += start
                ft = ty.field_type(bt, str(arg))
                assert ft is not None
                t = ft
            else:
                assert isinstance(bt, ty.ArrayType) and bt.length is not None
                idx_typed = arg
                assert isinstance(idx_typed, ex.TypedExpr)
                stride = len(ty.leaf_paths(bt.element))
                if idx_typed.value is not None:
                    i = int(idx_typed.value)
                    if not 0 <= i < bt.length:
                        raise CodegenError(f"index {i} outside 0..{bt.length - 1}", self.ref)
                    offset += i * stride
                else:
                    dyn.append((self.scalar(idx_typed), stride, bt.length, idx_typed))
                t = bt.element
        width = len(ty.leaf_paths(t))
        if not dyn:
            return base_leaves[offset : offset + width]
        if srcs is None:
            raise CodegenError(
                "a run-time index into an input of an expression evaluator is not supported",
                self.ref,
            )
        slots = [self.low.read_slot(sv, self.thread) for sv in srcs]
        tab = self.low.table(slots)
        out: list[Expr] = []
        # index = offset + sum(i_j * stride_j) + leaf; each i_j range-checked
        for leaf in range(width):
            idx: Expr = Const(offset + leaf, INT)
            checked: list[tuple[Expr, int, int]] = []
            for iexpr, stride, length, ityped in dyn:
                site = self.site("range", ityped)
                checked.append((iexpr, length, site))
                term = Bin("mul", CheckIndex(iexpr, length, site), Const(stride, INT), "INTEGER")
                idx = Bin("add", idx, term, "INTEGER")
            out.append(Table(tab, idx, len(slots), self.site("range", typed)))
        return out

    def scalar(self, typed: ex.TypedExpr) -> Expr:
        return self._at(typed, self._scalar(typed))

    def _scalar(self, typed: ex.TypedExpr) -> Expr:
        if typed.value is not None:
            vals = self.leaves(typed)
            return vals[0]
        e = typed.expr
        kind = (
            scalar_of(typed.type).kind
            if not isinstance(ty.base_of(typed.type), ty.RecordType | ty.ArrayType)
            else "RECORD"
        )
        if isinstance(e, ex.Now):
            return Now()
        if isinstance(e, ex.Name | ex.Field | ex.Index):
            vals = self.select(typed)
            if len(vals) != 1:
                raise CodegenError("a structured value where a scalar is expected", self.ref)
            return vals[0]
        if isinstance(e, ex.Unary):
            a = self.scalar(typed.args[0])
            if e.op == "+":
                return a
            if e.op == "NOT":
                return Un("not", a, "BOOLEAN")
            return Un("neg", a, kind, self.site("overflow", typed) if kind == "INTEGER" else -1)
        if isinstance(e, ex.Binary):
            a = self.scalar(typed.args[0])
            b = self.scalar(typed.args[1])
            op = e.op
            okind = _operand_kind(typed.args[0].type)
            if op == "AND":
                return Bin("and", a, b, "BOOLEAN")
            if op == "OR":
                return Bin("or", a, b, "BOOLEAN")
            rel = {"=": "eq", "#": "ne", "<": "lt", "<=": "le", ">": "gt", ">=": "ge"}
            if op in rel:
                return Bin(rel[op], a, b, okind)  # type: ignore[arg-type]
            if op == "/":
                return Bin("rdiv", a, b, "REAL", self.site("div_by_zero", typed))
            if op == "DIV":
                return Bin("idiv", a, b, "INTEGER", self.site("div_by_zero", typed))
            if op == "MOD":
                return Bin("imod", a, b, "INTEGER", self.site("div_by_zero", typed))
            arith = {"+": "add", "-": "sub", "*": "mul"}[op]
            site = self.site("overflow", typed) if kind == "INTEGER" else -1
            return Bin(arith, a, b, kind, site)  # type: ignore[arg-type]
        if isinstance(e, ex.Call):
            args = tuple(self.scalar(x) for x in typed.args)
            f = e.func
            site = -1
            if f in ("SQRT", "LN"):
                site = self.site("domain", typed)
            elif f in ("TRUNC",) or (f == "ABS" and kind == "INTEGER"):
                site = self.site("overflow", typed)
            return Call(f, args, kind, site)
        raise CodegenError(f"cannot compile {ex.format_expr(e)}", self.ref)


def _operand_kind(t: ty.Type) -> str:
    b = ty.base_of(t)
    if isinstance(b, ty.EnumType):
        return "ENUM"
    if isinstance(b, ty.ScalarType):
        return b.kind
    return "RECORD"
