"""Regenerate the paper's two objects in ``models/``.

- ``models/box.obj``: a parallelepiped of 0.12 x 0.15 x 0.25 m with exactly 3422 triangles, as
  the paper's Fig. 5a. A structured 1 cm grid (12 x 15 x 25 cells, two triangles per cell) gives
  4 * (12*15 + 15*25 + 25*12) = 3420 triangles; a closed triangulated sphere always has an even
  count F = 2V - 4, and 3422 is 2 mod 4, so no grid with equal opposite sides reaches it. The
  centre cell of the bottom side (z = 0) is therefore split into four triangles around its
  centre point, which keeps the surface flat and watertight and adds exactly two triangles.
- ``models/knight.obj``: the Staunton knight of ``../shared/meshes/knight`` (MIT, (c) 2014
  clarkerubber) decimated by quadric edge collapse to exactly 4750 triangles (Fig. 5b).

Run from the project root: ``python scripts/make_models.py`` (needs ``pip install -e '.[models]'``
for pymeshlab, whose quadric decimation reaches the exact face count while keeping the knight
watertight and its volume within 0.1 %; fast-simplification stalled near 7500 faces here).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
BOX_SIZE = (0.12, 0.15, 0.25)
BOX_CELLS = (12, 15, 25)
KNIGHT_FACES = 4750


def _grid_side(origin, u, v, nu, nv, split_centre=False):
    """Triangles of one box side: a grid of nu x nv cells spanned by vectors u and v."""
    verts, tris = [], []
    index = {}

    def vid(point):
        key = tuple(np.round(point, 12))
        if key not in index:
            index[key] = len(verts)
            verts.append(point)
        return index[key]

    for a in range(nu):
        for b in range(nv):
            p00 = origin + u * a / nu + v * b / nv
            p10 = origin + u * (a + 1) / nu + v * b / nv
            p11 = origin + u * (a + 1) / nu + v * (b + 1) / nv
            p01 = origin + u * a / nu + v * (b + 1) / nv
            if split_centre and a == nu // 2 and b == nv // 2:
                c = (p00 + p11) / 2
                ring = [p00, p10, p11, p01]
                for k in range(4):
                    tris.append([vid(ring[k]), vid(ring[(k + 1) % 4]), vid(c)])
            else:
                tris.append([vid(p00), vid(p10), vid(p11)])
                tris.append([vid(p00), vid(p11), vid(p01)])
    return np.array(verts), np.array(tris)


def make_box() -> trimesh.Trimesh:
    """The 3422-triangle parallelepiped with outward winding, corner at the origin."""
    sx, sy, sz = BOX_SIZE
    nx, ny, nz = BOX_CELLS
    ex, ey, ez = np.array([sx, 0, 0]), np.array([0, sy, 0]), np.array([0, 0, sz])
    o = np.zeros(3)
    # (origin, u, v, nu, nv): u x v points outward.
    sides = [
        (o, ey, ex, ny, nx, True),  # z = 0, normal -z; its centre cell is split
        (o + ez, ex, ey, nx, ny, False),  # z = sz
        (o, ex, ez, nx, nz, False),  # y = 0, normal -y
        (o + ey, ez, ex, nz, nx, False),  # y = sy
        (o, ez, ey, nz, ny, False),  # x = 0, normal -x
        (o + ex, ey, ez, ny, nz, False),  # x = sx
    ]
    parts = [trimesh.Trimesh(*_grid_side(*s[:5], split_centre=s[5]), process=False) for s in sides]
    box = trimesh.util.concatenate(parts)
    box.merge_vertices()
    box.apply_translation(-np.asarray(BOX_SIZE) / 2)
    return box


def make_knight(source: Path) -> trimesh.Trimesh:
    """The Staunton knight decimated to exactly KNIGHT_FACES triangles."""
    import pymeshlab

    full = trimesh.load(source, force="mesh")
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(full.vertices, full.faces))
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=KNIGHT_FACES,
        preservenormal=True,
        preservetopology=True,
        optimalplacement=True,
        qualitythr=0.3,
    )
    cm = ms.current_mesh()
    knight = trimesh.Trimesh(cm.vertex_matrix(), cm.face_matrix())
    rel = abs(knight.volume / full.volume - 1)
    if rel > 0.01:
        raise SystemExit(f"decimated knight volume differs by {rel:.2%} from the source")
    return knight


def _check(mesh: trimesh.Trimesh, n_faces: int, name: str) -> None:
    if len(mesh.faces) != n_faces or not mesh.is_watertight or mesh.volume <= 0:
        raise SystemExit(
            f"{name}: {len(mesh.faces)} faces, watertight={mesh.is_watertight}, "
            f"volume={mesh.volume}: expected {n_faces} faces, watertight, outward"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "models")
    parser.add_argument(
        "--knight-source",
        type=Path,
        default=ROOT.parent / "shared" / "meshes" / "knight" / "staunton_knight.obj",
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    box = make_box()
    _check(box, 3422, "box")
    box.export(args.out / "box.obj", header=None)
    print(f"box.obj: {len(box.faces)} faces, extents {box.extents.round(4).tolist()} m")

    knight = make_knight(args.knight_source)
    _check(knight, KNIGHT_FACES, "knight")
    knight.export(args.out / "knight.obj", header=None)
    print(f"knight.obj: {len(knight.faces)} faces, extents {knight.extents.round(4).tolist()} m")


if __name__ == "__main__":
    main()
