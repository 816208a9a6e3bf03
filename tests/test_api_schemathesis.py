"""schemathesis against the app's own OpenAPI: no 5xx, and every response conforms to the
schema (status codes, content types, headers, bodies). Bounded in examples: every
operation gets `EXAMPLES` valid and `EXAMPLES` invalid generated requests (several hundred
in all). No time budget: one that ran out on a loaded machine left operations unfuzzed."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.specs.openapi.checks import positive_data_acceptance
from serverlib import TestClient, make_valid_program
from serverlib import settings as server_settings

from server.app import create_app

EXAMPLES = 25
# A document's event stream never ends by itself, so no body can be read whole here;
# tests/test_api_events.py covers it (its refusals included) against a real server.
ENDLESS = {"GET /api/programs/{name}/events", "GET /api/libraries/{name}/events"}


def _schema(tmp_path: Path) -> Any:
    app = create_app(server_settings(tmp_path))
    with TestClient(app) as http:
        make_valid_program(http)  # names that exist, for the cases that hit them
        http.post("/api/libraries", json={"name": "mylib"})
    return schemathesis.openapi.from_asgi("/openapi.json", app)


def _fuzz(operation: Any, mode: GenerationMode, counts: dict[str, int]) -> None:
    label = operation.label

    @given(case=operation.as_strategy(generation_mode=mode))
    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        database=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
    )
    def run(case: Any) -> None:
        counts[label] = counts.get(label, 0) + 1
        response = case.call()
        assert response.status_code < 500, f"{label}: {response.status_code} {response.text}"
        assert "Traceback" not in response.text
        # Every other check runs. A schema-valid request may still be refused with 422 on
        # what no schema can say (an operation on an element that does not exist, a
        # document whose views disagree): that refusal is the API's contract.
        case.validate_response(response, excluded_checks=[positive_data_acceptance])

    run()


@pytest.mark.slow  # fuzzing, bounded in examples (docs/testing.md)
@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_api_conforms_to_its_openapi(tmp_path: Path, mode: GenerationMode) -> None:
    schema = _schema(tmp_path)
    counts: dict[str, int] = {}
    failures: list[str] = []
    operations = [result.ok() for result in schema.get_all_operations()]
    operations = [op for op in operations if op.label not in ENDLESS]
    assert len(operations) >= 16
    for operation in operations:
        try:
            _fuzz(operation, mode, counts)
        except Unsatisfiable:
            assert mode == GenerationMode.NEGATIVE  # nothing to get wrong: no parameters
        except Exception as exc:  # collect every operation's failures, then report
            failures.append(f"{operation.label}: {exc}")
    assert failures == [], "\n\n".join(failures)
    total = sum(counts.values())
    print(f"{mode.value}: {total} cases over {len(counts)} operations")
    assert total >= 8 * len(operations), counts
