"""A file robot as a PyBullet URDF: the file's links and joints on its mount, a chain of massless
links from a fixed ``mount_world`` to the trunk through the body joints of
:data:`morti_lab.robots.file_mjcf.BODY_JOINTS` (``rail_x``, ``rail_z``, ``pitch``, and for
``mount: free`` ``lateral``, ``roll``, ``yaw``: MuJoCo's joints, in MuJoCo's order). No visuals
and no mesh colliders: ``collision: file`` keeps the file's primitives, ``collision: feet`` the
feet's alone (a sphere of the foot's radius where a foot has none). MuJoCo's inertia repairs of
``robot.repair`` are applied as its compiler does. The file's joint angles stay as they are: the
backend turns them into the CPG's (:mod:`morti_lab.backends.pybullet_file`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from morti_lab.config import ConfigError
from morti_lab.robots.file_mjcf import BODY_JOINTS
from morti_lab.robots.from_file import FileRobotModel, rotation
from morti_lab.robots.urdf import FREE_LIMIT, ROTOR_SUFFIX, VIRTUAL_INERTIA, VIRTUAL_MASS

MIN_MASS = 1e-3
"""kg: ``repair: boundmass`` (MuJoCo's ``boundmass`` as file_mjcf sets it)."""
MIN_INERTIA = 1e-6
"""kg m^2: ``repair: boundinertia``."""
TRIANGLE_TOLERANCE = 1e-6
"""Relative slack of the triangle inequality of principal moments (rounding in the file)."""
MOUNT_PREFIX = "mount_"
"""The massless links of the mount: ``mount_world`` (fixed), then one after each body joint
but the last (whose child is the file's trunk)."""


def leg_joint_names(robot: FileRobotModel) -> list[str]:
    """The file's motor joints the backend drives: hips, knees, then abductions (if any), each
    in LEGS order."""
    names = [leg.hip for leg in robot.legs_map] + [leg.knee for leg in robot.legs_map]
    return names + [leg.abduction for leg in robot.legs_map if leg.abduction is not None]


def bullet_urdf(robot: FileRobotModel, fold_armature: bool = False) -> str:
    """The URDF string of ``robot`` on its mount (no floor: the backend's). With
    ``fold_armature``, each motor joint's armature adds to its child link's inertia about the
    joint axis (else the backend's rotors of :func:`rotors_urdf` carry it)."""
    root = ET.parse(robot.urdf.path).getroot()
    links = {link.get("name"): link for link in root.findall("link")}
    children = {joint.find("child").get("link") for joint in root.findall("joint")}
    trunks = [name for name in links if name not in children]
    if len(trunks) != 1:
        raise ConfigError("robot.file", robot.urdf.path,
                          f"needs one root link, has {len(trunks)}: {', '.join(trunks)}")
    body_joints = BODY_JOINTS[robot.options.mount]
    file_joints = {joint.get("name") for joint in root.findall("joint")}
    taken = sorted(({name for name, _, _ in body_joints} & file_joints)
                   | {name for name in links if name.startswith(MOUNT_PREFIX)})
    if taken:
        raise ConfigError("robot.file", robot.urdf.path,
                          f"its names {', '.join(taken)} clash with the mount's joints and links")
    _keep_colliders(robot, links)
    _repair_inertias(robot, links)
    if fold_armature:
        _fold_armature(robot, root, links)
    chain = [f"{MOUNT_PREFIX}world", *(f"{MOUNT_PREFIX}{n}" for n, _, _ in body_joints[:-1]),
             trunks[0]]
    for name in chain[:-1]:
        root.append(_virtual_link(name))
    for (name, kind, axis), parent, child in zip(body_joints, chain[:-1], chain[1:], strict=True):
        root.append(_body_joint(name, kind, axis, parent, child))
    return ET.tostring(root, encoding="unicode")


def rotors_urdf(robot: FileRobotModel) -> str:
    """The armature rotors of the motor joints (hips, knees, abductions), a body of their own as
    Morti's (:func:`morti_lab.robots.urdf.rotors_urdf`): on a fixed ``world`` link, a revolute
    rotor ``<joint>_rotor`` per joint with the armature as its inertia, that the backend gears
    1:1 to the joint."""
    inertia = max(robot.options.motors.armature, VIRTUAL_INERTIA)
    root = ET.Element("robot", name=f"{robot.name}_rotors")
    root.append(ET.Element("link", name="world"))
    for joint in leg_joint_names(robot):
        name = f"{joint}{ROTOR_SUFFIX}"
        root.append(_link(name, VIRTUAL_MASS, np.eye(3) * inertia))
        root.append(_body_joint(name, "hinge", (0, 1, 0), "world", name))
    return ET.tostring(root, encoding="unicode")


def _keep_colliders(robot: FileRobotModel, links: dict[str, ET.Element]) -> None:
    """No visuals and no mesh colliders; with ``collision: feet`` only the feet's colliders,
    a sphere of the foot's radius at the foot link's origin where the file gives it none."""
    feet = {leg.foot: radius for leg, radius in zip(robot.legs_map, robot.foot_radius,
                                                    strict=True)}
    only_feet = robot.options.collision == "feet"
    for name, link in links.items():
        for element in link.findall("visual"):
            link.remove(element)
        for element in link.findall("collision"):
            if (only_feet and name not in feet) or element.find("geometry/mesh") is not None:
                link.remove(element)
        if name in feet and link.find("collision") is None:
            collision = ET.SubElement(link, "collision")
            geometry = ET.SubElement(collision, "geometry")
            ET.SubElement(geometry, "sphere", radius=f"{feet[name]:.9g}")


def _repair_inertias(robot: FileRobotModel, links: dict[str, ET.Element]) -> None:
    """MuJoCo's compiler repairs of ``robot.repair``, applied as it does (Bullet zeroes an
    inertia that breaks the triangle inequality): ``boundmass`` (at least 1e-3 kg),
    ``boundinertia`` (principal moments at least 1e-6 kg m^2), ``balanceinertia`` (principal
    moments that break the inequality replaced by their mean). Without the repair, such an
    inertia is an error naming it."""
    repairs = set(robot.options.repair)
    for name, link in links.items():
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass, element = inertial.find("mass"), inertial.find("inertia")
        if "boundmass" in repairs and mass is not None and float(mass.get("value")) < MIN_MASS:
            mass.set("value", f"{MIN_MASS:g}")
        if element is None:
            continue
        found, frame = np.linalg.eigh(_tensor(element))
        moments = found
        if "boundinertia" in repairs:
            moments = np.maximum(moments, MIN_INERTIA)
        if moments[0] + moments[1] < moments[2] * (1.0 - TRIANGLE_TOLERANCE):
            if "balanceinertia" not in repairs:
                raise ConfigError("robot.file", robot.urdf.path,
                                  f"link {name}'s inertia breaks the triangle inequality "
                                  f"(principal moments {np.round(moments, 9).tolist()}); "
                                  "robot.repair=[balanceinertia] fixes it")
            moments = np.full(3, moments.mean())
        if not np.array_equal(found, moments):
            repaired = frame @ np.diag(moments) @ frame.T
            for key, (i, j) in _INERTIA_KEYS.items():
                element.set(key, f"{repaired[i, j]:.12g}")


def _fold_armature(robot: FileRobotModel, root: ET.Element, links: dict[str, ET.Element]) -> None:
    """``armature: link``: armature·a·aᵀ added to the inertia of each motor joint's child link,
    a the joint axis (in the child's frame) turned into the inertial frame."""
    armature = robot.options.motors.armature
    if armature <= 0:
        return
    for name in leg_joint_names(robot):
        parsed = robot.urdf.joints[name]
        link = links[parsed.child]
        inertial = link.find("inertial")
        if inertial is None:
            raise ConfigError("robot.file", robot.urdf.path,
                              f"link {parsed.child} (below joint {name}) has no <inertial>: "
                              "backend.armature=link cannot fold the armature in")
        origin = inertial.find("origin")
        rpy = np.array([float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None
                                           else "0 0 0").split()])
        axis = rotation(rpy).T @ (parsed.axis / np.linalg.norm(parsed.axis))
        element = inertial.find("inertia")
        tensor = _tensor(element) + armature * np.outer(axis, axis)
        for key, (i, j) in _INERTIA_KEYS.items():
            element.set(key, f"{tensor[i, j]:.12g}")


