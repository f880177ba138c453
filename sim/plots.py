"""Pictures of a validation report (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import trimesh
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from .validate import ValidationReport


def plot_displacements(report: ValidationReport, path):
    """Histograms of each trial's largest translation (over the torque length) and rotation,
    ICR grasps against controls, with the thresholds of the verdict."""
    lam = report.result.torque_length
    cfg = report.config
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    data = {}
    for kind in ("icr", "control"):
        trials = [t for o in report.outcomes if o.grasp.kind == kind for t in o.trials]
        data[kind] = (
            np.array([t.max_translation / lam for t in trials]),
            np.array([t.max_rotation_deg for t in trials]),
        )
    floor = 1e-7
    for ax, idx, thr, label in (
        (axes[0], 0, cfg.max_translation, "max translation / torque length"),
        (axes[1], 1, cfg.max_rotation_deg, "max rotation (deg)"),
    ):
        values = [np.maximum(data[k][idx], floor) for k in data if len(data[k][idx])]
        if values:
            lo, hi = min(v.min() for v in values), max(v.max() for v in values)
            bins = np.logspace(np.log10(lo), np.log10(max(hi, lo * 10)), 60)
            for kind, colour in (("icr", "tab:blue"), ("control", "tab:orange")):
                v = data[kind][idx]
                if len(v):
                    ax.hist(
                        np.maximum(v, floor),
                        bins=bins,
                        alpha=0.7,
                        color=colour,
                        label=f"{kind} ({len(v)} trials)",
                    )
        ax.axvline(thr, color="k", ls="--", label=f"threshold {thr:g}")
        ax.set(xscale="log", xlabel=label, ylabel="trials")
        ax.legend(fontsize=8)
    s = report.summary()
    fig.suptitle(
        f"ICR grasps held in every direction: {s['icr']['held_all_directions']}/"
        f"{s['icr']['placed']} placed; controls: {s['control']['held_all_directions']}/"
        f"{s['control']['placed']}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_held_grasp(surface, report: ValidationReport, path):
    """The object with the fingers of the first ICR grasp held in every direction (``surface``:
    the result's analysed surface; the object drawn is the one the physics holds, its
    :attr:`icr.ContactSurface.physical`)."""
    held = [o for o in report.outcomes if o.grasp.kind == "icr" and o.held]
    outcome = held[0] if held else next((o for o in report.outcomes if o.placed), None)
    fig = plt.figure(figsize=(11, 5.5))
    # the object the fingers touch, as the physics holds it: not a surface of fingertip
    # centres, which the spheres' centres lie on (the knight's: 89,256 faces to its 4,750)
    tris = surface.physical.mesh.triangles
    r = report.config.finger_radius
    ball = trimesh.creation.icosphere(subdivisions=2, radius=r)
    lo, hi = surface.mesh.bounds
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2
    for k, azim in enumerate((-60, 120)):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.add_collection3d(
            Poly3DCollection(tris, facecolors=(0.8, 0.8, 0.82, 0.35), edgecolors="none")
        )
        if outcome is not None:
            for p, n in zip(outcome.grasp.points, outcome.grasp.normals, strict=True):
                sph = ball.triangles + (p - r * n)
                ax.add_collection3d(Poly3DCollection(sph, facecolors="tab:red", edgecolors="none"))
                ax.quiver(*(p - 4 * r * n), *(3 * r * n), color="k", linewidth=1)
        ax.set(
            xlim=(centre[0] - half, centre[0] + half),
            ylim=(centre[1] - half, centre[1] + half),
            zlim=(centre[2] - half, centre[2] + half),
        )
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=22, azim=azim)
        ax.tick_params(labelsize=6)
    if outcome is None:
        title = "no grasp could be placed"
    else:
        verdict = "held in every direction" if outcome.held else "NOT held in every direction"
        title = (
            f"{outcome.grasp.kind} grasp, analytic quality {outcome.grasp.quality:.4g}, "
            f"{verdict}; fingers of radius {r * 1e3:.2f} mm"
        )
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_error_curves(report, path):
    """Fractions of perturbed grasps against the error's standard deviation (mm)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    tol_mm = report.settings["tolerance_m"] * 1e3
    for ax, name in zip(axes, ("aim_points", "first_force_closure"), strict=True):
        curve = report.curves[name]
        s = np.array([p.sigma for p in curve]) * 1e3
        series = [
            ("force closure", [p.force_closure for p in curve], "o-"),
            ("quality >= Q_r", [p.above_min_quality for p in curve], "s-"),
            ("inside the regions", [p.inside_regions for p in curve], "^-"),
            ("held in MuJoCo", [np.nan if p.held is None else p.held for p in curve], "d--"),
        ]
        for label, values, style in series:
            if not np.all(np.isnan(np.asarray(values, dtype=float))):
                ax.plot(s, values, style, ms=4, label=label)
        ax.axvline(tol_mm, color="k", ls=":", lw=1, label=f"tolerance {tol_mm:.3g} mm")
        ax.set(
            xscale="log",
            xlabel="finger positioning error sigma (mm)",
            title="fingers aimed at the regions' aim points"
            if name == "aim_points"
            else "first force-closure grasp (Algorithm 1)",
        )
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fraction of perturbed grasps")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
