"""Positioning tolerance with the two objectives, for spherical fingertips (issue 7's table).

For each object: the surface of fingertip centres, Algorithm 2's grasp and its regions
(objective "quality", measured about the aim points) and the widened grasp (objective
"tolerance"), both at the same Q_r = alpha * Q; also the tolerance about Algorithm 2's own
contact points, as the product reported it before aim points; what the proof of every contact
removed (:func:`icr.widening.proven`). Prints a Markdown table and
writes it as JSON with the machine's core count.

    python scripts/tolerance_table.py [--alpha 0.5] [--seed 0] [--effort quick] [--restarts 4]
                                      [--out table.json]
    python scripts/tolerance_table.py --same-quality-as old.json   # each object at old's Q_r

``--same-quality-as`` compares at one guarantee: each object's alpha is set so that its Q_r is
the one that file's tolerance objective had (a tighter certification raises Q, and so the Q_r
of a fixed alpha).
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings
from pathlib import Path

import numpy as np

import icr
from icr.positioning import region_tolerances
from icr.widening import EFFORTS

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "meshes"
OBJECTS = [
    ("box", ROOT / "models" / "box.obj", 0.008),
    ("YCB mug", SHARED / "ycb" / "025_mug.obj", 0.008),
    ("YCB power drill", SHARED / "ycb" / "035_power_drill.obj", 0.008),
    ("YCB banana", SHARED / "ycb" / "011_banana.obj", 0.008),
    ("YCB cracker box", SHARED / "ycb" / "003_cracker_box.obj", 0.008),
    ("YCB mustard bottle", SHARED / "ycb" / "006_mustard_bottle.obj", 0.008),
    ("spot", SHARED / "classic" / "spot.obj", 0.008),
    ("knight", ROOT / "models" / "knight.obj", 0.004),
]


def _proof(run):
    proof = run.get("proof")
    if not proof:
        return "-"
    kept = ", Algorithm 2's kept" if proof.get("kept") else ""
    return f"{proof['faces_removed']} of {proof['faces']} ({run['proof_seconds']:.1f}){kept}"


def _mm(x):
    return "unbounded" if x is None else f"{x * 1e3:.3g}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--alpha", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--starts", type=int, default=icr.pipeline.DEFAULT_STARTS)
    ap.add_argument("--effort", choices=EFFORTS, default="full")
    ap.add_argument(
        "--restarts", type=int, default=1, help="searches of the tolerance objective (widest kept)"
    )
    ap.add_argument("--only", nargs="*", help="names to run (default: all)")
    ap.add_argument("--out", type=Path, help="write the rows as JSON")
    ap.add_argument(
        "--same-quality-as",
        type=Path,
        help="a table written by --out: run each object at the Q_r it had there",
    )
    args = ap.parse_args()
    targets = {}
    if args.same_quality_as:
        for row in json.loads(args.same_quality_as.read_text())["rows"]:
            if "min_quality" in row.get("tolerance", {}):
                targets[row["object"]] = row["tolerance"]["min_quality"]
    rows = []
    print(
        "| object | faces | r (mm) | analysed faces | Q_r | tolerance at Algorithm 2's points (mm) "
        "| objective quality (mm) | objective tolerance (mm) | Q_r tolerance obj. | time quality / "
        "tolerance (s) | proof: faces removed, quality / tolerance obj. (time, s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, path, radius in OBJECTS:
        if args.only and name not in args.only:
            continue
        if not path.is_file():
            print(f"| {name} | missing: {path} |")
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            base = icr.load_surface(path)
        t0 = time.perf_counter()
        surface = icr.prepare_surface(base, finger_radius=radius, coverage="face")
        t_surface = time.perf_counter() - t0
        out = {}
        alpha = args.alpha
        if name in targets:  # Q from a first run, then the alpha that gives the target Q_r
            first = icr.run_pipeline(surface, alpha=1.0, seed=args.seed, coverage="face")
            alpha = min(1.0, targets[name] / first.result.min_quality)
        for objective in ("quality", "tolerance"):
            t0 = time.perf_counter()
            try:
                p = icr.run_pipeline(
                    surface,
                    alpha=alpha,
                    seed=args.seed,
                    coverage="face",
                    objective=objective,
                    n_starts=args.starts,
                    effort=args.effort,
                    restarts=args.restarts if objective == "tolerance" else 1,
                )
            except icr.IcrError as exc:
                out[objective] = {"error": str(exc), "seconds": time.perf_counter() - t0}
                continue
            r = p.result
            seed_tol = None
            if objective == "quality":
                radii = region_tolerances(p.surface, r.grasp.faces, r.regions)
                seed_tol = float(radii.min()) if np.isfinite(radii.min()) else None
            out[objective] = {
                "alpha": alpha,
                "min_quality": r.min_quality,
                "tolerance_m": r.tolerance["min_m"],
                "seed_tolerance_m": seed_tol,
                "seconds": t_surface + time.perf_counter() - t0,
                "analysed_faces": surface.n_faces,
                "proof": r.history.get("proof"),
                "proof_seconds": r.timings_s.get("proof"),
            }
        q, t = out["quality"], out["tolerance"]
        if "error" in q or "error" in t:
            print(
                f"| {name} | {base.n_faces} | {radius * 1e3:g} | {surface.n_faces} | "
                f"error: {q.get('error') or t.get('error')} |"
            )
        else:
            print(
                f"| {name} | {base.n_faces} | {radius * 1e3:g} | {surface.n_faces} | "
                f"{q['min_quality']:.4g} | {_mm(q['seed_tolerance_m'])} | "
                f"{_mm(q['tolerance_m'])} | "
                f"{_mm(t['tolerance_m'])} | {t['min_quality']:.4g} | "
                f"{q['seconds']:.1f} / {t['seconds']:.1f} | {_proof(q)} / {_proof(t)} |",
                flush=True,
            )
        rows.append({"object": name, "mesh": str(path), "finger_radius_m": radius, **out})
    if args.out:
        args.out.write_text(
            json.dumps(
                {"cores": os.cpu_count(), "alpha": args.alpha, "effort": args.effort, "rows": rows},
                indent=1,
            )
        )


if __name__ == "__main__":
    main()
