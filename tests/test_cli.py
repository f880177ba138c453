"""The icr command line: the main job works, and every bad input gives one line, exit code 2."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time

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
    assert d["schema"] == "icr-result/2" and d["alpha"] == 0.5 and d["seed"] == 2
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
        # alphas of the trade-off ask for it, so they are checked even without --tradeoff
        (
            lambda t: [MODELS / "box.obj", "--finger-radius", "0.008", "--tradeoff-alphas", "2"],
            "--tradeoff-alphas must be in (0, 1]",
        ),
        # the error names the option the user gave
        (lambda t: [MODELS / "box.obj", "--tradeoff-alphas", "0.5"], "--tradeoff-alphas needs"),
        (lambda t: [MODELS / "box.obj", "--tradeoff"], "--tradeoff needs --coverage face"),
        (lambda t: [MODELS / "box.obj", "--restarts", "2"], "searches of the tolerance objective"),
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


def test_output_piped_to_a_reader_that_stops_ends_quietly(tmp_path):
    # `icr regions MESH | head -0`: the reader has gone before anything is written
    read, write = os.pipe()
    os.close(read)
    proc = subprocess.run(
        [sys.executable, "-m", "icr.cli", "regions", str(MODELS / "box.obj")],
        cwd=tmp_path,
        stdout=write,
        stderr=subprocess.PIPE,
        text=True,
        check=False,
    )
    os.close(write)
    assert proc.returncode == 141  # 128 + SIGPIPE, as the shell reports a tool stopped so
    assert proc.stderr == "", proc.stderr  # neither "icr: error: Broken pipe" nor a traceback


def test_validate_writes_report_pictures_and_mjcf(tmp_path, capsys):
    result = tmp_path / "box.json"
    code, _, err = _run(
        ["regions", MODELS / "box.obj", "--coverage", "face", "--alpha", "0.5", "--out", result],
        capsys,
    )
    assert code == 0, err
    report, plot, xml = tmp_path / "v.json", tmp_path / "v.png", tmp_path / "scene.xml"
    code, stdout, err = _run(
        [
            "validate",
            result,
            "--samples",
            "2",
            "--controls",
            "2",
            "--directions",
            "12",
            "--threads",
            "1",
            "--out",
            report,
            "--plot",
            plot,
            "--export-xml",
            xml,
        ],
        capsys,
    )
    assert code == 0, err
    assert "held all" in stdout and "largest contact dim 1" in stdout
    d = json.loads(report.read_text())
    assert d["schema"] == "icr-validation/1"
    assert d["summary"]["icr"]["sampled"] == 2 and d["summary"]["control"]["sampled"] == 2
    assert len(d["directions"]) == 12 and d["config"]["n_directions"] == 12
    for g in d["grasps"]:
        assert g["placement"] == "ok" or g["held"] is None
    assert plot.read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "v_grasp.png").read_bytes()[:4] == b"\x89PNG"
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(xml))
    assert model.nu == 7 and model.npair > 0


def test_run_writes_the_report_folder(tmp_path, capsys):
    out = tmp_path / "run"
    code, stdout, err = _run(
        [
            "run",
            MODELS / "box.obj",
            "--samples",
            "1",
            "--controls",
            "1",
            "--directions",
            "12",
            "--out-dir",
            out,
        ],
        capsys,
    )
    assert code == 0, err
    assert "fingertip centres for radius 8 mm" in stdout and "aim at these points" in stdout
    assert "clearance   " in stdout  # whether fingertips centred in two regions can overlap
    for name in (
        "result.json",
        "result.surface.obj",
        "validation.json",
        "regions.png",
        "convergence.png",
        "quality.png",
        "displacements.png",
        "displacements_grasp.png",
    ):
        assert (out / name).is_file(), name
    r = json.loads((out / "result.json").read_text())
    assert r["coverage"] == "face" and r["objective"] == "tolerance"
    assert r["surface"]["kind"] == "fingertip" and r["surface"]["finger_radius_m"] == 0.008


def test_validate_bad_inputs(tmp_path, capsys):
    code, _, err = _run(["validate", tmp_path / "none.json"], capsys)
    assert code == 2 and "result file not found" in err
    bad = tmp_path / "bad.json"
    bad.write_text("[]")
    code, _, err = _run(["validate", bad], capsys)
    assert code == 2 and "icr-result/2" in err
    result = tmp_path / "r.json"
    _run(["regions", MODELS / "box.obj", "--out", result], capsys)
    code, _, err = _run(["validate", result, "--grip-force", "-1"], capsys)
    assert code == 2 and "grip_force" in err and len(err.strip().splitlines()) == 1


def test_icr_core_does_not_import_mujoco():
    code = (
        "import sys, icr, icr.cli, icr.plots, icr.sampling; "
        "assert not {'mujoco', 'coal', 'ray', 'sim'} & set(sys.modules), sorted(sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_study_writes_its_report_folder(tmp_path, capsys):
    out = tmp_path / "study"
    code, stdout, err = _run(
        [
            "study",
            MODELS / "box.obj",
            "--alphas",
            "0.75",
            "0.5",
            "--samples",
            "20",
            "--physics",
            "1",
            "--directions",
            "12",
            "--sigmas",
            "0.3",
            "5",
            "--starts",
            "1",
            "--effort",
            "quick",
            "--out-dir",
            out,
        ],
        capsys,
    )
    assert code == 0, err
    assert "Alpha sweep" in stdout and "Positioning errors" in stdout
    d = json.loads((out / "study.json").read_text())
    assert d["schema"] == "icr-study/1"
    # the tolerance objective's options reach the study (--starts was once ignored there)
    assert d["settings"]["n_starts"] == 1 and d["settings"]["effort"] == "quick"
    assert [a["alpha"] for a in d["alpha_sweep"]] == [0.75, 0.5]
    # fingers perturbed about the aim points, for 8 mm fingertips: within the tolerance the
    # guarantee holds; larger errors leave the regions more often
    assert d["settings"]["finger_radius_m"] == 0.008
    aimed = d["positioning"]["aim_points"]
    assert d["settings"]["sigma_factors"] == [0.3, 5.0] and len(aimed) == 2
    assert all(p["within_tolerance_below_min"] == 0 for p in aimed)
    assert aimed[0]["inside_regions"] >= aimed[-1]["inside_regions"]
    for name in (
        "study.md",
        "positioning.png",
        "regions_alpha_0.75.png",
        "regions_alpha_0.5.png",
        "convergence.png",
        "quality.png",
    ):
        assert (out / name).is_file(), name


def test_millimetre_mesh_is_refused_before_any_work_and_runs_with_units(tmp_path, capsys):
    mm = tmp_path / "knight_mm.obj"
    trimesh.load(MODELS / "knight.obj", force="mesh").apply_scale(1000.0).export(mm)
    code, _, err = _run(["run", mm, "--out-dir", tmp_path / "run"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "59.05 m across" in err and "--units mm" in err
    assert not (tmp_path / "run").exists()  # refused before any folder or physics
    code, stdout, err = _run(["regions", mm, "--units", "mm", "--out", tmp_path / "k.json"], capsys)
    assert code == 0, err
    assert "read in mm" in stdout
    assert json.loads((tmp_path / "k.json").read_text())["mesh"]["units"] == "mm"


def test_two_bodies_are_refused_naming_body_largest(tmp_path, capsys):
    box = trimesh.creation.box((0.05, 0.06, 0.08)).subdivide().subdivide()  # 192 faces
    ball = trimesh.creation.icosphere(2, radius=0.01).apply_translation([0.1, 0, 0])
    both = tmp_path / "two.obj"
    trimesh.util.concatenate([box, ball]).export(both)
    code, _, err = _run(["regions", both, "--out", tmp_path / "t.json"], capsys)
    assert code == 2 and "2 disjoint bodies" in err and "--body largest" in err
    code, stdout, err = _run(
        ["regions", both, "--body", "largest", "--out", tmp_path / "t.json"], capsys
    )
    assert code == 0, err
    assert ": 192 faces" in stdout and "the largest body" in stdout


def test_validate_reads_a_fingertip_result_from_its_files(tmp_path, capsys):
    # the surface read back knows the contacts of region faces only; controls lie elsewhere,
    # and comparing their contact normals with no recorded cone once aborted the process
    result = tmp_path / "box.json"
    code, _, err = _run(
        ["regions", MODELS / "box.obj", "--finger-radius", "0.008", "--alpha", "0.5",
         "--out", result],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    out = tmp_path / "box.validation.json"
    code, _, err = _run(
        ["validate", result, "--samples", "2", "--controls", "3", "--directions", "12",
         "--workers", "1", "--out", out],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    s = json.loads(out.read_text())["summary"]
    assert s["icr"]["placed"] == 2 and s["control"]["sampled"] == 3
    assert s["control"]["held_all_directions"] == 0
    # icr check reads the same files back without physics
    code, stdout, err = _run(["check", result, "--samples", "50"], capsys)
    assert code == 0, err
    assert "guarantee   holds" in stdout and "re-measured about the aim points" in stdout
    assert (
        "aims        7 fingers' contact points and push directions agree with the object's"
        in stdout
    )
    # an edited claim is refused in one line, by check and by validate, before any physics
    d = json.loads(result.read_text())
    d["min_quality"] *= 2
    result.write_text(json.dumps(d))
    for command in (["check", result], ["validate", result, "--samples", "1", "--workers", "1"]):
        code, _, err = _run(command, capsys)
        assert code == 2 and err.startswith("icr: error: ") and "min_quality" in err
        assert len(err.strip().splitlines()) == 1


def test_the_tolerance_line_says_when_the_fingertips_clearance_bounds_it():
    """Aim points 18 mm apart with 16 mm fingertips: each finger may miss by 1 mm, not by its
    region's 3 mm, and the line says why; aim points closer than a diameter state nothing."""
    from types import SimpleNamespace

    from icr.cli.common import tolerance_line

    def line(apart):
        tol = {"radii_m": [0.003, 0.004], "min_m": min(0.003, apart), "apart_m": apart}
        r = SimpleNamespace(
            tolerance=tol,
            finger_radius=0.008,
            aim_points=[(0, 0, 0), (0.018, 0, 0)],
            aim_contacts=[{"normal": (1.0, -1e-9, 0.0)}, {"normal": (-0.6, 0.8, 0.0)}],
        )
        return tolerance_line(r)

    text = line(0.001)
    assert "may miss by up to 1 mm" in text and "two aim points are 18 mm apart" in text
    assert "push along (1.00, 0.00, 0.00), stays in its region within 3 mm" in text
    assert "push along (-0.60, 0.80, 0.00)" in text
    assert "closer than the fingertips' diameter, 16 mm" in line(0.0)
    assert "touch each other" not in line(0.005)  # the regions bound it: nothing to add


