"""Pass `resolve`: attributes folded per instance, with the run configuration's
overrides; in a tunable elaboration (the FMU's, docs/fmu.md "Parameters") the program's
parameters tracked through the attributes that copy them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from blocks import TICK, AttrInfo, Document
from blocks import types as ty
from blocks.model import AttributeDecl

from .._common import CodegenError, Scalar, leaf_values, scalar_of
from ._state import ResolveState

_NAME = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*")


@dataclass(frozen=True)
class TrackedAttr(AttrInfo):
    """An attribute whose value is a program parameter's, unchanged (`param`). Every read
    of its `value` that is not the tracking's own (the elaboration's `param_quiet`) is a
    fold, an expression or a period using the value at generation time: the parameter
    is then fixed (`param_folded`)."""

    param: str = ""
    tracker: Any = None

    def __getattribute__(self, name: str) -> Any:
        if name == "value":
            tr = object.__getattribute__(self, "tracker")
            if tr is not None and tr.param_quiet == 0:
                tr.param_folded.add(object.__getattribute__(self, "param"))
        return object.__getattribute__(self, name)


class Attributes(ResolveState):
    """Folding attributes and applying overrides."""

    def _quiet_value(self, a: AttrInfo) -> Any:
        self.param_quiet += 1
        try:
            return a.value
        finally:
            self.param_quiet -= 1

    def _fold(
        self,
        decls: list[tuple[AttributeDecl, str, Any]],
        owner_doc: Document,
        outer: dict[str, AttrInfo],
        where: str,
        track: dict[str, str] | None = None,
    ) -> dict[str, AttrInfo]:
        """Fold attributes: `decls` = (declaration, text, lookup scope for the text:
        None = this environment itself); later declarations shadow earlier ones.
        `track` (tunable elaboration): attribute → the parameter it is; an attribute whose
        text is only the name of a tracked attribute of its type stays tracked."""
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
            info: AttrInfo | None = None
            if text is not None:
                lookup = get if scope is None else scope
                m = _NAME.fullmatch(text) if self.tunable else None
                src = lookup(m.group(1)) if m is not None else None
                if isinstance(src, TrackedAttr) and src.type == t and not (track and name in track):
                    info = TrackedAttr(a, where, t, self._quiet_value(src), src.param, self)
                else:
                    value = self.ctx.fold_constant(text, t, lookup)
                if info is None and value is None:
                    raise CodegenError(
                        f"attribute {name!r} of {where}: cannot fold {text!r} to a constant "
                        f"{ty.format_type(t)}"
                    )
            if info is None:
                if track and name in track:
                    info = TrackedAttr(a, where, t, value, track[name], self)
                else:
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
        track = None
        if self.tunable and owner is self.doc:  # the program's own are parameters
            track = {a.name: a.name for a in owner.attributes if a.name != "tick"}
        env = self._fold(decls, owner, {}, path, track)
        if owner is not self.doc:
            env.pop("tick", None)
        return env

    def _attr_values(self, env: dict[str, AttrInfo]) -> dict[str, tuple[Any, Scalar | None]]:
        out: dict[str, tuple[Any, Scalar | None]] = {}
        self.param_quiet += 1  # a primitive's are read by its body (`_attr_params`)
        try:
            for name, a in env.items():
                value = a.value
                if a.type is None or value is None:
                    continue
                try:
                    vals = leaf_values(a.type, value)
                    sc = scalar_of(a.type) if len(vals) == 1 else None
                    out[name] = (vals[0] if sc is not None else value, sc)
                except (CodegenError, ValueError):
                    out[name] = (value, None)
        finally:
            self.param_quiet -= 1
        return out

    def _attr_params(
        self, env: dict[str, AttrInfo], attrs: dict[str, tuple[Any, Scalar | None]]
    ) -> dict[str, str]:
        """A primitive's attributes that are a parameter's value unchanged (a scalar):
        attribute → parameter (tunable elaboration)."""
        return {
            name: a.param
            for name, a in env.items()
            if isinstance(a, TrackedAttr) and name in attrs and attrs[name][1] is not None
        }

    def _param_track(self, path: str, decl: Any) -> dict[str, str] | None:
        """The parameters of a part the program's diagram draws: `<part>.<attribute>`,
        as `--attr` names them (tunable elaboration); HAL channels are not."""
        parent, _, leaf = path.rpartition("/")
        if not self.tunable or parent != self.doc.name:
            return None
        return {a.name: f"{leaf}.{a.name}" for a in decl.attributes if a.name != "channel"}
