"""Video of a MuJoCo rollout, rendered offscreen (headless: EGL or OSMesa) and encoded as MP4
with imageio-ffmpeg, and MuJoCo's interactive viewer for a desktop.

:class:`VideoWriter` follows a live ``MjData`` (call :meth:`VideoWriter.update` every control tick;
it renders a frame whenever one is due at ``fps``); :func:`render_video` renders recorded qpos.
Given the rollout's :class:`~morti_lab.results.recorder.Recorder`, a frame also shows the
rollout's state (:class:`RolloutState`): the feet coloured by measured contact and by the reflex
acting on the leg, and an overlay with time, phases and the running cost terms. All of it is
computed only when a frame is rendered; the colours are visual (``model.geom_rgba``).
The GL backend is created explicitly, so it works whether or not ``mujoco`` is imported yet.
"""

from __future__ import annotations

import ctypes.util
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from morti_lab import LEGS
from morti_lab.config import ConfigError
from morti_lab.extras import require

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


CLIP_NEAR_M = 0.01
"""m: the camera's near clipping plane at most this far (MuJoCo's default is 1 % of the model's
extent, which a floor of boxes 220 m long makes 2.2 m: the robot would be clipped away)."""
CLIP_FAR_M = 50.0
"""m: the far clipping plane at most this far (the same default, 50 extents, is 11 km there)."""


class OffscreenRenderer:
    """RGB frames (height, width, 3) of a model's state seen by a camera tracking one body from
    the side (the robot's sagittal plane is x-z). Visual settings only of ``model`` are touched:
    the offscreen buffer grows to the frame size, the clipping planes are at most
    :data:`CLIP_NEAR_M` and :data:`CLIP_FAR_M` away, and a model without lights gets a
    brighter headlight."""

    def __init__(
        self, model: Any, width: int = 640, height: int = 480, track_body: str | int = 1,
        distance: float = 1.3, azimuth: float = 90.0, elevation: float = -15.0,
    ) -> None:
        import mujoco

        self._mujoco = mujoco
        self.model, self.width, self.height = model, width, height
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        extent = max(float(model.stat.extent), 1e-9)  # znear and zfar are in units of it
        model.vis.map.znear = min(float(model.vis.map.znear), CLIP_NEAR_M / extent)
        model.vis.map.zfar = min(float(model.vis.map.zfar), CLIP_FAR_M / extent)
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
        self._render_context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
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

    def render(self, data: Any, overlay: Overlay | None = None) -> np.ndarray:
        """The current frame of ``data`` (a new array, top row first), with ``overlay``'s text
        and swatches drawn over it."""
        mujoco = self._mujoco
        self._context.make_current()
        mujoco.mjv_updateScene(self.model, data, self._option, None, self.camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._viewport, self._scene, self._render_context)
        if overlay is not None:
            self._draw(overlay)
        mujoco.mjr_readPixels(self._pixels, None, self._viewport, self._render_context)
        return np.flipud(self._pixels).copy()

    def _draw(self, overlay: Overlay) -> None:
        mujoco, context = self._mujoco, self._render_context
        font = mujoco.mjtFont.mjFONT_NORMAL
        mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_TOPLEFT, self._viewport,
                           "\n".join(overlay.labels), "\n".join(overlay.values), context)
        if overlay.legend:
            # one swatch and name per foot colour along the bottom edge
            size, x = 14, 6
            for name, rgba in overlay.legend:
                mujoco.mjr_rectangle(mujoco.MjrRect(x, 6, size, size), *rgba[:3], 1.0)
                width = 16 + 10 * len(name)
                label = mujoco.MjrRect(x + size, 0, width, size + 12)
                mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, label, name, "",
                                   context)
                x += size + width + 10

    def close(self) -> None:
        """Free the GL resources (safe to call twice)."""
        if getattr(self, "_render_context", None) is not None:
            self._render_context.free()
            self._render_context = None
        if getattr(self, "_context", None) is not None:
            self._context.free()
            self._context = None


@dataclass(frozen=True)
class Overlay:
    """What a frame shows over the scene: ``labels`` and ``values`` (two columns of text, one
    line each, top left) and a ``legend`` of (name, rgba) swatches along the bottom."""

    labels: list[str]
    values: list[str]
    legend: tuple[tuple[str, tuple[float, float, float, float]], ...] = ()


