"""Morti's parameters (Table S1 plus documented modelling choices) and the backend-neutral
:class:`RobotModel` built from them: segment geometry, masses and inertias, springs, motors,
joint limits and the FootTile contact model. Simulators generate their model files from it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from morti_lab import LEGS, registry
from morti_lab.config import RangeError, check_range, defaults_from
from morti_lab.robots.rig import RandomizeConfig, RigConfig
from morti_lab.robots.world import FLAT, World


@dataclass(frozen=True)
@defaults_from("robot/morti.yaml", "body")
class BodyConfig:
    length: float  # m, shoulder-hip distance (Table S1)
    width: float  # m, shoulder-shoulder distance (Table S1)
    thickness: float  # m, height of the body's collision box
    mass: float  # kg, body with motors, electronics and rail carriage
    pitch_inertia: float  # kg m^2, body inertia about the pitch axis through its COM
    hip_height: float  # m, hip axes above the body's COM

    def __post_init__(self) -> None:
        for name in ("length", "width", "thickness", "mass", "pitch_inertia"):
            check_range(self, name, 1e-6, None)


@dataclass(frozen=True)
@defaults_from("robot/morti.yaml", "leg")
class LegConfig:
    femur_length: float  # m, hip to knee
    shank_length: float  # m, knee to ankle
    foot_length: float  # m, ankle to the FootTile dome's centre
    femur_mass: float  # kg
    shank_mass: float  # kg
    foot_mass: float  # kg
    femur_angle: float  # deg, femur forward of vertical at zero hip and knee angles
    knee_max: float  # deg, knee flexion limit (the extension stop is at 0)
    ankle_max: float  # deg, ankle flexion limit relative to the shank
    ankle_stop: float  # deg, least foot flexion relative to the parallel mechanism

    def __post_init__(self) -> None:
        for name in ("femur_length", "shank_length", "foot_length"):
            check_range(self, name, 1e-3, 1.0)
        for name in ("femur_mass", "shank_mass", "foot_mass"):
            check_range(self, name, 1e-4, None)
        check_range(self, "femur_angle", 0.0, 60.0)
        check_range(self, "knee_max", 10.0, 170.0)
        check_range(self, "ankle_max", 10.0, 170.0)
        check_range(self, "ankle_stop", -30.0, 30.0)
        reach = self.shank_length / (self.femur_length + self.foot_length)
        if math.sin(math.radians(self.femur_angle)) > reach:
            raise RangeError(
                "femur_angle", self.femur_angle,
                f"too large: the toe cannot reach below the hip (sin must be <= {reach:.3f})",
            )

    @property
    def length(self) -> float:
        """Total leg length (Table S1: 408 mm)."""
        return self.femur_length + self.shank_length + self.foot_length

    @property
    def mass(self) -> float:
        return self.femur_mass + self.shank_mass + self.foot_mass


@dataclass(frozen=True)
@defaults_from("robot/morti.yaml", "springs")
class SpringConfig:
    knee_stiffness: float  # N/mm, monoarticular knee spring (Table S1)
    knee_cam_radius: float  # m, knee cam radius (Table S1)
    biarticular_stiffness: float  # N/mm, biarticular spring (Table S1)
    biarticular_lever: float  # m, moment arm of the biarticular spring at knee and ankle
    knee_preload: float  # deg, knee spring rest angle below the extension stop

    def __post_init__(self) -> None:
        for name in ("knee_stiffness", "knee_cam_radius", "biarticular_stiffness",
                     "biarticular_lever"):
            check_range(self, name, 0.0, None)
        check_range(self, "knee_preload", 0.0, 45.0)


@dataclass(frozen=True)
@defaults_from("robot/morti.yaml", "motors")
class MotorConfig:
    torque_constant: float  # N m/A, MN7005 KV115 outrunner (60 / (2π·115))
    hip_gear: float  # hip planetary gearbox ratio 1:5 (Table S1)
    knee_gear: float  # knee cable drive ratio 1:12 (Table S1)
    hip_max_torque: float  # N m at the hip joint (Table S1)
    knee_max_torque: float  # N m at the knee joint (Table S1)
    hip_armature: float  # kg m^2, rotor inertia reflected through the hip gear
    knee_armature: float  # kg m^2, rotor and cable inertia reflected to the knee
    joint_damping: float  # N m s/rad, viscous friction of every leg joint

    def __post_init__(self) -> None:
        for name in ("torque_constant", "hip_gear", "knee_gear", "hip_max_torque",
                     "knee_max_torque"):
            check_range(self, name, 1e-6, None)
        for name in ("hip_armature", "knee_armature", "joint_damping"):
            check_range(self, name, 0.0, None)

    @property
    def hip_max_current(self) -> float:
        """A: the current limit that gives the hip torque limit."""
        return self.hip_max_torque / (self.torque_constant * self.hip_gear)

    @property
    def knee_max_current(self) -> float:
        return self.knee_max_torque / (self.torque_constant * self.knee_gear)


@dataclass(frozen=True)
@defaults_from("robot/morti.yaml", "foot")
class FootConfig:
    dome_radius: float  # m, FootTile dome radius (10 mm diameter, Table S1)
    friction: float  # sliding friction coefficient, Vytaflex dome on the treadmill belt
    idle_pressure: float  # kPa, FootTile reading without contact (98.5-99 kPa, S1)
    pressure_gain: float  # kPa/N, FootTile pressure rise per newton of normal force
    contact_threshold: float  # kPa, contact when the pressure is above this (S1)
    pressure_time_constant: float  # s, first-order lag of the dome's pressure response
    pressure_noise: float  # kPa, std of seeded Gaussian noise on each pressure sample

    def __post_init__(self) -> None:
        check_range(self, "dome_radius", 1e-4, 0.05)
        check_range(self, "friction", 0.0, 5.0)
        check_range(self, "pressure_gain", 1e-6, None)
        check_range(self, "pressure_time_constant", 0.0, 1.0)
        check_range(self, "pressure_noise", 0.0, 10.0)
        if self.contact_threshold <= self.idle_pressure:
            raise RangeError("contact_threshold", self.contact_threshold,
                             f"must be above idle_pressure ({self.idle_pressure} kPa)")


@dataclass(frozen=True)
@defaults_from("robot/morti.yaml", "initial")
class InitialPose:
    hip: float  # deg, hip angle of every leg at reset
    knee: float  # deg, knee flexion of every leg at reset
    drop: float  # m, toes above the ground at reset
    perturbation: float  # deg, std of a seeded random hip-angle perturbation at reset

    def __post_init__(self) -> None:
        check_range(self, "hip", -45.0, 45.0)
        check_range(self, "knee", 0.0, 90.0)
        check_range(self, "drop", 0.0, 0.1)
        check_range(self, "perturbation", 0.0, 10.0)


TABLE_S1_KEYS = (
    "body.length", "body.width", "springs.knee_stiffness", "springs.knee_cam_radius",
    "springs.biarticular_stiffness", "motors.hip_gear", "motors.knee_gear",
    "motors.hip_max_torque", "motors.knee_max_torque", "foot.dome_radius",
    "foot.contact_threshold",
)
"""``robot.*`` keys whose values Table S1 gives: a calibration never frees them."""


def _total_mass(robot: dict[str, Any]) -> float:
    leg = robot["leg"]
    return float(robot["body"]["mass"] + 4 * (leg["femur_mass"] + leg["shank_mass"]
                                              + leg["foot_mass"]))


def _leg_length(robot: dict[str, Any]) -> float:
    leg = robot["leg"]
    return float(leg["femur_length"] + leg["shank_length"] + leg["foot_length"])


@dataclass(frozen=True)
@defaults_from("robot/morti.yaml")
class MortiOptions:
    """The ``robot`` section for Morti: every length, mass, spring, motor and limit."""

    given: ClassVar[tuple[str, ...]] = TABLE_S1_KEYS
    """Keys of Table S1 (fixed for a calibration)."""
    totals: ClassVar[dict[str, Callable[[dict[str, Any]], float]]] = {
        "mass": _total_mass, "leg_length": _leg_length,
    }
    """Table S1's totals (3.6 kg, 408 mm) as functions of the plain ``robot`` section."""

    body: BodyConfig  # carbon-fibre body
    leg: LegConfig  # one biarticular leg (all four equal)
    springs: SpringConfig  # knee and biarticular springs
    motors: MotorConfig  # hip and knee drives
    foot: FootConfig  # FootTile domes and contact sensing
    initial: InitialPose  # standing pose at reset
    rig: RigConfig  # the rig's non-idealities (all off by default)
    randomize: RandomizeConfig  # rig draws per rollout (off by default)
    reference: dict[str, float]  # sizes the failure rules use (fall_height_m)
    params: dict[str, float]  # the default CPG parameters (params.*)
    space: dict[str, list[float]]  # the campaign's search box (task.space)
    control: dict[str, Any]  # the joint loops' gains (control.*)
    mount: str  # rail: Morti runs on its boom, its legs in one plane
    mounts: tuple[str, ...]  # the mounts Morti supports: the rail only

    def __post_init__(self) -> None:
        if self.mount not in self.mounts:
            raise RangeError("mount", self.mount,
                             f"Morti supports {', '.join(self.mounts)} only: its legs lie in "
                             f"one plane, on a boom (robot=a1 or mini_cheetah run free)")
        self.rig.check_mount(self.mount, carriage=True)


