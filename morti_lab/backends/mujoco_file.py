"""The MuJoCo backend for a robot from a file (:mod:`morti_lab.robots.from_file`): the model of
:func:`morti_lab.robots.file_mjcf.file_spec`, whose ``qpos`` already holds the CPG's angles, read
in place as Morti's are, so the compiled step of :mod:`morti_lab.backends.mujoco_kernels` runs it
unchanged. Motor commands are joint torques (N m: the controller's "current" with k_t·gear = 1);
the contact sensor is a force threshold. ``mount: free`` also reads the lateral position and the
roll. :func:`make_mujoco`, the factory of ``backend=mujoco``, builds this backend or Morti's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from morti_lab import registry
from morti_lab.backends.base import SIMULATOR_FEATURES, Observation
from morti_lab.backends.foottile import FootTile
from morti_lab.backends.mujoco import MujocoBackend, MujocoOptions
from morti_lab.robots.file_mjcf import BODY_JOINTS, compile_spec, file_spec
from morti_lab.robots.from_file import FileRobotModel
from morti_lab.robots.mjcf import PhysicsSettings


class MujocoFileBackend(MujocoBackend):
    """:class:`MujocoBackend` over a file robot's model (rail or free mount)."""

    def _compile(self, physics: PhysicsSettings) -> Any:
        spec = file_spec(self.robot, physics)
        model = compile_spec(spec, self.robot)
        self.xml = spec.to_xml()
        return model

    def _index_model(self) -> None:
        m, mj, robot = self.model, self._mujoco, self.robot
        joint = mj.mjtObj.mjOBJ_JOINT

        def address(name: str) -> tuple[int, int]:
            index = mj.mj_name2id(m, joint, name)
            return int(m.jnt_qposadr[index]), int(m.jnt_dofadr[index])

        body = [name for name, _, _ in BODY_JOINTS[robot.options.mount]]
        if [address(n) for n in body] != [(i, i) for i in range(len(body))]:
            raise RuntimeError("unexpected body joint order in the file robot's model")
        self._base = len(body)
        self._per_leg = 2 + (robot.legs_map[0].abduction is not None)
        for leg, joints in enumerate(robot.legs_map):
            first = self._base + self._per_leg * leg
            names = [joints.abduction] if joints.abduction is not None else []
            names += [joints.hip, joints.knee]
            if len(names) != self._per_leg or [address(n) for n in names] != [
                    (first + i, first + i) for i in range(self._per_leg)]:
                raise RuntimeError(f"leg {leg}: its joints are not laid out hip after abduction")
        self._pitch_dof = 2
        self._torso = int(m.jnt_bodyid[mj.mj_name2id(m, joint, "rail_x")])
        act = mj.mjtObj.mjOBJ_ACTUATOR
        ids = [mj.mj_name2id(m, act, f"{leg}_{part}_motor") for part in ("hip", "knee")
               for leg in robot.legs]
        if ids != list(range(8)):
            raise RuntimeError("unexpected actuator order in the file robot's model")
        touch = [int(m.sensor_adr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_SENSOR, f"{leg}_foot_touch")])
                 for leg in robot.legs]
        if touch != list(range(touch[0], touch[0] + 4)):
            raise RuntimeError("unexpected sensor order in the file robot's model")
        self._touch_start = touch[0]
        self._free = robot.options.mount == "free"
        self._lateral_and_roll = (3, 4) if self._free else (-1, -1)
        """qpos of the lateral and roll joints (BODY_JOINTS), read by the compiled step."""

    def _foot_solrefs(self, leg: int, foot: int) -> list[tuple[np.ndarray, int]]:
        """The foot's geoms (they take precedence over the floor's: ``file_mjcf``)."""
        m = self.model
        return [(m.geom_solref, g) for g in range(m.ngeom) if m.geom_bodyid[g] == foot]

    def _make_buffers(self) -> None:
        d, n, base = self.data, self._per_leg, self._base
        self._torques = np.zeros(8)
        a = d.qpos[base:base + 4 * n].reshape(4, n).T
        v = d.qvel[base:base + 4 * n].reshape(4, n).T
        tau = self._torques
        self.observation = Observation(
            hip_angle=a[n - 2], knee_angle=a[n - 1], hip_velocity=v[n - 2],
            knee_velocity=v[n - 1], hip_torque=tau[0:4], knee_torque=tau[4:8],
        )
        self._abduction = a[0] if n == 3 else None
        self._qpos, self._qvel = d.qpos, d.qvel
        self._actuator_force = d.actuator_force[0:8]  # the motors' (the servos' follow)
        self._ctrl_hip = d.ctrl[0:4]
        self._ctrl_knee = d.ctrl[4:8]
        self._ctrl_abduction = d.ctrl[8:12] if n == 3 else None
        self._touch = d.sensordata[self._touch_start:self._touch_start + 4]
        self._torque_gains = np.ones(8)
        self._foot_tile = FootTile(self.robot.foot, self.control_dt)

    def reset(self, seed: int = 0) -> Any:
        """Standing still at the robot's pose, feet ``initial.drop`` above the floor."""
        mj, m, d, robot = self._mujoco, self.model, self.data, self.robot
        mj.mj_resetData(m, d)
        hips, knees, height = robot.initial_pose(seed)
        obs = self.observation
        obs.hip_angle[:] = hips
        obs.knee_angle[:] = knees
        if self._abduction is not None:
            self._abduction[:] = robot.abduction_pose
            self._ctrl_abduction[:] = robot.abduction_pose
        d.qpos[1] = height
        mj.mj_forward(m, d)
        self._tick = 0
        self._foot_tile.reset(self._touch)
        self._foot_tile.reseed(seed)
        obs.diverged = False
        self._torques[:] = 0.0
        self._read_state()
        self._sample_contact()
        return obs

    def _read_state(self) -> None:
        super()._read_state()
        if self._free and not self.observation.diverged:
            self.observation.body_y = float(self._qpos[3])
            self.observation.body_roll = float(self._qpos[4])


def make_mujoco(options: MujocoOptions, robot: Any, seed: int = 0) -> Any:
    """Backend factory: ``factory(options, robot_model, seed) -> Backend``: Morti's generated
    model, or a robot from a file (:class:`FileRobotModel`)."""
    if isinstance(robot, FileRobotModel):
        return MujocoFileBackend(options, robot, seed)
    return MujocoBackend(options, robot, seed)


registry.register("backend", "mujoco", make_mujoco, schema=MujocoOptions,
                  features=SIMULATOR_FEATURES)
