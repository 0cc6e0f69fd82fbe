"""A file robot as a MuJoCo model: its URDF compiled through ``MjSpec`` (the legs reordered to
FL, FR, HL, HR), then the mount, the motors, the foot sensors and the floor added.

The model's joint angles follow the project's conventions: each hip and knee hinge is turned to
its sign (the axis flipped where the sign is -1) and referenced at the standing pose (``ref``),
so ``qpos`` holds the CPG's angles and the backend reads them as Morti's, in place. Names the
backend relies on: body joints ``rail_x``, ``rail_z``, ``pitch`` (and for ``mount: free``
``lateral``, ``roll``, ``yaw``, in that order, after them), actuators ``<leg>_hip_motor``,
``<leg>_knee_motor`` (control: joint torque in N m) then ``<leg>_abduction_servo``, touch
sensors ``<leg>_foot_touch``.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from typing import Any

from morti_lab import LEGS
from morti_lab.config import ConfigError
from morti_lab.robots.from_file import FileRobotModel
from morti_lab.robots.mjcf import CONTACT_SOLIMP, LIMIT_SOLREF, PhysicsSettings

BODY_JOINTS = {
    "rail": (("rail_x", "slide", (1, 0, 0)), ("rail_z", "slide", (0, 0, 1)),
             ("pitch", "hinge", (0, -1, 0))),
}
BODY_JOINTS["free"] = (*BODY_JOINTS["rail"], ("lateral", "slide", (0, 1, 0)),
                       ("roll", "hinge", (1, 0, 0)), ("yaw", "hinge", (0, 0, 1)))
"""The body's joints per mount, in qpos order: x, z and pitch first (the compiled loop reads
them there); free adds y, roll and yaw (Euler angles applied pitch, roll, yaw)."""
FOOT_SITE_SCALE = 1.5
"""The touch site's radius over the foot sphere's: the site must contain the contact points."""


def ordered_urdf(robot: FileRobotModel) -> str:
    """The URDF text with its joints in leg order (the body's fixed joints first, then each leg
    FL, FR, HL, HR from abduction to foot), so that MuJoCo lays the legs out in that order;
    with ``collision: feet`` every collision element but the feet's removed."""
    root = ET.parse(robot.urdf.path).getroot()
    joints = [j for j in root if j.tag == "joint"]
    leg_of = {}
    for index, leg in enumerate(robot.legs_map):
        link = leg.foot
        while (joint := robot.urdf.joint_to(link)) is not None:
            leg_of[joint.name] = index
            link = joint.parent
    for joint in joints:
        root.remove(joint)
    joints.sort(key=lambda j: leg_of.get(j.get("name"), -1))
    root.extend(joints)
    if robot.options.collision == "feet":
        feet = {leg.foot for leg in robot.legs_map}
        for link in root.findall("link"):
            if link.get("name") not in feet:
                for collision in link.findall("collision"):
                    link.remove(collision)
    # The URDF's visual meshes, for the video: MuJoCo reads this while parsing (not from the
    # spec after it); the visuals (group 1) neither collide nor add mass (inertia from group 0).
    extension = root.find("mujoco")
    if extension is None:
        extension = ET.SubElement(root, "mujoco")
    compiler = extension.find("compiler")
    if compiler is None:
        compiler = ET.SubElement(extension, "compiler")
    compiler.set("discardvisual", "false")
    compiler.set("inertiagrouprange", "0 0")
    return ET.tostring(root, encoding="unicode")


