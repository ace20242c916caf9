"""Off-screen videos by replaying a Log (never inside the simulation loop).

**What a frame shows.** The flight seen by an automatically framed camera (:class:`AutoView`:
``overview`` from 60° above the horizon, or ``top``; every vehicle at least
:data:`MIN_VEHICLE_FRACTION` of the frame wide, followed when the flight is too wide for that),
a chase inset (bottom right, :class:`ChaseView`: the first vehicle, its line of sight kept clear
of the obstacles), every vehicle's trail over the whole flight in its figure colour, its
reference path and active waypoint, the formation virtual points, a blob shadow under each
vehicle, the obstacles (model geoms), a key (colour, vehicle, controller) and the time. Frames
are sampled at the video's own rate (default 30 fps), independent of the control and physics
rates: frame i shows the physics state at t = i/fps (:func:`frame_indices`), so the frame count
is ``floor(duration·fps) + 1``. ``camera`` may also be ``chase`` (full frame) or any camera of
the model by name (:func:`make_views`).

**How it is rendered, and why it is fast on a CPU.** One OpenGL context, one ``MjrContext`` and
two ``MjvScene`` (overview, chase); per frame (:class:`FrameRenderer`):

1. replay: ``qpos`` from the log, then ``mj_kinematics`` + ``mj_comPos`` + ``mj_camlight`` (all
   that drawing needs: poses, the subtree centre of mass that the ``trackcom`` chase camera
   follows, camera and light poses; no collision detection, no dynamics);
2. ``mjv_updateScene`` for each camera, then the overlay geoms appended to each scene;
3. ``mjr_render`` of the overview into the whole frame, ``mjr_render`` of the chase camera into
   a sub-viewport of the *same* framebuffer, the text with ``mjr_overlay`` (MuJoCo's own
   font, drawn by OpenGL);
4. one ``mjr_readPixels`` of the composed frame and a vertical flip.

Against a first version (two ``mujoco.Renderer``, ``mj_forward``, PIL text, 4× multisampling,
x264 at its default preset), this renders about three times as many frames per second on a
2-core machine with Mesa llvmpipe EGL (the numbers, and the cost of each stage, are in
BENCHMARKS.md's video section, written by ``bench/bench_render.py``). Where the time went: 4×
multisample anti-aliasing made llvmpipe's rasterisation and read-back about 2× slower
(``offsamples`` 4 → 0 in the default look); MuJoCo's default tessellation (28 slices) cost
about a fifth of the frame with three vehicles in two views (12 slices look the same at these
sizes); the second renderer cost a clear and read-back of its own framebuffer; PIL converted
the whole frame twice for two lines of text; x264's default preset took CPU from the renderer on
two cores (``veryfast`` gives about the same file size here at half the encoder time).
``mj_forward``, ``mjv_updateScene`` and the frame copies were never significant.

**The full look** (``full_look=True``, ``--full-look``): 4× multisampling, shadows from the sun
(2048² shadow map) and a floor reflection, for a GPU or a final cut. On llvmpipe shadow maps
and multisampling each cost a multiple of the default frame time (BENCHMARKS.md), which would
take the default below 30 fps, so the default look has blob shadows (:data:`BLOB_SHADOW_RGBA`)
instead.

**Backends.** ``mujoco.GLContext`` under ``MUJOCO_GL=egl`` (set by ``import mjquad`` unless the
user set another value). MUJOCO_GL is read once, when mujoco is imported, so when this process
cannot render, :func:`mjquad.flight.runner.write_video` retries in a child process with
``MUJOCO_GL=osmesa`` (:func:`render_in_subprocess`) when libOSMesa can be found, and says so;
when neither works, :class:`~mjquad.errors.RenderUnavailable` carries one line saying what to
install (:func:`unavailable_message`).

**Files.** mp4 (H.264, yuv420p, so width and height must be even) through mediapy pointed at
imageio-ffmpeg's bundled ffmpeg (no system ffmpeg needed); a GIF, on request, through Pillow at
:data:`GIF_FPS` frames/s (whole centiseconds per frame, so it plays at the flight's speed),
:data:`GIF_WIDTH_PX` wide (:class:`GifFrames`). Both are written under a temporary name and
renamed when complete. Campaign tiles get their verdict from :func:`draw_verdict`;
``mjquad view`` replays a run in MuJoCo's viewer (:class:`Replay`, :func:`view_run`).

Units: sizes in pixels (width × height), rates in frames per second, times in seconds, positions
in metres (world frame).
"""

