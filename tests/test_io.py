"""Reading and writing documents: canonical text, migrations, the JSON Schema."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jsonschema
import pytest

import blocks
from blocks import _io

ROOT = Path(__file__).resolve().parent.parent
PICK = ROOT / "examples" / "pick_and_place.json"


def test_canonical_text_round_trips() -> None:
    text = PICK.read_text()
    assert blocks.dumps(blocks.loads(text)) == text


def test_examples_and_std_validate_against_the_published_schema() -> None:
    schema = blocks.json_schema()
    for path in (PICK, ROOT / "blocks" / "stdlib" / "std.json"):
        jsonschema.validate(json.loads(path.read_text()), schema)


def test_schema_rejects_what_the_model_rejects() -> None:
    data = json.loads(PICK.read_text())
    data["body"]["dataflow"]["nodes"][0]["kind"] = "gizmo"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(data, blocks.json_schema())
    with pytest.raises(blocks.DocumentError) as err:
        blocks.document_from_json(data)
    assert err.value.errors and err.value.errors[0][0].startswith("body/dataflow/nodes/0")


def test_a_migration_step_runs_on_an_old_document(monkeypatch: pytest.MonkeyPatch) -> None:
    def v1_to_v2(raw: dict[str, Any]) -> dict[str, Any]:
        raw["doc"] = (raw.get("doc") or "") + " (migrated)"
        return raw

    monkeypatch.setattr(_io, "FORMAT_VERSION", 2)
    monkeypatch.setitem(_io.MIGRATIONS, 1, v1_to_v2)
    doc = blocks.loads(PICK.read_text())
    assert doc.format_version == 2 and doc.doc.endswith("(migrated)")


def test_newer_format_and_non_documents_are_refused_clearly() -> None:
    data = json.loads(PICK.read_text())
    data["format_version"] = 99
    with pytest.raises(blocks.DocumentError, match="newer"):
        blocks.document_from_json(data)
    with pytest.raises(blocks.DocumentError, match="not valid JSON"):
        blocks.loads("{")
    with pytest.raises(blocks.DocumentError, match="not a Dualflow document"):
        blocks.document_from_json({"format": "other"})