STANCE_RGBA = (0.10, 0.25, 0.75, 1.0)
"""A foot in measured contact and no reflex acting: dark blue."""
SWING_RGBA = (0.92, 0.92, 0.92, 1.0)
"""A foot off the ground and no reflex acting: white."""


def reflex_rgba() -> dict[str, tuple[float, float, float, float]]:
    """Every registered reflex's colour (:func:`morti_lab.plots.figure.reflex_color`: Fig. 2d /
    4b for the built-ins) as RGBA."""
    from matplotlib.colors import to_rgba

    from morti_lab.plots.figure import reflex_color
    from morti_lab.reflexes.base import reflex_names

    colours = {}
    for name in reflex_names():
        colour = reflex_color(name)
        red, green, blue, alpha = to_rgba(colour)
        colours[name] = (float(red), float(green), float(blue), float(alpha))
    return colours


class RolloutState:
    """The rollout's state at the latest recorded tick, read from a
    :class:`~morti_lab.results.recorder.Recorder` when a frame is due: per leg the phase, the
    measured contact and the reflex acting (the first active one in the recorder's order), and
    the running cost terms: x_body (body x since the first recorded tick), the time-averaged
    reflex activity so far (percent, averaged over legs, as ``reflex_activity`` of result.json
    but counted from the start, entrainment included) and the pitch range of the last complete
    stride (between FL's last two phase wraps). Sums are kept between frames, so a frame costs
    the rows recorded since the previous one."""

    def __init__(self, recorder: Any) -> None:
        self.recorder = recorder
        self.reflexes: tuple[str, ...] = tuple(recorder.reflexes)
        index = {name: i for i, name in enumerate(recorder.columns)}
        self._t, self._x, self._pitch = index["t"], index["x"], index["pitch"]
        self._phase = [index[f"phase_{leg}"] for leg in LEGS]
        self._contact = [index[f"contact_{leg}"] for leg in LEGS]
        self._reflex = [[index[f"reflex_{r}_{leg}"] for leg in LEGS] for r in self.reflexes]
        colours = reflex_rgba()
        self.legend = (("stance", STANCE_RGBA), ("swing", SWING_RGBA),
                       *((r.upper(), colours[r]) for r in self.reflexes if r in colours))
        self._reset()

    def _reset(self) -> None:
        self._seen = 0
        self._active_ticks = np.zeros(len(self.reflexes))
        self._wraps: list[int] = []

    def _catch_up(self, rows: np.ndarray) -> None:
        """Fold the rows recorded since the last call into the running sums."""
        if len(rows) < self._seen:  # the recorder was cleared: a new rollout
            self._reset()
        new = rows[self._seen:]
        if len(new):
            for i, columns in enumerate(self._reflex):
                self._active_ticks[i] += float(np.sum(new[:, columns] > 0.5)) / len(LEGS)
            start = max(self._seen - 1, 0)
            phase = rows[start:, self._phase[0]]
            drops = np.flatnonzero(np.diff(phase) < -math.pi) + start + 1
            self._wraps = (self._wraps + drops.tolist())[-2:]
        self._seen = len(rows)

    def leg_states(self) -> list[tuple[float, bool, str | None]]:
        """Per leg (LEGS order): phase (cycles, 0–1), in contact, the reflex acting (or None)."""
        rows = self.recorder.rows
        if not len(rows):
            return [(0.0, False, None)] * len(LEGS)
        row = rows[-1]
        states = []
        for leg in range(len(LEGS)):
            acting = next((name for name, columns in zip(self.reflexes, self._reflex, strict=True)
                           if row[columns[leg]] > 0.5), None)
            phase = (float(row[self._phase[leg]]) / (2.0 * math.pi)) % 1.0
            states.append((phase, bool(row[self._contact[leg]] > 0.5), acting))
        return states

    def overlay(self, time_s: float) -> Overlay:
        """The text of a frame at simulated time ``time_s`` (s)."""
        rows = self.recorder.rows
        self._catch_up(rows)
        labels, values = ["time"], [f"{time_s:6.2f} s"]
        if not len(rows):
            return Overlay(labels, values)
        for leg, (phase, contact, acting) in zip(LEGS, self.leg_states(), strict=True):
            labels.append(f"{leg} phase")
            values.append(f"{phase:4.2f}  {'stance' if contact else 'swing '}"
                          f"  {acting.upper() if acting else ''}")
        x_body = float(rows[-1, self._x] - rows[0, self._x])
        labels.append("x_body")
        values.append(f"{x_body:6.3f} m")
        labels.append("reflexes so far")
        share = 100.0 * self._active_ticks / len(rows)
        values.append("  ".join(f"{r.upper()} {p:.1f}%"
                                for r, p in zip(self.reflexes, share, strict=True)))
        labels.append("pitch range, last stride")
        if len(self._wraps) == 2:
            first, last = self._wraps
            pitch = np.degrees(rows[first:last, self._pitch])
            period = float(rows[last, self._t] - rows[first, self._t])
            values.append(f"{np.ptp(pitch):5.2f} deg  (stride {period:.2f} s)")
        else:
            values.append("no complete stride yet")
        return Overlay(labels, values, self.legend)


