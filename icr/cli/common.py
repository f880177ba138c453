"""What every command shares: the default model, loading, option types, the summary text."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from ..errors import IcrError
from ..surface import UNITS
from ..widening import EFFORTS

DEFAULT_MODEL = Path(__file__).resolve().parents[2] / "models" / "knight.obj"


def default_mesh() -> Path:
    if not DEFAULT_MODEL.is_file():
        raise IcrError(
            f"the bundled default model {DEFAULT_MODEL} is missing (install from a source checkout "
            "with 'pip install -e .'); pass a MESH path instead"
        )
    return DEFAULT_MODEL


def mesh_arg(args) -> Path:
    return Path(args.mesh) if args.mesh else default_mesh()


def load(mesh, args, torque_length=None):
    """The object's surface with the command's ``--units`` and ``--body``."""
    from ..surface import load_surface

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # kept in surface.warnings, printed with the result
        return load_surface(mesh, torque_length=torque_length, units=args.units, body=args.body)


def png(path):
    """The picture path of a --plot option: PNG, the suffix added when missing."""
    if path is None:
        return None
    p = Path(path)
    if p.suffix == "":
        return p.with_suffix(".png")
    if p.suffix.lower() != ".png":
        raise IcrError(f"--plot must name a .png file; got {path}")
    return p


def writable(path, option: str) -> Path:
    """An output path, checked before any work: not a folder, in a folder that can be written
    (made if missing)."""
    p = Path(path)
    if p.is_dir():
        raise IcrError(f"{option} {path} is a folder; give a file name in it")
    probe = p.with_name(p.name + ".probe.tmp")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise IcrError(
            f"cannot write {option} {path} ({exc.strerror or exc}); give a writable folder"
        ) from None
    return p


def out_folder(path, *, make: bool = True) -> Path:
    """A report folder, made before any work (``make``); refused if it is a file or cannot be
    made."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise IcrError(f"--out-dir {path} is a file; give a folder name")
    if not make:
        return p
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise IcrError(f"cannot make --out-dir {path} ({exc.strerror or exc})") from None
    return p


def json_out(path) -> Path:
    """The result path of an --out option, checked before any work: a writable .json file (its
    side files are named from its stem)."""
    p = writable(path, "--out")
    if p.suffix.lower() != ".json":
        raise IcrError(f"--out must name a .json file (its side files take its stem); got {path}")
    return p


def mm(x) -> str:
    return "unbounded" if x is None else f"{x * 1e3:.3g}"


def nonneg_int(text):
    v = int(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text}")
    return v


def positive_int(text):
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return v


def positive_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text}") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return v


def add_mesh_options(p):
    p.add_argument(
        "--units",
        choices=UNITS,
        default=None,
        help="unit of the mesh's coordinates (default m); objects outside 5 mm to 2 m across "
        "are refused",
    )
    p.add_argument(
        "--body",
        choices=("largest",),
        default=None,
        help="a file with several disjoint bodies is refused; 'largest' analyses the largest "
        "by volume",
    )


def add_core_options(p, *, objective: str, finger_radius):
    p.add_argument(
        "--objective",
        choices=("quality", "tolerance"),
        default=objective,
        help="grow regions around Algorithm 2's optimum (quality, the paper) or find the "
        f"grasp with the largest positioning tolerance at the same Q_r (default {objective})",
    )
    p.add_argument(
        "--starts",
        type=nonneg_int,
        default=2,
        help="further random starts of the tolerance objective (default 2)",
    )
    p.add_argument(
        "--effort",
        choices=EFFORTS,
        default="full",
        help="the tolerance objective's certification: full (default), or quick, without its "
        "last fits of the zones: 1.6 to 3 times faster on YCB scans, 4 to 18 %% narrower "
        "(no effect with --objective quality)",
    )
    p.add_argument(
        "--restarts",
        type=positive_int,
        default=1,
        help="searches of the tolerance objective, each from its own random stream, the "
        "widest kept: never narrower than one, about as many times slower; the trade-off's "
        "other alphas search once (default 1)",
    )
    if finger_radius is None:
        p.add_argument(
            "--finger-radius",
            type=float,
            default=None,
            help="spherical fingertip radius in metres: regions of fingertip centres "
            "(default: point contacts)",
        )
    add_mesh_options(p)


