"""The bad-document corpus through `dualflow check`, as a user runs it: for every code of
the checker, a document on which the installed CLI prints that code on the expected
element, and exits 1 for an error (0 when the code is a warning and nothing else is
wrong). The corpus is collected from the checker's tests by tools/build_corpus.py."""

from __future__ import annotations

import json
import re
from concurrent.futures import ThreadPoolExecutor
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


@pytest.fixture(scope="module")
def cli_results() -> dict[str, tuple[int, list[str]]]:
    def run(code: str) -> tuple[str, tuple[int, list[str]]]:
        res = dualflow("check", str(CORPUS / f"{code}.json"))
        return code, (res.returncode, res.stdout.splitlines())

    with ThreadPoolExecutor(max_workers=4) as pool:
        return dict(pool.map(run, sorted(EXPECTED)))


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
