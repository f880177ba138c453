"""``icr check``: a result checked from its own files, without physics (never imports ``sim``)."""

from __future__ import annotations

import sys
import time

from .common import mm, positive_int


def add_parser(sub):
    c = sub.add_parser(
        "check",
        help="check a result against its files: fields, aim points, sampled grasps, proof",
        description="Read a result and its files back (checked by hash), check that its fields "
        "agree with each other and with the analysed surface, re-measure the tolerance about "
        "the aim points, and rebuild the quality of grasps sampled from the regions "
        "(qhull; fingertips touch their nearest object points), and prove that every contact "
        "of every region face lies in its zone. Exit 1 if a sampled grasp or the proof falls "
        "below Q_r (2 if the files do not match).",
    )
    c.add_argument("result", help="an icr-result/2 file")
    c.add_argument("--samples", type=positive_int, default=500, help="grasps sampled (default 500)")
    c.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    c.add_argument("--mesh", help="the object's mesh, if not at the path the result names")
    c.set_defaults(func=run)


def run(args) -> int:
    from ..result_audit import accepted_floor, audit

    t0 = time.perf_counter()
    report = audit(args.result, samples=args.samples, seed=args.seed, mesh=args.mesh)
    print(
        "fields      consistent with the analysed surface; grasp quality "
        f"{report.grasp_quality:.6g} rebuilt from its faces"
    )
    if report.tolerance_m is not None:
        r = report.finger_radius_m
        tip = f"fingertips of radius {r * 1e3:.3g} mm" if r > 0 else "point contacts"
        print(
            f"tolerance   re-measured about the aim points: each finger stays in its region "
            f"within {mm(report.tolerance_m)} mm ({tip})"
        )
    if report.aims_checked:
        touch = "the object's nearest points" if report.finger_radius_m > 0 else "their faces"
        print(
            f"aims        {report.aims_checked} fingers' contact points and push directions "
            f"agree with {touch}"
        )
    verdict = "holds" if report.holds else "FAILS"
    print(
        f"guarantee   {verdict}: lowest quality {report.lowest:.6g} among {report.samples} "
        f"sampled grasps, Q_r = {report.min_quality:.6g} ({time.perf_counter() - t0:.1f} s)"
    )
    if report.zones_shown is not None:
        how = {
            "fan": "seven unit normals that positively span R^6 (a linear programme)",
            "hull": "the facets of the grasp's hull at each finger (qhull)",
        }[report.zones_shown]
        print(f"zones       imply Q_r for any contacts in them: {how}")
    if report.zone_lowest is not None:
        print(
            f"zones       least a . w over the sampled contacts and their regions' zone normals: "
            f"{report.zone_lowest:.6g} (each zone claims at least Q_r)"
        )
    if report.proven_lowest is not None:
        over = (
            "every object feature a fingertip centred on them can touch"
            if report.finger_radius_m > 0
            else "their corners (point contacts: a face's wrenches are linear across it)"
        )
        floor = accepted_floor(report.min_quality)
        verdict = "at least" if report.proven_lowest >= floor else "BELOW"
        print(
            f"proof       every contact of the {report.proven_faces} region faces reaches "
            f"{report.proven_lowest:.6g} along its zone's normals, {verdict} Q_r = "
            f"{report.min_quality:.6g} (bounded over {over})"
        )
    if not report.holds:
        print(
            f"icr: error: a grasp or contact from the regions of {args.result} falls below the "
            f"claimed Q_r = {report.min_quality:.6g} (grasp quality {report.lowest:.6g}"
            + ("" if report.zone_lowest is None else f", zone reach {report.zone_lowest:.6g}")
            + ("" if report.proven_lowest is None else f", proven {report.proven_lowest:.6g}")
            + "): do not trust this result",
            file=sys.stderr,
        )
        return 1
    return 0
