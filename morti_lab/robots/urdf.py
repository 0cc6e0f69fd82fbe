"""The URDF of Morti on its sagittal rail, generated from the same :class:`RobotModel` as the MJCF.

Links ``world`` (fixed), ``rail_x_carriage``, ``rail_z_carriage``, ``torso``, ``<leg>_femur``,
``<leg>_shank``, ``<leg>_foot``; joints ``rail_x``, ``rail_z``, ``pitch``, ``<leg>_hip``,
``<leg>_knee``, ``<leg>_ankle`` with the MJCF's axes, so angles follow the project's conventions.
URDF has no springs, no tendons and no armature: the PyBullet backend applies the springs as
joint torques; each motor's armature is a virtual rotor, link ``<leg>_<joint>_rotor`` of a
second, fixed body (:func:`rotors_urdf`) with the armature as its inertia, that the backend
gears 1:1 to the joint.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from morti_lab.robots.mjcf import ANKLE_AXIS, HIP_AXIS, KNEE_AXIS, PITCH_AXIS
from morti_lab.robots.morti import RobotModel, Segment

VIRTUAL_MASS = 1e-6
"""kg of the links that stand in for massless parts: the two rail carriages (MuJoCo's torso has
three joints, a URDF link one) and the armature rotors."""
ROTOR_SUFFIX = "_rotor"
"""A rotor's link and joint are named after the motor's joint: ``<leg>_<joint>_rotor``."""
VIRTUAL_INERTIA = 1e-9
MIN_INERTIA = 1e-7
"""kg m^2: the MJCF's floor for a segment's inertia and its value about the segment's axis."""
FREE_LIMIT = 1e3
"""Bound (m or rad) for unlimited joints: URDF requires a limit, Bullet ignores lower > upper."""


def morti_urdf(robot: RobotModel, rotors: bool = True) -> str:
    """The URDF string of Morti on the rail (the floor is the backend's). With ``rotors``, the
    links leave out the armature, which the rotors of :func:`rotors_urdf` carry. Without, each
    armature adds to the pitch inertia of the joint's child link (cheaper, but it then also
    turns with the parent link and couples the joints)."""
    body = robot.options.body
    parts = [
        '<?xml version="1.0"?>',
        '<robot name="morti">',
        '  <link name="world"/>',
        _link("rail_x_carriage", VIRTUAL_MASS, (0.0, 0.0, 0.0),
              (VIRTUAL_INERTIA,) * 3),
        _link("rail_z_carriage", VIRTUAL_MASS + robot.options.rig.carriage_mass_kg,
              (0.0, 0.0, 0.0), (VIRTUAL_INERTIA,) * 3),
        _link("torso", body.mass, (0.0, 0.0, 0.0),
              (_body_roll_inertia(robot), body.pitch_inertia, body.pitch_inertia),
              collision=_box((body.length + 0.04, body.width, body.thickness),
                             (0.0, 0.0, body.hip_height))),
        _joint("rail_x", "prismatic", "world", "rail_x_carriage", "1 0 0", (0.0, 0.0, 0.0)),
        _joint("rail_z", "prismatic", "rail_x_carriage", "rail_z_carriage", "0 0 1",
               (0.0, 0.0, 0.0)),
        _joint("pitch", "revolute", "rail_z_carriage", "torso", PITCH_AXIS, (0.0, 0.0, 0.0)),
    ]
    for index in range(4):
        parts.extend(_leg(robot, index, rotors))
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


def _leg(robot: RobotModel, index: int, rotors: bool) -> list[str]:
    leg = robot.legs[index]
    femur, shank, foot = robot.segments
    options = robot.options
    motors = options.motors
    knee_max = math.radians(options.leg.knee_max)
    ankle_max = math.radians(options.leg.ankle_max)
    dome = _sphere(options.foot.dome_radius, _point(foot, foot.length))
    hip = tuple(robot.hip_positions[index])
    knee = _point(femur, femur.length)
    folded = (0.0, 0.0) if rotors else (motors.hip_armature, motors.knee_armature)
    parts = [
        _segment_link(leg, femur, folded[0]),
        _segment_link(leg, shank, folded[1]),
        _segment_link(leg, foot, 0.0, collision=dome),
        _joint(f"{leg}_hip", "revolute", "torso", f"{leg}_femur", HIP_AXIS, hip),
        _joint(f"{leg}_knee", "revolute", f"{leg}_femur", f"{leg}_shank", KNEE_AXIS, knee,
               limits=(0.0, knee_max)),
        _joint(f"{leg}_ankle", "revolute", f"{leg}_shank", f"{leg}_foot", ANKLE_AXIS,
               _point(shank, shank.length), limits=(-ankle_max, ankle_max)),
    ]
    return parts


