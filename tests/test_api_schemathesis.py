"""schemathesis against a live server process (`dualflow serve` on a free port, over
HTTP): no 5xx, every response conforms to the OpenAPI (status codes, content types,
headers, bodies), schema-valid requests are accepted (`positive_data_acceptance`), and a
stateful phase chains operations through the links schemathesis infers (create a program,
then read, edit, check, generate it). Bounded in examples, under a minute in all; the long
run (≥ 20,000 cases, the CLI) is in docs/testing.md.

`positive_data_acceptance` holds with one exception, the API's contract: a schema-valid
request may be refused with 422 on what no schema can say (an operation on an element
that does not exist, a program that fails checking, a mapping number above the server's
setting), but never with `invalid_request` or `invalid_value`: those mean that the server
enforces something its schema does not say."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.specs.openapi.checks import positive_data_acceptance
from serverlib import ServerProcess, make_valid_program

EXAMPLES = 6
STATEFUL_RUNS = 15
# A document's event stream never ends by itself, and a run's lasts as long as the run,
# so no body can be read whole here; tests/test_api_events.py and tests/test_api_runs.py
# cover them (their refusals included) against real servers.
ENDLESS = r"/events$"
# Refusals that mean "the schema did not say so": never the answer to schema-valid data.
SCHEMA_REFUSALS = {"invalid_request", "invalid_value", "malformed_json"}


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    server = ServerProcess(tmp_path_factory.mktemp("st") / "dualflow.db")
    try:
        with httpx.Client(base_url=server.url) as http:
            make_valid_program(http)  # names that exist, for the cases that hit them
            assert http.post("/api/libraries", json={"name": "mylib"}).status_code == 201
        yield server
    finally:
        server.stop()
    assert "Traceback" not in server.log.read_text(errors="replace")


def _schema(server: ServerProcess) -> Any:
    schema = schemathesis.openapi.from_url(f"{server.url}/openapi.json")
    schema.config.update(base_url=server.url)
    return schema.exclude(path_regex=ENDLESS)


def _error_code(response: Any) -> str | None:
    try:
        body = response.json()
    except ValueError:
        return None
    err = body.get("error") if isinstance(body, dict) else None
    return err.get("code") if isinstance(err, dict) else None


def _validate(case: Any, response: Any) -> None:
    label = case.operation.label
    assert response.status_code < 500, f"{label}: {response.status_code} {response.text[:500]}"
    assert "Traceback" not in response.text
    excluded = []
    if response.status_code == 422 and _error_code(response) not in SCHEMA_REFUSALS:
        excluded = [positive_data_acceptance]  # a refusal on what no schema can say
    if response.status_code == 503 and _error_code(response) == "server_busy":
        excluded = [positive_data_acceptance]  # the CPU pool was full: retry later
    case.validate_response(response, excluded_checks=excluded)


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
        _validate(case, case.call(timeout=30))

    run()


@pytest.mark.slow  # fuzzing, bounded in examples (docs/testing.md)
@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_api_conforms_to_its_openapi(live: ServerProcess, mode: GenerationMode) -> None:
    schema = _schema(live)
    counts: dict[str, int] = {}
    failures: list[str] = []
    operations = [result.ok() for result in schema.get_all_operations()]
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
    assert total >= 3 * len(operations), counts


# The stateful phase runs in schemathesis' own engine (its CLI), which chains operations
# through the links it infers and copes with a server whose state changes between
# sequences (Hypothesis alone calls that flaky). There a sequence often edits an element
# that a previous step did not create: 422 on what no schema can say, accepted here; the
# per-operation test above holds schema-valid requests to the precise rule.
STATEFUL_CONFIG = """
[checks.positive_data_acceptance]
expected-statuses = ["2xx", "404", "409", "422", "429", "503"]
"""


@pytest.mark.slow
def test_api_stateful_sequences(live: ServerProcess, tmp_path: Path) -> None:
    config = tmp_path / "schemathesis.toml"
    config.write_text(STATEFUL_CONFIG)
    st = Path(sys.executable).parent / "st"
    cmd = [str(st), "--config-file", str(config), "run", f"{live.url}/openapi.json"]
    cmd += ["--phases", "stateful", "--checks", "all", "--max-examples", str(STATEFUL_RUNS)]
    cmd += ["--exclude-path-regex", ENDLESS, "--request-timeout", "30"]
    env = {**os.environ, "NO_COLOR": "1"}
    done = subprocess.run(  # in tmp_path: the CLI writes its cache where it runs
        cmd, capture_output=True, text=True, timeout=300, check=False, env=env, cwd=tmp_path
    )
    out = done.stdout + done.stderr
    assert done.returncode == 0, out[-6000:]
    assert "Stateful" in out or "stateful" in out, out[-2000:]


def test_the_live_server_holds_after_fuzzing(live: ServerProcess) -> None:
    with httpx.Client(base_url=live.url) as http:
        assert http.get("/api/health").status_code == 200
        assert http.get("/api/programs/P/check").json()["errors"] == 0

