"""Pass `resolve`: attributes folded per instance, with the run configuration's
overrides.
"""

from __future__ import annotations

from typing import Any

from blocks import TICK, AttrInfo, Document
from blocks import types as ty
from blocks.model import AttributeDecl

from .._common import CodegenError, Scalar, leaf_values, scalar_of
from ._state import ResolveState


class Attributes(ResolveState):
    """Folding attributes and applying overrides."""

    def _fold(
        self,
        decls: list[tuple[AttributeDecl, str, Any]],
        owner_doc: Document,
        outer: dict[str, AttrInfo],
        where: str,
    ) -> dict[str, AttrInfo]:
        """Fold attributes: `decls` = (declaration, text, lookup scope for the text:
        None = this environment itself); later declarations shadow earlier ones."""
        tenv = self.ctx.types(owner_doc)
        pending: dict[str, tuple[AttributeDecl, str | None, Any]] = {}
        for a, text, scope in decls:
            pending[a.name] = (a, text, scope)
        done: dict[str, AttrInfo] = {}
        visiting: set[str] = set()

        def get(name: str) -> AttrInfo | None:
            if name in done:
                return done[name]
            if name not in pending:
                return outer.get(name)
            if name in visiting:
                raise CodegenError(f"attribute {name!r} of {where} is defined in terms of itself")
            visiting.add(name)
            a, text, scope = pending[name]
            t = tenv.resolve(a.type)
            if isinstance(t, str):
                raise CodegenError(f"attribute {name!r} of {where}: {t}")
            value = None
            if text is not None:
                lookup = get if scope is None else scope
                value = self.ctx.fold_constant(text, t, lookup)
                if value is None:
                    raise CodegenError(
                        f"attribute {name!r} of {where}: cannot fold {text!r} to a constant "
                        f"{ty.format_type(t)}"
                    )
            info = AttrInfo(a, where, t, value)
            visiting.discard(name)
            done[name] = info
            return info

        for name in pending:
            get(name)
        return {**outer, **done}

    def _override(self, path: str, a: AttributeDecl) -> str | None:
        key = (path, a.name)
        if key in self.qualified:
            if a.mode == "local":
                raise CodegenError(f"attribute {a.name!r} of {path} is local: it cannot be set")
            self.used.add(self.qualified_key[key])
            return self.qualified[key]
        if a.name in self.plain and a.mode == "global":
            self.used.add(a.name)
            return self.plain[a.name]
        return None

    def _doc_attrs(self, owner: Document, path: str) -> dict[str, AttrInfo]:
        decls: list[tuple[AttributeDecl, str, Any]] = []
        prog_tick = owner is self.doc and any(a.name == "tick" for a in owner.attributes)
        if owner is self.doc and not prog_tick:
            text = self._override(path, TICK) or TICK.value
            decls.append((TICK, text or "0.001", None))
        for a in owner.attributes:
            text = self._override(path, a) if owner is self.doc else None
            decls.append((a, text if text is not None else a.value, None))  # type: ignore[arg-type]
        env = self._fold(decls, owner, {}, path)
        if owner is not self.doc:
            env.pop("tick", None)
        return env

    def _attr_values(self, env: dict[str, AttrInfo]) -> dict[str, tuple[Any, Scalar | None]]:
        out: dict[str, tuple[Any, Scalar | None]] = {}
        for name, a in env.items():
            if a.type is None or a.value is None:
                continue
            try:
                vals = leaf_values(a.type, a.value)
                sc = scalar_of(a.type) if len(vals) == 1 else None
                out[name] = (vals[0] if sc is not None else a.value, sc)
            except (CodegenError, ValueError):
                out[name] = (a.value, None)
        return out