def rotors_urdf(robot: RobotModel) -> str:
    """The URDF string of the armature rotors: on a fixed ``world`` link, a revolute rotor per
    motor, ``<leg>_hip_rotor`` and ``<leg>_knee_rotor``, with the motor's armature as its
    inertia. Geared 1:1 to its joint, a rotor stores ½·armature·q̇² and couples to nothing
    else: MuJoCo's armature. A body of their own keeps them out of the robot's tree, whose
    every constraint row would otherwise span their freedoms too."""
    motors = robot.options.motors
    parts = ['<?xml version="1.0"?>', '<robot name="morti_rotors">', '  <link name="world"/>']
    for leg in robot.legs:
        for joint, armature, axis in (("hip", motors.hip_armature, HIP_AXIS),
                                      ("knee", motors.knee_armature, KNEE_AXIS)):
            name = f"{leg}_{joint}{ROTOR_SUFFIX}"
            parts += [_rotor_link(name, max(armature, VIRTUAL_INERTIA)),
                      _joint(name, "revolute", "world", name, axis, (0.0, 0.0, 0.0))]
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


def _segment_link(leg: str, segment: Segment, armature: float, collision: str = "") -> str:
    """A leg segment as a rod (the MJCF's inertia, plus a folded ``armature``); roll takes the
    pitch value, as Bullet wants principal moments that satisfy the triangle inequality, and
    the rail fixes roll."""
    inertia = max(segment.inertia, MIN_INERTIA) + armature
    return _link(f"{leg}_{segment.name}", segment.mass, _point(segment, segment.length / 2),
                 (inertia, inertia, MIN_INERTIA), collision=collision)


def _rotor_link(name: str, inertia: float) -> str:
    return _link(name, VIRTUAL_MASS, (0.0, 0.0, 0.0), (inertia,) * 3)


def _link(name: str, mass: float, com: tuple[float, float, float],
          inertia: tuple[float, float, float], collision: str = "") -> str:
    ixx, iyy, izz = inertia
    return (
        f'  <link name="{name}">\n'
        f'    <inertial>\n'
        f'      <origin xyz="{_join(com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{mass:.9g}"/>\n'
        f'      <inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0"'
        f' izz="{izz:.9g}"/>\n'
        f'    </inertial>\n'
        f'{collision}'
        f'  </link>'
    )


def _joint(name: str, kind: str, parent: str, child: str, axis: str,
           origin: Iterable[float], limits: tuple[float, float] | None = None) -> str:
    lower, upper = limits if limits is not None else (FREE_LIMIT, -FREE_LIMIT)
    return (
        f'  <joint name="{name}" type="{kind}">\n'
        f'    <parent link="{parent}"/>\n'
        f'    <child link="{child}"/>\n'
        f'    <origin xyz="{_join(origin)}" rpy="0 0 0"/>\n'
        f'    <axis xyz="{axis}"/>\n'
        f'    <limit lower="{lower:.9g}" upper="{upper:.9g}" effort="1000" velocity="1000"/>\n'
        f'    <dynamics damping="0" friction="0"/>\n'
        f'  </joint>'
    )


def _box(size: tuple[float, float, float], origin: tuple[float, float, float]) -> str:
    return _collision(f'<box size="{_join(size)}"/>', origin)


def _sphere(radius: float, origin: tuple[float, float, float]) -> str:
    return _collision(f'<sphere radius="{radius:.9g}"/>', origin)


def _collision(geometry: str, origin: tuple[float, float, float]) -> str:
    return (
        f'    <collision>\n'
        f'      <origin xyz="{_join(origin)}" rpy="0 0 0"/>\n'
        f'      <geometry>{geometry}</geometry>\n'
        f'    </collision>\n'
    )


def _point(segment: Segment, distance: float) -> tuple[float, float, float]:
    dx, dz = segment.direction
    return (distance * dx, 0.0, distance * dz)


def _body_roll_inertia(robot: RobotModel) -> float:
    body = robot.options.body
    return body.mass * (body.width**2 + body.thickness**2) / 12.0


def _join(values: Iterable[float]) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)
