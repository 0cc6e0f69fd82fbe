"""The PyBullet backend (the paper's simulator, III-B): Morti from the same robot config as the
MuJoCo backend, generated as URDF and stepped in DIRECT mode at 1 kHz physics, 500 Hz control and
250 Hz FootTile contact sampling. Bullet has no joint springs or tendons: the velocity motors are
off and every physics step applies the motor torques, the knee spring, the biarticular spring
with its parallel-mechanism stop and the joint damping as joint torques (docs/pybullet.md).
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from morti_lab.backends.base import Command, Observation, SimulatedBackend
from morti_lab.backends.foottile import ContactFaults, FootTile
from morti_lab.config import RangeError, check_choice, check_range, defaults_from
from morti_lab.extras import require
from morti_lab.robots.morti import RobotModel
from morti_lab.robots.urdf import ROTOR_SUFFIX, morti_urdf, rotors_urdf

RAIL_JOINTS = ("rail_x", "rail_z", "pitch")
LEG_JOINTS = ("hip", "knee", "ankle")
GRAVITY = -9.81
FLOOR_FRICTION = 1.0
"""Bullet multiplies the two bodies' friction coefficients: 1 leaves the robot's own."""
GEAR_MAX_TORQUE = 1e3
"""N m: the rotor gears' torque bound, far above what they ever transmit."""
UNLIMITED_JOINT_SPEED = 1e5
"""rad/s or m/s: Bullet's joint speed clamp, lifted (MuJoCo has none)."""


@dataclass(frozen=True)
@defaults_from("backend/pybullet.yaml")
class PybulletOptions:
    timestep: float  # s, physics step (1 kHz)
    control_substeps: int  # physics steps per control step (500 Hz control)
    contact_substeps: int  # physics steps per FootTile sample (250 Hz), held in between
    solver_iterations: int  # Bullet's constraint solver iterations per physics step
    solver_residual: float  # solver stops once every constraint's velocity error is below
    cone: str  # friction cone: pyramidal (as the MuJoCo backend) or elliptic
    erp: float  # error reduction of joint limits (share of the violation fixed per step)
    contact_erp: float  # error reduction of rigid contacts (the body's box; domes are soft)
    armature: str  # motor armature: rotor (geared virtual rotors) or link (folded in)
    contact_stiffness: float  # N/m, compliant dome contact (0: Bullet's rigid contact)
    contact_damping: float  # N s/m, damping of the compliant dome contact
    stop_stiffness: float  # N m/rad, the parallel mechanism's stop (soft, as in MuJoCo)
    stop_damping: float  # N m s/rad, damping of the stop while it is engaged
    max_speed: float  # m/s or rad/s: a faster generalised velocity counts as diverged

    def __post_init__(self) -> None:
        check_range(self, "timestep", 1e-5, 0.01)
        check_range(self, "control_substeps", 1, 100)
        check_range(self, "contact_substeps", 1, 1000)
        check_range(self, "solver_iterations", 1, 1000)
        check_range(self, "solver_residual", 0.0, 1.0)
        check_choice(self, "cone", ("pyramidal", "elliptic"))
        check_choice(self, "armature", ("rotor", "link"))
        for name in ("erp", "contact_erp"):
            check_range(self, name, 0.0, 1.0)
        check_range(self, "contact_stiffness", 0.0, None)
        check_range(self, "contact_damping", 0.0, None)
        check_range(self, "stop_stiffness", 0.0, None)
        check_range(self, "stop_damping", 0.0, None)
        check_range(self, "max_speed", 1.0, None)
        if self.contact_substeps % self.control_substeps:
            raise RangeError("contact_substeps", self.contact_substeps,
                             f"must be a multiple of control_substeps ({self.control_substeps})")


