"""Offscreen video of MuJoCo rollouts: frames rendered headless and encoded as MP4, read back
with imageio; the rollout task's ``task.render`` writes rollout.mp4 with one frame per 1/fps,
its floor checkered (visual only: the physics is unchanged), its feet coloured by contact and
reflex and an overlay of time, phases and running cost terms read from the rollout's recorder."""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import missing, require

from morti_lab import LEGS
from morti_lab.config import ConfigError
from morti_lab.plots import video
from morti_lab.reflexes.base import reflex_names
from morti_lab.results.recorder import Recorder

BALL = """<mujoco><worldbody><light pos="0 0 3"/><geom type="plane" size="1 1 .1"/>
<body name="ball" pos="0 0 .5"><freejoint/><geom type="sphere" size=".1" rgba="1 0 0 1"/></body>
</worldbody></mujoco>"""


@pytest.fixture(scope="module")
def ball_model():
    mujoco = require("mujoco")
    model = mujoco.MjModel.from_xml_string(BALL)
    try:
        video.OffscreenRenderer(model, 32, 24).close()
    except video.GLUnavailableError as error:
        missing(f"no OpenGL backend for offscreen rendering: {error}")
    return model


def read_frames(path):
    import imageio.v2 as imageio

    with imageio.get_reader(path) as reader:
        return [frame for frame in reader]


@pytest.mark.slow
def test_render_video_writes_one_frame_per_qpos_row(ball_model, tmp_path):
    qpos = np.tile(ball_model.qpos0, (7, 1))
    qpos[:, 2] = np.linspace(0.5, 0.1, 7)
    path = tmp_path / "ball.mp4"
    assert video.render_video(ball_model, qpos, path, fps=10, width=64, height=48) == 7
    frames = read_frames(path)
    assert len(frames) == 7
    assert frames[0].shape == (48, 64, 3)
    assert frames[0].std() > 0  # a scene was drawn, not a blank buffer


@pytest.mark.slow
def test_video_writer_renders_a_frame_every_one_over_fps(ball_model, tmp_path):
    import mujoco

    data = mujoco.MjData(ball_model)
    path = tmp_path / "fall.mp4"
    with video.VideoWriter(ball_model, data, path, fps=20, width=48, height=32) as writer:
        for _ in range(300):
            mujoco.mj_step(ball_model, data)
            writer.update()
    expected = math.floor((data.time - ball_model.opt.timestep) * 20 + 1e-6) + 1
    assert writer.frames == expected
    assert len(read_frames(path)) == expected


