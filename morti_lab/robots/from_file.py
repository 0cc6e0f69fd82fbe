"""A quadruped from a URDF file: the options of ``conf/robot/urdf.yaml``, the leg map (given, or
guessed from Unitree-style joint names), the standing pose and the sizes the failure rules use,
read from the file with no simulator. The backends build their models from the
:class:`FileRobotModel` (:mod:`morti_lab.robots.file_mjcf`, :mod:`morti_lab.robots.file_urdf`).

Joint conventions are the project's (:mod:`morti_lab.robots.morti`): a positive hip angle swings
the foot forward, a positive knee angle flexes the knee, both zero at the standing pose. A file
angle ``q`` is ``pose + sign * angle``.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from morti_lab import LEGS, registry
from morti_lab.config import RangeError, check_choice, check_range, defaults_from
from morti_lab.registry import did_you_mean
from morti_lab.robots.morti import FootConfig
from morti_lab.robots.rig import RandomizeConfig, RigConfig
from morti_lab.robots.world import FLAT, World

MOUNTS = ("rail", "free")
COLLISIONS = ("feet", "file")
REPAIRS = ("balanceinertia", "boundmass", "boundinertia")
"""MuJoCo compiler repairs a robot may ask for (``robot.repair``)."""
PYBULLET_DATA = "pybullet_data:"
LEG_PARTS = ("abduction", "hip", "knee", "foot")
FILE_LEGS = {"FL": ("FL",), "FR": ("FR",), "HL": ("RL", "HL"), "HR": ("RR", "HR")}
"""The leg prefixes of the common naming patterns for each of our legs."""
AUTO_PATTERNS = (
    ("{leg}_hip_joint", "{leg}_thigh_joint", "{leg}_calf_joint"),
    ("{leg}_hip_joint", "{leg}_upper_joint", "{leg}_lower_joint"),
)
"""Abduction, hip and knee joint names that ``legs: auto`` recognises."""


@dataclass(frozen=True)
class Signs:
    hip: int | None  # +1 or -1: the file's hip direction that swings the foot forward
    knee: int | None  # +1 or -1: the file's knee direction that flexes

    def __post_init__(self) -> None:
        for name in ("hip", "knee"):
            value = getattr(self, name)
            if value not in (None, 1, -1):
                raise RangeError(name, value, "must be 1, -1 or null (from the joint's axis)")


@dataclass(frozen=True)
class Stand:
    knee_flexion_deg: float  # deg, knee flexion from the straight leg
    abduction_deg: float  # deg, abduction joints held here

    def __post_init__(self) -> None:
        check_range(self, "knee_flexion_deg", 0.0, 170.0)
        check_range(self, "abduction_deg", -45.0, 45.0)


@dataclass(frozen=True)
class FileMotors:
    hip_max_torque: float | None  # N m; null: the file's effort limit
    knee_max_torque: float | None  # N m; null: the file's effort limit
    abduction_kp: float  # N m/rad
    abduction_kd: float  # N m s/rad
    armature: float  # kg m^2
    damping: float  # N m s/rad

    def __post_init__(self) -> None:
        for name in ("hip_max_torque", "knee_max_torque"):
            check_range(self, name, 1e-3, None)
        for name in ("abduction_kp", "abduction_kd", "armature", "damping"):
            check_range(self, name, 0.0, None)


@dataclass(frozen=True)
class ForceContact:
    threshold_n: float  # N, contact above this normal force
    friction: float  # sliding friction coefficient

    def __post_init__(self) -> None:
        check_range(self, "threshold_n", 0.0, None)
        check_range(self, "friction", 0.0, 5.0)

    def foot_config(self, radius: float) -> FootConfig:
        """The FootTile model that reads this sensor: no lag, no idle offset, a gain of 1, so
        the ``foot_pressure`` channel carries the normal force in N."""
        return FootConfig(dome_radius=min(max(radius, 1e-4), 0.05), friction=self.friction,
                          idle_pressure=0.0, pressure_gain=1.0,
                          contact_threshold=max(self.threshold_n, 1e-9),
                          pressure_time_constant=0.0, pressure_noise=0.0)


@dataclass(frozen=True)
class FileInitial:
    drop: float  # m, feet above the ground at reset
    perturbation: float  # deg, std of a seeded hip-angle perturbation

    def __post_init__(self) -> None:
        check_range(self, "drop", 0.0, 0.1)
        check_range(self, "perturbation", 0.0, 10.0)


@dataclass(frozen=True)
class Reference:
    fall_height_m: float | None  # m, a fall below this body height; null: half the standing

    def __post_init__(self) -> None:
        check_range(self, "fall_height_m", 0.0, None)


@dataclass(frozen=True)
class LegJoints:
    """One leg of the map: joint names of the file, and the foot's link."""

    abduction: str | None
    hip: str
    knee: str
    foot: str