class FootPainter:
    """Colours each leg's foot (the ``<leg>_foot`` segment and ``<leg>_dome`` geoms and the
    ``<leg>_foot_site``) by its state: :data:`STANCE_RGBA` in contact, :data:`SWING_RGBA` off
    the ground, the reflex's colour while a reflex acts. Writes ``model.geom_rgba`` and
    ``model.site_rgba`` only (visual)."""

    def __init__(self, model: Any) -> None:
        import mujoco

        self.model = model
        geom, site = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_SITE
        self.geoms = [[i for name in (f"{leg}_foot", f"{leg}_dome")
                       if (i := mujoco.mj_name2id(model, geom, name)) >= 0] for leg in LEGS]
        self.sites = [[i for i in [mujoco.mj_name2id(model, site, f"{leg}_foot_site")] if i >= 0]
                      for leg in LEGS]
        self._colours = reflex_rgba()

    @property
    def found(self) -> bool:
        """Whether the model has feet to paint (Morti's MJCF has)."""
        return any(self.geoms)

    def rgba(self, contact: bool, acting: str | None) -> tuple[float, float, float, float]:
        """The colour of a foot in contact (or not) with reflex ``acting`` (or None)."""
        if acting is not None:
            return self._colours.get(acting, (1.0, 0.0, 1.0, 1.0))
        return STANCE_RGBA if contact else SWING_RGBA

    def paint(self, states: list[tuple[float, bool, str | None]]) -> None:
        for geoms, sites, (_, contact, acting) in zip(self.geoms, self.sites, states,
                                                      strict=True):
            rgba = self.rgba(contact, acting)
            for i in geoms:
                self.model.geom_rgba[i] = rgba
            for i in sites:
                self.model.site_rgba[i] = rgba


class VideoWriter:
    """Writes an MP4 of a live simulation: :meth:`update` renders a frame whenever ``data.time``
    has reached the next frame time (every 1/fps simulated seconds); :meth:`capture` renders one
    unconditionally. With the rollout's ``recorder``, each frame has its feet coloured and the
    overlay of :class:`RolloutState`; without, the overlay shows the time only. Use as a context
    manager or call :meth:`close`."""

    def __init__(self, model: Any, data: Any, path: Path, fps: int = 30, width: int = 640,
                 height: int = 480, recorder: Any = None, **camera: Any) -> None:
        imageio = require("imageio.v2", "a rollout video")

        self.data, self.path, self.fps = data, Path(path), fps
        self.frames = 0
        self._next_time: float | None = None
        self.state = RolloutState(recorder) if recorder is not None else None
        self.feet = FootPainter(model) if recorder is not None else None
        self.last_overlay: Overlay | None = None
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
        time_s = float(self.data.time)
        if self.state is None:
            overlay = Overlay(["time"], [f"{time_s:6.2f} s"])
        else:
            overlay = self.state.overlay(time_s)
            if self.feet is not None and self.feet.found:
                self.feet.paint(self.state.leg_states())
        self.last_overlay = overlay
        self._writer.append_data(self._renderer.render(self.data, overlay))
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
def watch(backend: Any, video_path: Path | None, fps: int = 30, viewer: bool = False,
          recorder: Any = None) -> Iterator[list[Callable[[], None]]]:
    """Observers for a rollout loop (call each once per control tick): a :class:`VideoWriter` to
    ``video_path`` (its feet and overlay read from the rollout's ``recorder`` when given) and/or
    a :class:`LiveViewer` on the backend's ``model`` and ``data``; closed on exit. Without
    either, the list is empty. Problems are :class:`ConfigError`s."""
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
                opened.append(VideoWriter(model, data, video_path, fps, recorder=recorder))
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
