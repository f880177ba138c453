"""What the physics commands (validate, run, study, batch) share: their options, the physics
settings they make, the validation table they print. ``sim`` is imported here, never by the
core commands."""

from __future__ import annotations

from .common import nonneg_int, positive_int


def add_sim_options(p, *, workers_help="processes testing grasps in parallel (default 2)"):
    p.add_argument("--samples", type=nonneg_int, default=200, help="ICR grasps to test")
    p.add_argument(
        "--controls", type=nonneg_int, default=200, help="random non-force-closure grasps to test"
    )
    p.add_argument(
        "--directions",
        type=int,
        default=None,
        help="perturbation directions per grasp (default 32)",
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help=workers_help,
    )
    p.add_argument(
        "--threads", type=positive_int, default=1, help="rollout threads per worker (default 1)"
    )
    p.add_argument(
        "--finger-radius",
        type=float,
        default=None,
        help="fingertip radius in metres (run: 8 mm or 6%% of the diagonal if smaller; "
        "validate: the result's, or 2%% of the torque length for point-contact results)",
    )
    p.add_argument(
        "--grip-force",
        type=float,
        default=None,
        help="total preload in newtons (default: the contact stiffness times the finger radius "
        "over 200, at most 10 N; 10 N with --gravity)",
    )
    p.add_argument(
        "--beta",
        type=float,
        default=None,
        help="perturbation as a fraction of Q_r times the grip force (default 0.5)",
    )
    p.add_argument("--hold-time", type=float, default=None, help="seconds per trial")
    p.add_argument("--density", type=float, default=None, help="object density, kg/m^3")
    p.add_argument("--gravity", action="store_true", help="turn gravity on")


def sim_config(args, *, finger_radius: bool = True):
    """The :class:`sim.SimConfig` of the options (the fingertip radius left to the regions'
    when ``finger_radius`` is False)."""
    from sim import SimConfig

    overrides = {
        k: v
        for k, v in {
            "finger_radius": args.finger_radius if finger_radius else None,
            "grip_force": args.grip_force,
            "beta": args.beta,
            "hold_time": args.hold_time,
            "n_directions": args.directions,
            "density": args.density,
        }.items()
        if v is not None
    }
    if args.gravity:
        overrides["gravity"] = True
    return SimConfig(**overrides)


def job_settings(args, *, workers: int = 2):
    """The :class:`sim.main_job.JobSettings` of ``icr run``'s options (and ``icr batch``'s,
    whose objects test their grasps in one process each: ``workers=1``)."""
    from sim.main_job import JobSettings

    from ..errors import IcrError

    if args.restarts > 1 and args.objective != "tolerance":  # refused before any object
        raise IcrError(
            f"--restarts {args.restarts} are searches of the tolerance objective: use "
            "--objective tolerance, or one restart"
        )
    if args.restarts > 100:
        raise IcrError(f"--restarts must be at most 100; got {args.restarts}")
    return JobSettings(
        finger_radius=args.finger_radius,
        fingers=args.fingers,
        alpha=args.alpha,
        seed=args.seed,
        objective=args.objective,
        starts=args.starts,
        effort=args.effort,
        restarts=args.restarts,
        units=args.units,
        body=args.body,
        samples=args.samples,
        controls=args.controls,
        workers=workers,
        threads=args.threads,
        config=sim_config(args, finger_radius=False),
    )


def validation_table(report) -> str:
    s = report.summary()
    lines = [
        f"{'':9s} {'sampled':>8s} {'placed':>7s} {'held all':>9s} {'escaped':>8s} "
        f"{'unstable':>9s} {'not placed':>11s}"
    ]
    for kind in ("icr", "control"):
        c = s[kind]
        lines.append(
            f"{kind:9s} {c['sampled']:8d} {c['placed']:7d} "
            f"{c['held_all_directions']:9d} {c['escaped']:8d} {c['unstable']:9d} "
            f"{c['not_placed']:11d}"
        )
    lines.append(
        f"trials    {s['trials']} in {s['wall_time_s']:.1f} s "
        f"({s['trials_per_second']:.0f} per second), {s['unstable_trials']} unstable, "
        f"largest contact dim {s['max_contact_dim']}"
    )
    return "\n".join(lines)
