"""``icr run``: the main job on one object (a physics command: imports ``sim``)."""

from __future__ import annotations

import sys

from .common import StageLine, add_core_options, mesh_arg, out_folder, summary, writable
from .physics_options import add_sim_options, job_settings, validation_table


def add_run_options(p, **sim_options):
    """The options of the main job, shared by ``icr run`` and ``icr batch``."""
    p.add_argument(
        "--alpha", type=float, default=0.5, help="guaranteed fraction of Q, in (0, 1] (default 0.5)"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--fingers", type=int, default=7, help="number of fingers, >= 7 (default 7)")
    add_core_options(p, objective="tolerance", finger_radius="shared")
    add_sim_options(p, **sim_options)


def add_parser(sub):
    run_p = sub.add_parser(
        "run",
        help="the main job: regions for real fingertips, then physics",
        description="Regions of fingertip centres for spherical fingertips (default "
        "radius 8 mm, or 6 % of the object's diagonal if smaller), widened for positioning "
        "tolerance, then validation in MuJoCo; writes a report folder.",
    )
    run_p.add_argument("mesh", nargs="?", help="mesh file (default: the bundled knight)")
    run_p.add_argument("--out-dir", help="report folder (default: MESHNAME-icr-run)")
    add_run_options(run_p)
    run_p.add_argument("--export-xml", help="write the scene of one ICR grasp as MJCF")
    run_p.set_defaults(func=run)


def run(args) -> int:
    from tqdm import tqdm

    from sim.main_job import FILES, export_scene_xml, load_object, run_main_job

    mesh = mesh_arg(args)
    settings = job_settings(args, workers=args.workers or 2)
    folder = out_folder(args.out_dir or f"{mesh.stem}-icr-run", make=False)
    if args.export_xml:
        writable(args.export_xml, "--export-xml")
    surface = load_object(mesh, settings)  # refuses a bad mesh before any folder is made

    stage = StageLine()  # the analysis's steps, then a bar over the grasps tested in physics
    total = settings.samples + settings.controls
    bar = None

    def grasps_bar():
        nonlocal bar
        if bar is None:  # the analysis's line gives way to it
            stage.close()
            bar = tqdm(total=total, desc="grasps", unit="grasp", leave=False, disable=None)
        return bar

    def analysed(p, wall):
        stage.close()
        print(summary(p, wall))
        for w in p.result.warnings:
            print(f"warning: {w}", file=sys.stderr)
        print(
            f"wrote       {folder}/result.json, result.surface.obj, regions.png, "
            "convergence.png, quality.png"
        )
        grasps_bar()  # the physics begins

    def tested(n):
        grasps_bar().update(n)

    try:
        job = run_main_job(
            surface, folder, settings, on_analysed=analysed, progress=tested, stage=stage
        )
    finally:
        stage.close()
        if bar is not None:
            bar.close()
    print(validation_table(job.report))
    print(f"wrote       {folder}/{', '.join(f for f in FILES if f.startswith(('val', 'disp')))}")
    if args.export_xml:
        xml = export_scene_xml(job.report, job.pipeline.surface, args.export_xml)
        print(f"wrote       {xml} (MJCF, meshes inline)")
    return 0
