"""Video of a MuJoCo rollout, rendered offscreen (headless: EGL or OSMesa) and encoded as MP4
with imageio-ffmpeg, and MuJoCo's interactive viewer for a desktop.

:class:`VideoWriter` follows a live ``MjData`` (call :meth:`VideoWriter.update` every control tick;
it renders a frame whenever one is due at ``fps``); :func:`render_video` renders recorded qpos.
The GL backend is created explicitly, so it works whether or not ``mujoco`` is imported yet.
"""

from __future__ import annotations

import ctypes.util
import logging
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from morti_lab.config import ConfigError

DEBIAN_PACKAGES = "libosmesa6 libegl1 libgl1 libgl1-mesa-dri"
_EGL_VENDOR_DIRS = (Path("/usr/share/glvnd/egl_vendor.d"), Path("/etc/glvnd/egl_vendor.d"))


class GLUnavailableError(RuntimeError):
    """No OpenGL backend MuJoCo can render offscreen with."""


def gl_backend() -> str:
    """The GL backend to render with, stored in ``MUJOCO_GL`` when that is unset.

    ``MUJOCO_GL`` if set; else ``glfw`` with a display; else ``egl`` on an NVIDIA GPU, then
    ``osmesa`` (software), then ``egl`` through Mesa, whichever is installed first.
    """
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if chosen:
        return chosen
    has_egl = ctypes.util.find_library("EGL") is not None
    if os.environ.get("DISPLAY"):
        chosen = "glfw"
    elif has_egl and _nvidia_egl():
        chosen = "egl"
    elif ctypes.util.find_library("OSMesa") is not None:
        chosen = "osmesa"
    elif has_egl:
        chosen = "egl"
    else:
        raise GLUnavailableError(
            "no display and neither libOSMesa nor libEGL is installed; on Debian/Ubuntu: "
            f"apt-get install {DEBIAN_PACKAGES}")
    os.environ["MUJOCO_GL"] = chosen
    return chosen


def _nvidia_egl() -> bool:
    return any(any(folder.glob("*nvidia*.json")) for folder in _EGL_VENDOR_DIRS if folder.is_dir())


def _gl_context(backend: str, width: int, height: int) -> Any:
    logging.getLogger("OpenGL").setLevel(logging.WARNING)
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    elif backend == "glfw":
        from mujoco.glfw import GLContext
    else:
        raise GLUnavailableError(f"MUJOCO_GL={backend!r}: use egl, osmesa or glfw")
    return GLContext(width, height)


class OffscreenRenderer:
    """RGB frames (height, width, 3) of a model's state seen by a camera tracking one body from
    the side (the robot's sagittal plane is x-z). Visual settings only of ``model`` are touched:
    the offscreen buffer grows to the frame size, and a model without lights gets a brighter
    headlight."""

    def __init__(
        self, model: Any, width: int = 640, height: int = 480, track_body: str | int = 1,
        distance: float = 1.6, azimuth: float = 90.0, elevation: float = -10.0,
    ) -> None:
        import mujoco

        self._mujoco = mujoco
        self.model, self.width, self.height = model, width, height
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        if model.nlight == 0:
            model.vis.headlight.ambient[:] = 0.4
            model.vis.headlight.diffuse[:] = 0.7
        try:
            self._context = _gl_context(gl_backend(), width, height)
            self._context.make_current()
        except (ImportError, OSError, RuntimeError, AttributeError) as error:
            backend = os.environ.get("MUJOCO_GL")
            raise GLUnavailableError(f"cannot create an OpenGL context for offscreen rendering "
                                     f"(MUJOCO_GL={backend}): {error}") from error
        self._scene = mujoco.MjvScene(model, maxgeom=10000)
        self._render_context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._render_context)
        self._viewport = mujoco.MjrRect(0, 0, width, height)
        self._option = mujoco.MjvOption()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.camera.trackbodyid = (track_body if isinstance(track_body, int) else
                                   mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, track_body))
        self.camera.distance = distance
        self.camera.azimuth, self.camera.elevation = azimuth, elevation
        self._pixels = np.zeros((height, width, 3), dtype=np.uint8)

    def render(self, data: Any) -> np.ndarray:
        """The current frame of ``data`` (a new array, top row first)."""
        mujoco = self._mujoco
        self._context.make_current()
        mujoco.mjv_updateScene(self.model, data, self._option, None, self.camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._viewport, self._scene, self._render_context)
        mujoco.mjr_readPixels(self._pixels, None, self._viewport, self._render_context)
        return np.flipud(self._pixels).copy()

    def close(self) -> None:
        """Free the GL resources (safe to call twice)."""
        if getattr(self, "_render_context", None) is not None:
            self._render_context.free()
            self._render_context = None
        if getattr(self, "_context", None) is not None:
            self._context.free()
            self._context = None