@dataclass(frozen=True)
class PassiveTorques:
    """The joint torques MuJoCo computes from the MJCF and Bullet does not: the knee spring
    (joint stiffness), the biarticular spring (a fixed tendon on ankle - knee), its parallel
    mechanism's one-sided stop (the tendon's lower limit) and the viscous joint damping."""

    knee_stiffness: float  # N m/rad
    knee_rest: float  # rad, knee angle of the relaxed knee spring
    biarticular_stiffness: float  # N m/rad of ankle - knee
    stop: float  # rad, least ankle - knee
    stop_stiffness: float  # N m/rad below the stop
    stop_damping: float  # N m s/rad below the stop
    damping: float  # N m s/rad on every leg joint

    @classmethod
    def of(cls, robot: RobotModel, options: PybulletOptions) -> PassiveTorques:
        return cls(
            knee_stiffness=robot.knee_spring_stiffness, knee_rest=robot.knee_spring_rest,
            biarticular_stiffness=robot.biarticular_stiffness,
            stop=math.radians(robot.options.leg.ankle_stop),
            stop_stiffness=options.stop_stiffness, stop_damping=options.stop_damping,
            damping=robot.options.motors.joint_damping + robot.options.rig.joint_viscous_nms,
        )

    def torques(self, states: Sequence[Sequence[float]], motor: list[float]) -> list[float]:
        """Leg joint torques (hips, knees, ankles; N m): ``motor`` plus the passive ones, from
        the joint ``states`` (position, velocity, ...) of the rail joints, hips, knees, ankles.
        τ_knee = -k_knee·(knee - rest) + k_bi·(ankle - knee) - f_stop - c·q̇,
        τ_ankle = -k_bi·(ankle - knee) + f_stop - c·q̇, τ_hip = -c·q̇ (plus the motors)."""
        out = list(motor)
        c = self.damping
        for leg in range(4):
            hip, knee, ankle = states[3 + leg], states[7 + leg], states[11 + leg]
            deflection = ankle[0] - knee[0]
            spring = self.biarticular_stiffness * deflection
            if deflection < self.stop:
                rate = ankle[1] - knee[1]
                spring -= max(self.stop_stiffness * (self.stop - deflection)
                              - self.stop_damping * rate, 0.0)
            out[leg] -= c * hip[1]
            out[4 + leg] += (spring - self.knee_stiffness * (knee[0] - self.knee_rest)
                             - c * knee[1])
            out[8 + leg] -= spring + c * ankle[1]
        return out


