"""The result of the whole pipeline and its JSON file (``"schema": "icr-result/1"``).

The file holds everything needed to check a result from it and the mesh alone (DESIGN.md): the
mesh's hash and face count, the reference point and torque length that define the wrenches, the
grasps, ``Q_r`` and the regions as face indices.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

from .errors import ResultFileError
from .grasp import Grasp

SCHEMA = "icr-result/1"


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
        may miss its grasp point and stay in its region (:mod:`icr.positioning`; ``None`` stands
        for unbounded).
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

    @property
    def quality(self) -> float:
        """``Q``, the quality the regions are built on (``min_quality = alpha * Q``): the optimal
        grasp's quality, or with ``coverage="face"`` its face quality."""
        if self.coverage == "face" and self.grasp.face_quality is not None:
            return self.grasp.face_quality
        return self.grasp.quality

    @property
    def improvement_factor(self) -> float:
        """The optimal grasp's quality over that of the first force-closure grasp (both at the
        face centroids)."""
        q0 = self.initial_grasp.quality
        return self.grasp.quality / q0 if q0 > 0 else math.inf

    @property
    def region_sizes(self) -> tuple[int, ...]:
        return tuple(len(r) for r in self.regions)

    @property
    def n_grasps(self) -> int:
        """Distinct guaranteed grasps: the product of the region sizes."""
        return math.prod(self.region_sizes)

    def to_dict(self) -> dict:
        """The JSON document of the result file."""
        d = asdict(self)
        d = {"schema": SCHEMA, **d}
        d["reference_point"] = list(self.reference_point)
        d["regions"] = [list(r) for r in self.regions]
        d["initial_grasp"] = {
            "faces": list(self.initial_grasp.faces),
            "quality": self.initial_grasp.quality,
        }
        d["grasp"] = {"faces": list(self.grasp.faces), "quality": self.grasp.quality}
        if self.grasp.face_quality is not None:
            d["grasp"]["face_quality"] = self.grasp.face_quality
        d["warnings"] = list(self.warnings)
        d["summary"] = {
            "improvement_factor": self.improvement_factor,
            "region_sizes": list(self.region_sizes),
            "n_grasps": self.n_grasps,
        }
        return d

    def save(self, path) -> Path:
        """Write the result file (JSON); returns its path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=1) + "\n")
        return path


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
    if not path.is_file():
        raise ResultFileError(f"result file not found: {path}")
    try:
        d = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ResultFileError(
            f"{path} is not JSON ({exc}); give a file written by 'icr regions'"
        ) from None
    if not isinstance(d, dict) or d.get("schema") != SCHEMA:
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
            grasp=Grasp(
                tuple(int(f) for f in d["grasp"]["faces"]),
                float(d["grasp"]["quality"]),
                None
                if d["grasp"].get("face_quality") is None
                else float(d["grasp"]["face_quality"]),
            ),
            min_quality=float(d["min_quality"]),
            regions=tuple(tuple(int(f) for f in r) for r in d["regions"]),
            history={k: list(v) for k, v in d["history"].items()},
            iterations=dict(d.get("iterations", {})),
            timings_s=dict(d["timings_s"]),
            warnings=tuple(d.get("warnings", ())),
            version=str(d.get("version", "")),
            contact_filter=d.get("contact_filter"),
            tolerance=d.get("tolerance"),
        )
    except (TypeError, KeyError, ValueError) as exc:
        raise ResultFileError(f"{path} has a malformed field ({exc})") from None
