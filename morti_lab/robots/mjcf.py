"""The MJCF (MuJoCo XML) of Morti on its sagittal rail, generated from a :class:`RobotModel`.

Names the backend relies on: joints ``rail_x``, ``rail_z``, ``pitch`` and ``<leg>_hip``,
``<leg>_knee``, ``<leg>_ankle``; actuators ``<leg>_hip_motor``, ``<leg>_knee_motor`` (control =
motor current in A); touch sensors ``<leg>_foot_touch``; tendons ``<leg>_biarticular``.
Collisions are explicit ``<pair>`` elements, :func:`colliders` against ``floor`` (no broadphase);
the robot is one kinematic tree, so constraint islands are off. The floor wears a checker
material (:data:`FLOOR_MATERIAL`, 0.1 m squares, a line every 0.2 m) and the scene a sky
gradient, both visual only: the video reads motion against them, the physics never sees them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from morti_lab.robots.morti import RobotModel, Segment

# Hinge axes that make the model's angles follow the project's conventions (module docstring of
# morti_lab.robots.morti). A MuJoCo hinge about +y turns a downward segment backward.
HIP_AXIS = "0 -1 0"
KNEE_AXIS = "0 1 0"
ANKLE_AXIS = "0 -1 0"
PITCH_AXIS = "0 -1 0"

FLOOR_BITS = 'contype="0" conaffinity="0"'  # collisions come from the <contact> pairs only
COLLIDER_BITS = 'contype="0" conaffinity="0"'
VISUAL_BITS = 'contype="0" conaffinity="0" group="1"'
FLOOR_MATERIAL = "floor_checker"
"""The floor's material (a checker texture); pieces with their own friction wear
:data:`PATCH_MATERIAL`, the same checker tinted blue."""
PATCH_MATERIAL = "floor_patch"
VISUAL_ASSETS = f"""  <asset>
    <texture name="floor_checker" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.80 0.80 0.78" rgb2="0.62 0.62 0.60" mark="edge" markrgb="0.30 0.30 0.30"/>
    <material name="{FLOOR_MATERIAL}" texture="floor_checker" texrepeat="5 5" texuniform="true"/>
    <material name="{PATCH_MATERIAL}" texture="floor_checker" texrepeat="5 5" texuniform="true"
              rgba="0.65 0.80 1.0 1"/>
    <texture name="sky" type="skybox" builtin="gradient" width="256" height="256"
             rgb1="0.60 0.75 0.92" rgb2="0.97 0.97 1.0"/>
  </asset>"""
"""Textures and materials only: geoms refer to them for their colour, the physics ignores them."""
TORSIONAL_FRICTION = 0.005  # torsional and rolling friction of the domes (MuJoCo's defaults)
ROLLING_FRICTION = 0.0001


@dataclass(frozen=True)
class PhysicsSettings:
    """Simulator settings that go into ``<option>`` and the contacts' solref: the backend's
    options (``conf/backend/mujoco.yaml``, :meth:`MujocoOptions.physics`) give them."""

    timestep: float
    integrator: str
    solver: str
    iterations: int
    ls_iterations: int
    cone: str
    contact_solref: tuple[float, float]


CONTACT_SOLIMP = (0.9, 0.95, 0.001)
"""solimp of every contact (MuJoCo's default impedance curve)."""
LIMIT_SOLREF = (0.005, 1.0)
"""solreflimit of the joints' and tendons' limits (the hard stops)."""
CARRIAGE_INERTIA = 1e-6
"""kg m^2 of the boom's carriage (it only slides: any small positive inertia)."""



def morti_mjcf(robot: RobotModel, physics: PhysicsSettings) -> str:
    """The MJCF string of Morti on the rail, on the floor of ``robot.world``."""
    body = robot.options.body
    legs = "\n".join(_leg_xml(robot, i) for i in range(4))
    tendons = "\n".join(_tendon_xml(robot, leg) for leg in robot.legs)
    actuators = _actuators_xml(robot)
    pitch = f'      <joint name="pitch" type="hinge" axis="{PITCH_AXIS}" damping="0"/>'
    sensors = "\n".join(
        f'    <touch name="{leg}_foot_touch" site="{leg}_foot_site"/>' for leg in robot.legs
    )
    return f"""<mujoco model="morti">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{physics.timestep}" integrator="{physics.integrator}"
          solver="{physics.solver}" iterations="{physics.iterations}"
          ls_iterations="{physics.ls_iterations}" cone="{physics.cone}" gravity="0 0 -9.81">
    <flag energy="disable" island="disable"/>
  </option>
  <size memory="1M"/>
{VISUAL_ASSETS}
  <default>
    <geom solref="{_join(physics.contact_solref)}" solimp="{_join(CONTACT_SOLIMP)}"
          friction="{robot.options.foot.friction} {TORSIONAL_FRICTION} {ROLLING_FRICTION}"
          condim="3"/>
    <joint solreflimit="{_join(LIMIT_SOLREF)}"/>
    <tendon solreflimit="{_join(LIMIT_SOLREF)}"/>
  </default>
  <worldbody>
{_floor_xml(robot)}
{_carriage_open(robot)}    <body name="torso" pos="0 0 0">
{_rail_joints_xml(robot, carriage=False)}{pitch}
      <inertial pos="0 0 0" mass="{body.mass}" diaginertia="{_body_inertia(robot)}"/>
      <geom name="torso_box" type="box" size="{_join((body.length / 2 + 0.02,
                                                        body.width / 2, body.thickness / 2))}"
            pos="0 0 {body.hip_height}" mass="0" {COLLIDER_BITS}/>
{legs}
    </body>
{_carriage_close(robot)}  </worldbody>
  <contact>
{_contact_pairs_xml(robot, physics)}
  </contact>
  <tendon>
{tendons}
  </tendon>
  <actuator>
{actuators}
  </actuator>
  <sensor>
{sensors}
  </sensor>
</mujoco>
"""


def _rail_joints_xml(robot: RobotModel, carriage: bool) -> str:
    """The rail's slide joints, in the carriage's body where it has mass (``rig.carriage_mass_kg``
    > 0), else in the torso's; ``rig.rail_friction_n`` is the x slide's ``frictionloss``."""
    if carriage != (robot.options.rig.carriage_mass_kg > 0):
        return ""
    friction = robot.options.rig.rail_friction_n
    loss = f' frictionloss="{friction}"' if friction > 0 else ""
    return (f'      <joint name="rail_x" type="slide" axis="1 0 0" damping="0"{loss}/>\n'
            f'      <joint name="rail_z" type="slide" axis="0 0 1" damping="0"/>\n')


def _carriage_open(robot: RobotModel) -> str:
    """The boom's carriage (``rig.carriage_mass_kg`` > 0): a body on the rail's slides that
    carries the torso on its pitch hinge, so that its mass moves in x and z but never pitches."""
    mass = robot.options.rig.carriage_mass_kg
    if mass <= 0:
        return ""
    inertia = _join((CARRIAGE_INERTIA,) * 3)
    return (f'    <body name="carriage" pos="0 0 0">\n{_rail_joints_xml(robot, carriage=True)}'
            f'      <inertial pos="0 0 0" mass="{mass}" diaginertia="{inertia}"/>\n')


def _carriage_close(robot: RobotModel) -> str:
    return "    </body>\n" if robot.options.rig.carriage_mass_kg > 0 else ""


def colliders(robot: RobotModel) -> list[str]:
    """The geoms that touch the floor: the body's box, then the four domes (FL, FR, HL, HR)."""
    return ["torso_box", *(f"{leg}_dome" for leg in robot.legs)]


def _contact_pairs_xml(robot: RobotModel, physics: PhysicsSettings) -> str:
    """One ``<pair>`` per collider with the floor, with the parameters the geoms would mix to
    (both sides share the defaults): the same contacts as the broadphase gives, without it."""
    lines = []
    for floor, sliding in floor_geoms(robot):
        friction = _join((sliding, sliding, TORSIONAL_FRICTION, ROLLING_FRICTION,
                          ROLLING_FRICTION))
        lines += [
            f'    <pair geom1="{floor}" geom2="{geom}" condim="3" friction="{friction}" '
            f'solref="{_join(physics.contact_solref)}" solimp="{_join(CONTACT_SOLIMP)}"/>'
            for geom in colliders(robot)
        ]
    return "\n".join(lines)


def floor_geoms(robot: RobotModel) -> list[tuple[str, float]]:
    """(geom name, dome friction) of the floor: ``floor`` (the plane) on flat ground, else one
    box ``floor_<i>`` per piece of ``robot.world``."""
    default = robot.options.foot.friction
    if robot.world.flat:
        return [("floor", default)]
    return [(f"floor_{i}", default if piece.friction is None else piece.friction)
            for i, piece in enumerate(robot.world.pieces)]


def _floor_xml(robot: RobotModel) -> str:
    """The plane at z = 0, or a box per floor piece (top at its height), in the checker
    material (tinted where the piece has its own friction)."""
    world = robot.world
    if world.flat:
        return (f'    <geom name="floor" type="plane" size="0 0 0.1" material="{FLOOR_MATERIAL}" '
                f'{FLOOR_BITS}/>')
    bottom = world.bottom
    boxes = []
    for i, piece in enumerate(world.pieces):
        half = (0.5 * (piece.end - piece.start), 1.0, 0.5 * (piece.height - bottom))
        centre = (0.5 * (piece.start + piece.end), 0.0, 0.5 * (piece.height + bottom))
        material = FLOOR_MATERIAL if piece.friction is None else PATCH_MATERIAL
        boxes.append(f'    <geom name="floor_{i}" type="box" size="{_join(half)}" '
                     f'pos="{_join(centre)}" material="{material}" {FLOOR_BITS}/>')
    return "\n".join(boxes)


def _leg_xml(robot: RobotModel, index: int) -> str:
    leg = robot.legs[index]
    femur, shank, foot = robot.segments
    options = robot.options
    motors = options.motors
    hip = robot.hip_positions[index]
    rig = options.rig
    damping = motors.joint_damping + rig.joint_viscous_nms
    loss = f' frictionloss="{rig.joint_coulomb_nm}"' if rig.joint_coulomb_nm > 0 else ""
    knee_max = math.radians(options.leg.knee_max)
    ankle_max = math.radians(options.leg.ankle_max)
    radius = options.foot.dome_radius
    tip = _point(foot, foot.length)
    return f"""      <body name="{leg}_femur" pos="{_join(hip)}">
        <joint name="{leg}_hip" type="hinge" axis="{HIP_AXIS}" damping="{damping}"
               armature="{motors.hip_armature}"{loss}/>
{_segment_xml(leg, femur)}
        <body name="{leg}_shank" pos="{_join(_point(femur, femur.length))}">
          <joint name="{leg}_knee" type="hinge" axis="{KNEE_AXIS}" range="0 {knee_max}"
                 damping="{damping}" armature="{motors.knee_armature}"{loss}
                 stiffness="{robot.knee_spring_stiffness}" springref="{robot.knee_spring_rest}"/>
{_segment_xml(leg, shank)}
          <body name="{leg}_foot" pos="{_join(_point(shank, shank.length))}">
            <joint name="{leg}_ankle" type="hinge" axis="{ANKLE_AXIS}"
                   range="{-ankle_max} {ankle_max}" damping="{damping}"{loss}/>
{_segment_xml(leg, foot)}
            <geom name="{leg}_dome" type="sphere" size="{radius}" pos="{_join(tip)}" mass="0"
                  {COLLIDER_BITS}/>
            <site name="{leg}_foot_site" type="sphere" size="{2.5 * radius}" pos="{_join(tip)}"/>
          </body>
        </body>
      </body>"""


def _segment_xml(leg: str, segment: Segment) -> str:
    middle = _point(segment, segment.length / 2)
    end = _point(segment, segment.length)
    inertia = max(segment.inertia, 1e-7)
    return (
        f'        <inertial pos="{_join(middle)}" mass="{segment.mass}" '
        f'diaginertia="{inertia} {inertia} 1e-7"/>\n'
        f'        <geom name="{leg}_{segment.name}" type="capsule" size="0.006" '
        f'fromto="0 0 0 {_join(end)}" mass="0" {VISUAL_BITS}/>'
    )


def _tendon_xml(robot: RobotModel, leg: str) -> str:
    """The biarticular spring: length = ankle - knee, relaxed at zero; the parallel mechanism's
    hard stop keeps it at or above ``ankle_stop``."""
    stop = math.radians(robot.options.leg.ankle_stop)
    return (
        f'    <fixed name="{leg}_biarticular" stiffness="{robot.biarticular_stiffness}" '
        f'springlength="0" range="{stop} {math.pi}">\n'
        f'      <joint joint="{leg}_ankle" coef="1"/>\n'
        f'      <joint joint="{leg}_knee" coef="-1"/>\n'
        f'    </fixed>'
    )


def _actuators_xml(robot: RobotModel) -> str:
    """The four hip motors, then the four knee motors (control = motor current, A)."""
    motors = robot.options.motors
    hips = [
        f'    <motor name="{leg}_hip_motor" joint="{leg}_hip" gear="{robot.hip_torque_gain}" '
        f'ctrlrange="{-motors.hip_max_current} {motors.hip_max_current}"/>'
        for leg in robot.legs
    ]
    knees = [
        f'    <motor name="{leg}_knee_motor" joint="{leg}_knee" gear="{robot.knee_torque_gain}" '
        f'ctrlrange="0 {motors.knee_max_current}"/>'
        for leg in robot.legs
    ]
    return "\n".join(hips + knees)


def _point(segment: Segment, distance: float) -> tuple[float, float, float]:
    dx, dz = segment.direction
    return (distance * dx, 0.0, distance * dz)


def _body_inertia(robot: RobotModel) -> str:
    """Roll (a box's; the rail holds it), pitch (configured) and yaw (as pitch)."""
    body = robot.options.body
    roll = body.mass * (body.width**2 + body.thickness**2) / 12.0
    return _join((roll, body.pitch_inertia, body.pitch_inertia))


def _join(values: Iterable[float]) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)
