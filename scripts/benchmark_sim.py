"""Benchmark the physics harness: trials per second with the default settings, by thread count.

    python scripts/benchmark_sim.py [--mesh models/knight.obj] [--grasps 200] [--controls 200]

Computes the regions for real fingertips once, then validates ``--grasps`` ICR grasps and
``--controls`` controls (the main job's defaults) with each combination of worker processes
and rollout threads, and prints the wall time of the validation (sampling, placement, scene
building and simulation) and the trials per second (each trial the full ramp, settle and hold).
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
        f"{args.grasps} grasps x {config.n_directions + 1} directions (the set and the weakest), "
        f"{steps} steps per trial "
        f"(timestep {config.timestep} s)"
    )
    print(f"{'workers':>7s} {'threads':>7s} {'wall s':>7s} {'trials/s':>9s}")
    for workers, threads in ((1, 1), (1, 2), (2, 1)):
        t0 = time.perf_counter()
        report = sim.validate(
            p.result,
            surface=p.surface,
            n_samples=args.grasps,
            n_controls=0,
            n_threads=threads,
            n_workers=workers,
            seed=0,
        )
        wall = time.perf_counter() - t0
        print(f"{workers:7d} {threads:7d} {wall:7.2f} {report.n_trials / wall:9.1f}")


if __name__ == "__main__":
    main()
