"""Robustness sweeps (docs/sweeps.md): the 7 by 7 grid of PickAndPlace over the object's
displacement on the local engine and on a real local Ray, the same table from both; a
wider grid whose map shows where the centring grasp stops working, judged from the
geometry of the fingers and the object; the sweep document's refusals; the command line
cancelled with Ctrl-C leaving no process behind."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from pictures import taken

import blocks
from codegen.sweeps import (
    MAX_RUNS,
    LocalEngine,
    RayEngine,
    Sweep,
    SweepError,
    base_scenario,
    execute,
    expand,
    prepare,
    read_table,
    run_sweep,
    summary,
    write_all,
    write_table,
)

ROOT = Path(__file__).resolve().parent.parent
PROGRAM = ROOT / "examples" / "pick_and_place.json"
P2 = (0.30, 0.05)  # the wrist's target (docs/machine.md, the work surface)
TIMING = ("sim_s", "wall_s")


@pytest.fixture(scope="module")
def doc() -> blocks.Document:
    return blocks.load(PROGRAM)


@pytest.fixture(scope="module")
def ray_local() -> Any:
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def grid(dx: tuple[float, float, int], dy: tuple[float, float, int], **kw: Any) -> Sweep:
    return Sweep.model_validate(
        {
            "name": kw.pop("name", "dxdy"),
            "program": {"file": str(PROGRAM)},
            "scenario": "nominal",
            "language": "c",
            "mapping": "single",
            "axes": [
                {
                    "path": "object.x",
                    "offset": True,
                    "label": "object dx (m)",
                    "linspace": {"start": dx[0], "stop": dx[1], "num": dx[2]},
                },
                {
                    "path": "object.y",
                    "offset": True,
                    "label": "object dy (m)",
                    "linspace": {"start": dy[0], "stop": dy[1], "num": dy[2]},
                },
            ],
            **kw,
        }
    )


def untimed(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def test_grid_on_local_and_on_ray_gives_one_table(
    c_toolchain: None, doc: blocks.Document, ray_local: Any, tmp_path: Path
) -> None:
    sweep = grid((-0.015, 0.015, 7), (-0.010, 0.010, 7))
    base = base_scenario("nominal")
    prep = prepare(sweep, doc, base, revision="test")  # generated and built once for both
    try:
        t0 = time.perf_counter()
        local = execute(prep, LocalEngine(2))
        t1 = time.perf_counter()
        on_ray = execute(prep, RayEngine())
        t2 = time.perf_counter()
    finally:
        prep.close()
    print(f"generate {prep.generate_s:.1f} s, local {t1 - t0:.1f} s, ray {t2 - t1:.1f} s")
    assert len(local.rows) == 49 and not local.cancelled
    assert untimed(local.rows) == untimed(on_ray.rows)
    assert local.meta["engine"] == "local" and on_ray.meta["engine"] == "ray"
    assert on_ray.meta["workers"] == 2
    # inside the fingers' span every displacement is taken: the object ends at P2 with
    # its y offset kept (the fingers close along x only), pushed less than 1 mm, the pads
    # squeezing it with Grasp.squeeze (10 N, docs/language.md)
    for r in local.rows:
        dx, dy = r["axis:object.x"], r["axis:object.y"]
        assert r["event"] == "done", (dx, dy, r)
        assert abs(r["object_x"] - P2[0]) < 1e-3
        assert abs(r["object_y"] - (P2[1] + dy)) < 1e-3
        assert r["max_push"] <= 1e-3
        assert r["max_grip_force"] == pytest.approx(10.0, rel=1e-6)
    # reproducible: the results name the program revision, generator version and seeds
    meta = local.meta
    assert meta["program"] == {"name": "PickAndPlace", "revision": "test"}
    assert meta["generator"]["version"]
    assert meta["seeds"]["scenario_seed"] == 0 and meta["programs"][0]["code_digest"]
    out = write_all(sweep, local.rows, local.meta, tmp_path / "out")
    assert Path(out["table"]).suffix == ".parquet"
    assert untimed(read_table(Path(out["table"]))) == untimed(local.rows)
    csv = write_table(sweep, local.rows, tmp_path, parquet=False)
    back = read_table(csv)
    assert [r["event"] for r in back] == ["done"] * 49
    assert json.loads((tmp_path / "out" / "meta.json").read_text())["runs"] == 49


@pytest.mark.pictures
def test_wider_grid_maps_where_the_centring_grasp_works(
    c_toolchain: None, doc: blocks.Document, tmp_path: Path
) -> None:
    sweep = grid((-0.030, 0.030, 7), (-0.010, 0.010, 3), name="PickAndPlace-dx-dy")
    base = base_scenario("nominal")
    res = run_sweep(sweep, doc, base, LocalEngine(2), revision="test")
    width = base["object"]["width"]
    opened = max(r["fingers"] for r in res.rows if r["event"] == "done")  # fingers open
    for r in res.rows:
        dx = r["axis:object.x"]
        inside = abs(dx) + width / 2 <= opened / 2  # between the fingers' rigid faces
        if inside:
            assert r["event"] == "done", (dx, r)
        else:
            # the object is not between the opened fingers: they close on nothing, and the
            # program ends with Grasp's documented `missed` (docs/machine.md, no_object)
            assert (r["event"], r["error_code"]) == ("error", "missed"), (dx, r)
            assert r["error_element"] == "PickAndPlace/Grasp"
    s = summary(sweep, res.rows)
    assert s["first_failing"]["object.x"] == {"low": -0.02, "high": 0.02}
    assert s["outcomes"] == {"done": 9, "missed": 12}
    out = write_all(sweep, res.rows, res.meta, tmp_path)
    svg = (tmp_path / "success_map.svg").read_text()
    assert "boundary" in svg and "missed (12)" in svg
    taken("sweep-success-map.png", Path(out["maps"][0]).read_bytes())


def test_random_samples_are_reproducible_and_refusals_name_the_field() -> None:
    base = base_scenario("nominal")
    doc = {
        "program": {"file": "x.json"},
        "scenario": "nominal",
        "samples": {"n": 20, "seed": 7},
        "axes": [
            {"path": "machine.noise", "distribution": {"kind": "uniform", "low": 0, "high": 1e-5}},
            {"path": "seed", "distribution": {"kind": "integers", "low": 0, "high": 1000}},
            {
                "path": "attributes.Grasp.squeeze",
                "distribution": {"kind": "choice", "values": [5, 10]},
            },
        ],
    }
    a = expand(Sweep.model_validate(doc), base)
    b = expand(Sweep.model_validate(doc), base)
    assert [p.scenario for p in a] == [p.scenario for p in b]
    assert len({p.scenario["seed"] for p in a}) > 1
    assert {p.attributes for p in a} == {(("Grasp.squeeze", "5.0"),), (("Grasp.squeeze", "10.0"),)}
    other = expand(Sweep.model_validate({**doc, "samples": {"n": 20, "seed": 8}}), base)
    assert [p.values for p in other] != [p.values for p in a]

    def refused(axes: list[dict[str, Any]], **kw: Any) -> SweepError:
        sw = Sweep.model_validate(
            {"program": {"file": "x"}, "scenario": "nominal", "axes": axes, **kw}
        )
        with pytest.raises(SweepError) as info:
            expand(sw, base)
        return info.value

    e = refused([{"path": "object.z", "values": [1]}])
    assert e.field == "axes.0.path" and "object.z" in e.message
    e = refused([{"path": "object.x", "values": [0]}, {"path": "name", "values": [1]}])
    assert e.field == "axes.1.path" and "not a number" in e.message
    e = refused([{"path": "machine.axes.x.mass", "offset": True, "values": [-5.0]}])
    assert e.field == "axes" and "mass" in e.message
    big = {"start": 0, "stop": 1e-3, "num": 1000}
    e = refused([{"path": "object.x", "linspace": big}, {"path": "object.y", "linspace": big}])
    assert str(MAX_RUNS) in e.message
    e = refused([{"path": "seed", "distribution": {"kind": "normal", "mean": 0, "std": 1}}])
    assert e.field == "axes.0.distribution" and "needs samples" in e.message
    e = refused([{"path": "seed", "values": [1], "linspace": {"start": 0, "stop": 1, "num": 2}}])
    assert e.field == "axes.0" and "exactly one" in e.message
    e = refused([{"path": "seed", "values": [1]}, {"path": "seed", "values": [2]}])
    assert e.field == "axes.1.path"


def _session(sid: int) -> list[int]:
    """The live processes of a session (not zombies)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if int(fields[3]) == sid and fields[0] != "Z":
            out.append(int(d.name))
    return out


def test_ctrl_c_cancels_the_command_and_leaves_no_process(
    c_toolchain: None, tmp_path: Path
) -> None:
    sweep = grid((-0.015, 0.015, 25), (-0.010, 0.010, 20), name="long")
    path = tmp_path / "sweep.json"
    path.write_text(sweep.model_dump_json(), encoding="utf-8")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "server.cli",
            "sweep",
            str(path),
            "--workers",
            "2",
            "--out",
            str(tmp_path / "out"),
        ],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while len(_session(proc.pid)) < 3:  # the command and its two workers
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the workers did not start"
            time.sleep(0.1)
        time.sleep(1.0)  # some runs done
        os.kill(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "cancelled after" in err
    assert _session(proc.pid) == []
    meta = json.loads((tmp_path / "out" / "meta.json").read_text())
    assert meta["cancelled"] and meta["runs_done"] < meta["runs"] == 500
