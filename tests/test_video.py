"""Offscreen video of MuJoCo rollouts: frames rendered headless and encoded as MP4, read back
with imageio; the rollout task's ``task.render`` writes rollout.mp4 with one frame per 1/fps."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import missing, require

from morti_lab.config import ConfigError
from morti_lab.plots import video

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


def test_render_video_writes_one_frame_per_qpos_row(ball_model, tmp_path):
    qpos = np.tile(ball_model.qpos0, (7, 1))
    qpos[:, 2] = np.linspace(0.5, 0.1, 7)
    path = tmp_path / "ball.mp4"
    assert video.render_video(ball_model, qpos, path, fps=10, width=64, height=48) == 7
    frames = read_frames(path)
    assert len(frames) == 7
    assert frames[0].shape == (48, 64, 3)
    assert frames[0].std() > 0  # a scene was drawn, not a blank buffer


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
    from morti_lab.results.rollout_result import RolloutResult

    overrides = [
        "task=rollout",
        "task.entrainment_s=0.2",
        "task.evaluation_s=0.3",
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