def tolerance_line(r) -> str:
    if r.tolerance is None:
        return "tolerance   none stated: with centroid coverage only face centroids are guaranteed"
    m = r.tolerance["min_m"]
    if m is None:
        return "tolerance   unbounded: every region covers its whole surface"
    tip = (
        f" with fingertips of radius {r.finger_radius * 1e3:.3g} mm"
        if r.finger_radius > 0
        else " (point contacts)"
    )
    lines = [
        f"tolerance   aim at these points; each finger may miss by up to {m * 1e3:.3g} mm{tip}"
    ]
    radii = r.tolerance["radii_m"]
    apart = r.tolerance.get("apart_m")
    if apart is not None and apart <= m:  # the clearance, not a region, bounds the miss
        across = 2 * r.finger_radius
        lines.append(
            f"            (fingertips that miss by more may touch each other: two aim points are "
            f"{(across + 2 * apart) * 1e3:.3g} mm apart, the fingertips {across * 1e3:.3g} mm "
            "across)"
            if apart > 0
            else "            (fingertips aimed at two of these points touch each other: they "
            f"are closer than the fingertips' diameter, {across * 1e3:.3g} mm)"
        )
    contacts = r.aim_contacts or ()
    for i, (p, rad) in enumerate(zip(r.aim_points or (), radii, strict=False)):
        far = "unbounded" if rad is None else f"{rad * 1e3:.3g} mm"
        xyz = ", ".join(f"{x * 1e3:.1f}" for x in p)
        push = ""
        if i < len(contacts):  # the direction the finger pushes in, into the object
            along = ", ".join(f"{round(x, 2) + 0.0:.2f}" for x in contacts[i]["normal"])  # no -0
            push = f", push along ({along})"
        lines.append(f"  finger {i}  aim ({xyz}) mm{push}, stays in its region within {far}")
    return "\n".join(lines)


def _surface_line(s, searched=None) -> str:
    """The analysed surface: as built (``searched``, where the regions were searched) and, where
    the certification split its faces about the regions, as the result indexes it (``s``)."""
    built = searched if searched is not None else s
    split = f", {s.n_faces} once split about the regions" if built.n_faces != s.n_faces else ""
    if s.kind == "fingertip":
        return (
            f"surface     fingertip centres for radius {s.finger_radius * 1e3:.3g} mm: "
            f"{built.n_faces} faces{split} ({int(s.valid.sum())} usable)"
        )
    if s.kind == "refined":
        return f"surface     refined for face coverage: {built.n_faces} faces{split}"
    return f"surface     the mesh's own {built.n_faces} faces{split}"


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _restart_lines(r) -> list[str]:
    """Each restart's tolerance (certified, fingertips kept apart) and which was kept."""
    restarts = r.history.get("restarts")
    if restarts is None:
        return []
    each = ", ".join(mm(x) for x in restarts["tolerance_m"])
    return [
        f"restarts    {len(restarts['tolerance_m'])} searches (the times above are their sum): "
        f"{each} mm; restart {restarts['kept'] + 1}'s kept"
    ]


def summary(p, wall: float) -> str:
    """What the analysis found, phase by phase, as the commands print it."""
    r, s = p.result, p.surface
    optimal = r.optimal_grasp or r.grasp  # Algorithm 2's (the tolerance objective's start)
    t = r.timings_s
    sizes = " ".join(str(n) for n in r.region_sizes)
    units = "" if s.units == "m" else f", read in {s.units}"
    body = ", the largest body" if s.body else ""
    lines = [
        f"mesh        {s.path}: {r.mesh['n_faces']} faces"
        f" ({'watertight' if s.watertight else 'NOT watertight'}{units}{body}),"
        f" torque length {s.torque_length:.4g} m",
        _surface_line(s, p.searched),
        f"phase 1     force-closure search: {_count(r.iterations['fc_search'], 'iteration')}, "
        f"{t['fc_search'] * 1e3:.1f} ms, Q = {r.initial_grasp.quality:.4g}",
        f"phase 2     optimisation ({r.method}): "
        f"{_count(r.iterations['optimization'], 'iteration')}, "
        f"{t['optimization'] * 1e3:.1f} ms, Q = {optimal.quality:.4g} "
        f"(improvement x{r.improvement_factor:.1f})"
        + (f", face quality {optimal.face_quality:.4g}" if r.coverage == "face" else ""),
        f"phase 3     regions ({r.coverage}, alpha = {r.alpha:g}): "
        f"{t['regions'] * 1e3:.1f} ms, Q_r = {r.min_quality:.4g}",
        *(
            [
                f"objective   tolerance: {p.widening.evaluations} grasps scored from "
                f"{len(p.widening.start_tolerances)} starts in "
                f"{t['tolerance_search'] * 1e3:.0f} ms; smallest tolerance "
                f"{mm(r.history['certified_tolerance_m']['algorithm_2'])} mm about Algorithm 2's "
                f"grasp -> {mm(r.history['certified_tolerance_m']['chosen'])} mm, same Q_r, "
                f"{r.history.get('effort', 'full')} effort"
            ]
            if p.widening is not None
            else []
        ),
        *_restart_lines(r),
        f"regions     faces per finger: {sizes}",
        f"grasps      {r.n_grasps:,} distinct guaranteed grasps (quality >= Q_r)",
        tolerance_line(r),
        *clearance_lines(p),
        *proof_lines(r, t),
        f"total       {sum(t.values()) * 1e3:.1f} ms computing ({' + '.join(t)}), "
        f"{wall:.2f} s wall with loading and the analysed surface",
    ]
    return "\n".join(lines)