from __future__ import annotations

import os
import time
import warnings
from typing import Iterator, Sequence

import mujoco
import numpy as np

from mjquad.errors import describe
from mjquad.video.backend import _unavailable
from mjquad.video.framing import DEFAULT_CAMERA, DEFAULT_FPS, DEFAULT_SIZE, INSET_BORDER_PX, INSET_FRACTION, INSET_MARGIN_PX, make_views
from mjquad.video.overlays import INSET_TRAIL_S, Overlay, _label_lines, blend_patch, make_key, vehicle_rgba

__all__ = [
    "MAX_SCENE_GEOMS",
    "FONT_SCALE_BY_HEIGHT",
    "DEFAULT_LOOK_SAMPLES",
    "FULL_LOOK_SAMPLES",
    "DEFAULT_LOOK_SLICES",
    "FULL_LOOK_SHADOW_PX",
    "FULL_LOOK_FLOOR_REFLECTANCE",
    "FULL_LOOK_HEADLIGHT",
    "FULL_LOOK_LIGHT_DIFFUSE",
    "STAGES",
    "frame_indices",
    "look_model",
    "replay_state",
    "FrameRenderer",
    "render_frames",
]

#: Most geoms per scene: the model's (a few dozen) plus the overlays (≈ 420 per vehicle).
MAX_SCENE_GEOMS = 3000


#: Text (time, scenario): MuJoCo font scale [%] chosen by frame height [px]: the first entry
#: whose height bound exceeds the frame height.
FONT_SCALE_BY_HEIGHT = ((200, 50), (400, 100), (10**9, 150))


#: Multisample anti-aliasing samples of the default look (0: none; llvmpipe renders 4× MSAA
#: about 2× slower) and of the full look.
DEFAULT_LOOK_SAMPLES = 0


FULL_LOOK_SAMPLES = 4


#: Default look: slices and stacks of the rendered spheres, cylinders and capsules (MuJoCo's
#: default 28 and 16; the vehicles' parts are a few dozen pixels wide at most, and fewer
#: triangles save about a fifth of llvmpipe's time with three vehicles in two views).
DEFAULT_LOOK_SLICES = (12, 8)


#: Full look: shadow map size [px], floor reflectance (0..1), and the light intensities (0..1)
#: that keep the floor from washing out to white once the sun's shadow pass adds its light:
#: headlight ambient and diffuse, and the diffuse of every model light.
FULL_LOOK_SHADOW_PX = 2048


FULL_LOOK_FLOOR_REFLECTANCE = 0.2


FULL_LOOK_HEADLIGHT = (0.3, 0.3)


FULL_LOOK_LIGHT_DIFFUSE = 0.5


#: Rendering stages timed by :class:`FrameRenderer` (wall seconds, summed over frames).
STAGES = ("replay", "scene", "overlay", "render_main", "render_inset", "text", "readback", "flip")


def frame_indices(log, fps: float) -> np.ndarray:
    """Physics index shown by each frame (−1 = the initial state), at the video's own rate.

    Frame i shows t = i/fps [s], i = 0 … floor(duration·fps), duration = N·physics_dt_s: the
    state after step round(t/physics_dt_s) − 1. Only ``fps`` and the duration matter, never the
    control rate.
    """
    duration = len(log.qpos) * log.physics_dt_s
    n_frames = int(np.floor(duration * fps + 1e-9)) + 1
    t = np.arange(n_frames) / fps
    return np.minimum(np.round(t / log.physics_dt_s).astype(int) - 1, len(log.qpos) - 1)


