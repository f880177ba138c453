"""How far past each result's positioning tolerance any guarantee about its aim points could go.

For each result file (written by ``icr regions`` with face coverage): the least grasp quality
found with every finger within radius ``rho`` of its aim point, measured across the surface,
for ``rho`` at multiples of the result's tolerance ``t``
(:func:`icr.tolerance_headroom.tolerance_headroom`). The search stops at the first radius where
it finds a placement below ``Q_r``: no guarantee about those aim points can state a tolerance
(the smallest miss it allows a finger) of that radius, so ``rho / t`` bounds what any widening
of the regions about them could gain. At ``rho = t`` such a placement would contradict the
guarantee itself.

Prints a Markdown table with the machine's core count, and with ``--plot`` draws the least
quality against the radius for every result. Exit status: 1 if a guarantee is contradicted,
else 2 if a file could not be measured (one line each on stderr; the others still are), else 0.

    python scripts/headroom_table.py RESULT.json [RESULT.json ...] [--plot headroom.png]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

import icr
from icr.result_audit import accepted_floor
from icr.tolerance_headroom import DEFAULT_MULTIPLES, tolerance_headroom


def _plot(runs, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9.5, 4.8))
    colours = plt.get_cmap("tab20")  # ten dark hues first, then their light pairs
    for i, (name, h) in enumerate(runs):
        x = [r.radius_m / h.tolerance_m for r in h.rows]
        y = [r.least_quality / h.min_quality for r in h.rows]
        label = f"{name} (t = {1000 * h.tolerance_m:.3g} mm)"
        colour = colours((2 * i) % 20 + (2 * i) // 20 % 2)
        ax.plot(x, y, marker="o", ms=4, color=colour, label=label)
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.annotate("Q_r", (0.99, 1.0), xycoords=("axes fraction", "data"), ha="right", va="bottom")
    ax.set_xlabel("radius about the aim points / proven tolerance t")
    ax.set_ylabel("least quality found / Q_r")
    ax.set_title("Least quality with every finger within the radius of its aim point")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="+", type=Path, help="result files of 'icr regions'")
    ap.add_argument(
        "--multiples",
        nargs="+",
        type=float,
        default=list(DEFAULT_MULTIPLES),
        help="radii as multiples of each result's tolerance",
    )
    ap.add_argument(
        "--starts", type=int, default=16, help="random placements the search starts from"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plot", type=Path, help="write the least quality against the radius")
    args = ap.parse_args(argv)
    if args.plot is not None and not args.plot.parent.resolve().is_dir():
        print(f"--plot: no folder {args.plot.parent}; make it or name another", file=sys.stderr)
        return 2

    runs, contradicted, failed = [], False, False
    print(f"{os.cpu_count()} cores")
    print(
        "| result | finger radius (mm) | Q_r | proven tolerance t (mm) | least quality / Q_r at t "
        "| bound (mm) | bound / t | finger breaking alone at the bound | time (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for path in args.results:
        try:
            result = icr.load_result(path)
            surface = icr.load_analysed_surface(result, path)
            start = time.perf_counter()
            h = tolerance_headroom(
                result, surface, multiples=args.multiples, starts=args.starts, seed=args.seed
            )
        except icr.IcrError as exc:  # the others are still measured
            print(f"{path}: {exc}", file=sys.stderr)
            failed = True
            continue
        seconds = time.perf_counter() - start
        runs.append((path.stem, h))
        contradicted |= h.contradicts
        at_t = [r for r in h.rows if r.radius_m <= h.tolerance_m]
        first = f"{at_t[-1].least_quality / h.min_quality:.3f}" if at_t else "-"
        if h.bound_m is None:
            bound = f"none found up to {1000 * h.rows[-1].radius_m:.3g}"
            ratio, alone = "-", "-"
        else:
            row = h.rows[-1]
            broken = np.flatnonzero(row.alone < accepted_floor(h.min_quality))
            bound, ratio = f"{1000 * h.bound_m:.3g}", f"{h.ratio:.3g}"
            alone = ", ".join(str(int(k)) for k in broken) or "none (only together)"
        print(
            f"| {path.name} | {1000 * result.finger_radius:.3g} | {h.min_quality:.4g} | "
            f"{1000 * h.tolerance_m:.3g} | {first} | {bound} | {ratio} | {alone} | {seconds:.1f} |"
        )
    if args.plot and runs:
        _plot(runs, args.plot)
        print(f"wrote {args.plot}")
    if contradicted:
        print("a placement within a proven tolerance fell below Q_r: the guarantee is wrong")
        return 1
    return 2 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