def test_gl_backend_keeps_mujoco_gl_and_picks_a_headless_one(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    assert video.gl_backend() == "egl"
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setattr(video, "_nvidia_egl", lambda: False)
    libraries = {"EGL": "libEGL.so.1", "OSMesa": "libOSMesa.so.8"}
    monkeypatch.setattr(video.ctypes.util, "find_library", libraries.get)
    assert video.gl_backend() == "osmesa"
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setattr(video, "_nvidia_egl", lambda: True)
    assert video.gl_backend() == "egl"
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setattr(video.ctypes.util, "find_library", lambda name: None)
    with pytest.raises(video.GLUnavailableError, match="apt-get install libosmesa6"):
        video.gl_backend()


def test_viewer_without_a_desktop_is_refused_in_one_line(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(video.sys, "platform", "linux")
    backend = SimpleNamespace(model=object(), data=object())
    with pytest.raises(ConfigError, match="^task.viewer=True: needs a desktop"):
        with video.watch(backend, None, 30, viewer=True):
            pass


def test_watch_needs_a_mujoco_backend(tmp_path):
    with video.watch(SimpleNamespace(), None, 30, viewer=False) as observers:
        assert observers == []
    with pytest.raises(ConfigError, match="^task.render=True: needs a MuJoCo backend"):
        with video.watch(SimpleNamespace(), tmp_path / "x.mp4", 30):
            pass
    assert not (tmp_path / "x.mp4").exists()


@pytest.mark.slow
def test_rollout_task_renders_rollout_mp4(ball_model, tmp_path):
    from hydra import compose, initialize_config_module

    from morti_lab.app import run_task
    from morti_lab.results.result import RolloutResult

    overrides = [
        "task=rollout",
        "rollout.entrainment_s=0.2",
        "rollout.evaluation_s=0.3",
        "task.render=true",
        "task.render_fps=10",
    ]
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    run_task(cfg, tmp_path)
    result = RolloutResult.from_json(tmp_path / "result.json")
    control_dt = 0.002
    expected = math.floor((result.sim_time_s - control_dt) * 10 + 1e-6) + 1
    frames = read_frames(tmp_path / "rollout.mp4")
    assert len(frames) == expected == 5
    assert frames[0].shape == (480, 640, 3)
    # the task hands its recorder to the writer: the feet standing at the start are drawn in
    # the stance colour, and the overlay is drawn (white text in its box)
    assert colour_mask(frames[-1], video.STANCE_RGBA).sum() > 20
    assert (frames[-1][:180, :400].min(axis=2) > 200).sum() > 100


# --- the scene: checker floor, feet and overlay ---------------------------------------------


def morti_model(world=None):
    import dataclasses

    mujoco = require("mujoco")
    from morti_lab.backends.mujoco import MujocoOptions
    from morti_lab.robots.mjcf import morti_mjcf
    from morti_lab.robots.morti import MortiOptions, build_morti

    robot = build_morti(MortiOptions())
    if world is not None:
        robot = dataclasses.replace(robot, world=world)
    xml = morti_mjcf(robot, MujocoOptions().physics())
    return mujoco.MjModel.from_xml_string(xml), xml


def without_visual_assets(xml: str) -> str:
    """The MJCF with its <asset> block and every material reference removed."""
    xml = re.sub(r"<asset>.*?</asset>", "", xml, flags=re.S)
    return re.sub(r'\s+material="[^"]*"', "", xml)


def run_steps(model, steps=600):
    """qpos after ``steps`` steps of a motor pattern, from a pose above the floor."""
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[model.joint("rail_z").qposadr[0]] = 0.02
    trajectory = []
    for i in range(steps):
        data.ctrl[:4] = 2.0 * math.sin(i * 0.01)
        data.ctrl[4:] = 1.0 + math.sin(i * 0.013)
        mujoco.mj_step(model, data)
        trajectory.append(data.qpos.copy())
    return np.array(trajectory)


@pytest.mark.parametrize("stepped", [False, True])
def test_the_floor_wears_the_checker_material_and_the_physics_is_unchanged(stepped):
    mujoco = require("mujoco")
    from morti_lab.robots.mjcf import FLOOR_MATERIAL, PATCH_MATERIAL
    from morti_lab.robots.world import FrictionPatch, HeightStep, build_world

    world = build_world([HeightStep(0.05, 0.01), FrictionPatch(0.1, 0.3, 0.3)]) if stepped else None
    model, xml = morti_model(world)
    checker = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, FLOOR_MATERIAL)
    patch = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, PATCH_MATERIAL)
    assert checker >= 0 and model.mat_texid[checker].max() >= 0  # textured
    floors = [i for i in range(model.ngeom) if model.geom(i).name.startswith("floor")]
    materials = [int(model.geom_matid[i]) for i in floors]
    if stepped:
        assert len(floors) == len(world.pieces) == 4
        assert materials == [checker, checker, patch, checker]  # the patch is tinted
    else:
        assert materials == [checker]
    plain = mujoco.MjModel.from_xml_string(without_visual_assets(xml))
    assert plain.nmat == 0 and plain.ntex == 0
    np.testing.assert_array_equal(run_steps(model), run_steps(plain))


class FakeTick:
    """An observation and controller state the Recorder reads (arrays updated in place)."""

    def __init__(self):
        zeros = np.zeros
        self.obs = SimpleNamespace(time=0.0, body_x=0.0, body_z=0.3, body_pitch=0.0,
                                   contact=zeros(4), hip_angle=zeros(4), knee_angle=zeros(4),
                                   hip_torque=zeros(4), knee_torque=zeros(4))
        self.controller = SimpleNamespace(phase=zeros(4), hip_des=zeros(4), knee_des=zeros(4),
                                          reflex_active={r: zeros(4) for r in reflex_names()})

    def record(self, recorder, t, x=0.0, pitch=0.0, phase=0.0, contact=(1, 1, 1, 1),
               reflex=None):
        self.obs.time, self.obs.body_x, self.obs.body_pitch = t, x, pitch
        self.obs.contact[:] = contact
        self.controller.phase[:] = phase
        for name, active in self.controller.reflex_active.items():
            active[:] = 0.0
            if reflex is not None and reflex[0] == name:
                active[LEGS.index(reflex[1])] = 1.0
        recorder.record(self.obs, self.controller)


def test_rollout_state_reads_phases_contacts_reflexes_and_running_terms():
    recorder, tick = Recorder(100), FakeTick()
    state = video.RolloutState(recorder)
    assert state.overlay(0.0).values == ["  0.00 s"]  # nothing recorded yet: the time only
    period = 20  # ticks per stride; FL's phase wraps at ticks 20, 40 and 60
    for i in range(50):
        phase = 2.0 * math.pi * (i % period) / period
        pitch = math.radians(3.0) * (i % period) / (period - 1) if 20 <= i < 40 else 0.0
        reflex = ("ltd", "HL") if i < 10 else None
        tick.record(recorder, 0.01 * i, x=0.02 * i, pitch=pitch, phase=phase, reflex=reflex)
        if i in (15, 30):
            state.overlay(0.01 * i)  # frames in between: the sums carry over
    overlay = state.overlay(0.49)
    text = dict(zip(overlay.labels, overlay.values, strict=True))
    assert text["time"] == "  0.49 s"
    assert text["x_body"] == " 0.980 m"
    # ltd on one leg of four for 10 of 50 ticks: 5 % averaged over legs
    assert text["reflexes so far"] == "LTD 5.0%  ETD 0.0%  ETO 0.0%  LTO 0.0%"
    assert text["pitch range, last stride"] == " 3.00 deg  (stride 0.20 s)"
    assert text["FL phase"] == "0.45  stance  "
    tick.record(recorder, 0.5, phase=0.5 * math.pi, contact=(0, 1, 1, 1), reflex=("eto", "FL"))
    states = state.leg_states()
    assert states[0] == (0.25, False, "eto") and states[2] == (0.25, True, None)
    assert dict(zip(*[state.overlay(0.5).labels, state.overlay(0.5).values], strict=True)
                )["FL phase"] == "0.25  swing   ETO"
    recorder.clear()  # a new rollout starts the sums anew
    tick.record(recorder, 0.0)
    assert state.overlay(0.0).values[-1] == "no complete stride yet"
    assert state.overlay(0.0).values[-2].startswith("LTD 0.0%")


