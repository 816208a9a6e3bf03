"""Diagnostics are data: a stable code, a severity, a message for a control engineer, the
primary source reference and related ones (a cycle lists every element on it)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict

Severity = Literal["error", "warning"]


class SourceRef(BaseModel):
    """Where in the diagrams something is: document, view (None for declarations), element
    id, and optionally a port or a character span inside an expression."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    document: str
    view: str | None = None
    element: str | None = None
    port: str | None = None
    span: tuple[int, int] | None = None

    def __str__(self) -> str:
        where = self.document
        if self.view:
            where += f"/{self.view}"
        if self.element:
            where += f":{self.element}"
        if self.port:
            where += f".{self.port}"
        return where


class Diagnostic(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    code: str
    severity: Severity
    message: str
    ref: SourceRef
    related: tuple[SourceRef, ...] = ()

    def format(self) -> str:
        return f"{self.code} {self.severity} {self.ref}: {self.message}"


def has_errors(diagnostics: list[Diagnostic]) -> bool:
    return any(d.severity == "error" for d in diagnostics)
