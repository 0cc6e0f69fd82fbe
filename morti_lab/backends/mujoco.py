"""The MuJoCo backend: Morti on its sagittal rail at 1 kHz physics, 500 Hz control and 250 Hz
FootTile contact sampling. Motor currents become joint torques through k_t·gear inside MuJoCo
(actuator gear and control range); the knee springs are MuJoCo joint and tendon springs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from morti_lab.backends.base import Command, Observation, SimulatedBackend
from morti_lab.backends.foottile import ContactFaults, FootTile
from morti_lab.config import RangeError, check_choice, check_range, defaults_from
from morti_lab.extras import require
from morti_lab.robots.mjcf import CONTACT_SOLIMP, PhysicsSettings, morti_mjcf
from morti_lab.robots.morti import RobotModel


@dataclass(frozen=True)
@defaults_from("backend/mujoco.yaml")
class MujocoOptions:
    timestep: float  # s, physics step (1 kHz)
    control_substeps: int  # physics steps per control step (500 Hz control)
    contact_substeps: int  # physics steps per FootTile sample (250 Hz), held in between
    integrator: str  # MuJoCo integrator: Euler, implicitfast, implicit, RK4
    solver: str  # constraint solver: Newton, CG, PGS
    iterations: int  # constraint solver iterations per step
    ls_iterations: int  # line-search iterations per solver iteration
    cone: str  # friction cone: pyramidal or elliptic
    contact_timeconst: float  # s, contact solref time constant (softness of the domes)
    contact_dampratio: float  # contact solref damping ratio
    max_speed: float  # m/s or rad/s: a faster generalised velocity counts as diverged

    def __post_init__(self) -> None:
        check_range(self, "timestep", 1e-5, 0.01)
        check_range(self, "control_substeps", 1, 100)
        check_range(self, "contact_substeps", 1, 1000)
        check_choice(self, "integrator", ("Euler", "implicitfast", "implicit", "RK4"))
        check_choice(self, "solver", ("Newton", "CG", "PGS"))
        check_range(self, "iterations", 1, 1000)
        check_range(self, "ls_iterations", 1, 1000)
        check_choice(self, "cone", ("pyramidal", "elliptic"))
        check_range(self, "contact_timeconst", 2 * self.timestep, 1.0)
        check_range(self, "contact_dampratio", 0.0, 10.0)
        check_range(self, "max_speed", 1.0, None)
        if self.contact_substeps % self.control_substeps:
            raise RangeError("contact_substeps", self.contact_substeps,
                             f"must be a multiple of control_substeps ({self.control_substeps})")

    def physics(self) -> PhysicsSettings:
        return PhysicsSettings(
            timestep=self.timestep, integrator=self.integrator, solver=self.solver,
            iterations=self.iterations, ls_iterations=self.ls_iterations, cone=self.cone,
            contact_solref=(self.contact_timeconst, self.contact_dampratio),
        )


_multiply, _copyto = np.multiply, np.copyto
_RAIL_QPOS = slice(0, 3)  # qpos of rail_x, rail_z and pitch (checked against the model)
_RAIL_Z = 1

WARNINGS: list[str] = []
"""The latest MuJoCo warnings of this process (a diverging rollout is reported through
Observation.diverged; its warning is kept here instead of in a MUJOCO_LOG.TXT file)."""
_MAX_WARNINGS = 100


def _keep_warning(message: str) -> None:
    WARNINGS.append(message)
    del WARNINGS[:-_MAX_WARNINGS]


class MujocoBackend(SimulatedBackend):
    """A :class:`~morti_lab.backends.base.Backend` over one ``MjModel``/``MjData`` pair."""

    kernels = "morti_lab.backends.mujoco_kernels"

    def __init__(self, options: MujocoOptions, robot: RobotModel, seed: int = 0) -> None:
        mujoco = require("mujoco", "backend=mujoco")
        mujoco.set_mju_user_warning(_keep_warning)
        self._mujoco = mujoco
        self._mj_step = mujoco.mj_step
        self.options = options
        self.robot = robot
        self.model = self._compile(options.physics())
        self.data = mujoco.MjData(self.model)
        self.control_dt = options.timestep * options.control_substeps
        self._substeps = options.control_substeps
        self._contact_every = options.contact_substeps // options.control_substeps
        self.contact_dt = options.timestep * options.contact_substeps
        """Seconds between two FootTile contact samples."""
        self._max_speed_sq = options.max_speed**2
        self._glue: Any = None
        self._index_model()
        self._make_buffers()
        if robot.options.rig.soft_feet:
            self.soften_feet()
        self.reset(seed)

    def soften_feet(self) -> None:
        """``robot.rig``'s soft domes: each foot's contact a spring-damper of k (N/m) and c
        (N s/m) in MuJoCo's direct solref. MuJoCo's soft contact holds a static load F at a
        penetration F·(1 - d)/(m·k') for a solref stiffness k' (d: the solimp impedance, m: the
        effective mass at the foot, 1 / (J M⁻¹ Jᵀ) along the normal at the standing pose), so
        solref = (-k·(1 - d)/m, -c·(1 - d)/m) gives k and c at the foot."""
        mj, m, d = self._mujoco, self.model, self.data
        rig = self.robot.options.rig
        self.reset(0)
        impedance = 1.0 - CONTACT_SOLIMP[1]
        jacobian, solved = np.zeros((3, m.nv)), np.zeros(m.nv)
        for leg, name in enumerate(self.robot.legs):
            site = mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, f"{name}_foot_site")
            mj.mj_jacSite(m, d, jacobian, None, site)
            normal = jacobian[2].copy()
            mj.mj_solveM(m, d, solved.reshape(1, -1), normal.reshape(1, -1))
            mass = 1.0 / float(normal @ solved)
            solref = (-rig.foot_stiffness_n_per_m * impedance / mass,
                      -rig.foot_damping_ns_per_m * impedance / mass)
            for array, index in self._foot_solrefs(leg, int(m.site_bodyid[site])):
                array[index] = solref

    def _foot_solrefs(self, leg: int, foot: int) -> list[tuple[np.ndarray, int]]:
        """(model array, row) of every solref that sets leg ``leg``'s foot contacts: the
        dome's ``<pair>`` with each floor geom."""
        m = self.model
        dome = self._mujoco.mj_name2id(m, self._mujoco.mjtObj.mjOBJ_GEOM,
                                       f"{self.robot.legs[leg]}_dome")
        return [(m.pair_solref, p) for p in range(m.npair) if m.pair_geom2[p] == dome]

    def _compile(self, physics: PhysicsSettings) -> Any:
        """The model of the robot (``self.xml``: its MJCF)."""
        self.xml = morti_mjcf(self.robot, physics)
        return self._mujoco.MjModel.from_xml_string(self.xml)

    def _index_model(self) -> None:
        m, mj = self.model, self._mujoco
        joint = mj.mjtObj.mjOBJ_JOINT

        def qpos(name: str) -> int:
            return int(m.jnt_qposadr[mj.mj_name2id(m, joint, name)])

        def dof(name: str) -> int:
            return int(m.jnt_dofadr[mj.mj_name2id(m, joint, name)])

        names = [f"{leg}_{j}" for j in ("hip", "knee", "ankle") for leg in self.robot.legs]
        self._joint_qpos = np.array([qpos(n) for n in names])
        # The observation's joint arrays are strided views into qpos/qvel (no copies per step):
        # the generated MJCF puts each leg's hip, knee and ankle after the three rail joints.
        layout = np.array([3 + 3 * leg + j for j in range(3) for leg in range(4)])
        if not (np.array_equal(self._joint_qpos, layout)
                and np.array_equal([dof(n) for n in names], layout)):
            raise RuntimeError("unexpected joint order in the generated MJCF")
        # The rail joints come first, in order (read as one slice of qpos).
        if [qpos("rail_x"), qpos("rail_z"), qpos("pitch")] != list(range(3)):
            raise RuntimeError("unexpected rail joint order in the generated MJCF")
        self._pitch_dof = dof("pitch")
        self._torso = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, "torso")
        act = mj.mjtObj.mjOBJ_ACTUATOR
        hip_ids = [mj.mj_name2id(m, act, f"{leg}_hip_motor") for leg in self.robot.legs]
        knee_ids = [mj.mj_name2id(m, act, f"{leg}_knee_motor") for leg in self.robot.legs]
        if hip_ids != [0, 1, 2, 3] or knee_ids != [4, 5, 6, 7]:
            raise RuntimeError("unexpected actuator order in the generated MJCF")
        touch = [int(m.sensor_adr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_SENSOR, f"{leg}_foot_touch")])
                 for leg in self.robot.legs]
        if touch != list(range(touch[0], touch[0] + 4)):
            raise RuntimeError("unexpected sensor order in the generated MJCF")
        self._touch_start = touch[0]

    def _make_buffers(self) -> None:
        d = self.data
        self._torques = np.zeros(8)
        a = d.qpos[3:15].reshape(4, 3).T
        v = d.qvel[3:15].reshape(4, 3).T
        tau = self._torques
        self.observation = Observation(
            hip_angle=a[0], knee_angle=a[1], ankle_angle=a[2],
            hip_velocity=v[0], knee_velocity=v[1], ankle_velocity=v[2],
            hip_torque=tau[0:4], knee_torque=tau[4:8],
        )
        self._qpos, self._qvel, self._actuator_force = d.qpos, d.qvel, d.actuator_force
        self._ctrl_hip = d.ctrl[0:4]
        self._ctrl_knee = d.ctrl[4:8]
        self._touch = d.sensordata[self._touch_start:self._touch_start + 4]
        self._torque_gains = np.array([self.robot.hip_torque_gain] * 4
                                      + [self.robot.knee_torque_gain] * 4)
        self._foot_tile = FootTile(self.robot.options.foot, self.control_dt)

    def reset(self, seed: int = 0) -> Observation:
        """Standing still: the initial pose of the robot config, toes just above the ground.
        ``seed`` draws the hip-angle perturbation (``robot.initial.perturbation``, std in deg)."""
        mj, m, d = self._mujoco, self.model, self.data
        mj.mj_resetData(m, d)
        hips, knee, height = self.robot.initial_pose(seed)
        d.qpos[self._joint_qpos[0:4]] = hips
        d.qpos[self._joint_qpos[4:8]] = knee
        d.qpos[self._joint_qpos[8:12]] = knee
        d.qpos[_RAIL_Z] = height
        mj.mj_forward(m, d)
        self._tick = 0
        self._foot_tile.reset(self._touch)
        self._foot_tile.reseed(seed)
        obs = self.observation
        obs.diverged = False
        self._torques[:] = 0.0
        self._read_state()
        self._sample_contact()
        return obs

    def step(self, command: Command) -> Observation:
        """One control period: apply the currents, ``control_substeps`` physics steps.

        MuJoCo clamps the currents to the actuators' control ranges: ±the hip limit, and
        [0, knee limit] for the knee cable, which cannot push. A disabled hip gets 0 A.
        """
        obs = self.observation
        if obs.diverged:
            return obs
        _copyto(self._ctrl_hip, command.hip_current)
        if False in command.hip_enabled.tolist():
            self._ctrl_hip[~command.hip_enabled] = 0.0
        _copyto(self._ctrl_knee, command.knee_current)
        self._mj_step(self.model, self.data, self._substeps)
        tick = self._tick = self._tick + 1
        self._read_state()
        _multiply(self._actuator_force, self._torque_gains, out=self._torques)
        self._foot_tile.update(self._touch)
        if tick % self._contact_every == 0:
            self._foot_tile.sample(obs.foot_pressure, obs.contact)
        return obs

    def _read_state(self) -> None:
        obs, qvel = self.observation, self._qvel
        time = self.data.time
        # MuJoCo resets the data (time back to 0) when the accelerations become unusable.
        if (not qvel.dot(qvel) < self._max_speed_sq
                or abs(time - self._tick * self.control_dt) > 1e-6):
            obs.diverged = True
            return
        obs.time = time
        obs.body_x, obs.body_z, obs.body_pitch = self._qpos[_RAIL_QPOS].tolist()
        obs.body_pitch_rate = qvel[self._pitch_dof]

    def _sample_contact(self) -> None:
        """FootTile: p = p_idle + gain·F_normal, F_normal through the dome's first-order lag
        (updated every control step); contact while p is above the threshold."""
        obs = self.observation
        self._foot_tile.sample(obs.foot_pressure, obs.contact)

    def foot_force(self) -> np.ndarray:
        """N: the normal force on each foot's dome after the last step (the touch sensors, before
        the FootTile's lag); a view, valid until the next step."""
        return self._touch

    def set_body_force(self, force: float) -> None:
        """A horizontal force (N, +x forward) on the body's COM from now on (MuJoCo's
        ``xfrc_applied``; a reset clears it)."""
        self.data.xfrc_applied[self._torso, 0] = force

    def set_contact_faults(self, faults: ContactFaults | None) -> None:
        """FootTile contact faults from the next reset on (None: none)."""
        self._foot_tile.faults = faults

    def applied_controls(self) -> np.ndarray:
        """A copy of the simulator's control vector (motor currents) of the last step."""
        return self.data.ctrl.copy()

    def replay_physics(self, controls: np.ndarray) -> None:
        """Bare physics: one control period per row of ``controls`` (as from
        :meth:`applied_controls`), no observation, no checks (benchmarking); in compiled code
        where numba is installed, as the compiled rollout loop steps."""
        glue = self.kernel_glue()
        if glue is not None:
            from morti_lab.backends.mujoco_kernels import replay

            replay(glue.counts, self.data.ctrl, np.ascontiguousarray(controls, dtype=float))
            return
        mj, m, d, n = self._mujoco, self.model, self.data, self._substeps
        ctrl = d.ctrl
        for row in controls:
            ctrl[:] = row
            mj.mj_step(m, d, nstep=n)

    def close(self) -> None:
        self._glue = None
        self.model = None  # type: ignore[assignment]
        self.data = None  # type: ignore[assignment]