def file_spec(robot: FileRobotModel, physics: PhysicsSettings) -> Any:
    """The ``MjSpec`` of ``robot`` on its mount, on a flat floor; compiling it is the caller's."""
    import mujoco

    if not robot.world.flat:
        raise ConfigError("perturbations", "terrain",
                          f"robot={robot.name}: only a flat floor is built for file robots")
    spec = mujoco.MjSpec.from_string(ordered_urdf(robot))
    spec.meshdir = os.path.dirname(robot.urdf.path)
    spec.modelname = robot.name
    compiler = spec.compiler
    compiler.fusestatic = False
    for repair in robot.options.repair:
        if repair == "balanceinertia":
            compiler.balanceinertia = True
        elif repair == "boundmass":
            compiler.boundmass = 1e-3
        elif repair == "boundinertia":
            compiler.boundinertia = 1e-6
    _options(spec, physics)
    trunk = spec.worldbody.first_body()
    rig = robot.options.rig
    for name, kind, axis in BODY_JOINTS[robot.options.mount]:
        joint = trunk.add_joint(name=name, axis=list(axis), type=(
            mujoco.mjtJoint.mjJNT_SLIDE if kind == "slide" else mujoco.mjtJoint.mjJNT_HINGE))
        if name == "rail_x" and rig.rail_friction_n > 0:
            joint.frictionloss = rig.rail_friction_n
    motors = robot.options.motors
    damping = motors.damping + rig.joint_viscous_nms
    for leg, joints in enumerate(robot.legs_map):
        for name, sign, pose in ((joints.hip, robot.hip_sign[leg], robot.hip_pose[leg]),
                                 (joints.knee, robot.knee_sign[leg], robot.knee_pose[leg])):
            joint = spec.joint(name)
            joint.axis = [sign * a for a in joint.axis]
            joint.ref = -sign * pose
            limited = joint.limited != mujoco.mjtLimited.mjLIMITED_FALSE
            if limited and joint.range[1] > joint.range[0]:
                low, high = sorted(sign * (r - pose) for r in joint.range)
                joint.range = [low, high]
            joint.damping, joint.armature = [damping, 0.0, 0.0], motors.armature
            if rig.joint_coulomb_nm > 0:
                joint.frictionloss = rig.joint_coulomb_nm
            joint.solref_limit = list(LIMIT_SOLREF)
        if joints.abduction is not None:
            joint = spec.joint(joints.abduction)
            joint.damping, joint.armature = [motors.damping, 0.0, 0.0], motors.armature
    for part, limit in (("hip", robot.hip_max_torque), ("knee", robot.knee_max_torque)):
        for leg, joints in zip(LEGS, robot.legs_map, strict=True):
            actuator = spec.add_actuator(name=f"{leg}_{part}_motor", target=getattr(joints, part),
                                         trntype=mujoco.mjtTrn.mjTRN_JOINT)
            actuator.set_to_motor()
            actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            actuator.ctrlrange = [-limit, limit]
    for leg, joints in zip(LEGS, robot.legs_map, strict=True):
        if joints.abduction is not None:
            servo = spec.add_actuator(name=f"{leg}_abduction_servo", target=joints.abduction,
                                      trntype=mujoco.mjtTrn.mjTRN_JOINT)
            servo.set_to_position(kp=motors.abduction_kp, kv=motors.abduction_kd)
    friction = robot.foot.friction
    for leg, joints in enumerate(robot.legs_map):
        foot = spec.body(joints.foot)
        foot.add_site(name=f"{LEGS[leg]}_foot_site", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                      size=[robot.foot_radius[leg] * FOOT_SITE_SCALE, 0, 0])
        spec.add_sensor(name=f"{LEGS[leg]}_foot_touch", type=mujoco.mjtSensor.mjSENS_TOUCH,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{LEGS[leg]}_foot_site")
    for geom in spec.geoms:
        geom.solref = list(physics.contact_solref)
        geom.solimp = [*CONTACT_SOLIMP, 0.5, 2.0]
        geom.friction = [friction, 0.005, 0.0001]
        geom.condim = 3
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1],
                            friction=[friction, 0.005, 0.0001],
                            solref=list(physics.contact_solref), solimp=[*CONTACT_SOLIMP, 0.5, 2.0])
    if rig.soft_feet:
        _soften_feet(spec, robot)
    return spec


def _soften_feet(spec: Any, robot: FileRobotModel) -> None:
    """The feet's geoms take precedence over the floor's in a contact (``priority``), so that
    the solref the backend gives them for ``rig.foot_stiffness_n_per_m`` is the contact's
    (:meth:`morti_lab.backends.mujoco.MujocoBackend.soften_feet`)."""
    for joints in robot.legs_map:
        for geom in spec.body(joints.foot).geoms:
            geom.priority = 1


def _options(spec: Any, physics: PhysicsSettings) -> None:
    import mujoco

    option = spec.option
    option.timestep = physics.timestep
    option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{physics.integrator.upper()}")
    option.solver = getattr(mujoco.mjtSolver, f"mjSOL_{physics.solver.upper()}")
    option.iterations = physics.iterations
    option.ls_iterations = physics.ls_iterations
    option.cone = getattr(mujoco.mjtCone, f"mjCONE_{physics.cone.upper()}")
    option.gravity = [0.0, 0.0, -9.81]
    option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ISLAND)


def compile_spec(spec: Any, robot: FileRobotModel) -> Any:
    """``spec.compile()``, a compiler error as one line naming the file, the element and the
    repair that fixes it."""
    try:
        return spec.compile()
    except ValueError as error:
        text = " ".join(str(error).split())
        hint = next((f"; robot.repair=[{repair}] fixes it" for repair, words in (
            ("balanceinertia", "balanceinertia"), ("boundmass", "mass and inertia"))
            if words in text), "")
        raise ConfigError("robot.file", robot.urdf.path, f"MuJoCo cannot compile it: {text}"
                          f"{hint}") from None