class PybulletBackend(SimulatedBackend):
    """A :class:`~morti_lab.backends.base.Backend` over one PyBullet DIRECT-mode client."""

    kernels = "morti_lab.backends.pybullet_kernels"

    def __init__(self, options: PybulletOptions, robot: RobotModel, seed: int = 0) -> None:
        pybullet = require("pybullet", "backend=pybullet")  # wheels for Python < 3.12

        self._pb = pybullet
        self.options = options
        self.robot = robot
        self.urdf, self.rotors_urdf = self._urdfs()
        """The robot's URDF and the armature rotors' (a body of their own), or None."""
        self.control_dt = options.timestep * options.control_substeps
        self._substeps = options.control_substeps
        self._contact_every = options.contact_substeps // options.control_substeps
        self.contact_dt = options.timestep * options.contact_substeps
        """Seconds between two FootTile contact samples."""
        self._max_speed_sq = options.max_speed**2
        self.client = pybullet.connect(pybullet.DIRECT)
        try:
            self._build_world()
        except Exception as error:
            pybullet.disconnect(self.client)
            self._refuse_load(error)
            raise
        self._make_buffers()
        self.seed = seed
        self.reset(seed)

    def _urdfs(self) -> tuple[str, str | None]:
        """Morti's URDF and its rotors' (None for ``armature: link``)."""
        rotors = self.options.armature == "rotor"
        return morti_urdf(self.robot, rotors=rotors), rotors_urdf(self.robot) if rotors else None

    def _refuse_load(self, error: Exception) -> None:
        """Raise the one-line error for a world that failed to build (nothing to add here)."""

    def _build_world(self) -> None:
        pb, client, options = self._pb, self.client, self.options
        pb.setGravity(0.0, 0.0, GRAVITY, physicsClientId=client)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=options.timestep, numSubSteps=0,
            numSolverIterations=options.solver_iterations,
            solverResidualThreshold=options.solver_residual, erp=options.erp,
            contactERP=options.contact_erp, enableConeFriction=int(options.cone == "elliptic"),
            deterministicOverlappingPairs=1, physicsClientId=client,
        )
        self.body = self._load_urdf(self.urdf)
        self.rotor_body = None if self.rotors_urdf is None else self._load_urdf(self.rotors_urdf)
        self.floor = self._build_floor()
        self._index_joints()
        self._set_dynamics()
        self._gear_rotors()
        self._initial_state = pb.saveState(physicsClientId=client)

    def _build_floor(self) -> int:
        """The plane at z = 0, or one static box per piece of ``robot.world``, as one body
        (a link per piece). Bullet multiplies the two bodies' friction coefficients, so a
        piece's own coefficient is divided by the robot's."""
        pb, client, world = self._pb, self.client, self.robot.world
        if world.flat:
            plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
            floor = pb.createMultiBody(0.0, plane, physicsClientId=client)
            pb.changeDynamics(floor, -1, lateralFriction=FLOOR_FRICTION, physicsClientId=client)
            return floor
        bottom, foot = world.bottom, self.robot.options.foot.friction
        shapes, positions = [], []
        for piece in world.pieces:
            half = [0.5 * (piece.end - piece.start), 1.0, 0.5 * (piece.height - bottom)]
            shapes.append(pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half,
                                                  physicsClientId=client))
            positions.append([0.5 * (piece.start + piece.end), 0.0,
                              0.5 * (piece.height + bottom)])
        n = len(shapes)
        floor = pb.createMultiBody(
            0.0, -1, basePosition=[0.0, 0.0, 0.0], linkMasses=[0.0] * n,
            linkCollisionShapeIndices=shapes, linkVisualShapeIndices=[-1] * n,
            linkPositions=positions, linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * n,
            linkInertialFramePositions=[[0.0, 0.0, 0.0]] * n,
            linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * n,
            linkParentIndices=[0] * n, linkJointTypes=[pb.JOINT_FIXED] * n,
            linkJointAxis=[[0.0, 0.0, 1.0]] * n, physicsClientId=client,
        )
        for link, piece in enumerate(world.pieces):
            friction = FLOOR_FRICTION if piece.friction is None else piece.friction / foot
            pb.changeDynamics(floor, link, lateralFriction=friction, physicsClientId=client)
        return floor

    def _load_urdf(self, urdf: str) -> int:
        pb = self._pb
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "body.urdf")
            with open(path, "w", encoding="utf-8") as file:
                file.write(urdf)
            return pb.loadURDF(path, useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                               physicsClientId=self.client)

    def _index_joints(self) -> None:
        pb, client = self._pb, self.client
        by_name = {}
        for index in range(pb.getNumJoints(self.body, physicsClientId=client)):
            info = pb.getJointInfo(self.body, index, physicsClientId=client)
            by_name[info[1].decode()] = index
        self.joints = by_name
        """Bullet joint index by URDF joint name (a joint's child link has the same index)."""
        legs = self.robot.legs
        self._rail_joints = [by_name[name] for name in RAIL_JOINTS]
        self._leg_joints = [by_name[f"{leg}_{j}"] for j in LEG_JOINTS for leg in legs]
        """Hips, then knees, then ankles, each in LEGS order (the observation's layout)."""
        self._all_joints = self._rail_joints + self._leg_joints
        self._foot_leg = {by_name[f"{leg}_ankle"]: i for i, leg in enumerate(legs)}
        """Foot link index (= its ankle joint's index) -> leg index."""
        self._index_rotors(by_name)

    def _index_rotors(self, by_name: dict[str, int]) -> None:
        """``rotor_joints`` (joint index in the rotors' body by rotor name; empty without
        rotors, ``armature: link``) and ``_rotors``: (rotor joint, motor joint) pairs, the
        armature rotors and the robot's joints (``by_name``: index by joint name) they follow."""
        pb, client = self._pb, self.client
        self.rotor_joints: dict[str, int] = {}
        if self.rotor_body is not None:
            for index in range(pb.getNumJoints(self.rotor_body, physicsClientId=client)):
                info = pb.getJointInfo(self.rotor_body, index, physicsClientId=client)
                self.rotor_joints[info[1].decode()] = index
        self._rotors = [(rotor, by_name[name.removesuffix(ROTOR_SUFFIX)])
                        for name, rotor in self.rotor_joints.items()]

    def _set_dynamics(self) -> None:
        """No Bullet damping or speed clamps, the robot's friction on its colliders, and the
        default velocity motors off (force 0) so that only the applied torques drive joints."""
        pb, client, body = self._pb, self.client, self.body
        friction = self._foot_friction()
        joints = self._all_joints
        pb.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0,
                          physicsClientId=client)
        for link in self._collider_links():
            pb.changeDynamics(body, link, lateralFriction=friction, spinningFriction=0.0,
                              rollingFriction=0.0, restitution=0.0, jointDamping=0.0,
                              physicsClientId=client)
        for joint in joints:
            pb.changeDynamics(body, joint, maxJointVelocity=UNLIMITED_JOINT_SPEED,
                              physicsClientId=client)
        if self.rotor_body is not None:
            rotors = [rotor for rotor, _ in self._rotors]
            for link in [-1, *rotors]:
                pb.changeDynamics(self.rotor_body, link, linearDamping=0.0, angularDamping=0.0,
                                  jointDamping=0.0, physicsClientId=client)
            for rotor in rotors:
                pb.changeDynamics(self.rotor_body, rotor, maxJointVelocity=UNLIMITED_JOINT_SPEED,
                                  physicsClientId=client)
            pb.setJointMotorControlArray(self.rotor_body, rotors, pb.VELOCITY_CONTROL,
                                         forces=[0.0] * len(rotors), physicsClientId=client)
        stiffness, damping = self._foot_contact()
        if stiffness > 0:
            for foot in self._foot_leg:
                pb.changeDynamics(body, foot, contactStiffness=stiffness, contactDamping=damping,
                                  physicsClientId=client)
        pb.setJointMotorControlArray(body, joints, pb.VELOCITY_CONTROL,
                                     forces=self._friction_forces(joints, self._friction_joints()),
                                     physicsClientId=client)

    def _friction_joints(self) -> list[int]:
        """The joints of the rig's joint friction (``robot.rig.joint_coulomb_nm``)."""
        return self._leg_joints

    def _foot_friction(self) -> float:
        """The sliding friction of the robot's colliders (:meth:`_set_dynamics`)."""
        return self.robot.options.foot.friction

    def _collider_links(self) -> list[int]:
        """The base (-1) and the links whose friction :meth:`_set_dynamics` sets."""
        return [-1, *self._all_joints]

    def _foot_contact(self) -> tuple[float, float]:
        """(N/m, N s/m) of the feet's compliant contact: ``robot.rig``'s soft dome where set,
        else the backend's ``contact_stiffness`` and ``contact_damping`` (0: rigid)."""
        rig = self.robot.options.rig
        if rig.soft_feet:
            return rig.foot_stiffness_n_per_m, rig.foot_damping_ns_per_m
        return self.options.contact_stiffness, self.options.contact_damping

    def _friction_forces(self, joints: list[int], legs: list[int]) -> list[float]:
        """The default velocity motors' force bounds (N m or N) of ``joints``, which hold each
        joint at zero speed with at most that force: Coulomb friction, ``rig.joint_coulomb_nm``
        on the leg joints ``legs`` and ``rig.rail_friction_n`` on the rail's x slide; 0: off."""
        rig = self.robot.options.rig
        bounds = dict.fromkeys(legs, rig.joint_coulomb_nm)
        bounds[self._rail_joints[0]] = rig.rail_friction_n
        return [float(bounds.get(joint, 0.0)) for joint in joints]

    def _gear_rotors(self) -> None:
        """Each rotor turns with its joint's speed (Bullet's gear constraint:
        q̇_rotor + ratio·q̇_joint = 0 with ratio -1), so the joint carries the motor's armature."""
        pb, client, body = self._pb, self.client, self.body
        for rotor, joint in self._rotors:
            gear = pb.createConstraint(self.rotor_body, rotor, body, joint, pb.JOINT_GEAR,
                                       [0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0],
                                       physicsClientId=client)
            pb.changeConstraint(gear, gearRatio=-1.0, maxForce=GEAR_MAX_TORQUE,
                                physicsClientId=client)

    def _make_buffers(self) -> None:
        robot = self.robot
        self._positions = np.zeros(15)
        self._velocities = np.zeros(15)
        q, v = self._positions, self._velocities
        self._currents = np.zeros(8)
        """Applied motor currents (A): hips then knees (MuJoCo's control vector layout)."""
        self._motor_torque = np.zeros(12)
        """Motor torques at the leg joints (hips, knees, ankles = 0), N m."""
        self.observation = Observation(
            hip_angle=q[3:7], knee_angle=q[7:11], ankle_angle=q[11:15],
            hip_velocity=v[3:7], knee_velocity=v[7:11], ankle_velocity=v[11:15],
            hip_torque=self._motor_torque[0:4], knee_torque=self._motor_torque[4:8],
        )
        self._motor_list = self._motor_torque.tolist()
        self._springs = PassiveTorques.of(robot, self.options)
        self._normal_force = np.zeros(4)
        self._foot_tile = FootTile(robot.options.foot, self.control_dt)
        motors = robot.options.motors
        self._hip_limit = motors.hip_max_current
        self._knee_limit = motors.knee_max_current
        self._knee_floor = 0.0
        """The least knee current (A): the knee cable cannot push."""
        self._hip_gain = robot.hip_torque_gain
        self._knee_gain = robot.knee_torque_gain

    def reset(self, seed: int = 0) -> Observation:
        """Standing still: the initial pose of the robot config, toes just above the ground.
        ``seed`` draws the hip-angle perturbation (``robot.initial.perturbation``, std in deg)."""
        pb, client, body = self._pb, self.client, self.body
        pb.restoreState(self._initial_state, physicsClientId=client)
        pose = self._initial_positions(seed)
        for joint, angle in zip(self._all_joints, pose, strict=True):
            pb.resetJointState(body, joint, angle, 0.0, physicsClientId=client)
        self._states = pb.getJointStates(body, self._all_joints, physicsClientId=client)
        self._physics_steps = 0
        self._tick = 0
        self.set_body_force(0.0)
        self._currents[:] = 0.0
        self._set_motor_torques()
        obs = self.observation
        obs.diverged = False
        self._read_joints()
        self._read_state()
        self._normal_force[:] = 0.0
        self._foot_tile.reset(self._normal_force)
        self._foot_tile.reseed(seed)
        self._foot_tile.sample(obs.foot_pressure, obs.contact)
        return obs

    def _initial_positions(self, seed: int) -> list[float]:
        """The joint positions at reset, in the order of ``_all_joints``."""
        hips, knee, height = self.robot.initial_pose(seed)
        return [0.0, height, 0.0, *hips.tolist(), *[knee] * 8]

    def set_body_force(self, force: float) -> None:
        """A horizontal force (N, +x forward) on the body from now on: a force on the rail's
        x joint every physics step (the torso's COM is on the rail; a reset clears it)."""
        self._body_force = float(force)
        if force:
            self._physics_step = self._pushed_physics_step  # type: ignore[method-assign]
        else:
            self.__dict__.pop("_physics_step", None)

    def set_contact_faults(self, faults: ContactFaults | None) -> None:
        """FootTile contact faults from the next reset on (None: none)."""
        self._foot_tile.faults = faults

    def _pushed_physics_step(self) -> None:
        """A physics step with the body force of :meth:`set_body_force` on the rail."""
        self._pb.setJointMotorControl2(self.body, self._rail_joints[0], self._pb.TORQUE_CONTROL,
                                       force=self._body_force, physicsClientId=self.client)
        type(self)._physics_step(self)

    def set_joints(self, positions: dict[str, float]) -> Observation:
        """Place the named joints (URDF names, m or rad) at rest, e.g. ``rail_z`` to lift the
        robot off the floor; the observation follows."""
        pb, client, body = self._pb, self.client, self.body
        for name, value in positions.items():
            pb.resetJointState(body, self.joints[name], value, 0.0, physicsClientId=client)
        self._states = pb.getJointStates(body, self._all_joints, physicsClientId=client)
        self._read_joints()
        self._read_state()
        return self.observation

    def step(self, command: Command) -> Observation:
        """One control period: the motor currents, ``control_substeps`` physics steps."""
        obs = self.observation
        if obs.diverged:
            return obs
        hip, knee = self._currents[0:4], self._currents[4:8]
        np.minimum(command.hip_current, self._hip_limit, out=hip)
        np.maximum(hip, -self._hip_limit, out=hip)
        np.multiply(hip, command.hip_enabled, out=hip)
        np.minimum(command.knee_current, self._knee_limit, out=knee)
        np.maximum(knee, self._knee_floor, out=knee)
        self._set_motor_torques()
        self.advance()
        self._tick += 1
        self._read_state()
        if obs.diverged:
            return obs
        self._foot_tile.update(self._normal_force)
        if self._tick % self._contact_every == 0:
            self._foot_tile.sample(obs.foot_pressure, obs.contact)
        return obs

    def advance(self) -> None:
        """The physics of one control period, once the motor torques are set (by :meth:`step`,
        or by compiled code, :mod:`morti_lab.backends.pybullet_kernels`, which does the rest of
        a step): the physics steps, the joint states and the floor's contact forces."""
        self._physics()
        self._read_joints()
        self._read_contact_forces()

    def _set_motor_torques(self) -> None:
        """Current -> joint torque through k_t·gear (the currents are already limited)."""
        np.multiply(self._currents[0:4], self._hip_gain, out=self._motor_torque[0:4])
        np.multiply(self._currents[4:8], self._knee_gain, out=self._motor_torque[4:8])

    def _physics(self) -> None:
        """``control_substeps`` physics steps with the motor torques of ``_motor_torque``."""
        self._motor_list = self._motor_torque.tolist()
        for _ in range(self._substeps):
            self._physics_step()

    def _physics_step(self) -> None:
        """One 1 kHz step: :meth:`_leg_torques` applied for this step only (Bullet clears
        applied torques after each step)."""
        pb, body, client = self._pb, self.body, self.client
        torques = self._leg_torques()
        pb.setJointMotorControlArray(body, self._leg_joints, pb.TORQUE_CONTROL, forces=torques,
                                     physicsClientId=client)
        pb.stepSimulation(physicsClientId=client)
        self._physics_steps += 1
        self._states = pb.getJointStates(body, self._all_joints, physicsClientId=client)

    def _leg_torques(self) -> list[float]:
        """The leg joints' torques: the passive torques of the current state plus the motors'."""
        return self._springs.torques(self._states, self._motor_list)

    def _read_joints(self) -> None:
        """Joint states into the observation's arrays (rail joints first, then the legs)."""
        positions, velocities, _, _ = zip(*self._states, strict=True)
        self._positions[:] = positions
        self._velocities[:] = velocities

    def _read_state(self) -> None:
        obs, q, v = self.observation, self._positions, self._velocities
        speed_sq = float(np.dot(v, v))
        if not speed_sq < self._max_speed_sq or not math.isfinite(float(q.sum())):
            obs.diverged = True
            return
        obs.time = self._physics_steps * self.options.timestep
        obs.body_x = float(q[0])
        obs.body_z = float(q[1])
        obs.body_pitch = float(q[2])
        obs.body_pitch_rate = float(v[2])

    def _read_contact_forces(self) -> None:
        """The floor's normal force on each dome (getContactPoints), N, into ``_normal_force``."""
        force = self._normal_force
        force[:] = 0.0
        points = self._pb.getContactPoints(self.body, self.floor, physicsClientId=self.client)
        feet = self._foot_leg
        for point in points:
            leg = feet.get(point[3])
            if leg is not None:
                force[leg] += point[9]

    def applied_controls(self) -> np.ndarray:
        """A copy of the motor currents (A) of the last step: hips, then knees."""
        return self._currents.copy()

    def replay_physics(self, controls: np.ndarray) -> None:
        """Bare physics: one control period per row of ``controls`` (as from
        :meth:`applied_controls`), the model's springs included, no observation, no checks."""
        for row in controls:
            self._currents[:] = row
            self._set_motor_torques()
            self._physics()

    def close(self) -> None:
        if self.client is not None and self._pb.isConnected(self.client):
            self._pb.disconnect(self.client)
        self.client = None  # type: ignore[assignment]
