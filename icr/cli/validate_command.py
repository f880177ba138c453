"""``icr validate``: test a result's grasps in MuJoCo (a physics command: imports ``sim``)."""

from __future__ import annotations

from pathlib import Path

from .common import png, writable
from .physics_options import add_sim_options, sim_config, validation_table


def add_parser(sub):
    v = sub.add_parser(
        "validate",
        help="test grasps from a result in MuJoCo",
        description="Sample grasps from the regions and negative controls, hold "
        "the object with frictionless fingers in MuJoCo, perturb, judge.",
    )
    v.add_argument("result", help="an icr-result/2 file")
    v.add_argument("--mesh", help="the object's mesh, if not at the path the result names")
    v.add_argument(
        "--seed", type=int, default=0, help="random seed of the sampled grasps (default 0)"
    )
    v.add_argument("--out", help="report file (default: RESULT.validation.json)")
    v.add_argument("--plot", help="write FILE.png (displacements) and FILE_grasp.png")
    add_sim_options(v)
    v.add_argument("--export-xml", help="write the scene of one ICR grasp as MJCF")
    v.set_defaults(func=run)


def run_validation(result, surface, args, result_path=None):
    """Validate with the options' settings and a progress bar over grasps."""
    from tqdm import tqdm

    from sim import validate

    total = args.samples + args.controls
    with tqdm(total=total, desc="grasps", unit="grasp", leave=False, disable=None) as bar:
        return validate(
            result,
            surface=surface,
            config=sim_config(args),
            n_samples=args.samples,
            n_controls=args.controls,
            seed=args.seed,
            n_threads=args.threads,
            n_workers=args.workers or 2,
            result_path=result_path,
            progress=bar.update,
        )


def run(args) -> int:
    from sim import surface_for_result
    from sim.main_job import export_scene_xml
    from sim.plots import plot_displacements, plot_held_grasp

    from ..result import load_result

    args.plot = png(args.plot)
    out = Path(args.out) if args.out else Path(args.result).with_suffix(".validation.json")
    for option, path in (("--out", out), ("--plot", args.plot), ("--export-xml", args.export_xml)):
        if path is not None:
            writable(path, option)
    result = load_result(args.result)
    surface = surface_for_result(result, mesh=args.mesh, result_path=args.result)
    report = run_validation(result, surface, args, result_path=str(args.result))
    print(validation_table(report))
    report.save(out)
    print(f"wrote       {out}")
    if args.plot:
        stem = args.plot.with_suffix("")
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        plot_displacements(report, args.plot)
        plot_held_grasp(surface, report, f"{stem}_grasp.png")
        print(f"wrote       {args.plot}, {stem}_grasp.png")
    if args.export_xml:
        xml = export_scene_xml(report, surface, args.export_xml)
        print(f"wrote       {xml} (MJCF, meshes inline)")
    return 0