def colour_mask(frame, rgba, tolerance=40):
    """Pixels within ``tolerance`` (0–255 per channel) of ``rgba``, above the legend strip."""
    target = np.array(rgba[:3]) * 255.0
    scene = frame[:-30].astype(float)
    return np.all(np.abs(scene - target) < tolerance, axis=2)


@pytest.mark.slow
def test_feet_and_overlay_follow_contact_and_reflex(tmp_path):
    import mujoco

    model, _ = morti_model()
    data = mujoco.MjData(model)
    data.qpos[model.joint("rail_z").qposadr[0]] = 0.45  # stand the robot above the floor
    mujoco.mj_forward(model, data)
    recorder, tick = Recorder(10), FakeTick()
    try:
        writer = video.VideoWriter(model, data, tmp_path / "feet.mp4", fps=10,
                                   recorder=recorder)
    except video.GLUnavailableError as error:
        missing(f"no OpenGL backend for offscreen rendering: {error}")
    red = video.reflex_rgba()["ltd"]
    foot = model.geom("FL_foot").id
    with writer:
        tick.record(recorder, 0.1, contact=(1, 0, 1, 0))
        stance = writer._renderer.render(data, None)  # before painting: the model's own grey
        writer.capture()
        assert tuple(model.geom_rgba[foot]) == pytest.approx(video.STANCE_RGBA)
        assert tuple(model.geom_rgba[model.geom("FR_foot").id]) == pytest.approx(
            video.SWING_RGBA)
        assert tuple(model.site_rgba[model.site("FL_foot_site").id]) == pytest.approx(
            video.STANCE_RGBA)
        first_text = list(writer.last_overlay.values)
        frame_a = writer._renderer.render(data, writer.last_overlay)
        data.time = 1.5
        tick.record(recorder, 1.5, contact=(1, 0, 1, 0), reflex=("ltd", "FL"))
        writer.capture()
        assert tuple(model.geom_rgba[foot]) == pytest.approx(red)
        assert writer.last_overlay.values[1].endswith("LTD")
        frame_b = writer._renderer.render(data, writer.last_overlay)
    assert writer.last_overlay.values != first_text
    # the reflex's red shows on the foot in the scene, not before; the blue of stance before
    assert colour_mask(frame_b, red).sum() > 20 and colour_mask(frame_a, red).sum() == 0
    assert colour_mask(frame_a, video.STANCE_RGBA).sum() > 20
    assert colour_mask(stance, video.STANCE_RGBA).sum() == 0
    # the overlay's text changed pixels in its box (top left), the time and FL's line
    box = (slice(0, 180), slice(0, 400))
    assert np.abs(frame_a[box].astype(int) - frame_b[box].astype(int)).max() > 100
    assert (frame_a[box].min(axis=2) > 200).sum() > 100  # white text drawn


@pytest.mark.parametrize("stepped", [False, True])
@pytest.mark.slow
def test_the_robot_is_in_view_on_flat_and_stepped_floors(stepped):
    """A floor of boxes makes the model's extent 220 m, and MuJoCo's near clipping plane
    (1 % of it) would hide everything within 2.2 m of the camera: the renderer caps it."""
    import mujoco

    from morti_lab.robots.world import HeightStep, build_world

    model, _ = morti_model(build_world([HeightStep(0.5, 0.03)]) if stepped else None)
    data = mujoco.MjData(model)
    data.qpos[model.joint("rail_z").qposadr[0]] = 0.45
    mujoco.mj_forward(model, data)
    red = (1.0, 0.0, 0.0, 1.0)
    model.geom_rgba[model.geom("FL_foot").id] = red
    try:
        renderer = video.OffscreenRenderer(model)
    except video.GLUnavailableError as error:
        missing(f"no OpenGL backend for offscreen rendering: {error}")
    try:
        frame = renderer.render(data)
    finally:
        renderer.close()
    assert model.vis.map.znear * model.stat.extent <= video.CLIP_NEAR_M + 1e-12
    assert colour_mask(frame, red, tolerance=80).sum() > 20