def look_model(model: mujoco.MjModel, size: tuple[int, int] = DEFAULT_SIZE, full_look: bool = False) -> mujoco.MjModel:
    """A copy of ``model`` set up for rendering at ``size`` (width, height) [px].

    The off-screen framebuffer is enlarged to ``size`` if needed (so a saved run can be rendered
    at any size). Default look: no multisampling, coarser tessellation
    (:data:`DEFAULT_LOOK_SLICES`); shadows and reflection are off in the arena. Full look: 4×
    multisampling, the model's tessellation, the lights cast shadows (and are dimmed to make
    room for them), the floor reflects.
    """
    m = model.__copy__()
    g = m.vis.global_
    g.offwidth = max(int(g.offwidth), int(size[0]))
    g.offheight = max(int(g.offheight), int(size[1]))
    if not full_look:
        m.vis.quality.offsamples = DEFAULT_LOOK_SAMPLES
        m.vis.quality.numslices, m.vis.quality.numstacks = DEFAULT_LOOK_SLICES
        return m
    m.vis.quality.offsamples = FULL_LOOK_SAMPLES
    m.vis.quality.shadowsize = FULL_LOOK_SHADOW_PX
    m.light_castshadow[:] = 1
    m.vis.headlight.ambient[:], m.vis.headlight.diffuse[:] = FULL_LOOK_HEADLIGHT
    m.light_diffuse[:] = FULL_LOOK_LIGHT_DIFFUSE
    fid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MATERIAL, "floor")
    if fid >= 0:
        m.mat_reflectance[fid] = FULL_LOOK_FLOOR_REFLECTANCE
    return m


def replay_state(model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray) -> None:
    """Put a logged ``qpos`` into ``data`` with what drawing needs: body and geom poses
    (``mj_kinematics``), subtree centres of mass for ``trackcom`` cameras (``mj_comPos``),
    camera and light poses (``mj_camlight``).
    """
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_camlight(model, data)


def _fixed_camera(model: mujoco.MjModel, name: str) -> mujoco.MjvCamera:
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if cid < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise ValueError(f"no camera named {name!r} in the model; expected one of {names}")
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
    cam.fixedcamid = cid
    return cam


def _font_scale(height: int) -> int:
    return next(s for h, s in FONT_SCALE_BY_HEIGHT if height < h)


