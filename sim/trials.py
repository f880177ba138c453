"""Perturbation trials of one grasp scene, batched with ``mujoco.rollout``.

A trial ramps the grip up and lets it settle (the preloads balance exactly for a force-closure
grasp), then applies one perturbation wrench at the object's centre of mass through
``xfrc_applied`` for ``hold_time``. The object is held when its centre of mass moves less than
``max_translation * torque_length`` and it turns less than ``max_rotation_deg``, or it comes to
rest within twice those, deflected by the load, with every finger touching through the hold
(:data:`SETTLED_REACH`); and the simulation stayed stable. Whether every finger kept touching
is recorded either way (``contacts_kept``).

A trial is *unstable* when MuJoCo met NaN, infinite or huge accelerations: it then resets the
state to the model's, where the object sits at its start pose and would look held. A reset shows
as the simulation time running backwards, so a trial whose time is not the steps' or whose state
is not finite is unstable and never held. MuJoCo's warnings go to
:func:`recorded_mujoco_warnings` instead of its ``MUJOCO_LOG.TXT`` in the working folder.
"""

from __future__ import annotations

import threading
from contextlib import contextmanager
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout

import icr
from icr.errors import IcrError

from .config import SimConfig
from .scene import Scene

# The grip ramps up over RAMP_TIME (a step load makes the fingers bounce on heavy objects),
# then settles until SETTLE_TIME, when the perturbation starts.
RAMP_TIME = 0.02  # s
SETTLE_TIME = 0.03  # s
# A trial past the thresholds is still held when the object comes to rest within SETTLED_REACH
# times them: over the hold's last fifth it moves by less than SETTLED_FRACTION of them. On the
# knight (4.36 mm fingertips, alpha 0.5) ICR grasps that turned by 1.0-1.9 degrees, every finger
# in contact, changed by 0.013-0.023 degrees there (4 grasps); escaping controls by 14-31 (3).
SETTLED_FRACTION = 0.1
SETTLED_REACH = 2.0


class FrictionalContactError(IcrError):
    """A contact with friction dimensions appeared: the harness tests frictionless grasps only."""


@dataclass(frozen=True)
class TrialResult:
    """One perturbation trial.

    Attributes
    ----------
    direction : int
        Index into the direction set.
    max_translation : float, m
        Largest displacement of the centre of mass during the hold.
    max_rotation_deg : float, degrees
        Largest rotation of the object during the hold.
    contacts_kept : bool
        Every finger touched the object at every step of the hold.
    held : bool
    unstable : bool
        MuJoCo reset the simulation or its state left the finite numbers (never held).
    """

    direction: int
    max_translation: float
    max_rotation_deg: float
    contacts_kept: bool
    held: bool
    unstable: bool = False


_WARNINGS: list[str] = []
_WARNINGS_LOCK = threading.Lock()
_DEPTH = [0]


def _record_warning(message: str) -> None:
    with _WARNINGS_LOCK:
        _WARNINGS.append(message)


