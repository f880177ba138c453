"""A batch's files: ``summary.csv`` (one row per object), ``batch.json`` (the engine, versions,
settings and counts), ``report.md`` and its pictures across the set (``tolerance.png``,
``held.png``). Each is written to a temporary file and renamed."""

from __future__ import annotations

import csv
import io
import json
import platform
from datetime import UTC, datetime
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from .batch import COLUMNS, SCHEMA


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def summary_csv(rows) -> str:
    """The table as CSV text: the columns of :data:`sim.batch.COLUMNS`, empty for None."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow(["" if r.get(c) is None else _cell(r.get(c)) for c in COLUMNS])
    return buf.getvalue()


def _cell(v):
    if isinstance(v, float):
        return f"{v:.6g}"
    return v


def read_summary(path) -> list[dict]:
    """The rows of a ``summary.csv`` (text values, as written)."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _versions() -> dict:
    """The validation report's versions, with Python's and those of the batch's libraries."""
    import ray
    import scipy
    import trimesh

    from .validate import _versions as physics_versions

    return {
        "python": platform.python_version(),
        **physics_versions(),
        "scipy": scipy.__version__,
        "trimesh": trimesh.__version__,
        "ray": ray.__version__,
    }


def plot_tolerance(rows, path) -> Path:
    """Bars of each object's positioning tolerance (mm, with its fingertip radius); refused
    and failed objects are named with their status."""
    n = max(len(rows), 1)
    fig, ax = plt.subplots(figsize=(8, 0.32 * n + 1.4))
    names = [r["name"] for r in rows][::-1]
    vals = [r.get("tolerance_mm") or 0.0 for r in rows][::-1]
    colours = ["tab:blue" if r["status"] == "ok" else "tab:grey" for r in rows][::-1]
    ax.barh(range(len(names)), vals, color=colours)
    for k, r in enumerate(rows[::-1]):
        if r["status"] == "ok":
            tol = r.get("tolerance_mm")
            text = "unbounded" if tol is None else f"{tol:.3g} mm"
            text += f"  (tip {r['finger_radius_mm']:.3g} mm, Q_r {r['q_r']:.3g})"
        else:
            text = r["status"]
        ax.text(vals[k], k, "  " + text, va="center", fontsize=7)
    ax.set_yticks(range(len(names)), names, fontsize=7)
    ax.set_xlabel("positioning tolerance about the aim points (mm)")
    ax.set_title("Guaranteed positioning tolerance per object", fontsize=9)
    ax.set_xlim(0, max([*vals, 1e-3]) * 1.9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_held(rows, path) -> Path:
    """Fraction of placed grasps held in every direction, ICR grasps against controls."""
    ok = [r for r in rows if r["status"] == "ok"]
    n = max(len(ok), 1)
    fig, ax = plt.subplots(figsize=(8, 0.36 * n + 1.4))
    y = range(len(ok))

    def frac(held, placed):
        return held / placed if placed else 0.0

    icr_f = [frac(r["icr_held"], r["icr_placed"]) for r in ok]
    ctl_f = [frac(r["controls_held"], r["controls_placed"]) for r in ok]
    ax.barh([k + 0.2 for k in y], icr_f, height=0.4, color="tab:green", label="ICR grasps")
    ax.barh([k - 0.2 for k in y], ctl_f, height=0.4, color="tab:red", label="controls")
    for k, r in enumerate(ok):
        ax.text(icr_f[k], k + 0.2, f" {r['icr_held']}/{r['icr_placed']}", va="center", fontsize=6)
        ax.text(
            ctl_f[k],
            k - 0.2,
            f" {r['controls_held']}/{r['controls_placed']}",
            va="center",
            fontsize=6,
        )
    ax.set_yticks(list(y), [r["name"] for r in ok], fontsize=7)
    ax.invert_yaxis()  # the objects top down, as in the table and the tolerance picture
    ax.set_xlim(0, 1.4)
    ax.set_xlabel("placed grasps held in every perturbation direction")
    ax.set_title("Physics: ICR grasps against non-force-closure controls", fontsize=9)
    ax.legend(fontsize=7, loc="center right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _fmt(v, spec=".3g"):
    return "-" if v is None else format(v, spec)


def report_markdown(outcome, source, settings) -> str:
    c = outcome.counts()
    e = outcome.engine
    lines = [
        f"# Batch over `{source}`",
        "",
        f"{len(outcome.rows)} objects: {c['ok']} ok, {c['refused']} refused, "
        f"{c['error']} failed. This run computed {outcome.computed} and skipped "
        f"{outcome.skipped} already done, in {outcome.seconds:.1f} s on Ray "
        f"({e['address']}, {e['workers'] or '-'} workers).",
        "",
        f"Settings: alpha {settings.alpha:g}, objective {settings.objective}, seed "
        f"{settings.seed}, {settings.samples} ICR grasps and {settings.controls} controls per "
        "object; fingertip radius "
        + (
            f"{settings.finger_radius * 1e3:.3g} mm"
            if settings.finger_radius
            else "8 mm or 6 % of the object's diagonal if smaller"
        )
        + ".",
        "",
        "| object | status | Q | Q_r | fingertip (mm) | tolerance (mm) | ICR held / placed | "
        "controls held / placed | unstable | seconds | reason |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in outcome.rows:
        ok = r["status"] == "ok"
        tol = r.get("tolerance_mm")
        lines.append(
            f"| {r['name']} | {r['status']} | {_fmt(r.get('q'), '.4g')} | "
            f"{_fmt(r.get('q_r'), '.4g')} | {_fmt(r.get('finger_radius_mm'))} | "
            f"{('unbounded' if tol is None else f'{tol:.3g}') if ok else '-'} | "
            + (
                f"{r['icr_held']} / {r['icr_placed']} | "
                f"{r['controls_held']} / {r['controls_placed']} | {r['unstable_grasps']} | "
                if ok
                else "- | - | - | "
            )
            + f"{_fmt(r.get('seconds'), '.1f')} | {r.get('reason') or ''} |"
        )
    lines += [
        "",
        "![tolerance per object](tolerance.png)",
        "",
        "![held fractions per object](held.png)",
        "",
    ]
    return "\n".join(lines)


def _previous_runs(path: Path) -> list[dict]:
    try:
        runs = json.loads(path.read_text()).get("runs", [])
    except (OSError, ValueError, AttributeError):
        return []
    return runs if isinstance(runs, list) else []


def write_batch_files(outcome, source, settings, timeout) -> list[Path]:
    """Write the table, the metadata, the report and its pictures into the batch folder."""
    out = Path(outcome.folder)
    _atomic_write(out / "summary.csv", summary_csv(outcome.rows))
    run = {
        "finished_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "engine": outcome.engine,
        "versions": _versions(),
        "computed": outcome.computed,
        "skipped": outcome.skipped,
        "wall_time_s": outcome.seconds,
    }
    meta = {
        "schema": SCHEMA,
        "input": str(source),
        "settings": settings.to_dict(),
        "timeout_s": timeout,
        "counts": outcome.counts(),
        "objects": len(outcome.rows),
        **run,
        "runs": [*_previous_runs(out / "batch.json"), run],  # every run into this folder
    }
    _atomic_write(out / "batch.json", json.dumps(meta, indent=1, default=str) + "\n")
    for name, plot in (("tolerance.png", plot_tolerance), ("held.png", plot_held)):
        tmp = out / f".{name}"
        plot(outcome.rows, tmp.with_suffix(".tmp.png"))
        tmp.with_suffix(".tmp.png").replace(out / name)
    _atomic_write(out / "report.md", report_markdown(outcome, source, settings))
    names = ("summary.csv", "batch.json", "report.md", "tolerance.png", "held.png")
    return [out / n for n in names]
