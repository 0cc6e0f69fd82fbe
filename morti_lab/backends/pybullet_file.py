"""The PyBullet backend for a robot from a file (:mod:`morti_lab.robots.from_file`): the URDF of
:func:`morti_lab.robots.file_urdf.bullet_urdf` on its mount, stepped as Morti's
(:class:`~morti_lab.backends.pybullet.PybulletBackend`: 1 kHz physics, velocity motors off, the
motor torques applied every physics step, the compiled step of
:mod:`morti_lab.backends.pybullet_kernels` around :meth:`advance`). It observes what
:class:`~morti_lab.backends.mujoco_file.MujocoFileBackend` does: the CPG's hip and knee angles
(sign·(file angle - pose)), motor commands as joint torques (N m, ±the robot's limits, a disabled
hip 0), the joint damping, the abduction joints held at the standing pose by a PD servo (MuJoCo's
position actuator) and each foot's normal force against the robot's threshold. ``mount: free``
also reads the lateral position and the roll. :func:`make_pybullet`, the factory of
``backend=pybullet``, builds this backend or Morti's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from morti_lab import registry
from morti_lab.backends.base import SIMULATOR_FEATURES, Observation
from morti_lab.backends.foottile import FootTile
from morti_lab.backends.pybullet import PybulletBackend, PybulletOptions
from morti_lab.config import ConfigError
from morti_lab.robots.file_mjcf import BODY_JOINTS
from morti_lab.robots.file_urdf import bullet_urdf, leg_joint_names, rotors_urdf
from morti_lab.robots.from_file import FileRobotModel


class PybulletFileBackend(PybulletBackend):
    """:class:`PybulletBackend` over a file robot's URDF (rail or free mount).

    Joint arrays (``_positions``, ``_velocities``, ``_all_joints``): the body joints of the mount
    (x, z, pitch first, as the compiled step reads them), then the hips, the knees and the
    abductions, each in LEGS order; hips and knees in the CPG's convention."""

    def __init__(self, options: PybulletOptions, robot: FileRobotModel, seed: int = 0) -> None:
        if not robot.world.flat:
            raise ConfigError("perturbations", "terrain",
                              f"robot={robot.name}: only a flat floor is built for file robots")
        abductions = {leg.abduction is None for leg in robot.legs_map}
        if len(abductions) != 1:
            raise ConfigError("robot.legs", "abduction",
                              "give an abduction joint for every leg or for none")
        super().__init__(options, robot, seed)

    def _urdfs(self) -> tuple[str, str | None]:
        """The file's URDF on its mount, and the rotors' (None for ``armature: link`` or no
        armature)."""
        robot, armature = self.robot, self.robot.options.motors.armature
        rotors = self.options.armature == "rotor" and armature > 0
        return (bullet_urdf(robot, fold_armature=self.options.armature == "link"),
                rotors_urdf(robot) if rotors else None)

    def _refuse_load(self, error: Exception) -> None:
        if isinstance(error, self._pb.error):
            raise ConfigError("robot.file", self.robot.urdf.path,
                              f"PyBullet cannot load it: {error}") from None

    def _index_joints(self) -> None:
        pb, client, robot = self._pb, self.client, self.robot
        by_name, by_link = {}, {}
        for index in range(pb.getNumJoints(self.body, physicsClientId=client)):
            info = pb.getJointInfo(self.body, index, physicsClientId=client)
            by_name[info[1].decode()] = index
            by_link[info[12].decode()] = index
        self.joints = by_name
        """Bullet joint index by URDF joint name (a joint's child link has the same index)."""
        self._body_joints = [by_name[name] for name, _, _ in BODY_JOINTS[robot.options.mount]]
        self._rail_joints = self._body_joints[:3]
        self._leg_joints = [by_name[name] for name in leg_joint_names(robot)]
        """Hips, knees, then abductions, each in LEGS order (file names)."""
        self._all_joints = self._body_joints + self._leg_joints
        self._foot_leg = {by_link[leg.foot]: i for i, leg in enumerate(robot.legs_map)}
        """Foot link index -> leg index."""
        self._index_rotors(by_name)

    def _foot_friction(self) -> float:
        """The feet's friction, on every collider (``_set_dynamics`` as Morti's)."""
        return self.robot.foot.friction

    def _collider_links(self) -> list[int]:
        return list(range(-1, self._pb.getNumJoints(self.body, physicsClientId=self.client)))

    def _friction_joints(self) -> list[int]:
        return self._leg_joints[:8]  # hips and knees; the abduction servos keep their own

    def _make_buffers(self) -> None:
        robot = self.robot
        base = self._base = len(self._body_joints)
        hips, knees = slice(base, base + 4), slice(base + 4, base + 8)
        count = len(self._all_joints)
        self._positions = np.zeros(count)
        self._velocities = np.zeros(count)
        q, v = self._positions, self._velocities
        self._scale = np.ones(count)
        """File joint -> observed: sign on the hips and knees, 1 elsewhere."""
        self._scale[hips], self._scale[knees] = robot.hip_sign, robot.knee_sign
        self._offset = np.zeros(count)
        self._offset[hips] = -robot.hip_sign * robot.hip_pose
        self._offset[knees] = -robot.knee_sign * robot.knee_pose
        self._currents = np.zeros(8)
        """Applied motor torques (N m, the controller's "current"): hips then knees."""
        self._motor_torque = np.zeros(8)
        """The same torques as the observation's (k_t·gear = 1), CPG convention."""
        self._torque_sign = np.concatenate([robot.hip_sign, robot.knee_sign])
        self._motor_list = [0.0] * 8
        self.observation = Observation(
            hip_angle=q[hips], knee_angle=q[knees], hip_velocity=v[hips], knee_velocity=v[knees],
            hip_torque=self._motor_torque[0:4], knee_torque=self._motor_torque[4:8],
        )
        self._normal_force = np.zeros(4)
        self._foot_tile = FootTile(robot.foot, self.control_dt)
        self._hip_limit = robot.hip_max_torque
        self._knee_limit = robot.knee_max_torque
        self._knee_floor = -robot.knee_max_torque
        self._hip_gain = self._knee_gain = 1.0
        motors = robot.options.motors
        self._damping = motors.damping + robot.options.rig.joint_viscous_nms
        self._abduction_kp = motors.abduction_kp
        self._abduction_kd = motors.abduction_kd + motors.damping
        self._abductions = range(base + 8, count)
        self._free = robot.options.mount == "free"
        self._lateral_and_roll = (3, 4) if self._free else (-1, -1)
        """Positions of the lateral and roll joints (BODY_JOINTS), read by the compiled step."""

    def _initial_positions(self, seed: int) -> list[float]:
        """Standing still at the robot's pose, feet ``initial.drop`` above the floor."""
        robot = self.robot
        hips, knees, height = robot.initial_pose(seed)
        hip, knee = robot.file_angles(hips, knees)
        body = [0.0, height] + [0.0] * (self._base - 2)
        abductions = [robot.abduction_pose] * (len(self._all_joints) - self._base - 8)
        return [*body, *hip.tolist(), *knee.tolist(), *abductions]

    def _physics(self) -> None:
        """``control_substeps`` physics steps with the motor torques turned to the file's
        joint directions."""
        self._motor_list = (self._motor_torque * self._torque_sign).tolist()
        for _ in range(self._substeps):
            self._physics_step()

    def _leg_torques(self) -> list[float]:
        """The motor torques less the joint damping on the hips and knees, then the abduction
        servos' τ = kp·(pose - q) - (kd + damping)·q̇."""
        states, base, damping = self._states, self._base, self._damping
        torques = [torque - damping * states[base + i][1]
                   for i, torque in enumerate(self._motor_list)]
        pose, kp, kd = self.robot.abduction_pose, self._abduction_kp, self._abduction_kd
        for i in self._abductions:
            angle, speed = states[i][0], states[i][1]
            torques.append(kp * (pose - angle) - kd * speed)
        return torques

    def _read_joints(self) -> None:
        """Joint states into the observation's arrays, hips and knees in the CPG's convention."""
        positions, velocities, _, _ = zip(*self._states, strict=True)
        np.multiply(positions, self._scale, out=self._positions)
        self._positions += self._offset
        np.multiply(velocities, self._scale, out=self._velocities)

    def _read_state(self) -> None:
        super()._read_state()
        obs = self.observation
        if self._free and not obs.diverged:
            obs.body_y = float(self._positions[3])
            obs.body_roll = float(self._positions[4])

    def foot_force(self) -> np.ndarray:
        """N: the normal force on each foot after the last step (getContactPoints); a view,
        valid until the next step."""
        return self._normal_force


def make_pybullet(options: PybulletOptions, robot: Any, seed: int = 0) -> Any:
    """Backend factory: ``factory(options, robot_model, seed) -> Backend``: Morti's generated
    model, or a robot from a file (:class:`FileRobotModel`)."""
    if isinstance(robot, FileRobotModel):
        return PybulletFileBackend(options, robot, seed)
    return PybulletBackend(options, robot, seed)


registry.register("backend", "pybullet", make_pybullet, schema=PybulletOptions,
                  features=SIMULATOR_FEATURES)
