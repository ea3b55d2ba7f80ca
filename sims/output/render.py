"""Camera frames of a finished flight, rendered offscreen by MuJoCo, and an H.264 video of them.

A flight is not re-simulated: each frame's state row is written into the model's ``qpos`` (position and
the Eq. 1 quaternion of the recorded Euler angles), ``mj_forward`` places the bodies and the tracking
camera, and MuJoCo's OpenGL renderer draws the scene into an offscreen buffer.

Headless OpenGL. ``sims/__init__.py`` sets ``MUJOCO_GL=disable`` when the user chose nothing (importing
dm_control without a display otherwise warns loudly), and ``mujoco`` reads ``MUJOCO_GL`` once, when it is
first imported: after that ``mujoco.Renderer`` has no context class at all (``AttributeError: ... has no
attribute 'GLContext'``). So this module does not go through ``mujoco.Renderer``: it creates the GL context
itself (EGL, or OSMesa or GLFW when ``MUJOCO_GL`` asks for one) and drives the same MuJoCo calls the
renderer makes (``mjv_updateScene``, ``mjr_render``, ``mjr_readPixels``). That works whatever was imported
first. On Debian or Ubuntu, EGL with Mesa's software rasteriser needs
``apt-get install libegl1 libopengl0 libgl1-mesa-dri``; OSMesa (``MUJOCO_GL=osmesa``) needs ``libosmesa6``.
Without them ``RenderUnavailable`` says so in one line.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import Any, Callable

import mujoco
import numpy as np

from models.loader import load_model
from models.state import quat_wxyz_from_euler
from sims.flight.result import FlightResult

__all__ = ["DEFAULT_CAMERA", "FlightRenderer", "RenderUnavailable", "gl_backend", "render_frames", "write_video"]

#: The tracking camera of models/quadrotor.xml.
DEFAULT_CAMERA = "track"
_INSTALL_HINTS = {
    "egl": "headless EGL on Debian/Ubuntu needs `apt-get install libegl1 libopengl0 libgl1-mesa-dri`",
    "osmesa": "OSMesa on Debian/Ubuntu needs `apt-get install libosmesa6`",
    "glfw": "GLFW needs a display; on a headless machine use MUJOCO_GL=egl",
}


#: ``MUJOCO_GL`` values that name no backend in particular (dm_control's spellings of off, on and unset).
_ANY_BACKEND = ("", "0", "1", "disable", "disabled", "enable", "enabled", "false", "off", "on", "true")


class RenderUnavailable(RuntimeError):
    """No OpenGL context can be created for offscreen rendering on this machine."""


def gl_backend() -> str:
    """The OpenGL backend rendering uses: ``MUJOCO_GL`` if it names one (egl, osmesa, glfw), else egl.

    ``disable`` (what ``sims`` sets when the user chose nothing) means "nothing renders unless asked", and a
    call into this module is the asking, so it falls back to EGL, which needs no display; so do the other
    values that name no backend (``on``, ``1``). ``RenderUnavailable`` for any other name.
    """
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    if requested in ("egl", "osmesa", "glfw"):
        return requested
    if requested not in _ANY_BACKEND:
        raise RenderUnavailable(f"MUJOCO_GL={requested} is not an OpenGL backend MuJoCo renders with; choose egl, "
                                f"osmesa or glfw")
    return "egl"


def _gl_context(width: int, height: int) -> Any:
    backend = gl_backend()
    try:
        if backend == "egl":
            from mujoco.egl import GLContext
        elif backend == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            from mujoco.glfw import GLContext
        context = GLContext(width, height)
        context.make_current()
    # Any failure here (a missing library is an ImportError or OSError, no device a RuntimeError, PyOpenGL
    # raises its own GLError) means the same thing to the caller: there is no GL to render with.
    except Exception as error:  # noqa: BLE001
        reason = " ".join(str(error).split()) or type(error).__name__
        _drop_quietly(error)
        raise RenderUnavailable(f"cannot create an OpenGL context with MUJOCO_GL={backend} ({reason}); "
                                f"{_INSTALL_HINTS[backend]}") from None
    return context


def _drop_quietly(error: BaseException) -> None:
    """Frees ``error``'s traceback now, with the errors raised while it is freed silenced.

    A ``GLContext`` whose ``__init__`` failed is kept alive by the traceback, and its ``__del__`` then fails too
    (mujoco.osmesa's reads an attribute ``__init__`` never set), printing "Exception ignored in ..." with a
    traceback after the one-line ``RenderUnavailable``.
    """
    hook = sys.unraisablehook
    sys.unraisablehook = lambda unraisable: None
    try:
        error.__traceback__ = None
    finally:
        sys.unraisablehook = hook


def frame_rows(result: FlightResult, fps: float) -> np.ndarray:
    """(m,) indices of the state rows shown by frames at the absolute times k / fps within the flight.

    Frame k is taken at t_k = k / fps for every integer k with time[0] <= t_k < time[-1] + control_period,
    and shows the state at the start of the period holding t_k. Anchoring t_k to absolute time (not to the
    first row) makes rendering a flight chunk by chunk give exactly the frames of rendering it whole.
    """
    if not (math.isfinite(fps) and fps > 0.0):
        raise ValueError(f"fps must be a positive number of frames per second, got {fps!r}")
    if fps * result.control_period > 1.0 + 1e-12:
        raise ValueError(f"fps {fps:g} is above the control rate {1.0 / result.control_period:g} Hz: "
                         "frames would repeat states; choose a lower fps")
    if result.n_periods == 0:
        return np.zeros(0, dtype=int)
    # Tolerance of a millionth of a period: row times are k * dt in floating point, and a frame landing
    # on a period boundary belongs to the period that starts there.
    eps = 1e-6 * result.control_period
    first = math.ceil((result.time[0] - eps) * fps)
    end = result.time[-1] + result.control_period - eps
    last = math.floor(end * fps)
    if last / fps >= end:
        last -= 1
    times = np.arange(first, last + 1) / fps
    rows = np.searchsorted(result.time, times + eps, side="right") - 1
    return rows.clip(0, result.n_periods - 1)


class FlightRenderer:
    """An offscreen renderer of flight states through one named MJCF camera; keeps its GL context open.

    Use it to render a flight chunk by chunk while it flies (one GL context for the whole flight), or once
    through ``render_frames``. Close it (or use ``with``) to free the context.
    """

    def __init__(self, model: mujoco.MjModel | None = None, *, width: int = 320, height: int = 240,
                 camera: str = DEFAULT_CAMERA) -> None:
        self.model = model if model is not None else load_model()
        buffer_width, buffer_height = self.model.vis.global_.offwidth, self.model.vis.global_.offheight
        if not (isinstance(width, int) and isinstance(height, int) and width > 0 and height > 0):
            raise ValueError(f"frame size must be positive whole pixels, got {width!r} x {height!r}")
        if width > buffer_width or height > buffer_height:
            raise ValueError(f"frame {width} x {height} exceeds the model's offscreen buffer {buffer_width} x "
                             f"{buffer_height} (<visual><global offwidth=... offheight=.../> in the MJCF)")
        cameras = [self.model.camera(i).name for i in range(self.model.ncam)]
        if camera not in cameras:
            raise ValueError(f"no camera {camera!r} in the model; it has {cameras}")
        self.width, self.height, self.camera = width, height, camera
        self._data = mujoco.MjData(self.model)
        self._context = _gl_context(width, height)
        self._scene = mujoco.MjvScene(self.model, maxgeom=1000)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = self.model.camera(camera).id
        try:
            self._mjr = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_150)
        except mujoco.FatalError as error:
            # A context that was made but renders nothing: GLFW without a display only warns when it fails.
            self._context.free()
            self._context = None
            backend = gl_backend()
            raise RenderUnavailable(f"cannot render with MUJOCO_GL={backend} ({' '.join(str(error).split())}); "
                                    f"{_INSTALL_HINTS[backend]}") from None
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._joint_qpos = self.model.jnt_qposadr[self.model.joint("root").id]

    def render_state(self, state: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 image of the vehicle at one (12,) state in ``models.STATE_NAMES`` order."""
        if self._context is None:
            raise RuntimeError("this FlightRenderer is closed")
        a = self._joint_qpos
        self._data.qpos[a:a + 3] = state[0:3]
        self._data.qpos[a + 3:a + 7] = quat_wxyz_from_euler(*state[6:9])
        mujoco.mj_forward(self.model, self._data)
        self._context.make_current()
        mujoco.mjv_updateScene(self.model, self._data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._mjr)
        pixels = np.empty((self.height, self.width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(pixels, None, self._rect, self._mjr)
        return np.flipud(pixels)  # OpenGL's first row is the bottom one

    def render(self, result: FlightResult, *, fps: float = 30.0,
               progress: Callable[[int, int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Frames of ``result`` at the absolute times k / fps (see ``frame_rows``).

        ``progress(done, total)`` is called after each frame (a frame takes milliseconds to tens of them).

        Returns:
          times: (m,) start of the period each frame shows, s (the frame's state is ``result.state`` there).
          frames: (m, H, W, 3) uint8 RGB images.
        """
        rows = frame_rows(result, fps)
        frames = np.empty((len(rows), self.height, self.width, 3), dtype=np.uint8)
        for i, row in enumerate(rows):
            frames[i] = self.render_state(result.state[row])
            if progress is not None:
                progress(i + 1, len(rows))
        return result.time[rows].copy(), frames

    def close(self) -> None:
        """Frees the MuJoCo render context and the GL context; safe to call twice."""
        if self._context is not None:
            self._context.make_current()
            self._mjr.free()
            self._context.free()
            self._context = None

    def __enter__(self) -> FlightRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def render_frames(result: FlightResult, *, fps: float = 30.0, width: int = 320, height: int = 240,
                  camera: str = DEFAULT_CAMERA, model: mujoco.MjModel | None = None,
                  progress: Callable[[int, int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Renders a finished flight offscreen: frames at the absolute times k / fps through ``camera``
    (``progress(done, total)`` after each).

    Returns:
      times: (m,) start of the control period each frame shows, s.
      frames: (m, height, width, 3) uint8 RGB.

    Raises:
      RenderUnavailable: no OpenGL context can be created (the message says what to install).
      ValueError: fps not positive or above the control rate, a size beyond the offscreen buffer, an
        unknown camera.
    """
    with FlightRenderer(model, width=width, height=height, camera=camera) as renderer:
        return renderer.render(result, fps=fps, progress=progress)


def write_video(path: str | Path, frames: np.ndarray, fps: float) -> Path:
    """Writes (m, H, W, 3) uint8 frames as an H.264 mp4 (yuv420p, plays everywhere) at ``fps``.

    Uses the ffmpeg that ships inside the imageio-ffmpeg wheel, so nothing needs installing system-wide.
    Returns the path.
    """
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ImportError("write_video needs imageio-ffmpeg: pip install 'acnfc-quadrotor[video]' "
                          "(or pip install imageio-ffmpeg)") from None
    path = Path(path)
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[3] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"frames must be (m, H, W, 3) uint8 RGB, got {frames.shape} {frames.dtype}")
    if len(frames) == 0:
        raise ValueError("no frames to write: the flight was shorter than one frame interval")
    if not (math.isfinite(fps) and fps > 0.0):
        raise ValueError(f"fps must be a positive number of frames per second, got {fps!r}")
    height, width = frames.shape[1:3]
    if width % 2 or height % 2:
        raise ValueError(f"H.264 (yuv420p) needs an even width and height, got {width} x {height}")
    if not path.parent.is_dir():
        raise ValueError(f"video folder does not exist: {path.parent}")
    # macro_block_size=2: keep the size as rendered (the default 16 would rescale e.g. 1280 x 720 frames).
    writer = imageio_ffmpeg.write_frames(str(path), (width, height), fps=fps, codec="libx264",
                                         pix_fmt_out="yuv420p", macro_block_size=2, quality=None,
                                         output_params=["-crf", "20"])
    writer.send(None)
    try:
        for frame in frames:
            writer.send(np.ascontiguousarray(frame))
    finally:
        writer.close()
    return path
