"""Pictures of a result, drawn headless with matplotlib (Agg).

- :func:`plot_regions`: the object with each region coloured and the grasp points marked, from
  two opposite viewpoints (the paper's Fig. 6-7, 10, 13).
- :func:`plot_convergence`: distance ``|PO|`` over Algorithm 1 and quality over Algorithm 2
  (Fig. 8, 11).
- :func:`plot_quality_histogram`: qualities of the grasps within the regions against ``Q_r``
  (Fig. 9, 12).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from .result import IcrResult
from .surface import ContactSurface

_COLOURS = plt.get_cmap("tab10").colors
_GREY = (0.82, 0.82, 0.82)


def _shade(colours, normals, light=(0.3, -0.5, 0.8)):
    light = np.asarray(light) / np.linalg.norm(light)
    k = 0.55 + 0.45 * np.abs(-normals @ light)  # inward normals: outward is -n
    return np.clip(np.asarray(colours) * k[:, None], 0, 1)


def plot_regions(surface: ContactSurface, result: IcrResult, path, *, title: str | None = None):
    """Write a PNG of the object with its regions coloured and the grasp points marked."""
    tris = surface.mesh.triangles
    colours = np.tile(_GREY, (len(tris), 1))
    for i, region in enumerate(result.regions):
        colours[list(region)] = _COLOURS[i % len(_COLOURS)]
    shaded = _shade(colours, surface.normals)
    points = surface.points[list(result.grasp.faces)]
    normals = surface.normals[list(result.grasp.faces)]
    lo, hi = surface.mesh.bounds
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2
    fig = plt.figure(figsize=(11, 5.5))
    for k, azim in enumerate((-60, 120)):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        # translucent, so that contacts inside concavities or behind the object still show
        ax.add_collection3d(
            Poly3DCollection(tris, facecolors=shaded, edgecolors="none", alpha=0.35)
        )
        arrow = 0.25 * half
        ax.quiver(*(points - normals * arrow).T, *(normals * arrow).T, color="k", linewidth=1.2)
        for i, region in enumerate(result.regions):  # regions of a few faces stay visible
            c = surface.points[list(region)]
            ax.scatter(*c.T, color=_COLOURS[i % len(_COLOURS)], s=12, depthshade=False)
        ax.scatter(*points.T, color="k", s=14, depthshade=False)
        if result.aim_points is not None:  # where to aim each finger
            aims = np.asarray(result.aim_points)
            ax.scatter(*aims.T, color="k", marker="x", s=40, depthshade=False)
        for i, p in enumerate(points):
            ax.text(*(p - normals[i] * arrow * 1.3), str(i), fontsize=8)
        ax.set(
            xlim=(centre[0] - half, centre[0] + half),
            ylim=(centre[1] - half, centre[1] + half),
            zlim=(centre[2] - half, centre[2] + half),
            xlabel="x (m)",
            ylabel="y (m)",
            zlabel="z (m)",
        )
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=22, azim=azim)
        ax.tick_params(labelsize=6)
    sizes = " ".join(str(s) for s in result.region_sizes)
    fig.suptitle(
        title
        or (
            f"{Path(result.mesh.get('path') or 'mesh').name}: regions at alpha={result.alpha:g} "
            f"({result.coverage}), Q={result.quality:.4g}, Q_r={result.min_quality:.4g}\n"
            f"region sizes {sizes}; {result.n_grasps:,} guaranteed grasps"
            + (  # a third line: on two, the knight's title ran past the figure's edges
                f"\nx: aim points, each finger may miss by {result.tolerance['min_m'] * 1e3:.3g} mm"
                + (
                    f" with fingertips of radius {result.finger_radius * 1e3:.3g} mm"
                    if result.finger_radius > 0
                    else " (point contacts)"
                )
                if result.tolerance and result.tolerance.get("min_m")
                else ""
            )
        ),
        fontsize=10,
    )
    if result.warnings:
        fig.text(0.01, 0.01, "warning: " + result.warnings[-1][:160], fontsize=7, color="firebrick")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_convergence(result: IcrResult, path):
    """Write a PNG of |PO| over Algorithm 1 and Q over Algorithm 2."""
    dist = result.history["fc_search_distance"]
    qual = result.history["optimization_quality"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    a1.plot(range(len(dist)), dist, "o-", ms=3)
    a1.set(xlabel="iteration", ylabel="|PO|", title="Algorithm 1: centroid distance to origin")
    a2.plot(range(len(qual)), qual, "o-", ms=3, color="tab:green", label="quality at centroids")
    title = f"Algorithm 2 ({result.method}): quality"
    face = result.history.get("face_quality")
    if face:  # face coverage: then the quality guaranteed all over the seven faces
        start = max(len(qual) - 1, 0)
        a2.plot(
            range(start, start + len(face)), face, "s-", ms=3, color="tab:purple",
            label="face quality (what Q_r is a fraction of)",
        )  # fmt: skip
        title += ", then face quality"
    a2.set(xlabel="iteration", ylabel="Q", title=title)
    a2.axhline(
        result.min_quality, color="tab:red", ls="--", lw=1, label=f"Q_r = {result.min_quality:.4g}"
    )
    a2.legend(fontsize=8)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_quality_histogram(qualities, result: IcrResult, path, *, sampled: bool = False):
    """Write a PNG histogram of the qualities of grasps within the regions."""
    q = np.asarray(qualities)
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.hist(q, bins=60, color="tab:blue", alpha=0.85)
    ax.axvline(
        result.min_quality, color="tab:red", ls="--", label=f"Q_r = {result.min_quality:.4g}"
    )
    ax.axvline(result.quality, color="k", ls=":", label=f"Q = {result.quality:.4g}")
    what = f"{len(q):,} sampled" if sampled else f"all {len(q):,}"
    ax.set(
        xlabel="grasp quality",
        ylabel="grasps",
        title=f"Quality of {what} grasps within the regions (min {q.min():.4g})",
    )
    ax.title.set_fontsize(9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_region_quality(
    surface: ContactSurface,
    result: IcrResult,
    path,
    *,
    samples: int = 1_000_000,
    seed=0,
    progress=None,
):
    """Score grasps of the regions (all of them when there are at most ``samples``, else a
    seeded sample) and write their histogram; returns ``(path, qualities)``. ``progress`` is
    called with the number of grasps scored after each batch."""
    from .sampling import grasp_qualities, region_grasps

    grasps = region_grasps(result.regions, limit=samples, rng=seed)
    q = grasp_qualities(surface, grasps, progress=progress)
    return plot_quality_histogram(q, result, path, sampled=result.n_grasps > samples), q


def plot_tradeoff(rows, result: IcrResult, path):
    """Write a PNG of the guaranteed positioning tolerance against ``Q_r``, for both
    objectives (rows of :func:`icr.widening.tolerance_tradeoff`)."""
    q = [r["min_quality"] for r in rows]
    big = 1e3 * max((r["tolerance_m"] or 0) for r in rows) or 1.0
    fig, ax = plt.subplots(figsize=(6, 4))
    for key, label, style in (
        ("quality_tolerance_m", "objective quality (Algorithm 2's grasp)", "o--"),
        ("tolerance_m", "objective tolerance (widened)", "s-"),
    ):
        mm = [big * 1.05 if r[key] is None else r[key] * 1e3 for r in rows]
        ax.plot(q, mm, style, label=label)
    for r in rows:
        source = r.get("tolerance_alpha", r["alpha"])
        own = source == r["alpha"]
        ax.annotate(  # a borrowed value below its point, clear of the label it shares
            f"{r['alpha']:g}" if own else f"{r['alpha']:g} ({source:g}'s)",
            (r["min_quality"], (r["tolerance_m"] or 0) * 1e3),
            textcoords="offset points",
            xytext=(4, 4) if own else (4, -11),
            fontsize=7,
        )
    tip = result.finger_radius
    ax.set(
        xlabel="guaranteed quality Q_r",
        ylabel="positioning tolerance (mm)",
        title=f"{Path(result.mesh.get('path') or 'mesh').name}: tolerance against Q_r "
        + (f"(fingertips {tip * 1e3:.3g} mm)" if tip else "(point contacts)")
        + "\nlabels: alpha (a higher alpha's regions where wider)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