@dataclass(frozen=True)
class Segment:
    """A rigid leg segment: ``direction`` is its unit vector (x forward, z up) at zero angles."""

    name: str
    length: float
    mass: float
    direction: tuple[float, float]

    @property
    def inertia(self) -> float:
        """Pitch-axis inertia about its centre, a slender rod."""
        return self.mass * self.length**2 / 12.0


@dataclass(frozen=True)
class RobotModel:
    """Everything a backend needs to build Morti, in SI units and radians.

    Joint conventions: a positive hip angle swings the leg forward, a positive knee angle
    flexes the knee, a positive ankle angle flexes the foot toward the shank. The biarticular
    spring's deflection is ``ankle - knee`` (zero when the foot is parallel to the femur).
    """

    options: MortiOptions
    segments: tuple[Segment, Segment, Segment]
    hip_positions: np.ndarray
    """(4, 3) hip positions in the body frame (x forward, y left, z up), legs in LEGS order."""
    world: World = FLAT
    """The floor (flat unless a perturbation adds steps or friction patches)."""

    @property
    def legs(self) -> tuple[str, ...]:
        return LEGS

    @property
    def total_mass(self) -> float:
        return self.options.body.mass + 4 * self.options.leg.mass

    @property
    def knee_spring_stiffness(self) -> float:
        """N m/rad: k·r² of the knee spring on its cam."""
        s = self.options.springs
        return s.knee_stiffness * 1000.0 * s.knee_cam_radius**2

    @property
    def biarticular_stiffness(self) -> float:
        """N m/rad per rad of ``ankle - knee``: k·r² of the biarticular spring on its lever."""
        s = self.options.springs
        return s.biarticular_stiffness * 1000.0 * s.biarticular_lever**2

    @property
    def knee_spring_rest(self) -> float:
        """rad: knee angle at which the knee spring is relaxed (≤ 0, the extension stop)."""
        return -math.radians(self.options.springs.knee_preload)

    @property
    def hip_torque_gain(self) -> float:
        """N m/A at the hip joint: k_t · gear."""
        return self.options.motors.torque_constant * self.options.motors.hip_gear

    @property
    def knee_torque_gain(self) -> float:
        return self.options.motors.torque_constant * self.options.motors.knee_gear

    @property
    def standing_height(self) -> float:
        """m: hip height above the ground with all joints at zero (toe below the hip)."""
        reach = sum(-seg.length * seg.direction[1] for seg in self.segments)
        return reach + self.options.foot.dome_radius

    def description(self) -> dict[str, Any]:
        """What ``task=robot`` prints: the model, masses and sizes."""
        o = self.options
        return {
            "model": "generated from robot.* (conf/robot/morti.yaml, docs/robot.md)",
            "mount": o.mount,
            "legs": {leg: {"hip": f"{leg}_hip", "knee": f"{leg}_knee", "foot": f"{leg}_foot"}
                     for leg in LEGS},
            "mass_kg": {"total": round(self.total_mass, 4), "body": o.body.mass,
                        **{leg: round(o.leg.mass, 4) for leg in LEGS}},
            "standing_height_m": round(self.standing_height, 4),
            "fall_height_m": round(self.fall_height, 4),
            "leg_length_m": round(sum(seg.length for seg in self.segments), 4),
            "springs": {"knee_nm_per_rad": round(self.knee_spring_stiffness, 4),
                        "biarticular_nm_per_rad": round(self.biarticular_stiffness, 4)},
        }

    @property
    def fall_height(self) -> float:
        """m: a fall below this body height (``reference.fall_height_m``; null: 40 % of the
        standing height, as Morti's 0.15 m of 0.37 m)."""
        given = self.options.reference.get("fall_height_m")
        return 0.4 * self.standing_height if given is None else float(given)

    def initial_pose(self, seed: int) -> tuple[np.ndarray, float, float]:
        """The standing pose at reset: hip angles (4,), the knee and ankle angle (rad), and the
        body COM height that puts the lowest toe ``initial.drop`` above the ground. ``seed``
        draws the hip perturbation (``initial.perturbation``, std in deg)."""
        initial = self.options.initial
        hips = np.full(4, math.radians(initial.hip))
        if initial.perturbation > 0:
            rng = np.random.default_rng(seed)
            hips += rng.normal(0.0, math.radians(initial.perturbation), 4)
        knee = math.radians(initial.knee)
        lowest = min(self.toe_position(h, knee, knee)[1] for h in hips)
        height = (-lowest + self.options.foot.dome_radius + initial.drop
                  - self.options.body.hip_height)
        return hips, knee, height

    def toe_position(self, hip: float, knee: float, ankle: float) -> tuple[float, float]:
        """(x, z) of the dome centre relative to the hip axis, for joint angles in rad."""
        femur, shank, foot = self.segments
        absolute = (hip, hip - knee, hip - knee + ankle)
        x = z = 0.0
        for seg, angle in zip((femur, shank, foot), absolute, strict=True):
            dx, dz = seg.direction
            c, s = math.cos(angle), math.sin(angle)
            x += seg.length * (c * dx - s * dz)
            z += seg.length * (s * dx + c * dz)
        return x, z


def build_morti(options: MortiOptions) -> RobotModel:
    """The :class:`RobotModel` of Morti from its validated options."""
    leg = options.leg
    femur_angle = math.radians(leg.femur_angle)
    # The shank leans back just enough that the toe lies below the hip at zero angles.
    shank_angle = math.asin((leg.femur_length + leg.foot_length) * math.sin(femur_angle)
                            / leg.shank_length)
    forward = (math.sin(femur_angle), -math.cos(femur_angle))
    backward = (-math.sin(shank_angle), -math.cos(shank_angle))
    segments = (
        Segment("femur", leg.femur_length, leg.femur_mass, forward),
        Segment("shank", leg.shank_length, leg.shank_mass, backward),
        Segment("foot", leg.foot_length, leg.foot_mass, forward),
    )
    half_length, half_width = options.body.length / 2, options.body.width / 2
    z = options.body.hip_height
    hips = np.array([
        [half_length, half_width, z], [half_length, -half_width, z],
        [-half_length, half_width, z], [-half_length, -half_width, z],
    ])
    return RobotModel(options=options, segments=segments, hip_positions=hips)


registry.register("robot", "morti", build_morti, schema=MortiOptions)