class FrameRenderer:
    """Composes one video frame: overview, chase inset and text in one framebuffer, one read-back.

    Args:
        model: the compiled scene (use :func:`look_model` first; it is not modified).
        size: (width, height) [px], both even.
        camera: the main view: a camera name of the model, or an MjvCamera.
        chase: the inset's camera (a name or an MjvCamera), or None for no inset.

    The OpenGL context is bound to the creating thread. Raises RenderUnavailable (one line)
    when no context can be made. ``timings`` accumulates the wall seconds of each of
    :data:`STAGES`; ``frames`` counts rendered frames. Use as a context manager or call
    :meth:`close`.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        size: tuple[int, int] = DEFAULT_SIZE,
        camera: "str | mujoco.MjvCamera" = DEFAULT_CAMERA,
        chase: "str | mujoco.MjvCamera | None" = None,
    ):
        w, h = int(size[0]), int(size[1])
        if w <= 0 or h <= 0 or w % 2 or h % 2:
            raise ValueError(f"video size must be positive and even (H.264 yuv420p), got {w}x{h}")
        if w > model.vis.global_.offwidth or h > model.vis.global_.offheight:
            raise ValueError(f"video size {w}x{h} exceeds the model's off-screen buffer; use look_model()")
        self.model, self.width, self.height = model, w, h
        self.timings = dict.fromkeys(STAGES, 0.0)
        self.frames = 0
        self._gl = self._con = None
        # a camera is a name of the model's cameras or an MjvCamera (free cameras that the caller
        # moves between frames: the automatic views)
        self._cam = camera if isinstance(camera, mujoco.MjvCamera) else _fixed_camera(model, camera)
        self._chase = (chase if isinstance(chase, mujoco.MjvCamera) else _fixed_camera(model, chase)) if chase else None
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ctx_cls = getattr(mujoco, "GLContext", None)
                if ctx_cls is None:
                    raise RuntimeError("mujoco has no OpenGL context class (rendering disabled)")
                self._gl = ctx_cls(w, h)
                self._make_current()
                self._con = mujoco.MjrContext(model, _font_scale(h))
                mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        except Exception as e:
            self.close()
            raise _unavailable(os.environ.get("MUJOCO_GL", ""), describe(e)) from None
        self._opt = mujoco.MjvOption()
        self._scene = mujoco.MjvScene(model, MAX_SCENE_GEOMS)
        self._inset_scene = mujoco.MjvScene(model, MAX_SCENE_GEOMS) if chase else None
        self._full = mujoco.MjrRect(0, 0, w, h)
        iw = (int(w * INSET_FRACTION) // 2) * 2
        ih = (int(iw * h / w) // 2) * 2
        m, b = INSET_MARGIN_PX, INSET_BORDER_PX
        self._inset = mujoco.MjrRect(w - m - iw, m, iw, ih)  # OpenGL: origin bottom left
        self._border = mujoco.MjrRect(w - m - iw - b, m - b, iw + 2 * b, ih + 2 * b)
        self._buf = np.empty((h, w, 3), np.uint8)

    def render(
        self, data: mujoco.MjData, overlay=None, text: str = "", key: np.ndarray | None = None, inset_overlay=None
    ) -> np.ndarray:
        """One frame (H, W, 3) uint8, a new array, for ``data`` as set by :func:`replay_state`.

        ``overlay(scene)`` appends extra geoms to each scene (``inset_overlay``, if given, to
        the inset's instead); ``text`` (lines separated by
        newlines) is drawn top left on a translucent box; ``key`` (h, w, 4) uint8 RGBA, if
        given, is blended into the bottom-left corner.
        """
        if self._con is None:
            raise RuntimeError("render() after close()")
        tm = self.timings
        m, cat = self.model, mujoco.mjtCatBit.mjCAT_ALL
        t0 = time.perf_counter()
        mujoco.mjv_updateScene(m, data, self._opt, None, self._cam, cat, self._scene)
        if self._inset_scene is not None:
            mujoco.mjv_updateScene(m, data, self._opt, None, self._chase, cat, self._inset_scene)
        t1 = time.perf_counter()
        if overlay is not None:
            overlay(self._scene)
            if self._inset_scene is not None:
                (inset_overlay or overlay)(self._inset_scene)
        t2 = time.perf_counter()
        self._make_current()
        mujoco.mjr_render(self._full, self._scene, self._con)
        t3 = time.perf_counter()
        if self._inset_scene is not None:
            mujoco.mjr_rectangle(self._border, 1.0, 1.0, 1.0, 1.0)
            mujoco.mjr_render(self._inset, self._inset_scene, self._con)
        t4 = time.perf_counter()
        if text:
            mujoco.mjr_overlay(
                mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT, self._full, text, "", self._con
            )
        t5 = time.perf_counter()
        mujoco.mjr_readPixels(self._buf, None, self._full, self._con)  # waits for rasterisation
        t6 = time.perf_counter()
        frame = np.ascontiguousarray(self._buf[::-1])  # OpenGL rows are bottom-up
        if key is not None:
            blend_patch(frame, key, INSET_MARGIN_PX, y=self.height - INSET_MARGIN_PX - key.shape[0])
        t7 = time.perf_counter()
        for k, dt in zip(STAGES[1:], (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5, t7 - t6)):
            tm[k] += dt
        self.frames += 1
        return frame

    def _make_current(self) -> None:
        # every frame: renderers may interleave (and mujoco.Renderer changes the current
        # context); eglMakeCurrent of the current context costs about 10 µs
        self._gl.make_current()

    def close(self) -> None:
        """Free the OpenGL resources (idempotent)."""
        if self._con is not None:
            if self._gl is not None:
                self._make_current()
            self._con.free()
            self._con = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> "FrameRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


def render_frames(
    model: mujoco.MjModel,
    log,
    waypoints: Sequence[np.ndarray],
    *,
    qpos_adr: Sequence[int],
    label: str | Sequence[str],
    size: tuple[int, int] = DEFAULT_SIZE,
    fps: float = DEFAULT_FPS,
    camera: str = DEFAULT_CAMERA,
    chase: str | None = None,
    full_look: bool = False,
    max_frames: int | None = None,
    timings: dict[str, float] | None = None,
    hull_radius_m: Sequence[float] | None = None,
    obstacles=(),
    key: Sequence[str] | None = None,
) -> Iterator[np.ndarray]:
    """Yield the video's frames, (H, W, 3) uint8 each a new array, replaying ``log`` on ``model``.

    Args:
        model: the compiled scene the log was recorded on (not modified).
        log: a :class:`mjquad.simulation.log.Log` (``qpos`` at every physics step, ``qpos_initial``).
        waypoints: per vehicle, the (M, 3) points of its reference path [m] (see :class:`Overlay`).
        qpos_adr: per vehicle, the start of its free joint in ``qpos`` (see :class:`Overlay`).
        label: text under the time; a string is split into lines at " | ".
        size: (width, height) [px], both even.
        fps: video frame rate [frames/s].
        camera: ``overview`` (default) or ``top`` (framed on the flight), ``chase``, or a camera
            name of the model. See :func:`make_views`.
        chase: the inset's camera (``<vehicle>/chase``), None for none.
        full_look: shadow maps, reflection and anti-aliasing (slow without a GPU).
        max_frames: stop after this many frames (tests, benchmarks).
        timings: if given, receives the wall seconds per stage (:data:`STAGES`) and ``frames``.
        hull_radius_m: per vehicle [m] (framing, blob shadows).
        obstacles: the scenario's obstacles (the chase view keeps its line of sight clear of them).
        key: per vehicle, the text of its row in the key (e.g. "uav1: mpc"); None: no key.

    Rendering is deterministic: the same model and log give bit-identical frames.
    """
    m = look_model(model, size, full_look)
    data = mujoco.MjData(m)
    overlay = Overlay(log, waypoints, qpos_adr, hull_radius_m)
    idx = frame_indices(log, fps)
    if max_frames is not None:
        idx = idx[:max_frames]
    lines = _label_lines(label)
    per_tick = max(1, int(round(log.control_dt_s / log.physics_dt_s)))
    qinit = log.qpos_initial if log.qpos_initial is not None and len(log.qpos_initial) else m.qpos0
    main, inset = make_views(m, log, qpos_adr, waypoints=waypoints, size=size, camera=camera, chase=chase, hull_radius_m=hull_radius_m,
                             obstacles=obstacles, fps=fps)
    main_cam = main.cam if hasattr(main, "update") else main
    inset_cam = (inset.cam if hasattr(inset, "update") else inset) if inset is not None else None
    key_img = make_key([(t, vehicle_rgba(i)) for i, t in enumerate(key)], size[1]) if key else None
    with FrameRenderer(m, size, main_cam, inset_cam) as fr:
        replay_s = 0.0
        try:
            for n in idx:
                t0 = time.perf_counter()
                q = qinit if n < 0 else log.qpos[n]
                replay_state(m, data, q)
                for v in (main, inset):
                    if hasattr(v, "update"):
                        v.update(q)
                k = min(max(n, 0) // per_tick, len(log.t) - 1)
                replay_s += time.perf_counter() - t0
                t = (n + 1) * log.physics_dt_s
                yield fr.render(
                    data,
                    lambda scn, n=n, k=k, q=q: overlay.draw(scn, n, k, qpos=q),
                    "\n".join([f"t = {t:5.2f} s", *lines]),
                    key_img,
                    lambda scn, n=n, k=k, q=q: overlay.draw(scn, n, k, qpos=q, trail_s=INSET_TRAIL_S),
                )
        finally:
            if timings is not None:
                timings.update(fr.timings)
                timings["replay"] = replay_s
                timings["frames"] = fr.frames