@dataclass(frozen=True)
@defaults_from("robot/urdf.yaml")
class FileRobotOptions:
    """The ``robot`` section of a file robot (conf/robot/urdf.yaml)."""

    file: str  # the URDF: a path or pybullet_data:<path>
    mount: str  # rail or free
    mounts: list[str]  # the mounts this robot supports
    legs: Any  # auto, or {FL: {abduction, hip, knee, foot}, ...}
    repair: list[str]  # MuJoCo compiler repairs
    collision: str  # feet or file
    signs: Signs
    stand: Stand
    motors: FileMotors
    contact: ForceContact
    rig: RigConfig  # the rig's non-idealities (all off by default)
    randomize: RandomizeConfig  # rig draws per rollout (off by default)
    initial: FileInitial
    reference: Reference
    params: dict[str, float]  # the robot's default CPG parameters
    space: dict[str, list[float]]  # the campaign's search box
    control: dict[str, Any]  # the joint loops' gains
    # Set when validated (not options): ``path``, the file's absolute path, and ``leg_map``,
    # the legs in LEGS order checked against the file.

    def __post_init__(self) -> None:
        check_choice(self, "mount", MOUNTS)
        for mount in self.mounts:
            if mount not in MOUNTS:
                raise RangeError("mounts", self.mounts, f"each one of {', '.join(MOUNTS)}")
        if self.mount not in self.mounts:
            raise RangeError("mount", self.mount,
                             f"this robot supports {', '.join(self.mounts)} only")
        check_choice(self, "collision", COLLISIONS)
        self.rig.check_mount(self.mount, carriage=False)
        for repair in self.repair:
            if repair not in REPAIRS:
                raise RangeError("repair", repair, f"each one of {', '.join(REPAIRS)}"
                                 f"{did_you_mean(repair, REPAIRS)}")
        path = resolve_file(self.file)
        object.__setattr__(self, "path", path)
        object.__setattr__(self, "leg_map", leg_map(read_urdf(path), self.legs, path))


def resolve_file(name: str) -> str:
    """The absolute path of ``robot.file`` (``pybullet_data:`` resolved), checked to exist."""
    if name.startswith(PYBULLET_DATA):
        try:
            import pybullet_data
        except ImportError:
            raise RangeError("file", name, 'needs pybullet_data: pip install "morti-lab[pybullet]"'
                             ) from None
        path = os.path.join(pybullet_data.getDataPath(), name.removeprefix(PYBULLET_DATA))
    else:
        path = os.path.abspath(os.path.expanduser(name))
    if not os.path.isfile(path):
        raise RangeError("file", name, "no such file")
    if not path.endswith(".urdf"):
        raise RangeError("file", name, "must be a URDF file (.urdf)")
    return path


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray
    effort: float | None


@dataclass(frozen=True)
class Urdf:
    """The kinematic tree of a URDF file (joints by name, link names, each link's foot radius)."""

    path: str
    joints: dict[str, UrdfJoint]
    links: tuple[str, ...]
    sphere_radius: dict[str, float]
    """Radius of each link's first collision sphere (the feet)."""
    masses: dict[str, float]
    """Each link's mass (kg, its <inertial>; 0 without one)."""

    def joint_to(self, link: str) -> UrdfJoint | None:
        return next((j for j in self.joints.values() if j.child == link), None)

    def moving(self) -> list[str]:
        return [n for n, j in self.joints.items() if j.type in ("revolute", "continuous")]


