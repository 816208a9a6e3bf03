"""The registry of diagnostic codes. Each checker module owns its codes (a `CODES`
table); they are gathered here so that every code has one severity and one title."""

from __future__ import annotations

from .._diagnostics import Severity

REGISTRY: dict[str, tuple[Severity, str, str]] = {}  # code -> (severity, title, module)


def register(module: str, codes: dict[str, tuple[Severity, str]]) -> None:
    for code, (severity, title) in codes.items():
        owner = REGISTRY.get(code)
        if owner is not None and owner[2] != module:
            raise RuntimeError(f"diagnostic code {code} claimed by {owner[2]} and {module}")
        REGISTRY[code] = (severity, title, module)


def severity_of(code: str) -> Severity:
    return REGISTRY[code][0]
