"""Benchmark of the proof that every contact of every region face lies in its zone.

For the bundled knight (4.4 mm fingertips) and, when ``../shared/meshes`` is present, the YCB
mug and drill (8 mm): the quick tolerance objective's regions at alpha 0.5, seed 0, then the
proof over them (:func:`icr.contact_proof.proven_reach`, median of ``--repeats`` runs): the
region faces, the features per face the proof keeps beside those the 13 samples found, the
least bound over Q_r and the time, with the machine's core count.

    python scripts/benchmark_proof.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import warnings
from pathlib import Path

import numpy as np

import icr
from icr.contact_proof import proven_reach, touchable_features
from icr.fingertip_field import contact_sets

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "meshes"
OBJECTS = [
    ("knight", ROOT / "models" / "knight.obj", 0.0044),
    ("YCB mug", SHARED / "ycb" / "025_mug.obj", 0.008),
    ("YCB power drill", SHARED / "ycb" / "035_power_drill.obj", 0.008),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"{os.cpu_count()} cores")
    print(
        "| object | region faces | features per face: sampled / proven | least bound / Q_r "
        "| proof (s) | faces per s |"
    )
    print("|---|---|---|---|---|---|")
    for name, path, radius in OBJECTS:
        if not path.is_file():
            print(f"| {name} | skipped: {path} not found | | | | |")
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            p = icr.analyse(
                icr.load_surface(path),
                finger_radius=radius,
                coverage="face",
                alpha=0.5,
                seed=0,
                objective="tolerance",
                effort="quick",
            )
        s, res = p.surface, p.result
        obj = s.base.mesh
        tri = np.asarray(s.mesh.vertices)[np.asarray(s.mesh.faces)]
        regions = [np.asarray(r, dtype=np.int64) for r in res.regions]
        every = np.concatenate(regions)
        sampled = contact_sets(
            obj, tri[every].reshape(-1, 3), np.arange(3 * len(every)).reshape(-1, 3)
        )
        n_sampled = (sampled.features[:, :, 0] >= 0).sum(axis=1).mean()
        n_proven = (touchable_features(obj, tri[every])[:, :, 0] >= 0).sum(axis=1).mean()
        times, least = [], np.inf
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            for r, z in zip(regions, res.zone_normals, strict=True):
                b = proven_reach(
                    obj,
                    tri[r],
                    np.asarray(z),
                    s.reference_point,
                    s.torque_length,
                    target=res.min_quality,
                )
                least = min(least, float(b.min()) / res.min_quality)
            times.append(time.perf_counter() - t0)
        t = statistics.median(times)
        print(
            f"| {name} | {len(every):,} | {n_sampled:.2f} / {n_proven:.2f} | {least:.6f} | "
            f"{t:.2f} | {len(every) / t:,.0f} |"
        )


if __name__ == "__main__":
    main()