@cache
def read_urdf(path: str) -> Urdf:
    """The joints and links of the URDF at ``path``; a file that is not URDF raises
    :class:`RangeError` on ``file``."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:
        raise RangeError("file", path, f"not readable as URDF: {error}") from None
    if root.tag != "robot":
        raise RangeError("file", path, "not a URDF file (no <robot> element)")
    joints = {}
    for element in root.findall("joint"):
        origin = element.find("origin")
        axis = element.find("axis")
        limit = element.find("limit")

        def numbers(node: Any, key: str, default: str) -> np.ndarray:
            text = node.get(key, default) if node is not None else default
            return np.array([float(v) for v in text.split()])

        effort = limit.get("effort") if limit is not None else None
        joints[element.get("name")] = UrdfJoint(
            name=element.get("name"), type=element.get("type"),
            parent=element.find("parent").get("link"), child=element.find("child").get("link"),
            xyz=numbers(origin, "xyz", "0 0 0"), rpy=numbers(origin, "rpy", "0 0 0"),
            axis=numbers(axis, "xyz", "1 0 0"), effort=float(effort) if effort else None)
    radius = {}
    for link in root.findall("link"):
        sphere = link.find("collision/geometry/sphere")
        if sphere is not None:
            radius[link.get("name")] = float(sphere.get("radius"))
    links = tuple(link.get("name") for link in root.findall("link"))
    masses = {link.get("name"): float(mass.get("value", 0.0)) if mass is not None else 0.0
              for link in root.findall("link") for mass in [link.find("inertial/mass")]}
    return Urdf(path, joints, links, radius, masses)


def leg_map(urdf: Urdf, legs: Any, path: str) -> tuple[LegJoints, ...]:
    """The legs in LEGS order from ``robot.legs`` (a mapping, or ``auto``), each name checked
    against the file with a "did you mean"."""
    if legs == "auto":
        legs = guess_legs(urdf, path)
    if not isinstance(legs, dict):
        raise RangeError("legs", legs, "must be auto or a mapping FL, FR, HL, HR -> "
                         "{abduction, hip, knee, foot}")
    found = []
    for leg in LEGS:
        entry = legs.get(leg)
        if not isinstance(entry, dict):
            raise RangeError(f"legs.{leg}", entry, "missing: {abduction, hip, knee, foot}")
        for key in entry:
            if key not in LEG_PARTS:
                raise RangeError(f"legs.{leg}.{key}", entry[key],
                                 f"unknown key{did_you_mean(key, LEG_PARTS)}; allowed: "
                                 f"{', '.join(LEG_PARTS)}")
        joints = urdf.moving()
        for part in ("abduction", "hip", "knee"):
            name = entry.get(part)
            if name is None and part == "abduction":
                continue
            if name not in joints:
                raise RangeError(f"legs.{leg}.{part}", name,
                                 f"no such moving joint in {os.path.basename(path)}"
                                 f"{did_you_mean(name, joints)}; it has {', '.join(joints)}")
        foot = entry.get("foot")
        if foot not in urdf.links:
            raise RangeError(f"legs.{leg}.foot", foot,
                             f"no such link in {os.path.basename(path)}"
                             f"{did_you_mean(foot, urdf.links)}")
        found.append(LegJoints(entry.get("abduction"), entry["hip"], entry["knee"], foot))
    return tuple(found)


def guess_legs(urdf: Urdf, path: str) -> dict[str, dict[str, str | None]]:
    """``legs: auto``: the Unitree patterns (``FL_hip/thigh/calf_joint`` or
    ``FL_hip/upper/lower_joint``, ``RL``/``RR`` the hind legs), the foot the link at the end of
    the knee's chain."""
    for pattern in AUTO_PATTERNS:
        legs = {}
        for leg, prefixes in FILE_LEGS.items():
            for prefix in prefixes:
                names = [p.format(leg=prefix) for p in pattern]
                if all(n in urdf.joints for n in names):
                    legs[leg] = {"abduction": names[0], "hip": names[1], "knee": names[2],
                                 "foot": chain_end(urdf, urdf.joints[names[2]].child)}
                    break
        if len(legs) == 4:
            return legs
    raise RangeError("legs", "auto", f"{os.path.basename(path)}'s joint names follow no known "
                     "pattern (FL_hip/thigh/calf_joint or FL_hip/upper/lower_joint): give "
                     "robot.legs.<FL|FR|HL|HR>.abduction|hip|knee|foot")


def chain_end(urdf: Urdf, link: str) -> str:
    """The last link below ``link`` through fixed joints (a toe), or ``link`` itself."""
    while True:
        child = next((j.child for j in urdf.joints.values()
                      if j.parent == link and j.type == "fixed"), None)
        if child is None:
            return link
        link = child


def rotation(rpy: np.ndarray) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw as a matrix."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), \
        math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


