"""The bad-document corpus through `dualflow check`, as a user runs it: for every code of
the checker, a document on which the installed CLI prints that code on the expected
element, and exits 1 for an error (0 when the code is a warning and nothing else is
wrong). The corpus is collected from the checker's tests by tools/build_corpus.py."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from test_cli import dualflow

import blocks

CORPUS = Path(__file__).parent / "corpus"
EXPECTED: dict[str, dict[str, str | None]] = json.loads((CORPUS / "expected.json").read_text())
CODES = sorted(c for c in blocks.codes() if re.fullmatch(r"[A-Z]\d{3}", c))


def test_every_code_has_a_document_in_the_corpus() -> None:
    assert sorted(set(CODES) - set(EXPECTED)) == []
    assert sorted(set(EXPECTED) - set(CODES)) == [], "codes that no longer exist"


SUMMARY = re.compile(r"\S+: \d+ errors?, \d+ warnings?")


@pytest.fixture(scope="module")
def cli_results() -> dict[str, tuple[int, list[str]]]:
    """One `dualflow check` over the whole corpus (a user checks many files at once; one
    process instead of a hundred): each file's lines end with its summary line, in the
    order of the arguments. A file's exit code is 1 when its summary counts an error."""
    codes = sorted(EXPECTED)
    res = dualflow("check", *(str(CORPUS / f"{code}.json") for code in codes))
    blocks_of: list[list[str]] = [[]]
    for line in res.stdout.splitlines():
        blocks_of[-1].append(line)
        if SUMMARY.fullmatch(line):
            blocks_of.append([])
    assert blocks_of[-1] == [] and len(blocks_of) == len(codes) + 1, res.stdout[-2000:]
    out = {}
    for code, lines in zip(codes, blocks_of, strict=False):
        errors = int(lines[-1].rsplit(": ", 1)[1].split()[0])
        out[code] = (1 if errors else 0, lines[:-1])
    assert res.returncode == max(rc for rc, _ in out.values())
    return out


@pytest.mark.parametrize("code", sorted(EXPECTED))
def test_cli_prints_the_code_on_the_element(
    code: str, cli_results: dict[str, tuple[int, list[str]]]
) -> None:
    rc, lines = cli_results[code]
    element = EXPECTED[code]["element"]
    hits = [ln for ln in lines if ln.split(" ", 1)[0] == code]
    assert hits, f"{code} not printed: {lines}"
    if element is not None:
        assert any(f":{element}" in ln.split(" ", 3)[2] for ln in hits), hits
    has_error = any(ln.split(" ", 2)[1] == "error" for ln in lines)
    assert rc == (1 if has_error else 0)
    if EXPECTED[code]["severity"] == "error":
        assert rc == 1
