"""The API as documented: what the OpenAPI says is what the server enforces.

install_openapi(app)     the OpenAPI document with every discriminator's property
                         required in each member of its union (an operation without
                         `op` is refused by the server, so the schema says so)
allowed_methods(app, scope)
                         the methods of every route matching a path: the `Allow` of a
                         405 (Starlette's lists only the first route that matched,
                         e.g. `GET` on `/api/programs`, which takes POST too)
"""

from __future__ import annotations

import re
from typing import Any

from fastapi import FastAPI
from starlette.types import Scope

_METHODS = frozenset({"GET", "PUT", "POST", "DELETE", "PATCH", "HEAD", "OPTIONS", "TRACE"})


def _require_discriminators(openapi: dict[str, Any]) -> None:
    schemas: dict[str, Any] = openapi.get("components", {}).get("schemas", {})

    def visit(node: Any) -> None:
        if isinstance(node, dict):
            disc = node.get("discriminator")
            if isinstance(disc, dict) and isinstance(disc.get("propertyName"), str):
                prop = disc["propertyName"]
                refs = list((disc.get("mapping") or {}).values())
                refs += [m["$ref"] for m in node.get("oneOf", []) if "$ref" in m]
                for ref in refs:
                    target = schemas.get(str(ref).rsplit("/", 1)[-1])
                    if isinstance(target, dict) and prop in target.get("properties", {}):
                        required = target.setdefault("required", [])
                        if prop not in required:
                            required.insert(0, prop)
            for value in node.values():
                visit(value)
        elif isinstance(node, list):
            for value in node:
                visit(value)

    visit(openapi)


def install_openapi(app: FastAPI) -> None:
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = build()
            _require_discriminators(schema)
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


def _path_methods(app: Any) -> list[tuple[re.Pattern[str], frozenset[str]]]:
    cached = getattr(app.state, "path_methods", None)
    if cached is None:
        cached = []
        for template, item in app.openapi().get("paths", {}).items():
            parts = re.split(r"(\{[^}]+\})", template)
            regex = "".join("[^/]+" if p.startswith("{") else re.escape(p) for p in parts)
            methods = frozenset(m.upper() for m in item if m.upper() in _METHODS)
            cached.append((re.compile(f"^{regex}$"), methods))
        app.state.path_methods = cached
    return list(cached)


def allowed_methods(app: Any, scope: Scope) -> list[str] | None:
    """The methods the OpenAPI documents for this path (HEAD with GET), sorted; None for
    a path it does not describe."""
    path = scope.get("path", "")
    methods: set[str] = set()
    for regex, taken in _path_methods(app):
        if regex.match(path):
            methods |= taken
    if not methods:
        return None
    if "GET" in methods:
        methods.add("HEAD")
    return sorted(methods)