def test_tradeoff_row_at_the_runs_alpha_is_the_printed_tolerance(tmp_path, capsys):
    """``--tradeoff`` with the tolerance objective reuses the run's starts: at the run's own
    alpha its table states the tolerance the command printed, not another search's."""
    out = tmp_path / "box.json"
    code, stdout, err = _run(
        [
            "regions",
            MODELS / "box.obj",
            "--coverage",
            "face",
            "--alpha",
            "0.5",
            "--objective",
            "tolerance",
            "--tradeoff",
            "--tradeoff-alphas",
            "0.5",
            "--out",
            out,
        ],
        capsys,
    )
    assert code == 0, err
    tol = json.loads(out.read_text())["tolerance"]["min_m"]
    row = (tmp_path / "box-tradeoff.md").read_text().splitlines()[2].split("|")
    assert float(row[1]) == 0.5 and float(row[4]) == pytest.approx(tol * 1e3, rel=1e-2)
    assert f"may miss by up to {tol * 1e3:.3g} mm" in stdout


def test_the_analysis_shows_its_step_on_a_terminal_only():
    import io

    from icr.cli.common import StageLine

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    shown, piped = Terminal(), io.StringIO()
    for file in (shown, piped):
        with StageLine(file=file) as stage:
            stage("Algorithm 2")
            stage("certification: zones fitted to the regions")
            time.sleep(2.2)  # a long step: its time moves on
    lines = shown.getvalue().split("\r")
    assert re.fullmatch(r"analysis  Algorithm 2 \[00:0\d\]", lines[2]), lines
    step = [t for t in lines if t.startswith("analysis  certification: zones fitted")]
    assert re.fullmatch(r"analysis  certification: zones fitted to the regions \[00:0\d\]", step[0])
    assert len(set(step)) >= 2, step  # redrawn with a later time
    assert shown.getvalue().endswith("\r")  # the line is cleared when the analysis ends
    assert piped.getvalue() == ""  # nothing in a log or a pipe


@pytest.mark.parametrize("command", ["run", "batch"])
def test_restarts_of_the_quality_objective_are_refused_before_any_work(tmp_path, capsys, command):
    """Restarts are searches of the tolerance objective: asked of the quality objective they are
    refused in one line before any object is analysed (a batch would otherwise fail each)."""
    where = (
        [MODELS / "box.obj", "--out-dir", tmp_path / "o"]
        if command == "run"
        else [MODELS, "--out", tmp_path / "o"]
    )
    code, _, err = _run([command, *where, "--objective", "quality", "--restarts", "2"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "--restarts 2 are searches of the tolerance objective" in err
    assert not (tmp_path / "o").exists()
