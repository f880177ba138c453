"""All settings of the physics harness, in SI units, in one frozen dataclass."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from icr.errors import ParameterError, check_range

CONTACT_IMPEDANCE = 0.99
"""MuJoCo ``solimp`` impedance of every finger contact (``d0 = dmax``: constant, stiff)."""
MAX_GRIP = 10.0
"""N: the default grip force never exceeds this (:attr:`SimConfig.grip_force`)."""
RIGID_RATIO = 200.0
"""The default grip force is the contact stiffness times the finger radius over this
(:attr:`SimConfig.grip_force`)."""


def contact_compliance(inverse_weight, timeconst: float, dampratio: float):
    """Static compliance (m/N) of a MuJoCo soft contact of constant impedance ``d``
    (:data:`CONTACT_IMPEDANCE`) and ``solref (timeconst, dampratio)``: at rest it sinks
    ``R f / (d K)`` under a normal force ``f``, with reference stiffness
    ``K = 1 / (d^2 tc^2 zeta^2)`` and regulariser ``R = (1 - d) / d * A``, ``A`` the sum of the
    two bodies' translational inverse weights (``inverse_weight``, 1/kg; MuJoCo's approximate
    diagonal of the contact's inverse inertia). The stiffness scales with the masses, not with
    the force."""
    d = CONTACT_IMPEDANCE
    stiffness = 1.0 / (d**2 * timeconst**2 * dampratio**2)
    return (1 - d) * np.asarray(inverse_weight, dtype=float) / (d**2 * stiffness)


@dataclass(frozen=True)
class SimConfig:
    """Settings of a validation run. Every field is printed into the report.

    Attributes
    ----------
    finger_radius : float or None, m
        Radius of each spherical fingertip; ``None``: 2 % of the object's torque length (see
        :meth:`resolved`).
    finger_mass : float or None, kg
        Mass of each fingertip on its slide joint; ``None``: the larger of
        ``finger_kp * timestep**2`` (the actuator's natural frequency stays at or below one
        radian per step) and half the object's mass (fingers much lighter than the object
        chatter on it: on a 1 kg cube, 0.05 kg fingers lost contact at a third of the steps,
        0.3 kg fingers never).
    finger_kp : float, N/m
        Stiffness of each finger's position actuator. It must dominate the destabilising
        stiffness of the preload on curved contacts (about preload / finger radius): at
        2000 N/m four of six force-closure grasps of the knight fell out without any
        perturbation; at 5e4 N/m all held. A 2 ms step with it let 3 of 12 held knight grasps
        escape, so the step stays at 1 ms.
    finger_damping_ratio : float
        Damping of the actuator relative to critical for the finger mass.
    grip_force : float or None, N
        Total of the fingers' preload forces; ``None``: the contact stiffness times the finger
        radius over :data:`RIGID_RATIO` (200), at most :data:`MAX_GRIP` (10 N), or 10 N with
        gravity (whose weight the grip must carry). The guarantee is a rigid-body,
        first-order property, and in a rigid quasi-static model every force scales with the
        grip (the perturbation is ``beta * Q_r * grip_force``), so the grip's only effect is
        how far the soft contacts are from the rigid limit: a preload ``f`` on a curved
        contact adds a destabilising stiffness of about ``f / r`` against MuJoCo's contact
        stiffness, which scales with the object's mass. On the robosuite lemon (35 g, 4.3 mm
        tips, a weak axis about its length) 43 of 50 ICR grasps held at 10 N (stiffness times
        radius over grip 14), turning up to 14 degrees, and 50 of 50 at the default 0.70 N
        (200), turning at most 0.095; the 16 g knight's 50 of 50 at 10 N (8) turned up to
        0.87 degrees, 0.043 at the default 0.42 N. Heavy objects keep 10 N (the drill:
        0.58 kg, 200).
    density : float, kg/m^3
        Density of the object (mass and inertia from the mesh).
    gravity : bool
        Whether gravity acts (off by default: the grasp alone is tested).
    timestep : float, s
        Simulation step.
    hold_time : float or None, s
        Duration of each perturbation trial; ``None``: the longer of 0.1 s and three times the
        time an unresisted perturbation takes to carry the object past the translation or the
        rotation threshold (a heavy object drifts slowly: on the 4.5 kg box, a grasp that is not
        force closure stayed under the threshold for 0.2 s). Held grasps settle within a few
        milliseconds (actuator and contact frequencies of hundreds of rad/s).
    beta : float
        Perturbation magnitude as a fraction of ``Q_r * grip_force`` in the scaled wrench norm.
    n_directions : int
        Perturbation directions: +/- the six wrench axes, the rest seeded random unit vectors.
    max_translation : float
        Held if the object's centre of mass moves less than this fraction of the torque length.
        Measured (200 ICR grasps x 32 directions each on five objects, alpha 0.5): held grasps
        moved at most 4.8e-4 (box), 1.9e-3 (knight), 6.5e-4 (mug), 4.4e-4 (drill) and 7.0e-4
        (banana); escaping controls typically moved more than 0.1 in their worst direction.
        0.01 sits five times above the largest held motion.
    max_rotation_deg : float, degrees
        Held if the object rotates less than this. Held grasps turned at most 0.14 (box), 0.29
        (knight), 0.07 (mug), 0.07 (drill) and 0.21 (banana) degrees; 1 degree is three times
        the largest.
    contact_timeconst : float, s
        MuJoCo contact ``solref`` time constant: 4 steps. At 2 steps (MuJoCo's stiffest) the
        contacts of light objects chattered and some held grasps slipped.
    contact_dampratio : float
        MuJoCo contact ``solref`` damping ratio. At 1 (critical) the fingers bounced on the mug
        (7 of 11 held grasps lost contact at some step); at 2 none did.
    """

    finger_radius: float | None = None
    finger_mass: float | None = None
    finger_kp: float = 5.0e4
    finger_damping_ratio: float = 1.0
    grip_force: float | None = None
    density: float = 1000.0
    gravity: bool = False
    timestep: float = 0.001
    hold_time: float | None = None
    beta: float = 0.5
    n_directions: int = 32
    max_translation: float = 0.01
    max_rotation_deg: float = 1.0
    contact_timeconst: float = 0.004
    contact_dampratio: float = 2.0

    def __post_init__(self):
        if self.finger_radius is not None:
            check_range("finger_radius", self.finger_radius, low=0, low_open=True, high=1.0)
        if self.finger_mass is not None:
            check_range("finger_mass", self.finger_mass, low=0, low_open=True, high=1e6)
        if self.grip_force is not None:
            check_range(
                "grip_force",
                self.grip_force,
                low=0,
                low_open=True,
                high=float("inf"),
                high_open=True,
            )
        for name in (
            "finger_kp",
            "density",
            "timestep",
            "contact_timeconst",
            "max_translation",
            "max_rotation_deg",
        ):
            check_range(
                name, getattr(self, name), low=0, low_open=True, high=float("inf"), high_open=True
            )
        if self.hold_time is not None:
            check_range("hold_time", self.hold_time, low=0, low_open=True, high=3600)
        check_range("contact_dampratio", self.contact_dampratio, low=0.1, high=100)
        check_range("beta", self.beta, low=0, high=float("inf"), high_open=True)
        check_range("finger_damping_ratio", self.finger_damping_ratio, low=0, high=10)
        if not isinstance(self.n_directions, int) or self.n_directions < 12:
            raise ParameterError(
                f"n_directions must be an integer >= 12 (the +/- six axes come first); "
                f"got {self.n_directions!r}"
            )
        if self.contact_timeconst < 2 * self.timestep:
            raise ParameterError(
                f"contact_timeconst must be at least twice the timestep ({2 * self.timestep}); "
                f"got {self.contact_timeconst}"
            )

    def resolved(
        self,
        torque_length: float,
        object_mass: float,
        min_quality: float | None = None,
        object_inertia: float | None = None,
    ) -> SimConfig:
        """The config with the defaults that depend on the object filled in (``min_quality``,
        the result's ``Q_r``, and ``object_inertia``, the largest principal moment in kg m^2,
        set the default hold time)."""
        radius = self.finger_radius
        if radius is None:
            radius = 0.02 * float(torque_length)
        mass = self.finger_mass
        if mass is None:
            mass = max(self.finger_kp * self.timestep**2, 0.5 * float(object_mass))
        grip = self.grip_force
        if grip is None:
            grip = MAX_GRIP
            if not self.gravity:
                stiffness = 1.0 / float(
                    contact_compliance(
                        1.0 / float(object_mass) + 1.0 / mass,
                        self.contact_timeconst,
                        self.contact_dampratio,
                    )
                )
                grip = min(MAX_GRIP, stiffness * radius / RIGID_RATIO)
        hold = self.hold_time
        if hold is None:
            hold = HOLD_FLOOR
            force = self.beta * (min_quality or 0.0) * grip  # N, along a force axis
            if force > 0:  # time for an unresisted perturbation to pass a threshold
                drift = np.sqrt(2 * self.max_translation * torque_length * object_mass / force)
                if object_inertia:
                    torque = force * torque_length  # N m, along a torque axis
                    turn = np.sqrt(2 * np.radians(self.max_rotation_deg) * object_inertia / torque)
                    drift = max(drift, turn)
                hold = max(hold, 3 * float(drift))
        return replace(
            self,
            finger_radius=float(radius),
            finger_mass=float(mass),
            grip_force=float(grip),
            hold_time=float(hold),
        )

    def patch_radius(self, torque_length: float) -> float:
        """Radius (m) around each fingertip's centre within which the collision geometry is
        exact: the finger radius plus the largest motion a held object may make (its
        translation and rotation thresholds, times :data:`sim.trials.SETTLED_REACH` for a grasp
        deflected by the load that comes to rest), so that a finger never runs off the modelled
        surface while the verdict can still be "held"."""
        from .trials import SETTLED_REACH

        motion = SETTLED_REACH * (self.max_translation + np.radians(self.max_rotation_deg))
        return float(self.finger_radius + motion * torque_length)

    def to_dict(self) -> dict:
        return asdict(self)


HOLD_FLOOR = 0.1  # s, shortest default hold
DEFAULT_CONFIG = SimConfig()
