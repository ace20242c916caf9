"""Off-screen videos by replaying a Log (never inside the simulation loop).

Backend: ``mujoco.Renderer`` under ``MUJOCO_GL=egl`` (set by ``import mjquad`` unless the user
set another value). MUJOCO_GL is read once, when mujoco is imported, so when EGL cannot start
the render is retried in a child process with ``MUJOCO_GL=osmesa`` (``mjquad render``) and the
user is told; when neither works, :class:`~mjquad.errors.RenderUnavailable` carries one line
saying what to install.

Each frame shows the overview camera with a chase-camera inset, every vehicle's trail, the
reference path (waypoints), the formation virtual points, the obstacles (they are model geoms),
and the time and controller name. Frames are sampled at the video's own rate (default 30 fps),
independent of the control rate: frame i shows the physics state at t = i/fps.

mp4 goes through mediapy pointed at imageio-ffmpeg's bundled ffmpeg (no system ffmpeg
needed); a GIF, on request, through imageio (Pillow).

Speed: Mesa's software EGL renders 640×480 at about 40 fps with shadows and floor reflection
off and about 10 fps with them on, so the default look has both off; ``full_look=True``
turns them on (use it on a GPU).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from mjquad.errors import RenderUnavailable

#: Default video size [px] and rate [frames/s].
DEFAULT_SIZE = (640, 480)
DEFAULT_FPS = 30
#: Chase-camera inset as a fraction of the frame width.
INSET_FRACTION = 1.0 / 3.0
#: Trail length shown behind each vehicle [s] and spacing of its points [s].
TRAIL_S = 8.0
TRAIL_SPACING_S = 0.1
#: Largest GIF frame rate [frames/s] and GIF scale (GIFs are for previews).
GIF_MAX_FPS = 15
GIF_SCALE = 0.5
#: Colours (RGBA) of the overlays.
TRAIL_RGBA = ((0.1, 0.35, 0.9, 1.0), (0.95, 0.5, 0.1, 1.0), (0.15, 0.65, 0.2, 1.0), (0.8, 0.1, 0.2, 1.0))
WAYPOINT_RGBA = (0.9, 0.1, 0.1, 0.8)
VIRTUAL_RGBA = (0.6, 0.1, 0.8, 0.9)

INSTALL_HINT = (
    "no off-screen OpenGL backend: install Mesa's EGL (apt-get install libegl1 libgl1-mesa-dri) "
    "or OSMesa (apt-get install libosmesa6), or run with --no-video"
)


def ensure_ffmpeg() -> str:
    """Point mediapy at imageio-ffmpeg's bundled ffmpeg; returns its path."""
    import imageio_ffmpeg
    import mediapy

    exe = imageio_ffmpeg.get_ffmpeg_exe()
    mediapy.set_ffmpeg(exe)
    return exe


def check_backend() -> str:
    """Start a tiny renderer; returns the backend name or raises RenderUnavailable."""
    backend = os.environ.get("MUJOCO_GL", "")
    try:
        m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
        with mujoco.Renderer(m, 32, 32) as r:
            r.update_scene(mujoco.MjData(m))
            r.render()
    except Exception as e:  # FatalError, ImportError, AttributeError... (FACTS.md A2.1)
        raise RenderUnavailable(f"MUJOCO_GL={backend!r} cannot render ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); {INSTALL_HINT}") from None
    return backend


class Overlay:
    """Extra visual geoms drawn after update_scene: trails, waypoints, virtual points."""

    def __init__(self, log, waypoints: Sequence[np.ndarray], qpos_adr: Sequence[int]):
        self.log = log
        self.waypoints = [np.asarray(w, dtype=float) for w in waypoints]
        self.qpos_adr = list(qpos_adr)
        self.stride = max(1, int(round(TRAIL_SPACING_S / log.physics_dt_s)))
        self.trail_n = int(round(TRAIL_S / TRAIL_SPACING_S))
        has_wp = {i for i, w in enumerate(self.waypoints) if len(w)}
        self.virtual = [i for i in range(len(log.vehicle_names)) if i not in has_wp]

    def _add(self, scene, type_, size, pos, rgba) -> None:
        if scene.ngeom >= scene.maxgeom:
            return
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, type_, np.asarray(size, float), np.asarray(pos, float), np.eye(3).ravel(), np.asarray(rgba, np.float32))
        scene.ngeom += 1

    def _line(self, scene, a, b, rgba, width=2.0) -> None:
        if scene.ngeom >= scene.maxgeom:
            return
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.asarray(rgba, np.float32))
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width, np.asarray(a, float), np.asarray(b, float))
        scene.ngeom += 1

    def draw(self, scene, n: int, k: int) -> None:
        """Add the overlays for physics index n (state after step n; −1 = initial), tick k."""
        log = self.log
        for i, adr in enumerate(self.qpos_adr):
            rgba = TRAIL_RGBA[i % len(TRAIL_RGBA)]
            if n > 0:
                lo = max(0, n - self.stride * self.trail_n)
                pts = log.qpos[lo : n + 1 : self.stride, adr : adr + 3]
                for a, b in zip(pts[:-1], pts[1:]):
                    self._line(scene, a, b, rgba)
            wps = self.waypoints[i]
            for a, b in zip(wps[:-1], wps[1:]):
                self._line(scene, a, b, (*rgba[:3], 0.5), 1.0)
            for w in wps[1:]:
                self._add(scene, mujoco.mjtGeom.mjGEOM_SPHERE, (0.05, 0, 0), w, WAYPOINT_RGBA)
        if len(log.ref) and k >= 0:
            for i in self.virtual:
                self._add(scene, mujoco.mjtGeom.mjGEOM_SPHERE, (0.06, 0, 0), log.ref[min(k, len(log.ref) - 1), i], VIRTUAL_RGBA)