@dataclass(frozen=True)
class LegGeometry:
    """One leg at the file's zero angles, in the body frame: the hip and knee axes' points and
    directions, and the foot's centre."""

    hip: np.ndarray
    hip_axis: np.ndarray
    knee: np.ndarray
    knee_axis: np.ndarray
    foot: np.ndarray

    def foot_at(self, hip: float, knee: float) -> np.ndarray:
        """The foot's centre for file angles ``hip`` and ``knee`` (rad)."""
        shank = axis_rotation(self.knee_axis, knee) @ (self.foot - self.knee)
        return self.hip + axis_rotation(self.hip_axis, hip) @ (self.knee - self.hip + shank)


def leg_geometry(urdf: Urdf, leg: LegJoints) -> LegGeometry:
    """The leg's points from the chain of joints between the body and its foot."""
    chain = []
    link = leg.foot
    while (joint := urdf.joint_to(link)) is not None:
        chain.append(joint)
        link = joint.parent
    chain.reverse()
    frame, place = np.eye(3), np.zeros(3)
    points: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for joint in chain:
        place = place + frame @ joint.xyz
        frame = frame @ rotation(joint.rpy)
        points[joint.name] = (place.copy(), frame @ joint.axis)
    if leg.hip not in points or leg.knee not in points:
        raise RangeError("legs", leg.foot, "the foot must lie below its hip and knee joints")
    hip, knee = points[leg.hip], points[leg.knee]
    return LegGeometry(hip=hip[0], hip_axis=hip[1], knee=knee[0], knee_axis=knee[1], foot=place)


