"""The main job over a dataset, on Ray: resumable, lossless, one row per object.

Each object is one Ray task that runs :func:`sim.main_job.run_main_job` into a temporary folder
beside its final one, writes its row (``row.json``) last, and renames the folder into place: an
object's folder ``DIR/objects/NAME/`` exists complete or not at all, whenever the run is killed.
A run started again with the same command skips every object whose folder holds a row made with
the same settings and the same mesh bytes (:func:`object_key`), and recomputes the others.

An object that is refused (an implausible size, several bodies, no force-closure grasp, a body
of revolution) or fails (an unreadable file, an exception) is a row, as is one that runs past
the timeout or whose worker dies more often than Ray retries it; none stops the others.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import time
import traceback
import uuid
from dataclasses import dataclass, field, replace
from pathlib import Path

import icr
from icr.errors import (
    IcrError,
    NoForceClosureError,
    ParameterError,
    RegionError,
    UnsuitableObjectError,
)
from icr.surface import UNITS, file_sha256

from .main_job import JobSettings, run_main_job

SCHEMA = "icr-batch/1"
ROW_FILE = "row.json"
PARTIAL = ".partial-"
MANIFEST_KEYS = ("path", "name", "units", "body", "alpha", "finger_radius", "density")
"""Columns of a manifest: ``path`` (relative to the manifest's folder) and optional overrides."""

COLUMNS = (
    "name",
    "mesh",
    "status",
    "reason",
    "faces",
    "watertight",
    "q",
    "q_r",
    "finger_radius_mm",
    "tolerance_mm",
    "icr_sampled",
    "icr_placed",
    "icr_held",
    "controls_sampled",
    "controls_placed",
    "controls_held",
    "unstable_grasps",
    "trials",
    "seconds",
)
"""The columns of ``summary.csv``, in order."""

MAX_RETRIES = 2
"""Times Ray re-runs an object whose worker process died (killed, out of memory)."""


class BatchInputError(IcrError, ValueError):
    """The batch's input folder or manifest cannot be used (the message names the line)."""


@dataclass(frozen=True)
class ObjectSpec:
    """One object of a batch: its name (its folder under ``objects/``), its mesh file, the
    mesh's path as the table shows it, and its settings overrides from a manifest."""

    name: str
    path: str
    shown: str
    overrides: dict = field(default_factory=dict)


def mesh_suffixes() -> set[str]:
    """File suffixes trimesh reads as meshes (``.obj``, ``.stl``, ...)."""
    import trimesh

    return {f".{s.lower()}" for s in trimesh.available_formats()}


def discover(source) -> list[ObjectSpec]:
    """The objects of a folder (every mesh file trimesh reads, recursively, hidden files and
    folders left out) or of a manifest (``.csv``, ``.jsonl``), sorted by name.

    Raises
    ------
    BatchInputError
        Missing input, an empty folder, a bad manifest line, two objects of the same name.
    """
    source = Path(source)
    if not source.exists():
        raise BatchInputError(f"batch input not found: {source} (give a folder or a manifest)")
    if source.is_dir():
        suffixes = mesh_suffixes()
        files = sorted(
            p
            for p in source.rglob("*")
            if p.is_file()
            and p.suffix.lower() in suffixes
            and not any(part.startswith(".") for part in p.relative_to(source).parts)
        )
        if not files:
            raise BatchInputError(f"{source} holds no mesh file trimesh reads (OBJ, STL, PLY, ...)")
        specs = [_spec(p, p.relative_to(source), {}) for p in files]
    elif source.suffix.lower() == ".csv":
        with open(source, newline="") as fh:
            rows = list(csv.DictReader(fh))
        specs = [_manifest_spec(source, k + 2, row) for k, row in enumerate(rows)]
    elif source.suffix.lower() in (".jsonl", ".ndjson"):
        specs = []
        for k, line in enumerate(source.read_text().splitlines(), start=1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as exc:
                raise BatchInputError(f"{source} line {k} is not JSON ({exc.msg})") from None
            if not isinstance(row, dict):
                raise BatchInputError(f"{source} line {k} is not a JSON object")
            specs.append(_manifest_spec(source, k, row))
    else:
        raise BatchInputError(
            f"{source} is neither a folder nor a manifest (.csv or .jsonl with a 'path' column)"
        )
    if not specs:
        raise BatchInputError(f"{source} lists no object")
    names = {}
    for s in specs:
        if s.name in names:
            raise BatchInputError(
                f"two objects are named {s.name!r} ({names[s.name]} and {s.shown}); "
                "give them distinct names (a manifest's 'name' column)"
            )
        names[s.name] = s.shown
    return sorted(specs, key=lambda s: s.name)


def _spec(path: Path, shown: Path, overrides: dict, name: str | None = None) -> ObjectSpec:
    if name is None:
        name = "__".join(shown.with_suffix("").parts)
    return ObjectSpec(name, str(path.resolve()), shown.as_posix(), overrides)


def _manifest_spec(manifest: Path, line: int, row: dict) -> ObjectSpec:
    where = f"{manifest} line {line}"
    unknown = sorted(set(row) - set(MANIFEST_KEYS))
    if unknown:
        raise BatchInputError(
            f"{where}: unknown column {', '.join(map(repr, unknown))}; "
            f"the columns are {', '.join(MANIFEST_KEYS)}"
        )
    if not row.get("path"):
        raise BatchInputError(f"{where}: no 'path' given")
    overrides = {}
    for key in ("units", "body"):
        if row.get(key):
            overrides[key] = str(row[key])
    if "units" in overrides and overrides["units"] not in UNITS:
        raise BatchInputError(f"{where}: units must be one of {', '.join(UNITS)}")
    if overrides.get("body", "largest") != "largest":
        raise BatchInputError(f"{where}: body must be 'largest' or empty")
    for key in ("alpha", "finger_radius", "density"):
        if row.get(key) not in (None, ""):
            try:
                overrides[key] = float(row[key])
            except (TypeError, ValueError):
                raise BatchInputError(
                    f"{where}: {key} must be a number, got {row[key]!r}"
                ) from None
    shown = Path(str(row["path"]))
    path = shown if shown.is_absolute() else manifest.parent / shown
    return _spec(path, shown, overrides, name=str(row["name"]) if row.get("name") else None)


def object_settings(spec: ObjectSpec, settings: JobSettings) -> JobSettings:
    """The batch's settings with the object's manifest overrides."""
    o = dict(spec.overrides)
    config = settings.config
    if "density" in o:
        config = replace(config, density=o.pop("density"))
    return replace(settings, config=config, **o)


def object_key(spec: ObjectSpec, settings: JobSettings) -> str:
    """What an object's row depends on: its mesh bytes and its settings (not the speed
    settings). A finished object is skipped when its row carries the same key."""
    h = hashlib.sha256()
    try:
        h.update(file_sha256(spec.path).encode())
    except OSError:  # the object's row will say why
        h.update(b"<unreadable>")
    h.update(json.dumps(object_settings(spec, settings).outcome_dict(), sort_keys=True).encode())
    h.update(icr.__version__.encode())
    return h.hexdigest()


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if isinstance(exc, IcrError) else f"{type(exc).__name__}: {text}"


def _status_of(exc: BaseException) -> str:
    """``refused``: the object is outside what the method handles (not one hand-sized body, no
    force-closure grasp or a body of revolution, no region that keeps the guarantee);
    ``error``: it could not be processed."""
    refusals = UnsuitableObjectError | NoForceClosureError | RegionError
    return "refused" if isinstance(exc, refusals) else "error"


def _row(spec: ObjectSpec, key: str, status: str, reason: str = "", **values) -> dict:
    row = dict.fromkeys(COLUMNS)
    row.update(name=spec.name, mesh=spec.shown, status=status, reason=reason, **values)
    row["key"] = key
    return row


def _ok_row(spec: ObjectSpec, key: str, job) -> dict:
    r, s = job.pipeline.result, job.pipeline.surface
    c = job.report.summary()
    tol = (r.tolerance or {}).get("min_m")
    return _row(
        spec,
        key,
        "ok",
        faces=r.mesh["n_faces"],
        watertight=bool(s.watertight),
        q=r.quality,
        q_r=r.min_quality,
        finger_radius_mm=r.finger_radius * 1e3,
        tolerance_mm=None if tol is None else tol * 1e3,
        icr_sampled=c["icr"]["sampled"],
        icr_placed=c["icr"]["placed"],
        icr_held=c["icr"]["held_all_directions"],
        controls_sampled=c["control"]["sampled"],
        controls_placed=c["control"]["placed"],
        controls_held=c["control"]["held_all_directions"],
        unstable_grasps=c["icr"]["unstable"] + c["control"]["unstable"],
        trials=c["trials"],
    )


def write_object_folder(objects: Path, name: str, row: dict, tmp: Path | None = None) -> Path:
    """Put an object's folder in place atomically: its row written last into ``tmp`` (a new
    temporary folder when None), then ``tmp`` renamed to ``objects/NAME`` (the old one, if any,
    moved aside first and removed after)."""
    if tmp is None:
        tmp = objects / f".{name}{PARTIAL}{uuid.uuid4().hex}"
        tmp.mkdir(parents=True)
    (tmp / (ROW_FILE + ".tmp")).write_text(json.dumps(row, indent=1) + "\n")
    (tmp / (ROW_FILE + ".tmp")).replace(tmp / ROW_FILE)
    final = objects / name
    old = None
    if final.exists():
        old = objects / f".{name}{PARTIAL}old-{uuid.uuid4().hex}"
        final.replace(old)
    tmp.replace(final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return final


def process_object(spec: ObjectSpec, settings: JobSettings, objects: str, key: str) -> dict:
    """Run the main job on one object into ``objects/NAME`` (atomically); return its row,
    which carries ``key`` (:func:`object_key`). Never raises for the object's own problems:
    they are the row's status."""
    objects = Path(objects)
    tmp = objects / f".{spec.name}{PARTIAL}{uuid.uuid4().hex}"
    tmp.mkdir(parents=True)
    t0 = time.perf_counter()
    try:
        job = run_main_job(spec.path, tmp, object_settings(spec, settings))
        row = _ok_row(spec, key, job)
    except (IcrError, OSError) as exc:
        row = _row(spec, key, _status_of(exc), _one_line(exc))
    except Exception as exc:  # a bug must cost one row, not the batch
        row = _row(spec, key, "error", _one_line(exc))
        (tmp / "traceback.txt").write_text("".join(traceback.format_exception(exc)))
    if row["status"] != "ok":  # no half-written pictures beside a failure's row
        for p in tmp.iterdir():
            if p.name != "traceback.txt":
                p.unlink() if p.is_file() else shutil.rmtree(p)
    row["seconds"] = round(time.perf_counter() - t0, 3)
    write_object_folder(objects, spec.name, row, tmp)
    return row


def finished_row(objects: Path, spec: ObjectSpec, key: str) -> dict | None:
    """The object's row when its folder is complete and was made with ``key``."""
    try:
        row = json.loads((objects / spec.name / ROW_FILE).read_text())
    except (OSError, ValueError):
        return None
    return row if isinstance(row, dict) and row.get("key") == key else None


def remove_partials(objects: Path, names=None) -> int:
    """Remove the temporary folders a killed run left (of ``names`` only, when given)."""
    n = 0
    for p in objects.glob(f".*{PARTIAL}*"):
        name = p.name[1:].split(PARTIAL)[0]
        if names is None or name in names:
            shutil.rmtree(p, ignore_errors=True)
            n += 1
    return n


@dataclass
class BatchOutcome:
    """A finished batch: every row (in name order) and what this run did."""

    rows: list[dict]
    skipped: int
    computed: int
    seconds: float
    folder: Path
    engine: dict

    def counts(self) -> dict:
        out = {"ok": 0, "refused": 0, "error": 0}
        for r in self.rows:
            out[r["status"]] = out.get(r["status"], 0) + 1
        return out


def _start_ray(address, workers):
    import logging

    import ray

    started = not ray.is_initialized()
    if started:
        kwargs = dict(
            include_dashboard=False,
            log_to_driver=False,
            logging_level=logging.ERROR,
            configure_logging=True,
        )
        if address is None:
            ray.init(num_cpus=workers, **kwargs)
        else:
            ray.init(address=address, **kwargs)
    cpus = int(ray.cluster_resources().get("CPU", 1))
    return ray, started, cpus


def run_batch(
    source,
    out,
    settings: JobSettings | None = None,
    *,
    workers: int | None = None,
    address: str | None = None,
    timeout: float | None = None,
    progress=None,
    log=None,
) -> BatchOutcome:
    """Run the main job on every object of ``source`` into ``out`` and write the table.

    Parameters
    ----------
    source : str or Path
        A folder of meshes or a manifest (:func:`discover`).
    out : str or Path
        The batch folder: ``objects/NAME/`` per object, ``summary.csv``, ``batch.json``,
        ``report.md`` and its pictures.
    settings : JobSettings, optional
        The main job's settings; each object's grasps are tested as Ray tasks of
        :data:`sim.validate.RAY_CHUNK` grasps (``pool="ray"``), so that the cores of an object
        that waits for its grasps serve them.
    workers : int, optional
        Objects run at once: the CPUs of a local Ray (default ``os.cpu_count()``), or at most
        this many on a cluster (default: its CPUs).
    address : str, optional
        A Ray cluster to run on (``"auto"``: the one this machine belongs to); None: a local
        Ray started for this batch and stopped after it.
    timeout : float, s, optional
        An object still running after this long is stopped and recorded as an error.
    progress : callable, optional
        Called with 1 as each object finishes (skipped ones included, at the start).
    log : callable, optional
        Called with one line of text for what the run decides (objects skipped, retried).
    """
    t0 = time.perf_counter()
    settings = replace(settings or JobSettings(), workers=1, pool="ray")
    log = log or (lambda line: None)
    if workers is not None:
        icr.errors.check_range("workers", workers, low=1, high=100_000)
    if timeout is not None:
        icr.errors.check_range("timeout", timeout, low=0.0, low_open=True)
    specs = discover(source)
    out = Path(out)
    keys = {}
    for s in specs:  # every object's settings checked before anything is written
        try:
            keys[s.name] = object_key(s, settings)
        except ParameterError as exc:  # a manifest's value out of range
            raise BatchInputError(f"{s.shown}: {exc}") from None
    objects = out / "objects"
    objects.mkdir(parents=True, exist_ok=True)
    stale = remove_partials(objects)
    if stale:
        log(f"removed {stale} unfinished object folders left by an interrupted run")
    rows: dict[str, dict] = {}
    todo = []
    for s in specs:
        row = finished_row(objects, s, keys[s.name])
        limit = None if row is None else row.get("timed_out_after_s")
        if row is None or (limit is not None and (timeout is None or timeout > limit)):
            todo.append(s)  # unfinished, or it ran out of a shorter time than it has now
        else:
            rows[s.name] = row
    log(f"{len(specs)} objects: {len(rows)} already done (skipped), {len(todo)} to compute")
    if progress and rows:
        progress(len(rows))
    engine = {"name": "ray", "address": address or "local", "workers": None, "cpus": None}
    if todo:
        run = _run_on_ray(
            todo, settings, objects, workers, address, timeout, rows, keys, progress, log
        )
        engine.update(run)
    outcome = BatchOutcome(
        rows=[rows[s.name] for s in specs],
        skipped=len(specs) - len(todo),
        computed=len(todo),
        seconds=time.perf_counter() - t0,
        folder=out,
        engine=engine,
    )
    from .batch_report import write_batch_files

    write_batch_files(outcome, source, settings, timeout)
    return outcome


def _run_on_ray(todo, settings, objects, workers, address, timeout, rows, keys, progress, log):
    ray, started, cpus = _start_ray(address, workers or os.cpu_count() or 1)
    import ray.exceptions as rex

    try:
        slots = min(workers or cpus, cpus)
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(process_object)
        settings_ref = ray.put(settings)
        queue = list(todo)
        running: dict = {}  # ref -> (spec, started)
        while queue or running:
            while queue and len(running) < slots:
                s = queue.pop(0)
                ref = task.remote(s, settings_ref, str(objects), keys[s.name])
                running[ref] = (s, time.monotonic())
            ready, _ = ray.wait(list(running), num_returns=1, timeout=1.0)
            for ref in ready:
                s, _ = running.pop(ref)
                try:
                    rows[s.name] = ray.get(ref)
                except rex.RayError as exc:  # a crashed worker, or a bug past the row
                    cause = getattr(exc, "cause", None) or exc
                    reason = (
                        f"worker died {MAX_RETRIES + 1} times running it ({type(cause).__name__})"
                        if isinstance(exc, rex.WorkerCrashedError)
                        else _one_line(cause)
                    )
                    rows[s.name] = _failed(objects, s, keys[s.name], reason)
                    log(f"{s.name}: error: {reason}")
                if progress:
                    progress(1)
            if timeout is not None:
                now = time.monotonic()
                for ref, (s, began) in list(running.items()):
                    if now - began > timeout:
                        ray.cancel(ref, force=True)
                        running.pop(ref)
                        reason = f"timed out after {timeout:g} s (--timeout)"
                        rows[s.name] = _failed(
                            objects, s, keys[s.name], reason, seconds=now - began, limit=timeout
                        )
                        log(f"{s.name}: error: {reason}")
                        if progress:
                            progress(1)
        remove_partials(objects, {s.name for s in todo})
        return {"workers": slots, "cpus": cpus}
    finally:
        if started:
            ray.shutdown()


def _failed(
    objects: Path, spec: ObjectSpec, key: str, reason: str, seconds=None, limit=None
) -> dict:
    row = _row(spec, key, "error", reason)
    row["seconds"] = None if seconds is None else round(seconds, 3)
    if limit is not None:
        row["timed_out_after_s"] = limit
    write_object_folder(objects, spec.name, row)
    return row
