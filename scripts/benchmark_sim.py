"""Benchmark the physics harness: trials per second with the default settings, by thread count.

    python scripts/benchmark_sim.py [--mesh models/knight.obj] [--grasps 200] [--controls 200]

Computes the regions for real fingertips once, then validates ``--grasps`` ICR grasps with
one and two worker processes or rollout threads, and once more with ``--controls`` controls
as well (the main job's mix), printing the wall time of each validation (sampling,
placement, scene building and simulation) and the trials per second (each trial the full
ramp, settle and hold). Held grasps keep seven contacts in every step; escaping controls
lose theirs, so their steps are cheaper and the mix runs faster.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import mujoco

import sim
from sim.trials import SETTLE_TIME

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mesh", type=Path, default=ROOT / "models" / "knight.obj")
    parser.add_argument("--grasps", type=int, default=200)
    parser.add_argument("--controls", type=int, default=200)
    args = parser.parse_args()

    p = sim.physical_icr(args.mesh, alpha=0.5, seed=0)
    config = sim.resolve_config(sim.SimConfig(), p.surface, p.result.min_quality)
    steps = round((SETTLE_TIME + config.hold_time) / config.timestep)
    print(
        f"cores {os.cpu_count()}  mujoco {mujoco.__version__}  mesh {args.mesh.name}  "
        f"{config.n_directions + 1} directions per grasp (the set and the weakest), {steps} "
        f"steps per trial (timestep {config.timestep} s)"
    )
    print(
        f"{'grasps':>16s} {'workers':>7s} {'threads':>7s} {'trials':>7s} {'wall s':>7s} "
        f"{'trials/s':>9s}"
    )
    runs = [
        (args.grasps, 0, 1, 1),
        (args.grasps, 0, 1, 2),
        (args.grasps, 0, 2, 1),
        (args.grasps, args.controls, 2, 1),
    ]
    for n_icr, n_ctl, workers, threads in runs:
        t0 = time.perf_counter()
        report = sim.validate(
            p.result,
            surface=p.surface,
            n_samples=n_icr,
            n_controls=n_ctl,
            n_threads=threads,
            n_workers=workers,
            seed=0,
        )
        wall = time.perf_counter() - t0
        label = f"{n_icr} icr + {n_ctl} ctl"
        print(
            f"{label:>16s} {workers:7d} {threads:7d} {report.n_trials:7d} {wall:7.2f} "
            f"{report.n_trials / wall:9.1f}"
        )


if __name__ == "__main__":
    main()