@dataclass(frozen=True)
class FileRobotModel:
    """A file robot as the backends build it: the options, the file's legs in LEGS order with
    their signs and standing angles (file convention, rad), and the sizes the rules use."""

    options: FileRobotOptions
    urdf: Urdf
    legs_map: tuple[LegJoints, ...]
    hip_sign: np.ndarray
    knee_sign: np.ndarray
    hip_pose: np.ndarray
    knee_pose: np.ndarray
    abduction_pose: float
    foot_radius: np.ndarray
    standing_height: float
    """m: the body frame's height above the floor at the standing pose, feet on the floor."""
    leg_length: float
    """m: hip to knee plus knee to foot (the mean over the legs)."""
    hip_max_torque: float
    knee_max_torque: float
    foot: FootConfig
    world: World = FLAT

    @property
    def legs(self) -> tuple[str, ...]:
        return LEGS

    @property
    def name(self) -> str:
        return os.path.splitext(os.path.basename(self.urdf.path))[0]

    @property
    def fall_height(self) -> float:
        given = self.options.reference.fall_height_m
        return 0.5 * self.standing_height if given is None else given

    def initial_pose(self, seed: int) -> tuple[np.ndarray, np.ndarray, float]:
        """The CPG-convention hip angles (4,) and knee angles (4,) at reset (the standing pose,
        hips perturbed by ``initial.perturbation``) and the body height that puts the feet
        ``initial.drop`` above the floor."""
        initial = self.options.initial
        hips = np.zeros(4)
        if initial.perturbation > 0:
            rng = np.random.default_rng(seed)
            hips += rng.normal(0.0, math.radians(initial.perturbation), 4)
        return hips, np.zeros(4), self.standing_height + initial.drop

    def file_angles(self, hip: np.ndarray, knee: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """File-convention angles of CPG-convention ``hip`` and ``knee`` angles."""
        return self.hip_pose + self.hip_sign * hip, self.knee_pose + self.knee_sign * knee

    def _masses(self) -> dict[str, float]:
        """Total, per leg (every link below its first joint) and the rest (the body)."""
        urdf = self.urdf
        legs = {}
        for leg, joints in zip(LEGS, self.legs_map, strict=True):
            first = joints.abduction or joints.hip
            legs[leg] = round(sum(urdf.masses[link] for link in _leg_links(urdf, first)), 4)
        total = sum(urdf.masses.values())
        return {"total": round(total, 4), "body": round(total - sum(legs.values()), 4), **legs}

    def description(self) -> dict[str, Any]:
        """What ``task=robot`` prints: the map, signs, pose, masses and sizes."""
        return {
            "file": self.urdf.path,
            "mount": self.options.mount,
            "legs": {leg: vars(joints) for leg, joints in zip(LEGS, self.legs_map, strict=True)},
            "signs": {"hip": self.hip_sign.tolist(), "knee": self.knee_sign.tolist()},
            "standing_pose_rad": {"hip": self.hip_pose.round(4).tolist(),
                                  "knee": self.knee_pose.round(4).tolist(),
                                  "abduction": round(self.abduction_pose, 4)},
            "mass_kg": self._masses(),
            "standing_height_m": round(self.standing_height, 4),
            "fall_height_m": round(self.fall_height, 4),
            "leg_length_m": round(self.leg_length, 4),
            "max_torque_nm": {"hip": self.hip_max_torque, "knee": self.knee_max_torque},
        }


def _leg_links(urdf: Urdf, first_joint: str) -> list[str]:
    """The links below ``first_joint`` (its child and every link beneath)."""
    found, todo = [], [urdf.joints[first_joint].child]
    while todo:
        link = todo.pop()
        found.append(link)
        todo += [j.child for j in urdf.joints.values() if j.parent == link]
    return found


def _sign(given: int | None, axis: np.ndarray) -> float:
    """A joint's sign: given, or from its axis's y component (about +y turns a downward leg's
    foot backward: -1)."""
    if given is not None:
        return float(given)
    if abs(axis[1]) < 0.5:
        raise RangeError("signs", axis.tolist(), "the joint does not turn about y: give "
                         "robot.signs.hip and robot.signs.knee")
    return -1.0 if axis[1] > 0 else 1.0


def _hip_pose(geometry: LegGeometry, knee: float) -> float:
    """The file hip angle that puts the foot straight below the hip joint (bisection)."""
    def offset(angle: float) -> float:
        return float(geometry.foot_at(angle, knee)[0] - geometry.hip[0])

    low, high = -math.pi / 2, math.pi / 2
    if offset(low) * offset(high) > 0:
        raise RangeError("stand.knee_flexion_deg", knee, "no hip angle puts the foot below the hip")
    for _ in range(60):
        middle = 0.5 * (low + high)
        if offset(low) * offset(middle) <= 0:
            high = middle
        else:
            low = middle
    return 0.5 * (low + high)


def build_file_robot(options: FileRobotOptions) -> FileRobotModel:
    """The :class:`FileRobotModel` of validated options: signs, the standing pose, the sizes."""
    urdf = read_urdf(options.path)
    hip_sign, knee_sign, hip_pose, knee_pose, heights, lengths, radii = [], [], [], [], [], [], []
    flexion = math.radians(options.stand.knee_flexion_deg)
    for leg in options.leg_map:
        geometry = leg_geometry(urdf, leg)
        hs = _sign(options.signs.hip, geometry.hip_axis)
        ks = _sign(options.signs.knee, geometry.knee_axis)
        knee = ks * flexion
        hip = _hip_pose(geometry, knee)
        radius = urdf.sphere_radius.get(leg.foot, 0.01)
        hip_sign.append(hs)
        knee_sign.append(ks)
        hip_pose.append(hip)
        knee_pose.append(knee)
        heights.append(-geometry.foot_at(hip, knee)[2] + radius)
        lengths.append(float(np.linalg.norm(geometry.knee - geometry.hip)
                             + np.linalg.norm(geometry.foot - geometry.knee)))
        radii.append(radius)
    joints = urdf.joints
    motors = options.motors
    hip_effort = motors.hip_max_torque or joints[options.leg_map[0].hip].effort
    knee_effort = motors.knee_max_torque or joints[options.leg_map[0].knee].effort
    if hip_effort is None or knee_effort is None:
        raise RangeError("motors.hip_max_torque", None,
                         "the file gives no effort limit: set robot.motors.hip_max_torque and "
                         "knee_max_torque")
    return FileRobotModel(
        options=options, urdf=urdf, legs_map=options.leg_map, hip_sign=np.array(hip_sign),
        knee_sign=np.array(knee_sign), hip_pose=np.array(hip_pose),
        knee_pose=np.array(knee_pose), abduction_pose=math.radians(options.stand.abduction_deg),
        foot_radius=np.array(radii), standing_height=float(max(heights)),
        leg_length=float(np.mean(lengths)), hip_max_torque=float(hip_effort),
        knee_max_torque=float(knee_effort), foot=options.contact.foot_config(min(radii)))


SHIPPED = ("urdf", "a1", "mini_cheetah")
"""The file robots conf/robot/ ships (``urdf`` is the base of one's own)."""
for _name in SHIPPED:
    registry.register("robot", _name, build_file_robot, schema=FileRobotOptions)
