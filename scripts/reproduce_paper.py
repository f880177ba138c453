"""Run the paper's two experiments on the bundled models and tabulate ours beside the paper's.

    python scripts/reproduce_paper.py [--seeds 10] [--alphas 0.75 0.5] [--out table.md]

For each model (box: 3422 triangles, knight: 4750) and alpha, runs the pipeline for seeds
0..N-1 (centroid coverage, as the paper) and reports the median and range of: iterations and
time of each phase, Q of the first and the optimal grasp, the improvement factor, Q_r and the
number of grasps in the regions. Writes Markdown.
"""

from __future__ import annotations

import argparse
import os
import statistics
from pathlib import Path

import numpy as np
import scipy
from tqdm import tqdm

import icr

ROOT = Path(__file__).resolve().parents[1]
# The paper's figures (Section IV): a single run on each object, Matlab on a Pentium IV 3.2 GHz.
PAPER = {
    "box": {
        "it1": 17,
        "t1": 5.1,
        "it2": 32,
        "t2": 24.8,
        "t3": 0.25,
        "q0": 0.0102,
        "q": 0.2891,
        "factor": 28.4,
        "q_r": {0.75: 0.2168, 0.5: 0.1446},
        "grasps": {0.75: 75000},
    },
    "knight": {
        "it1": 9,
        "t1": 5.4,
        "it2": 48,
        "t2": 47.0,
        "t3": 0.17,
        "q0": 0.0003,
        "q": 0.077,
        "factor": 225.7,
        "q_r": {0.75: 0.058, 0.5: 0.039},
        "grasps": {0.75: 30},
    },
}


def fmt(values, spec=".3g"):
    med = statistics.median(values)
    return f"{med:{spec}} ({min(values):{spec}}-{max(values):{spec}})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--alphas", type=float, nargs="+", default=[0.75, 0.5])
    parser.add_argument("--out", type=Path, help="write the Markdown here as well")
    args = parser.parse_args()

    lines = [
        f"Seeds 0..{args.seeds - 1}, centroid coverage, `icr` {icr.__version__}, numpy "
        f"{np.__version__}, scipy {scipy.__version__}, {os.cpu_count()} cores. Ours: median "
        "(min-max) over seeds; paper: its one run.",
        "",
    ]
    for model in ("box", "knight"):
        surface = icr.load_surface(ROOT / "models" / f"{model}.obj")
        paper = PAPER[model]
        for alpha in args.alphas:
            runs = [
                icr.run_pipeline(surface, alpha=alpha, seed=s).result
                for s in tqdm(range(args.seeds), desc=f"{model} alpha={alpha}", leave=False)
            ]
            col = {
                "it1": [r.iterations["fc_search"] for r in runs],
                "t1": [r.timings_s["fc_search"] * 1e3 for r in runs],
                "it2": [r.iterations["optimization"] for r in runs],
                "t2": [r.timings_s["optimization"] * 1e3 for r in runs],
                "t3": [r.timings_s["regions"] * 1e3 for r in runs],
                "q0": [r.initial_grasp.quality for r in runs],
                "q": [r.quality for r in runs],
                "factor": [r.improvement_factor for r in runs],
                "q_r": [r.min_quality for r in runs],
                "grasps": [r.n_grasps for r in runs],
            }
            sizes = [" ".join(map(str, r.region_sizes)) for r in runs]
            p_qr = paper["q_r"].get(alpha, "-")
            p_gr = paper["grasps"].get(alpha, "-")
            lines += [
                f"### {model} ({surface.n_faces} triangles), alpha = {alpha}",
                "",
                "| quantity | ours | paper |",
                "|---|---|---|",
                f"| Algorithm 1 iterations | {fmt(col['it1'], '.0f')} | {paper['it1']} |",
                f"| Algorithm 1 time | {fmt(col['t1'], '.1f')} ms | {paper['t1']} s |",
                f"| Algorithm 2 iterations | {fmt(col['it2'], '.0f')} | {paper['it2']} |",
                f"| Algorithm 2 time | {fmt(col['t2'], '.1f')} ms | {paper['t2']} s |",
                f"| Algorithm 3 time | {fmt(col['t3'], '.2f')} ms | {paper['t3']} s |",
                f"| Q initial | {fmt(col['q0'], '.2g')} | {paper['q0']} |",
                f"| Q optimal | {fmt(col['q'], '.4f')} | {paper['q']} |",
                f"| improvement factor | {fmt(col['factor'], '.1f')} | {paper['factor']} |",
                f"| Q_r | {fmt(col['q_r'], '.4f')} | {p_qr} |",
                f"| grasps in the regions | {fmt(col['grasps'], '.3g')} | {p_gr} |",
                f"| region sizes, seed 0 | {sizes[0]} | - |",
                "",
            ]
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    np.set_printoptions(precision=4)
    main()