def proof_lines(r, t) -> list[str]:
    """What the proof of every contact found (surfaces of fingertip centres)."""
    proof = r.history.get("proof")
    if not proof:
        return []
    removed = proof["faces_removed"]
    kept = ", Algorithm 2's regions kept as wider once proven" if proof.get("kept") else ""
    cut = (
        f"; {removed:,} faces it could not prove were removed "
        f"(tolerance {mm(proof['tolerance_before_m'])} -> {mm(proof['tolerance_after_m'])} mm"
        f"{kept})"
        if removed
        else ""
    )
    return [
        f"proof       every contact of the {proof['faces'] - removed:,} region faces proven in its "
        f"zone, over every object feature a fingertip centred on them can touch, "
        f"{t.get('proof', 0) * 1e3:.0f} ms{cut}"
    ]


def clearance_lines(p) -> list[str]:
    """Whether fingertips centred in two regions can overlap (surfaces of fingertip centres)."""
    from ..positioning import clearance_beside_seeds, region_clearance

    r = p.surface.finger_radius
    res = p.result
    c = region_clearance(p.surface, res.regions, res.aim_points) if r > 0 else None
    if c is None:
        return []
    i, j = c.pair
    cut = (res.history.get("separation") or {}).get("faces_removed", 0)
    cut = f"; {cut:,} faces where they could were cut off" if cut else ""
    if c.lower >= 2 * r:
        return [
            f"clearance   fingertips never overlap: the regions are at least "
            f"{c.lower * 1e3:.3g} mm apart (twice the radius is {2 * r * 1e3:.3g} mm){cut}"
        ]
    how = "overlap for some placements" if c.upper < 2 * r else "may overlap"
    # the regions' first faces (the grasp's) are never cut: are they what comes too close?
    others = clearance_beside_seeds(p.surface, res.regions, res.aim_points)
    if others is not None and others.lower >= 2 * r:
        how += " only on the grasp's own faces, which put them that close"
    if (res.tolerance or {}).get("min_m"):  # the tolerance keeps fingertips apart
        how += ", never within the tolerance of their aim points"
    return [
        f"clearance   regions {i} and {j} come within {c.upper * 1e3:.3g} mm of each other: "
        f"fingertips of radius {r * 1e3:.3g} mm centred there {how}"
    ]


def histogram(p, plot_path: Path, samples: int, seed: int):
    """The quality histogram of the regions' grasps, with a progress bar."""
    from tqdm import tqdm

    from ..plots import plot_region_quality

    total = min(p.result.n_grasps, samples)
    with tqdm(total=total, desc="grasp qualities", unit="grasp", leave=False, disable=None) as bar:
        return plot_region_quality(
            p.surface, p.result, plot_path, samples=samples, seed=seed, progress=bar.update
        )


class StageLine:
    """A terminal line naming the step a long analysis is in and the time since it began
    (``analysis  certification: zones fitted to the regions [00:07]``), redrawn every second,
    shown only when ``file`` (stderr by default) is a terminal and cleared when closed. Call
    it with each step's name (the ``stage`` of :func:`icr.analyse`)."""

    def __init__(self, file=None):
        import sys
        import threading

        from tqdm import tqdm

        self._bar = tqdm(
            total=None,
            desc="starting",
            bar_format="analysis  {desc} [{elapsed}]",
            file=file if file is not None else sys.stderr,
            leave=False,
            disable=None,
        )
        self._stop = threading.Event()
        self._clock = None
        if not self._bar.disable:  # the elapsed time moves on within a long step too
            self._clock = threading.Thread(target=self._tick, daemon=True)
            self._clock.start()

    def _tick(self) -> None:
        while not self._stop.wait(1.0):
            self._bar.refresh()

    def __call__(self, name: str) -> None:
        self._bar.set_description_str(name)

    def close(self) -> None:
        self._stop.set()
        if self._clock is not None:
            self._clock.join()
        self._bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