@contextmanager
def recorded_mujoco_warnings():
    """Within the block, MuJoCo's warnings are appended to the list it yields (from every
    thread) instead of being printed and written to ``MUJOCO_LOG.TXT``."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_record_warning)
    with _WARNINGS_LOCK:
        start = len(_WARNINGS)
        _DEPTH[0] += 1
    seen: list[str] = []
    try:
        yield seen
    finally:
        mujoco.set_mju_user_warning(previous)
        with _WARNINGS_LOCK:
            seen.extend(_WARNINGS[start:])
            _DEPTH[0] -= 1
            if _DEPTH[0] == 0:  # the outermost block forgets them
                _WARNINGS.clear()


def direction_set(n: int, rng) -> np.ndarray:
    """Unit perturbation directions in the scaled wrench space, ``(n, 6)``: +/- each of the six
    axes first, then seeded random unit vectors."""
    axes = np.vstack([np.eye(6), -np.eye(6)])
    extra = rng.normal(size=(max(n - 12, 0), 6))
    extra /= np.linalg.norm(extra, axis=1, keepdims=True)
    return np.vstack([axes, extra])[:n]


def weakest_direction(wrenches) -> np.ndarray:
    """The perturbation direction (unit, scaled wrench space) the grasp resists least.

    Minus the outward normal of the hull facet nearest to (or, for a grasp that is not force
    closure, furthest behind) the origin: the pushes of the fingers can oppose at most ``Q``
    along it, and nothing at all when the origin lies beyond that facet. Wrenches spanning
    less than R^6 cannot oppose anything along their null direction. Every grasp gets this
    trial besides the common direction set, so that a control that is not force closure by a
    hair cannot pass by missing its thin cone of escape directions.
    """
    w = np.asarray(wrenches, dtype=float)
    facets = icr.hull_facets(w)
    if facets is not None:
        return -facets.normals[int(np.argmin(facets.distances))]
    u = np.linalg.svd(w.T)[0]
    return u[:, -1]


def _quat_angle_deg(q, q0):
    dot = np.abs(np.einsum("...i,i->...", q, q0) / np.linalg.norm(q, axis=-1))
    return np.degrees(2 * np.arccos(np.clip(dot, -1.0, 1.0)))


def _rotate(q, v):
    """Rotate vector v by unit quaternions q (..., 4), (w, x, y, z)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def initial_contact_normals(scene: Scene, n_fingers: int) -> np.ndarray:
    """MuJoCo's contact normal of each finger at the start (pointing into the object),
    ``(k, 3)``; the deepest contact of a finger when it has several, NaN when it has none."""
    model = scene.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    obj = model.body("object").id
    out = np.full((n_fingers, 3), np.nan)
    depth = np.full(n_fingers, np.inf)
    for k in range(data.ncon):
        c = data.contact[k]
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in c.geom]
        finger = [n for n in names if n.startswith("finger")]
        if not finger:
            continue
        i = int(finger[0][len("finger") :])
        normal = np.array(c.frame[:3])  # from geom1 to geom2
        if model.geom_bodyid[c.geom[1]] == obj:  # geom2 is the object: already inward
            inward = normal
        else:
            inward = -normal
        if c.dist < depth[i]:
            depth[i], out[i] = c.dist, inward
    return out


def contact_dims(model, data) -> int:
    """Largest ``dim`` among the active contacts (0 when there are none)."""
    return int(max((data.contact[k].dim for k in range(data.ncon)), default=0))


