"""``icr batch``: the main job over a dataset on Ray (a physics command: imports ``sim``)."""

from __future__ import annotations

import sys
from pathlib import Path

from .common import positive_float
from .run_command import add_run_options


def add_parser(sub):
    b = sub.add_parser(
        "batch",
        help="the main job over a folder of meshes or a manifest, on Ray",
        description="Run the main job of 'icr run' on every object of a folder (recursively, "
        "every format trimesh reads) or a manifest (CSV or JSON lines: path and optional "
        "name, units, body, alpha, finger_radius, density), one Ray task per object, into "
        "DIR/objects/NAME/, and write DIR/summary.csv, DIR/batch.json and DIR/report.md. "
        "Started again with the same command it computes only the unfinished objects.",
    )
    b.add_argument("input", help="a folder of meshes, or a manifest (.csv, .jsonl)")
    b.add_argument("--out", required=True, help="the batch folder")
    b.add_argument(
        "--address",
        default=None,
        help="a Ray cluster to run on ('auto': the cluster this machine belongs to); "
        "default: a local Ray on this machine's cores, stopped afterwards",
    )
    b.add_argument(
        "--timeout",
        type=positive_float,
        default=3600.0,
        help="seconds an object may run before it is stopped and recorded as an error "
        "(default 3600)",
    )
    add_run_options(
        b,
        workers_help="objects run at once (default: this machine's cores, or the cluster's "
        "CPUs); each object tests its grasps in one process",
    )
    b.set_defaults(func=run)


def run(args) -> int:
    from tqdm import tqdm

    from sim.batch import discover, run_batch

    from .physics_options import job_settings

    settings = job_settings(args, workers=1)
    specs = discover(args.input)  # a bad input is refused before Ray starts
    out = Path(args.out)

    def log(line):
        tqdm.write(f"batch       {line}", file=sys.stderr)

    with tqdm(total=len(specs), desc="objects", unit="object", disable=None) as bar:
        outcome = run_batch(
            args.input,
            out,
            settings,
            workers=args.workers,
            address=args.address,
            timeout=args.timeout,
            progress=bar.update,
            log=log,
        )
    c = outcome.counts()
    print(
        f"batch       {len(outcome.rows)} objects: {c['ok']} ok, {c['refused']} refused, "
        f"{c['error']} failed; computed {outcome.computed}, skipped {outcome.skipped} "
        f"already done; {outcome.seconds:.1f} s"
        + (
            f" ({outcome.computed / outcome.seconds * 60:.2f} objects per minute, "
            f"{outcome.engine['workers']} workers)"
            if outcome.computed
            else ""
        )
    )
    for r in outcome.rows:
        tol = r.get("tolerance_mm")
        what = (
            f"Q_r {r['q_r']:.4g}, tolerance "
            + ("unbounded" if tol is None else f"{tol:.3g} mm")
            + f" (tip {r['finger_radius_mm']:.3g} mm), ICR held {r['icr_held']}/{r['icr_placed']}, "
            f"controls held {r['controls_held']}/{r['controls_placed']}"
            if r["status"] == "ok"
            else r.get("reason") or ""
        )
        print(f"  {r['name']:32s} {r['status']:8s} {what}")
    print(f"wrote       {out}/summary.csv, batch.json, report.md, tolerance.png, held.png")
    return 0