_INERTIA_KEYS = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2),
                 "izz": (2, 2)}


def _tensor(element: ET.Element) -> np.ndarray:
    tensor = np.zeros((3, 3))
    for key, (i, j) in _INERTIA_KEYS.items():
        tensor[i, j] = tensor[j, i] = float(element.get(key, "0"))
    return tensor


def _virtual_link(name: str) -> ET.Element:
    return _link(name, VIRTUAL_MASS, np.eye(3) * VIRTUAL_INERTIA)


def _link(name: str, mass: float, inertia: np.ndarray) -> ET.Element:
    link = ET.Element("link", name=name)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{mass:.9g}")
    ET.SubElement(inertial, "inertia", **{key: f"{inertia[i, j]:.9g}"
                                          for key, (i, j) in _INERTIA_KEYS.items()})
    return link


def _body_joint(name: str, kind: str, axis: tuple[int, int, int], parent: str,
                child: str) -> ET.Element:
    """A joint without limits (URDF wants one: lower above upper, which Bullet ignores)."""
    joint = ET.Element("joint", name=name,
                       type="prismatic" if kind == "slide" else "revolute")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(joint, "axis", xyz=" ".join(str(a) for a in axis))
    ET.SubElement(joint, "limit", lower=f"{FREE_LIMIT:g}", upper=f"{-FREE_LIMIT:g}",
                  effort="1000", velocity="1000")
    ET.SubElement(joint, "dynamics", damping="0", friction="0")
    return joint