def frame_indices(log, fps: float) -> np.ndarray:
    """Physics index shown by each frame (−1 = the initial state), at the video's own rate."""
    duration = len(log.qpos) * log.physics_dt_s
    n_frames = int(np.floor(duration * fps + 1e-9)) + 1
    t = np.arange(n_frames) / fps
    return np.round(t / log.physics_dt_s).astype(int) - 1


def _text(frame: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    dr = ImageDraw.Draw(img)
    y = 6
    for line in lines:
        dr.rectangle((4, y - 2, 10 + 7 * len(line), y + 12), fill=(0, 0, 0))
        dr.text((8, y), line, fill=(255, 255, 255))
        y += 16
    return np.asarray(img)


def render_frames(
    model: mujoco.MjModel,
    log,
    waypoints: Sequence[np.ndarray],
    qpos_adr: Sequence[int],
    label: str,
    size: tuple[int, int] = DEFAULT_SIZE,
    fps: float = DEFAULT_FPS,
    camera: str = "overview",
    chase: str | None = None,
    full_look: bool = False,
    max_frames: int | None = None,
):
    """Yield frames (H, W, 3) uint8 replaying ``log`` on ``model``."""
    w, h = int(size[0]), int(size[1])
    if w % 2 or h % 2:
        raise ValueError(f"video size must be even (H.264 yuv420p), got {w}x{h}")
    model = _look(model, full_look)
    data = mujoco.MjData(model)
    overlay = Overlay(log, waypoints, qpos_adr)
    idx = frame_indices(log, fps)
    if max_frames is not None:
        idx = idx[:max_frames]
    iw = (int(w * INSET_FRACTION) // 2) * 2
    ih = (int(h * INSET_FRACTION) // 2) * 2
    main = mujoco.Renderer(model, h, w)
    inset = mujoco.Renderer(model, ih, iw) if chase else None
    try:
        per_tick = max(1, int(round(log.control_dt_s / log.physics_dt_s)))
        for n in idx:
            data.qpos[:] = log.qpos_initial if n < 0 else log.qpos[n]
            mujoco.mj_forward(model, data)
            k = min(max(n, 0) // per_tick, len(log.t) - 1)
            main.update_scene(data, camera=camera)
            overlay.draw(main.scene, n, k)
            frame = main.render().copy()
            if inset is not None:
                inset.update_scene(data, camera=chase)
                overlay.draw(inset.scene, n, k)
                sub = inset.render()
                frame[h - ih - 6 : h - 6, w - iw - 6 : w - 6] = sub
                frame[h - ih - 8 : h - ih - 6, w - iw - 8 : w - 4] = 255
            t = (n + 1) * log.physics_dt_s
            yield _text(frame, [f"t = {t:5.2f} s", label])
    finally:
        main.close()
        if inset is not None:
            inset.close()


def _look(model: mujoco.MjModel, full_look: bool) -> mujoco.MjModel:
    if not full_look:
        return model
    m = model.__copy__()
    m.vis.quality.shadowsize = 4096
    m.light_castshadow[:] = 1
    fid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MATERIAL, "floor")
    if fid >= 0:
        m.mat_reflectance[fid] = 0.2
    return m


def write_video(frames, path: Path, fps: float = DEFAULT_FPS, gif_path: Path | None = None) -> int:
    """Stream frames to an mp4 (mediapy, H.264) and optionally a GIF; returns the frame count.

    Files are written under a temporary name and renamed when complete.
    """
    import mediapy

    ensure_ffmpeg()
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    gif_frames = []
    gif_every = max(1, int(np.ceil(fps / GIF_MAX_FPS)))
    count = 0
    writer = None
    try:
        for fr in frames:
            if writer is None:
                writer = mediapy.VideoWriter(tmp, shape=fr.shape[:2], fps=fps, codec="h264")
                writer.__enter__()
            writer.add_image(fr)
            if gif_path is not None and count % gif_every == 0:
                gif_frames.append(fr[:: int(1 / GIF_SCALE), :: int(1 / GIF_SCALE)])
            count += 1
    finally:
        if writer is not None:
            writer.__exit__(None, None, None)
    if count == 0:
        raise ValueError("no frames to write")
    tmp.replace(path)
    if gif_path is not None:
        import imageio.v3 as iio

        gtmp = Path(gif_path).with_name(Path(gif_path).stem + ".tmp.gif")
        iio.imwrite(gtmp, np.stack(gif_frames), duration=1000.0 * gif_every / fps, loop=0)
        gtmp.replace(gif_path)
    return count


def render_in_subprocess(run_dir: Path, backend: str, extra: Sequence[str] = ()) -> subprocess.CompletedProcess:
    """Re-render a saved run in a child process with another MUJOCO_GL backend."""
    env = dict(os.environ, MUJOCO_GL=backend)
    env.pop("PYOPENGL_PLATFORM", None)
    return subprocess.run(
        [sys.executable, "-m", "mjquad.cli", "render", str(run_dir), *extra],
        env=env,
        capture_output=True,
        text=True,
    )