class VideoWriter:
    """Writes an MP4 of a live simulation: :meth:`update` renders a frame whenever ``data.time``
    has reached the next frame time (every 1/fps simulated seconds); :meth:`capture` renders one
    unconditionally. Use as a context manager or call :meth:`close`."""

    def __init__(self, model: Any, data: Any, path: Path, fps: int = 30, width: int = 640,
                 height: int = 480, **camera: Any) -> None:
        import imageio.v2 as imageio

        self.data, self.path, self.fps = data, Path(path), fps
        self.frames = 0
        self._next_time: float | None = None
        self._renderer = OffscreenRenderer(model, width, height, **camera)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = imageio.get_writer(self.path, fps=fps, codec="libx264", quality=7,
                                          macro_block_size=2, ffmpeg_log_level="error")

    def update(self) -> None:
        """Render a frame if one is due at the current simulated time."""
        now = float(self.data.time)
        if self._next_time is None or now + 1e-9 >= self._next_time:
            self.capture()
            self._next_time = (now if self._next_time is None else self._next_time) + 1.0 / self.fps

    def capture(self) -> None:
        """Render the current state as the next frame."""
        self._writer.append_data(self._renderer.render(self.data))
        self.frames += 1

    def close(self) -> None:
        """Finish the MP4 and free the renderer."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        self._renderer.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def render_video(model: Any, qpos: np.ndarray, path: Path, fps: int = 30, width: int = 640,
                 height: int = 480, **camera: Any) -> int:
    """Write an MP4 with one frame per row of ``qpos`` (frames, nq); returns the frame count."""
    import mujoco

    data = mujoco.MjData(model)
    with VideoWriter(model, data, path, fps, width, height, **camera) as video:
        for row in np.atleast_2d(qpos):
            data.qpos[:] = row
            mujoco.mj_forward(model, data)
            video.capture()
        return video.frames


class LiveViewer:
    """MuJoCo's interactive viewer on a desktop (``mujoco.viewer.launch_passive``), paced to the
    wall clock: call :meth:`update` every control tick; it syncs at about ``fps``."""

    def __init__(self, model: Any, data: Any, fps: float = 60.0) -> None:
        import mujoco.viewer

        self.data, self._period = data, 1.0 / fps
        self._handle = mujoco.viewer.launch_passive(model, data)
        self._start_wall, self._start_sim = time.perf_counter(), float(data.time)
        self._next_sync = 0.0

    @property
    def running(self) -> bool:
        """False once the window was closed."""
        return self._handle is not None and self._handle.is_running()

    def update(self) -> None:
        """Wait until the wall clock catches up with simulated time, and redraw when due."""
        elapsed_sim = float(self.data.time) - self._start_sim
        if elapsed_sim < self._next_sync or not self.running:
            return
        lag = elapsed_sim - (time.perf_counter() - self._start_wall)
        if lag > 0:
            time.sleep(lag)
        self._handle.sync()
        self._next_sync = elapsed_sim + self._period

    def close(self) -> None:
        """Close the viewer window."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None


@contextmanager
def watch(backend: Any, video_path: Path | None, fps: int = 30, viewer: bool = False
          ) -> Iterator[list[Callable[[], None]]]:
    """Observers for a rollout loop (call each once per control tick): a :class:`VideoWriter` to
    ``video_path`` and/or a :class:`LiveViewer` on the backend's ``model`` and ``data``; closed
    on exit. Without either, the list is empty. Problems are :class:`ConfigError`s."""
    key = "task.render" if video_path is not None else "task.viewer"
    if video_path is None and not viewer:
        yield []
        return
    model, data = getattr(backend, "model", None), getattr(backend, "data", None)
    if model is None or data is None:
        raise ConfigError(key, True, "needs a MuJoCo backend (backend=mujoco)")
    opened: list[Any] = []
    try:
        if video_path is not None:
            try:
                opened.append(VideoWriter(model, data, video_path, fps))
            except GLUnavailableError as error:
                raise ConfigError("task.render", True, str(error)) from None
        if viewer:
            if sys.platform.startswith("linux") and not (
                    os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
                raise ConfigError("task.viewer", True, "needs a desktop: neither DISPLAY nor "
                                  "WAYLAND_DISPLAY is set (task.render=true writes a video)")
            try:
                opened.append(LiveViewer(model, data))
            except Exception as error:  # glfw reports a missing display in several ways
                raise ConfigError("task.viewer", True,
                                  f"cannot open MuJoCo's viewer (it needs a desktop): {error}"
                                  ) from None
        yield [watcher.update for watcher in opened]
    finally:
        for watcher in opened:
            watcher.close()
