"""The result of the whole pipeline and its JSON file (``"schema": "icr-result/2"``).

The file holds everything needed to check a result from it and the mesh alone (DESIGN.md): the
mesh's hash and face count, the reference point and torque length that define the wrenches, the
grasps, ``Q_r`` and the regions as face indices. When the regions index another surface than the
mesh (a refinement of it, or the surface of fingertip centres), that surface is written beside
the result (``surface``: path relative to the result file, sha256, kind, finger radius), and
with fingertips the object faces each region touches. ``icr-result/1`` files still load.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from .errors import ResultFileError
from .grasp import Grasp

SCHEMA = "icr-result/2"
SCHEMAS = ("icr-result/1", "icr-result/2")
AIM_VECTORS = ("point", "normal", "centre")  # each aim contact's vectors, beside its "face"


@dataclass(frozen=True)
class IcrResult:
    """Independent contact regions of an object, with how they were found.

    Attributes
    ----------
    mesh : dict
        ``{"path": str or None, "n_faces": int, "sha256": str or None}``.
    reference_point : tuple of 3 float, metres
        Point about which torques are taken (centre of mass, or surface centroid).
    torque_length : float, metres
        Torque scale lambda.
    n_fingers, alpha, seed, coverage
        The settings: finger count, guaranteed fraction, seed, ``"centroid"`` or ``"face"``.
    method : str
        Improvement rule of Algorithm 2.
    initial_grasp : Grasp
        Algorithm 1's force-closure grasp.
    grasp : Grasp
        Algorithm 2's locally optimal grasp (with its face quality for ``coverage="face"``).
    min_quality : float
        ``Q_r = alpha * Q`` (see :attr:`quality`), guaranteed for every grasp with one contact
        per region (anywhere on the region faces with ``coverage="face"``).
    regions : tuple of tuple of int
        Face indices of each region; region ``i`` starts with ``grasp.faces[i]``.
    history : dict
        ``{"fc_search_distance": [...], "optimization_quality": [...]}`` per iteration; the
        latter is the maximised quality (the face quality with ``coverage="face"``).
    iterations : dict
        ``{"fc_search": int, "optimization": int}``.
    timings_s : dict
        ``{"fc_search": s, "optimization": s, "regions": s}``.
    warnings : tuple of str
        What the result should be read with (mesh estimates, near-symmetry).
    version : str
        Version of the icr package that made it.
    contact_filter : dict or None
        How contacts were restricted beyond the mesh's non-degenerate faces, e.g. to the faces
        a fingertip of some radius can reach: ``{"reason": str, "allowed_faces": int, ...}``.
    tolerance : dict or None
        With ``coverage="face"``: ``{"radii_m": [...], "min_m": float}``, how far each finger
        may miss its aim point and stay in its region (:mod:`icr.positioning`; ``None`` stands
        for unbounded).
    surface : dict or None
        The analysed surface when the regions index one other than the mesh:
        ``{"path", "sha256", "kind", "finger_radius_m"}`` (path relative to the result file;
        filled in by :meth:`icr.Pipeline.save`).
    objective : str
        ``"quality"`` (Algorithm 2's optimum grows the regions) or ``"tolerance"`` (the grasp
        whose regions have the largest tolerance at the same ``Q_r``, :mod:`icr.widening`).
    aim_points : tuple of 3-tuples or None
        Where to aim each finger (metres, on the analysed surface), with face coverage.
    optimal_grasp : Grasp or None
        With ``objective="tolerance"``, Algorithm 2's optimum, whose quality defines ``Q_r``.
    contact_patches : tuple of tuple of int or None
        With fingertips: the object faces (of the mesh) that a fingertip centred anywhere in
        each region touches. The guarantee is checkable from the files: a fingertip centred at
        any point ``x`` of region ``i``'s faces touches the object at its nearest point ``p``
        (on one of these faces), and the wrench ``(n, (x - c) x n / lambda)`` with
        ``n = (p - x) / |p - x|`` lies in zone ``i``.
    aim_contacts : tuple of dict or None
        With face coverage, per finger: where a finger aimed at its aim point touches the
        object, the direction it pushes, and where its centre is then,
        ``{"point", "normal", "centre", "face"}`` (:func:`icr.positioning.aim_contacts`).
    zone_normals : tuple or None
        The zone of each region: ``zone_normals[i]`` is a list of unit normals ``a`` (6 floats
        each), and every contact wrench ``w`` of region ``i`` has ``a . w >= min_quality``
        for each of them. With ``history["zones"] == "fitted"`` the seven regions' zones are
        one fan: seven distinct normals that positively span ``R^6``, region ``i``'s zone
        bounded by all but the ``i``-th (:mod:`icr.zone_fit`); otherwise they are the facet
        normals of the grasp's hull that contain its contact ``i`` (Algorithm 3).
    """

    mesh: dict
    reference_point: tuple[float, float, float]
    torque_length: float
    n_fingers: int
    alpha: float
    seed: int | None
    coverage: str
    method: str
    initial_grasp: Grasp
    grasp: Grasp
    min_quality: float
    regions: tuple[tuple[int, ...], ...]
    history: dict
    iterations: dict
    timings_s: dict
    warnings: tuple[str, ...] = ()
    version: str = ""
    contact_filter: dict | None = None
    tolerance: dict | None = None
    surface: dict | None = None
    objective: str = "quality"
    aim_points: tuple | None = None
    optimal_grasp: Grasp | None = None
    contact_patches: tuple | None = None
    zone_normals: tuple | None = None
    aim_contacts: tuple | None = None
    analysed: object | None = field(default=None, compare=False, repr=False)

    @property
    def quality(self) -> float:
        """``Q``, the quality that defines ``min_quality = alpha * Q``: Algorithm 2's optimal
        grasp's quality, or with ``coverage="face"`` its face quality."""
        g = self.optimal_grasp or self.grasp
        if self.coverage == "face" and g.face_quality is not None:
            return g.face_quality
        return g.quality

    @property
    def finger_radius(self) -> float:
        """Radius of the fingertips the regions are for (0: point contacts)."""
        return float((self.surface or {}).get("finger_radius_m") or 0.0)

    @property
    def improvement_factor(self) -> float:
        """The optimal grasp's quality over that of the first force-closure grasp (both at the
        face centroids)."""
        q0 = self.initial_grasp.quality
        return (self.optimal_grasp or self.grasp).quality / q0 if q0 > 0 else math.inf

    @property
    def region_sizes(self) -> tuple[int, ...]:
        return tuple(len(r) for r in self.regions)

    @property
    def n_grasps(self) -> int:
        """Distinct guaranteed grasps: the product of the region sizes."""
        return math.prod(self.region_sizes)

    def to_dict(self) -> dict:
        """The JSON document of the result file."""
        d = asdict(replace(self, analysed=None))
        del d["analysed"]
        d = {"schema": SCHEMA, **d}
        d["reference_point"] = list(self.reference_point)
        d["regions"] = [list(r) for r in self.regions]
        d["initial_grasp"] = {
            "faces": list(self.initial_grasp.faces),
            "quality": self.initial_grasp.quality,
        }
        d["grasp"] = _grasp_dict(self.grasp)
        d["optimal_grasp"] = None if self.optimal_grasp is None else _grasp_dict(self.optimal_grasp)
        if self.aim_points is not None:
            d["aim_points"] = [list(p) for p in self.aim_points]
        for key in ("contact_patches",):
            if getattr(self, key) is not None:
                d[key] = [list(r) for r in getattr(self, key)]
        if self.zone_normals is not None:
            d["zone_normals"] = [[list(a) for a in z] for z in self.zone_normals]
        if self.aim_contacts is not None:
            d["aim_contacts"] = [
                {**{k: list(c[k]) for k in AIM_VECTORS}, "face": c["face"]}
                for c in self.aim_contacts
            ]
        d["warnings"] = list(self.warnings)
        d["summary"] = {
            "improvement_factor": self.improvement_factor,
            "region_sizes": list(self.region_sizes),
            "n_grasps": self.n_grasps,
        }
        return d

    def save(self, path) -> Path:
        """Write the result file (JSON); returns its path.

        When the regions index another surface than the mesh and it is at hand
        (``analysed``, set by the pipeline), it is written beside as ``NAME.surface.obj`` and
        named in the file with its sha256. Both are written to a temporary file and renamed.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        result = self
        if self.analysed is not None and self.surface is not None:
            obj = path.with_name(path.stem + ".surface.obj")
            sha = self.analysed.save(obj)
            info = {**self.surface, "path": obj.name, "sha256": sha}
            base = self.analysed.base
            if self.analysed.kind == "fingertip" and base is not None and base.kind != "mesh":
                # the contact patches index the object's refined faces: write them too
                solid = path.with_name(path.stem + ".object.obj")
                info.update(object_path=solid.name, object_sha256=base.save(solid))
            result = replace(self, surface=info)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(result.to_dict(), indent=1) + "\n")
        tmp.replace(path)
        return path


def _grasp_dict(g: Grasp) -> dict:
    d = {"faces": list(g.faces), "quality": g.quality}
    if g.face_quality is not None:
        d["face_quality"] = g.face_quality
    return d


def _grasp(d) -> Grasp:
    fq = d.get("face_quality")
    return Grasp(
        tuple(int(f) for f in d["faces"]), float(d["quality"]), None if fq is None else float(fq)
    )


_REQUIRED = (
    "mesh",
    "reference_point",
    "torque_length",
    "n_fingers",
    "alpha",
    "seed",
    "coverage",
    "initial_grasp",
    "grasp",
    "min_quality",
    "regions",
    "history",
    "timings_s",
)


def load_result(path) -> IcrResult:
    """Read a result file written by :meth:`IcrResult.save` or ``icr regions``.

    Raises
    ------
    ResultFileError
        Missing file, not JSON, another schema, or a missing field.
    """
    path = Path(path)
    if path.is_dir():
        raise ResultFileError(f"{path} is a folder; give the result's .json file in it")
    if not path.is_file():
        raise ResultFileError(f"result file not found: {path}")
    try:
        d = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ResultFileError(
            f"{path} is not JSON ({exc}); give a file written by 'icr regions'"
        ) from None
    if not isinstance(d, dict) or d.get("schema") not in SCHEMAS:
        got = d.get("schema") if isinstance(d, dict) else type(d).__name__
        raise ResultFileError(f"{path} is not an {SCHEMA} result file (schema: {got!r})")
    missing = [k for k in _REQUIRED if k not in d]
    if missing:
        raise ResultFileError(f"{path} lacks the fields {missing}")
    try:
        return IcrResult(
            mesh=dict(d["mesh"]),
            reference_point=tuple(float(x) for x in d["reference_point"]),
            torque_length=float(d["torque_length"]),
            n_fingers=int(d["n_fingers"]),
            alpha=float(d["alpha"]),
            seed=d["seed"],
            coverage=str(d["coverage"]),
            method=str(d.get("method", "")),
            initial_grasp=Grasp(
                tuple(int(f) for f in d["initial_grasp"]["faces"]),
                float(d["initial_grasp"]["quality"]),
            ),
            grasp=_grasp(d["grasp"]),
            min_quality=float(d["min_quality"]),
            regions=tuple(tuple(int(f) for f in r) for r in d["regions"]),
            history={k: list(v) if isinstance(v, list) else v for k, v in d["history"].items()},
            iterations=dict(d.get("iterations", {})),
            timings_s=dict(d["timings_s"]),
            warnings=tuple(d.get("warnings", ())),
            version=str(d.get("version", "")),
            contact_filter=d.get("contact_filter"),
            tolerance=d.get("tolerance"),
            surface=d.get("surface"),
            objective=str(d.get("objective", "quality")),
            aim_points=None
            if d.get("aim_points") is None
            else tuple(tuple(float(x) for x in p) for p in d["aim_points"]),
            optimal_grasp=None if d.get("optimal_grasp") is None else _grasp(d["optimal_grasp"]),
            contact_patches=None
            if d.get("contact_patches") is None
            else tuple(tuple(int(x) for x in r) for r in d["contact_patches"]),
            zone_normals=None
            if d.get("zone_normals") is None
            else tuple(tuple(tuple(float(x) for x in a) for a in z) for z in d["zone_normals"]),
            aim_contacts=None
            if d.get("aim_contacts") is None
            else tuple(
                {
                    **{k: tuple(float(x) for x in c[k]) for k in AIM_VECTORS},
                    "face": int(c["face"]),
                }
                for c in d["aim_contacts"]
            ),
        )
    except (TypeError, KeyError, ValueError) as exc:
        raise ResultFileError(f"{path} has a malformed field ({exc})") from None
