"""The icr command line: the main job works, and every bad input gives one line, exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import trimesh
from conftest import MODELS, shared_mesh

from icr.cli import main


def _run(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_regions_writes_result_and_pictures(tmp_path, capsys):
    out = tmp_path / "box.json"
    plot = tmp_path / "pics" / "box.png"
    code, stdout, err = _run(
        [
            "regions",
            MODELS / "box.obj",
            "--alpha",
            "0.5",
            "--seed",
            "2",
            "--out",
            out,
            "--plot",
            plot,
            "--histogram-samples",
            "20000",
        ],
        capsys,
    )
    assert code == 0, err
    for word in ("phase 1", "phase 2", "phase 3", "improvement x", "Q_r =", "guaranteed grasps"):
        assert word in stdout
    d = json.loads(out.read_text())
    assert d["schema"] == "icr-result/1" and d["alpha"] == 0.5 and d["seed"] == 2
    for name in ("box.png", "box_convergence.png", "box_quality.png"):
        png = tmp_path / "pics" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the lowest sampled quality is printed and is not below Q_r
    line = next(s for s in stdout.splitlines() if s.startswith("check"))
    lowest, q_r = float(line.split(":")[1].split()[0]), d["min_quality"]
    assert lowest >= q_r - 1e-12


def test_default_model_is_the_knight(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, stdout, _ = _run(["regions"], capsys)
    assert code == 0
    assert "knight.obj: 4750 faces" in stdout
    assert (tmp_path / "knight-icr.json").is_file()


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("make_args", "message"),
    [
        (lambda t: [t / "missing.obj"], "mesh file not found"),
        (lambda t: [_write(t, "junk.obj", "hello\n")], "no triangle faces"),
        (lambda t: [_write(t, "nan.obj", "v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n")], "NaN"),
        (lambda t: [MODELS / "box.obj", "--alpha", "1.5"], "alpha must be in (0, 1]"),
        (lambda t: [MODELS / "box.obj", "--alpha", "0"], "alpha must be in (0, 1]"),
        (lambda t: [MODELS / "box.obj", "--fingers", "6"], "n_fingers must be an integer >= 7"),
        (lambda t: [MODELS / "box.obj", "--torque-length", "-2"], "torque_length"),
    ],
)
def test_bad_input_is_one_clear_line(tmp_path, capsys, make_args, message):
    code, _, err = _run(["regions", *make_args(tmp_path), "--out", tmp_path / "o.json"], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("icr: error: "), err
    assert message in lines[0]


def test_face_coverage_at_alpha_one(tmp_path, capsys):
    out = tmp_path / "f.json"
    code, stdout, _ = _run(
        ["regions", MODELS / "box.obj", "--coverage", "face", "--alpha", "1", "--out", out], capsys
    )
    assert code == 0 and "face quality" in stdout
    d = json.loads(out.read_text())
    assert d["min_quality"] == d["grasp"]["face_quality"] > 0


def test_object_without_force_closure(tmp_path, capsys):
    cone = tmp_path / "cone.obj"
    trimesh.creation.cone(0.05, 0.1, sections=64).export(cone)
    code, _, err = _run(["regions", cone, "--out", tmp_path / "o.json"], capsys)
    assert code == 2 and "admits no frictionless force-closure grasp" in err


def test_unwritable_output(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, _, err = _run(["regions", MODELS / "box.obj", "--out", blocker / "r.json"], capsys)
    assert code == 2 and err.startswith("icr: error: ") and len(err.strip().splitlines()) == 1


def test_not_watertight_mesh_runs_with_a_warning(tmp_path, capsys):
    bottle = shared_mesh("robosuite/bottle.obj")
    code, stdout, err = _run(
        ["regions", bottle, "--alpha", "0.5", "--out", tmp_path / "b.json"], capsys
    )
    assert code == 0
    assert "NOT watertight" in stdout
    assert "warning: " in err and "not watertight" in err


def test_console_script_has_no_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "icr.cli", "regions", str(tmp_path / "none.obj")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().startswith("icr: error: mesh file not found")
