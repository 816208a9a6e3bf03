"""The editor's headless tests (web/test, vitest) answer as the server would with a fake
API; what only the server's rules know (the ports table of each document, docs/api.md
"Ports") they read from `web/test/fixtures/answers.json`, the server's own answers for
the documents they open. This test keeps that file equal to what the app answers now.

When the rules, the API or one of the documents changes, refresh it with:

    .venv/bin/python tests/test_web_fixtures.py

Each answer is the app's `GET /api/programs/{name}` (or `/api/libraries/std`) of the
document imported into an empty database: PickAndPlace and std as they are in the
repository (the file keeps only their `source` path and their ports), and the variants
the sub-port tests need (web/test/subports.test.ts), built here from PickAndPlace as
those tests describe them and kept whole.
"""

from __future__ import annotations

import copy
import json
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
FIXTURE = ROOT / "web" / "test" / "fixtures" / "answers.json"
PNP = "examples/pick_and_place.json"
STD = "blocks/stdlib/std.json"

Doc = dict[str, Any]


def _read(path: str) -> Doc:
    data: Doc = json.loads((ROOT / path).read_text(encoding="utf-8"))
    return data


def _id(doc: Doc, name: str) -> str:
    ident: str = next(n["id"] for n in doc["body"]["dataflow"]["nodes"] if n.get("name") == name)
    return ident


def _expansion(doc: Doc) -> Doc:
    # xAxis.pos is fed by nothing, so MoveP1.pos (two long) can be dropped on it.
    x = _id(doc, "xAxis")
    df = doc["body"]["dataflow"]
    df["connections"] = [
        c for c in df["connections"] if not any(k["node"] == x for k in c["sinks"])
    ]
    return doc


def _compression(doc: Doc) -> Doc:
    # MoveP2's goal loses its constant and has a length of 2 set in the inspector; a REAL
    # element of MoveP1.pos fills goal[0]: goal[1] is what is left to offer.
    mp1, mp2 = _id(doc, "MoveP1"), _id(doc, "MoveP2")
    df = doc["body"]["dataflow"]
    next(n for n in df["nodes"] if n["id"] == mp2)["array_length"] = 2
    df["connections"] = [
        c
        for c in df["connections"]
        if not any(k["node"] == mp2 and k["path"][:1] == ["goal"] for k in c["sinks"])
    ]
    df["connections"].append(
        {
            "id": "cx",
            "source": {"node": mp1, "path": ["pos", 0]},
            "sinks": [{"node": mp2, "path": ["goal", 0]}],
        }
    )
    return doc


def _compression_real(doc: Doc) -> Doc:
    # The same, with the first constant made a REAL: a scalar to drop on MoveP2.goal.
    doc = _compression(doc)
    k = next(n for n in doc["body"]["dataflow"]["nodes"] if n["kind"] == "constant")
    k["type"], k["value"] = "REAL", 0.5
    return doc


def _expanded(doc: Doc) -> Doc:
    # The constant feeding MoveP1's goal, expanded into one connection per element (what
    # compress joins back).
    mp1 = _id(doc, "MoveP1")
    df = doc["body"]["dataflow"]
    conn = next(
        c
        for c in df["connections"]
        if any(k["node"] == mp1 and k["path"][:1] == ["goal"] for k in c["sinks"])
    )
    df["connections"] = [c for c in df["connections"] if c["id"] != conn["id"]]
    src = conn["source"]["node"]
    for i in range(2):
        df["connections"].append(
            {
                "id": f"e{i}",
                "source": {"node": src, "path": [i]},
                "sinks": [{"node": mp1, "path": ["goal", i]}],
            }
        )
    return doc


VARIANTS: dict[str, Callable[[Doc], Doc]] = {
    "SubportExpansion": _expansion,
    "SubportCompression": _compression,
    "SubportCompressionReal": _compression_real,
    "SubportExpanded": _expanded,
}


def answers() -> dict[str, Any]:
    from serverlib import client  # an app on an empty database, no examples seeded

    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp, client(Path(tmp)) as http:

        def answer(doc: Doc) -> dict[str, Any]:
            r = http.post("/api/programs", json={"document": doc})
            assert r.status_code == 201, r.text
            got: dict[str, Any] = http.get(f"/api/programs/{doc['name']}").json()
            return {"document": got["document"], "ports": got["ports"]}

        pnp = answer(_read(PNP))
        assert pnp["document"] == _read(PNP), f"the server stores {PNP} otherwise"
        out["PickAndPlace"] = {"source": PNP, "ports": pnp["ports"]}
        std = http.get("/api/libraries/std").json()
        assert std["document"] == _read(STD), f"the server answers {STD} otherwise"
        out["std"] = {"source": STD, "ports": std["ports"]}
        for name, build in VARIANTS.items():
            doc = build(copy.deepcopy(_read(PNP)))
            doc["name"] = name
            out[name] = answer(doc)
    return out


def _text(data: dict[str, Any]) -> str:
    about = "The server's answers for the documents web/test opens (tests/test_web_fixtures.py)."
    return json.dumps({"about": about, "answers": data}, indent=1, sort_keys=True) + "\n"


def test_the_editors_tests_read_the_servers_current_answers() -> None:
    assert FIXTURE.read_text(encoding="utf-8") == _text(answers()), (
        "web/test/fixtures/answers.json differs from what the server answers: "
        "run `.venv/bin/python tests/test_web_fixtures.py`"
    )


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    FIXTURE.parent.mkdir(parents=True, exist_ok=True)
    FIXTURE.write_text(_text(answers()), encoding="utf-8")
    print(f"wrote {FIXTURE.relative_to(ROOT)}")
