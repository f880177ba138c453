"""``icr batch``: dataset runs on a local Ray, one row per object, lossless and resumable.

The Ray tests share one local Ray of two CPUs (started once for the module: ``run_batch`` uses a
Ray it finds running and leaves it running). The objects are small boxes and a flattened
ellipsoid with few samples, so that a batch takes seconds; what is checked is the bookkeeping
(rows, atomic folders, skips, timeouts), the main job itself being tested in ``test_cli.py``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace

import pytest
import trimesh

from sim.batch import (
    BatchInputError,
    JobSettings,
    discover,
    finished_row,
    object_key,
    object_settings,
    process_object,
    run_batch,
    write_object_folder,
)
from sim.batch_report import read_summary

FAST = JobSettings(samples=2, controls=2, workers=1, starts=0, objective="quality")


def _dataset(folder):
    """Three small objects a hand can hold, a millimetre file, two bodies, a broken file."""
    folder.mkdir()
    trimesh.creation.box((0.05, 0.06, 0.08)).export(folder / "box.obj")
    (folder / "tall").mkdir()
    trimesh.creation.box((0.04, 0.05, 0.12)).export(folder / "tall" / "box.stl")
    trimesh.creation.icosphere(2, radius=0.03).apply_scale([1.0, 0.8, 0.6]).export(
        folder / "pebble.ply"
    )
    trimesh.creation.box((50.0, 60.0, 80.0)).export(folder / "box_mm.obj")
    two = trimesh.util.concatenate(
        [
            trimesh.creation.box((0.05, 0.05, 0.05)),
            trimesh.creation.icosphere(1, radius=0.01).apply_translation([0.1, 0, 0]),
        ]
    )
    two.export(folder / "two_bodies.obj")
    (folder / "broken.obj").write_text("this is not a mesh\n")
    (folder / ".hidden").mkdir()
    trimesh.creation.box((0.05, 0.05, 0.05)).export(folder / ".hidden" / "skip.obj")
    (folder / "notes.txt").write_text("not a mesh format: ignored\n")
    return folder


def test_discover_walks_the_folder_and_names_objects(tmp_path):
    specs = discover(_dataset(tmp_path / "set"))
    assert [s.name for s in specs] == [
        "box",
        "box_mm",
        "broken",
        "pebble",
        "tall__box",
        "two_bodies",
    ]
    assert {s.shown for s in specs} >= {"tall/box.stl", "pebble.ply"}


def test_manifest_gives_per_object_settings_and_clear_errors(tmp_path):
    folder = _dataset(tmp_path / "set")
    manifest = folder / "list.csv"
    manifest.write_text(
        "path,units,alpha,finger_radius,density\nbox_mm.obj,mm,0.4,0.005,500\nbox.obj,,,,\n"
    )
    specs = discover(manifest)
    mm = next(s for s in specs if s.name == "box_mm")
    s = object_settings(mm, FAST)
    assert (s.units, s.alpha, s.finger_radius, s.config.density) == ("mm", 0.4, 0.005, 500.0)
    assert object_settings(next(s for s in specs if s.name == "box"), FAST) == FAST
    lines = folder / "list.jsonl"
    lines.write_text('{"path": "box.obj", "name": "a"}\n{"path": "box.obj", "speed": 3}\n')
    with pytest.raises(BatchInputError, match=r"line 2: unknown column 'speed'"):
        discover(lines)
    lines.write_text('{"path": "box.obj"}\n{"path": "tall/box.stl", "name": "box"}\n')
    with pytest.raises(BatchInputError, match="two objects are named 'box'"):
        discover(lines)
    (folder / "bad.csv").write_text("path,alpha\nbox.obj,half\n")
    with pytest.raises(BatchInputError, match="line 2: alpha must be a number, got 'half'"):
        discover(folder / "bad.csv")
    (folder / "far.csv").write_text("path,alpha\nbox.obj,1.5\n")
    with pytest.raises(BatchInputError, match=r"box.obj: alpha must be in \(0, 1\]"):
        run_batch(folder / "far.csv", tmp_path / "far-out", FAST)
    assert not (tmp_path / "far-out").exists()  # refused before anything is written
    with pytest.raises(BatchInputError, match="batch input not found"):
        discover(tmp_path / "nowhere")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BatchInputError, match="holds no mesh file"):
        discover(empty)


def test_key_changes_with_the_mesh_bytes_and_the_settings_not_the_speed(tmp_path):
    folder = _dataset(tmp_path / "set")
    spec = next(s for s in discover(folder) if s.name == "box")
    key = object_key(spec, FAST)
    assert object_key(spec, replace(FAST, workers=4, threads=2, pool="ray")) == key
    assert object_key(spec, replace(FAST, alpha=0.4)) != key
    trimesh.creation.box((0.05, 0.06, 0.081)).export(folder / "box.obj")
    assert object_key(spec, FAST) != key


def test_refused_and_broken_objects_are_rows_without_ray(tmp_path):
    folder = _dataset(tmp_path / "set")
    objects = tmp_path / "out" / "objects"
    specs = {s.name: s for s in discover(folder)}
    rows = {
        n: process_object(specs[n], FAST, str(objects), object_key(specs[n], FAST))
        for n in ("box_mm", "two_bodies", "broken")
    }
    assert rows["box_mm"]["status"] == "refused" and "--units mm" in rows["box_mm"]["reason"]
    assert rows["two_bodies"]["status"] == "refused"
    assert "--body largest" in rows["two_bodies"]["reason"]
    assert rows["broken"]["status"] == "error" and "no triangle faces" in rows["broken"]["reason"]
    for name, row in rows.items():
        assert "\n" not in row["reason"]
        # a failure's folder holds its row only, and the row is what a resume would find
        assert sorted(p.name for p in (objects / name).iterdir()) == ["row.json"]
        assert finished_row(objects, specs[name], row["key"]) == row


def test_object_folder_is_replaced_whole(tmp_path):
    objects = tmp_path / "objects"
    objects.mkdir()
    write_object_folder(objects, "a", {"key": "1"})
    (objects / "a" / "old.png").write_text("from the first run")
    write_object_folder(objects, "a", {"key": "2"})
    assert sorted(p.name for p in objects.iterdir()) == ["a"]  # no temporary folder left
    assert [p.name for p in (objects / "a").iterdir()] == ["row.json"]
    assert json.loads((objects / "a" / "row.json").read_text()) == {"key": "2"}


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    yield ray
    ray.shutdown()


def _table(path):
    """The summary without its timing column (the only one that differs between runs)."""
    return [{k: v for k, v in r.items() if k != "seconds"} for r in read_summary(path)]


def test_batch_on_ray_writes_the_table_and_resumes(tmp_path, local_ray):
    folder = _dataset(tmp_path / "set")
    out = tmp_path / "out"
    lines = []
    first = run_batch(folder, out, FAST, workers=2, log=lines.append)
    assert first.computed == 6 and first.skipped == 0
    status = {r["name"]: r["status"] for r in read_summary(out / "summary.csv")}
    assert status == {
        "box": "ok",
        "box_mm": "refused",
        "broken": "error",
        "pebble": "ok",
        "tall__box": "ok",
        "two_bodies": "refused",
    }
    rows = {r["name"]: r for r in read_summary(out / "summary.csv")}
    for name in ("box", "pebble", "tall__box"):
        r = rows[name]
        assert int(r["icr_sampled"]) == 2 and int(r["controls_sampled"]) == 2
        assert float(r["q_r"]) > 0 and float(r["finger_radius_mm"]) > 0
        assert (out / "objects" / name / "validation.json").is_file()
        assert (out / "objects" / name / "regions.png").is_file()
    meta = json.loads((out / "batch.json").read_text())
    assert meta["engine"]["name"] == "ray" and meta["versions"]["ray"] == local_ray.__version__
    assert meta["counts"] == {"ok": 3, "refused": 2, "error": 1}
    report = (out / "report.md").read_text()
    assert "tolerance.png" in report and "| pebble | ok |" in report
    for png in ("tolerance.png", "held.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"
    table = _table(out / "summary.csv")

    # a finished batch: nothing recomputed, the same table to the byte (seconds included:
    # a row keeps the time its object took when it was computed)
    text = (out / "summary.csv").read_text()
    again = run_batch(folder, out, FAST, workers=2, log=lines.append)
    assert again.computed == 0 and again.skipped == 6
    assert (out / "summary.csv").read_text() == text
    runs = json.loads((out / "batch.json").read_text())["runs"]
    assert [(r["computed"], r["skipped"]) for r in runs] == [(6, 0), (0, 6)]
    assert runs[0]["engine"]["workers"] == 2

    # as after a kill: one object's folder missing, a temporary one left behind
    import shutil

    shutil.rmtree(out / "objects" / "pebble")
    (out / "objects" / ".box.partial-dead").mkdir()
    lines.clear()
    resumed = run_batch(folder, out, FAST, workers=2, log=lines.append)
    assert resumed.computed == 1 and resumed.skipped == 5
    assert any("5 already done (skipped), 1 to compute" in line for line in lines)
    assert not (out / "objects" / ".box.partial-dead").exists()
    assert _table(out / "summary.csv") == table


def test_an_object_past_the_timeout_is_a_row_and_runs_again_with_more_time(tmp_path, local_ray):
    folder = tmp_path / "one"
    folder.mkdir()
    trimesh.creation.box((0.05, 0.06, 0.08)).export(folder / "box.obj")
    out = tmp_path / "out"
    timed = run_batch(folder, out, FAST, workers=1, timeout=0.5)
    (row,) = timed.rows
    assert row["status"] == "error" and "timed out after 0.5 s" in row["reason"]
    assert run_batch(folder, out, FAST, workers=1, timeout=0.5).computed == 0
    longer = run_batch(folder, out, FAST, workers=1, timeout=600)
    assert longer.computed == 1 and longer.rows[0]["status"] == "ok"


def test_killed_driver_resumes_to_the_same_table(tmp_path, local_ray):
    """``kill -9`` on a running ``icr batch`` (its local Ray goes with it) once an object is
    done, then the same command again: only the unfinished object is computed, and the table
    is that of an uninterrupted run (here one in this process, on the module's Ray). The
    object done first is one that fails at once (not a mesh), so that the box computes only
    twice, not four times (each run of it is a whole analysis and validation)."""
    folder = tmp_path / "set"
    folder.mkdir()
    (folder / "a_broken.obj").write_text("this is not a mesh\n")
    trimesh.creation.box((0.05, 0.06, 0.08)).export(folder / "box.obj")
    out = tmp_path / "out"
    args = [
        sys.executable, "-m", "icr.cli", "batch", str(folder), "--out", str(out),
        "--samples", "2", "--controls", "2", "--objective", "quality", "--starts", "0",
        "--workers", "1",
    ]  # fmt: skip
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (out / "objects" / "a_broken" / "row.json").exists():  # one object done
        assert time.monotonic() < deadline and proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "summary.csv").exists()
    run = subprocess.run(args, capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    assert "2 objects: 1 already done (skipped), 1 to compute" in run.stderr
    uninterrupted = run_batch(folder, tmp_path / "whole", FAST, workers=1)
    assert uninterrupted.computed == 2
    assert _table(out / "summary.csv") == _table(tmp_path / "whole" / "summary.csv")
    assert [r["status"] for r in read_summary(out / "summary.csv")] == ["error", "ok"]