def run_trials(
    scene: Scene, directions, magnitude: float, torque_length: float, config: SimConfig, datas
) -> tuple[list[TrialResult], int]:
    """Run every direction on one scene.

    Parameters
    ----------
    scene : Scene
    directions : (d, 6) float
        Unit directions in the scaled wrench space.
    magnitude : float
        Perturbation size in the scaled wrench norm (``beta * Q_r * grip_force``); the
        physical torque is the scaled part times ``torque_length``.
    torque_length : float, m
    config : SimConfig
    datas : list of mujoco.MjData
        One per rollout thread, for ``scene.model``.

    Returns
    -------
    trials : list of TrialResult
    max_dim : int
        Largest contact ``dim`` seen.

    Raises
    ------
    FrictionalContactError
        A contact had ``dim > 1``.
    """
    model = scene.model
    d0 = mujoco.MjData(model)
    mujoco.mj_forward(model, d0)
    max_dim = contact_dims(model, d0)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, d0, state0, spec)

    n_settle = round(SETTLE_TIME / config.timestep)
    n_hold = round(config.hold_time / config.timestep)
    nstep = n_settle + n_hold
    cspec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
    ncontrol = mujoco.mj_stateSize(model, cspec)
    obj = model.body("object").id
    wrench = np.asarray(directions, dtype=float) * magnitude
    wrench[:, 3:] *= torque_length  # physical torque
    control = np.zeros((len(wrench), nstep, ncontrol))
    n_ramp = round(RAMP_TIME / config.timestep)
    control[:, :, : model.nu] = scene.ctrl
    control[:, :n_ramp, : model.nu] *= np.linspace(0, 1, n_ramp)[None, :, None]
    xfrc = model.nu + 6 * obj
    control[:, n_settle:, xfrc : xfrc + 6] = wrench[:, None, :]
    with recorded_mujoco_warnings():
        state, sensordata = rollout.rollout(
            model, datas, state0[None, :], control, control_spec=cspec, nstep=nstep
        )
    # a reset sends the time back to 0: each step must add one timestep to the start's
    expected = d0.time + config.timestep * np.arange(1, nstep + 1)
    unstable = ~np.isfinite(state).all(axis=(1, 2)) | ~np.isfinite(sensordata).all(axis=(1, 2))
    unstable |= (np.abs(state[:, :, 0] - expected) > 0.5 * config.timestep).any(axis=1)
    state = np.where(np.isfinite(state), state, 0.0)

    qpos = state[:, :, 1 : 1 + model.nq]  # FULLPHYSICS starts with time
    pos, quat = qpos[:, :, 0:3], qpos[:, :, 3:7]
    zero = np.linalg.norm(quat, axis=-1, keepdims=True) == 0  # NaNs zeroed above
    quat = np.where(zero, [1.0, 0.0, 0.0, 0.0], quat)
    com = scene.com
    com_world = pos + _rotate(quat / np.linalg.norm(quat, axis=-1, keepdims=True), com)
    com0 = d0.qpos[0:3] + _rotate(d0.qpos[3:7], com)
    hold = slice(n_settle, nstep)
    moved = np.linalg.norm(com_world[:, hold] - com0, axis=-1)  # (trials, hold steps)
    turned = _quat_angle_deg(quat[:, hold], d0.qpos[3:7])
    trans, rot = moved.max(axis=1), turned.max(axis=1)
    touching = (sensordata[:, hold, :] > 0).all(axis=(1, 2))
    # come to rest: over the last fifth of the hold the object moves and turns by less than a
    # tenth of the thresholds (a perturbation no grasp resists would turn it by about 3.2 times
    # the threshold there, the hold being three times the time to pass it unresisted)
    tail = max(1, moved.shape[1] // 5)
    settled = (
        np.ptp(moved[:, -tail:], axis=1) < SETTLED_FRACTION * config.max_translation * torque_length
    ) & (np.ptp(turned[:, -tail:], axis=1) < SETTLED_FRACTION * config.max_rotation_deg)

    with recorded_mujoco_warnings():
        for k in np.flatnonzero(~unstable):  # frictionless in fact: the contacts at the end
            mujoco.mj_setState(model, d0, state[k, -1], spec)
            mujoco.mj_forward(model, d0)
            max_dim = max(max_dim, contact_dims(model, d0))
    if max_dim > 1:
        raise FrictionalContactError(
            f"a contact with dim={max_dim} appeared: the harness models frictionless contacts "
            "only (condim=1 on every contact pair)"
        )
    within = (trans < config.max_translation * torque_length) & (rot < config.max_rotation_deg)
    # a grasp that deflects past the thresholds under the load, with every finger in contact,
    # and comes to rest within SETTLED_REACH times them, is held too (the collision geometry
    # is exact that far: SimConfig.patch_radius)
    deflected = (
        settled
        & (trans < SETTLED_REACH * config.max_translation * torque_length)
        & (rot < SETTLED_REACH * config.max_rotation_deg)
    )
    # a finger may lift off under the load while the object stays within the thresholds: the
    # compliant fingers share the load by their stiffness, not as the guarantee's non-negative
    # forces would (on the YCB drill, fingers pushing with exactly their preloads, 130 of 200
    # ICR grasps lifted a finger in some direction; those trials moved the object by at most
    # 26 um, 2e-4 of the torque length, and turned it by at most 0.023 degrees)
    held = (within | (deflected & touching)) & ~unstable
    results = [
        TrialResult(
            k, float(trans[k]), float(rot[k]), bool(touching[k]), bool(held[k]), bool(unstable[k])
        )
        for k in range(len(wrench))
    ]
    return results, max_dim
