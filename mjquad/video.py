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
x264 at its default preset), on the same 2-core machine (Mesa llvmpipe EGL), three vehicles at
640×480, end to end into the mp4: about 13 fps before, about 37 fps after, so the 50 s
formation video takes about 40 s instead of about 2 minutes (``bench/bench_render.py`` has the
current numbers and the per-stage costs). Where the time went: 4× multisample anti-aliasing
made llvmpipe's rasterisation and read-back about 2× slower (``offsamples`` 4 → 0 in the
default look); MuJoCo's default tessellation (28 slices) cost about a fifth of the frame with
three vehicles in two views (12 slices look the same at these sizes); the second renderer
cost a clear and read-back of its own framebuffer; PIL converted the whole frame twice for two
lines of text; x264's default preset took CPU from the renderer on two cores (``veryfast``
gives about the same file size here at half the encoder time). ``mj_forward``,
``mjv_updateScene`` and the frame copies were never significant (well under 1 ms).

**The full look** (``full_look=True``, ``--full-look``): 4× multisampling, shadows from the sun
(2048² shadow map) and a floor reflection; about 6 fps on llvmpipe, for a GPU or a final cut.
Shadow maps alone cost 2.3–8× the default frame time on llvmpipe and 2× multisampling 1.7–3.9×
(``bench/bench_render.py``, three runs on a shared 2-core machine), which would take the default
below 30 fps, so the default look has blob shadows (:data:`BLOB_SHADOW_RGBA`) instead.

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

import contextlib
import ctypes.util
import errno
import os
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Iterable, Iterator, Sequence

import mujoco
import numpy as np

from mjquad.errors import ConfigError, RenderUnavailable, describe
from mjquad.files import tmp_name

#: Default video size (width, height) [px] and rate [frames/s].
DEFAULT_SIZE = (640, 480)
DEFAULT_FPS = 30.0
#: Default view. ``overview`` and ``top`` are framed automatically on the flight (see
#: :func:`plan_view`); ``chase`` follows the first vehicle; any other name is a camera of the scene.
DEFAULT_CAMERA = "overview"
VIEWS = ("overview", "top", "chase")

#: Automatic framing: the camera's elevation [deg] (negative: looking down) and azimuth [deg]
#: (90: looking along +y, x to the right) of the overview and of the top view; the fraction of
#: the frame kept free around the flight's extent on each side.
OVERVIEW_ELEVATION_DEG = -60.0
TOP_ELEVATION_DEG = -89.0
VIEW_AZIMUTH_DEG = 90.0
FRAME_MARGIN = 0.06
#: Smallest on-screen size of a vehicle: its hull's diameter covers at least this fraction of
#: the frame width (32 px at 640×480, 16 px in a 320×240 campaign tile). At 32 px the four rotors
#: of the shipped vehicles (each about a fifth of the hull's diameter) are 6 px discs, so the
#: vehicle's attitude can still be read; a flight too wide for that at full view is followed
#: (the camera moves with the vehicles' centroid) instead of shrinking them further.
MIN_VEHICLE_FRACTION = 0.05
#: The floor is drawn from at most this far below the lowest point of the flight [m], so the
#: vehicles' shadows are in view without framing empty floor.
FLOOR_VIEW_M = 0.6
#: Hull radius [m] assumed when the caller gives none.
DEFAULT_HULL_RADIUS_M = 0.25

#: Chase-camera inset: width as a fraction of the frame width (same aspect ratio as the frame),
#: margin from the bottom-right corner and width of its white border [px].
INSET_FRACTION = 1.0 / 3.0
INSET_MARGIN_PX = 6
INSET_BORDER_PX = 2
#: Chase camera (a free camera tracking the vehicle): it keeps the offset of the vehicle's own
#: ``chase`` camera (distance and elevation) and turns about the vehicle, never faster than
#: CHASE_TURN_DEG_PER_S, to the azimuth nearest to the default (looking along +x) from which
#: its line of sight to the vehicle stays CHASE_CLEARANCE_M clear of every obstacle.
CHASE_DEFAULT_AZIMUTH_DEG = 0.0
CHASE_DEFAULT_DISTANCE_M = 2.4
CHASE_DEFAULT_ELEVATION_DEG = -24.0
CHASE_TURN_DEG_PER_S = 90.0
CHASE_CLEARANCE_M = 0.1
CHASE_AZIMUTH_STEP_DEG = 5.0
#: Points along the chase camera's line of sight tested against the obstacles.
SIGHT_SAMPLES = 48

#: Trails: each vehicle's whole flight in its own colour, a point every TRAIL_SPACING_S or, for
#: long flights, spaced so that a trail has at most TRAIL_MAX_SEGMENTS segments.
TRAIL_SPACING_S = 0.1
TRAIL_MAX_SEGMENTS = 400
#: The chase inset draws only the last INSET_TRAIL_S of each trail [s] (its view is a few metres
#: wide; the whole trail is in the main view), which halves the cost of the trails.
INSET_TRAIL_S = 8.0
#: Line widths [px] of the trails and of the reference path; sphere radii [m].
TRAIL_WIDTH_PX = 2.0
PATH_WIDTH_PX = 1.5
WAYPOINT_RADIUS_M = 0.04
ACTIVE_WAYPOINT_RADIUS_M = 0.09
VIRTUAL_POINT_RADIUS_M = 0.06
#: Colours (RGBA, 0..1): the vehicles' are mjquad.figures.style's palette (the figures' colours); the
#: reference path uses the vehicle's colour at PATH_ALPHA; inactive waypoints are grey, the
#: active one is the vehicle's colour.
PATH_ALPHA = 0.55
WAYPOINT_RGBA = (0.35, 0.35, 0.35, 0.8)
ACTIVE_ALPHA = 0.75
VIRTUAL_RGBA = (0.1, 0.1, 0.1, 0.85)
#: Blob shadow under each vehicle (a dark translucent disc on the floor, the hull's radius):
#: a depth cue at no measurable cost, where MuJoCo's shadow maps cost 2.3–8× (see the bench).
BLOB_SHADOW_RGBA = (0.0, 0.0, 0.0, 0.3)
BLOB_SHADOW_THICKNESS_M = 0.002
#: Most geoms per scene: the model's (a few dozen) plus the overlays (≈ 420 per vehicle).
MAX_SCENE_GEOMS = 3000

#: Text (time, scenario): MuJoCo font scale [%] chosen by frame height [px]: the first entry
#: whose height bound exceeds the frame height.
FONT_SCALE_BY_HEIGHT = ((200, 50), (400, 100), (10**9, 150))
#: The key (bottom left: a colour swatch and "name: controller" per vehicle): text height as a
#: fraction of the frame height, at least KEY_MIN_PX; background opacity.
KEY_TEXT_FRACTION = 0.032
KEY_MIN_PX = 9
KEY_BG_ALPHA = 0.6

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

#: H.264 encoding through libx264: preset and constant rate factor (lower = better, 23 is
#: x264's default). ``veryfast`` is about 2× cheaper than the default ``medium`` at about the
#: same size for these mostly static scenes; the encoder shares the CPU with llvmpipe.
X264_PRESET = "veryfast"
X264_CRF = 23
#: GIF frame rate [frames/s]: GIF stores frame delays in whole centiseconds, so 100/GIF_FPS
#: must be an integer (10, 20, 25, 50) or the GIF plays at the wrong speed; frames are picked
#: from the video's at the GIF's own times (nearest frame). Width of a GIF [px] (for a README;
#: a smaller video keeps its own size).
GIF_FPS = 20
GIF_WIDTH_PX = 480

#: Verdict band of a campaign tile: height as a fraction of the tile height (at least
#: VERDICT_MIN_PX) and its colour (RGB 0..255) per verdict; other verdicts are grey.
VERDICT_FRACTION = 0.09
VERDICT_MIN_PX = 12
VERDICT_RGB = {
    "success": (0, 158, 115),
    "collision": (200, 30, 30),
    "diverged": (230, 159, 0),
    "controller_failed": (204, 121, 167),
}
VERDICT_OTHER_RGB = (110, 110, 110)

INSTALL_HINT = (
    "install Mesa's EGL (apt-get install libegl1 libgl1-mesa-dri; MUJOCO_GL=egl, the default) "
    "or OSMesa (apt-get install libosmesa6; MUJOCO_GL=osmesa), or skip the video with --no-video"
)

#: Rendering stages timed by :class:`FrameRenderer` (wall seconds, summed over frames).
STAGES = ("replay", "scene", "overlay", "render_main", "render_inset", "text", "readback", "flip")


# --------------------------------------------------------------------------- backends


def unavailable_message(backend: str, cause: str, fallback: str = "") -> str:
    """The one-line reason that no video can be made, with what to install.

    ``cause``: why ``backend`` failed; ``fallback``: why the OSMesa fallback failed, if tried.
    """
    fb = f", and the OSMesa fallback {fallback}" if fallback else ""
    return f"no off-screen OpenGL: MUJOCO_GL={backend or '(unset)'} cannot render ({cause}){fb}; {INSTALL_HINT}"


def _unavailable(backend: str, cause: str) -> RenderUnavailable:
    e = RenderUnavailable(unavailable_message(backend, cause))
    e.backend, e.cause = backend, cause  # for the fallback's message
    return e


def check_backend() -> str:
    """Start a tiny renderer; returns the backend name or raises RenderUnavailable (one line).

    GLFW's "DISPLAY is missing" warnings are silenced here: the exception says it all.
    """
    backend = os.environ.get("MUJOCO_GL", "")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
            with mujoco.Renderer(m, 32, 32) as r:
                r.update_scene(mujoco.MjData(m))
                r.render()
    except Exception as e:  # FatalError, ImportError, AttributeError... (no usable GL backend)
        raise _unavailable(backend, describe(e)) from None
    return backend


def osmesa_available() -> bool:
    """Whether libOSMesa can be found (PyOpenGL loads it by this name)."""
    return ctypes.util.find_library("OSMesa") is not None


def render_in_subprocess(run_dir: Path, backend: str, extra: Sequence[str] = ()) -> subprocess.CompletedProcess:
    """Re-render a saved run (``mjquad render RUN_DIR *extra``) in a child process with another
    MUJOCO_GL backend; stdout and stderr are captured.
    """
    env = dict(os.environ, MUJOCO_GL=backend)
    env.pop("PYOPENGL_PLATFORM", None)  # let mujoco's backend module choose it
    return subprocess.run(
        [sys.executable, "-m", "mjquad.cli", "render", str(run_dir), *extra],
        env=env,
        capture_output=True,
        text=True,
    )


def ensure_ffmpeg() -> str:
    """Point mediapy at imageio-ffmpeg's bundled ffmpeg; returns its path."""
    import imageio_ffmpeg
    import mediapy

    exe = imageio_ffmpeg.get_ffmpeg_exe()
    mediapy.set_ffmpeg(exe)
    return exe


# --------------------------------------------------------------------------- overlays


_EYE9 = np.eye(3).ravel()
_ZERO3 = np.zeros(3)


def vehicle_rgba(i: int) -> np.ndarray:
    """Vehicle i's colour (RGBA 0..1, float32): mjquad.figures.style's palette, as in the figures."""
    from matplotlib.colors import to_rgba

    from mjquad.figures.style import color

    return np.asarray(to_rgba(color(i)), np.float32)


class Overlay:
    """Extra visual geoms drawn after ``mjv_updateScene``: each vehicle's trail (its whole flight
    so far, in its colour), its reference path, the waypoints (the active one large, in the
    vehicle's colour), the formation virtual points, and a blob shadow under each vehicle.

    Args:
        log: the :class:`mjquad.simulation.log.Log` being replayed.
        waypoints: per vehicle, the (M, 3) points of its reference path [m] (start first), or an
            empty array for a vehicle without waypoints (a formation follower: its virtual
            point, ``log.ref``, is drawn instead).
        qpos_adr: per vehicle, the start of its free joint in ``qpos``.
        hull_radius_m: per vehicle, its hull radius [m] (the blob shadow's radius).
    """

    def __init__(
        self,
        log,
        waypoints: Sequence[np.ndarray],
        qpos_adr: Sequence[int],
        hull_radius_m: Sequence[float] | None = None,
    ):
        self.log = log
        self.waypoints = [np.asarray(w, dtype=float).reshape(-1, 3) for w in waypoints]
        self.qpos_adr = list(qpos_adr)
        duration = len(log.qpos) * log.physics_dt_s
        spacing = max(TRAIL_SPACING_S, duration / TRAIL_MAX_SEGMENTS)
        self.stride = max(1, int(round(spacing / log.physics_dt_s)))
        has_wp = {i for i, w in enumerate(self.waypoints) if len(w)}
        self.virtual = [i for i in range(len(log.vehicle_names)) if i not in has_wp]
        V = len(self.qpos_adr)
        self.hull = list(hull_radius_m) if hull_radius_m is not None else [DEFAULT_HULL_RADIUS_M] * V
        self._rgba = [vehicle_rgba(i) for i in range(V)]
        self._path_rgba = [np.asarray((*c[:3], PATH_ALPHA), np.float32) for c in self._rgba]
        self._active_rgba = [np.asarray((*c[:3], ACTIVE_ALPHA), np.float32) for c in self._rgba]
        self._wp_rgba = np.asarray(WAYPOINT_RGBA, np.float32)
        self._vp_rgba = np.asarray(VIRTUAL_RGBA, np.float32)
        self._shadow_rgba = np.asarray(BLOB_SHADOW_RGBA, np.float32)
        # the reference each vehicle was given (recorded at the control rate), as a path: its
        # distinct points in order (a waypoint schedule gives its waypoints, a moving
        # reference its curve)
        self._ref_paths = []
        step = max(1, int(round(spacing / log.control_dt_s)))
        for i in range(V):
            r = np.asarray(log.ref[::step, i], float) if len(log.ref) else np.zeros((0, 3))
            if len(r) > 1:
                keep = np.r_[True, np.any(np.abs(np.diff(r, axis=0)) > 1e-9, axis=1)]
                r = r[keep]
            self._ref_paths.append(np.ascontiguousarray(r))

    @staticmethod
    def _geom(scene, kind: int, size, pos, rgba) -> None:
        """Append one decorative geom (``mjtGeom`` ``kind``, ``size`` [m]) unless the scene is full."""
        if scene.ngeom >= scene.maxgeom:
            return
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], kind, np.asarray(size, float), np.asarray(pos, float), _EYE9, rgba)
        scene.ngeom += 1

    @classmethod
    def _sphere(cls, scene, radius: float, pos, rgba) -> None:
        cls._geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, (radius, 0.0, 0.0), pos, rgba)

    @classmethod
    def _disc(cls, scene, radius: float, pos, rgba) -> None:
        cls._geom(scene, mujoco.mjtGeom.mjGEOM_ELLIPSOID, (radius, radius, BLOB_SHADOW_THICKNESS_M), pos, rgba)

    @staticmethod
    def _polyline(scene, pts: np.ndarray, rgba, width: float) -> None:
        n = scene.ngeom
        room = scene.maxgeom - n
        line = mujoco.mjtGeom.mjGEOM_LINE
        geoms = scene.geoms
        for a, b in zip(pts[:-1][:room], pts[1:][:room]):
            g = geoms[n]
            mujoco.mjv_initGeom(g, line, _ZERO3, _ZERO3, _EYE9, rgba)
            mujoco.mjv_connector(g, line, width, a, b)
            n += 1
        scene.ngeom = n

    def draw(self, scene, n: int, k: int, qpos: np.ndarray | None = None, trail_s: float | None = None) -> None:
        """Add the overlays for physics index n (the state after step n; −1 = initial state) and
        control tick k; ``qpos``: the state shown (for the shadows); ``trail_s``: only the last
        this many seconds of the trails (the chase inset: :data:`INSET_TRAIL_S`), None: all.
        """
        log = self.log
        first = 0
        if trail_s is not None:
            back = int(round(trail_s / log.physics_dt_s)) // self.stride * self.stride
            first = max(0, n - back) // self.stride * self.stride
        for i, adr in enumerate(self.qpos_adr):
            if n > 0:
                pts = log.qpos[first : n + 1 : self.stride, adr : adr + 3]
                if n % self.stride:  # end the trail at the vehicle
                    pts = np.vstack([pts, log.qpos[n, adr : adr + 3]])
                self._polyline(scene, np.ascontiguousarray(pts, dtype=float), self._rgba[i], TRAIL_WIDTH_PX)
            if qpos is not None:
                x, y = qpos[adr], qpos[adr + 1]
                self._disc(scene, self.hull[i], (x, y, BLOB_SHADOW_THICKNESS_M), self._shadow_rgba)
            wps = self.waypoints[i]
            rp = self._ref_paths[i]
            path = wps if len(wps) > 1 else rp if i not in self.virtual else wps
            if len(path) > 1:
                self._polyline(scene, path, self._path_rgba[i], PATH_WIDTH_PX)
            if len(wps) > 1:
                active = -1
                if len(log.ref) and k >= 0:  # the waypoint the vehicle is being sent to
                    r = log.ref[min(k, len(log.ref) - 1), i]
                    dist = np.linalg.norm(wps[1:] - r, axis=1)
                    active = int(np.argmin(dist)) if dist.min() < 1e-6 else -1
                for j, w in enumerate(wps[1:]):
                    if j == active:
                        self._sphere(scene, ACTIVE_WAYPOINT_RADIUS_M, w, self._active_rgba[i])
                    else:
                        self._sphere(scene, WAYPOINT_RADIUS_M, w, self._wp_rgba)
        if len(log.ref) and k >= 0:
            for i in self.virtual:
                self._sphere(scene, VIRTUAL_POINT_RADIUS_M, log.ref[min(k, len(log.ref) - 1), i], self._vp_rgba)


# --------------------------------------------------------------------------- views


def _basis(azimuth_deg: float, elevation_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, right, up) unit vectors of a MuJoCo free camera (z up)."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    f = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    r = np.cross(f, (0.0, 0.0, 1.0))
    nr = np.linalg.norm(r)
    r = r / nr if nr > 1e-9 else np.array([np.sin(az), -np.cos(az), 0.0])
    return f, r, np.cross(r, f)


def fit_distance(
    points: np.ndarray,
    lookat: np.ndarray,
    azimuth_deg: float,
    elevation_deg: float,
    fovy_deg: float,
    aspect: float,
    margin: float = FRAME_MARGIN,
) -> float:
    """Smallest distance [m] from ``lookat`` at which a free camera sees every point of
    ``points`` (n, 3) inside the frame, ``margin`` of it kept free on each side.
    """
    f, r, u = _basis(azimuth_deg, elevation_deg)
    q = np.asarray(points, float) - lookat
    x, y, z = q @ r, q @ u, q @ f
    ty = np.tan(np.radians(fovy_deg) / 2) * (1.0 - 2.0 * margin)
    tx = ty * aspect
    return float(max(np.max(np.abs(x) / tx - z), np.max(np.abs(y) / ty - z), 0.1))


def vehicle_pixels(hull_radius_m: float, depth_m: float, height_px: int, fovy_deg: float) -> float:
    """On-screen diameter [px] of a hull of radius ``hull_radius_m`` at ``depth_m`` from the camera."""
    return 2.0 * hull_radius_m * (height_px / 2.0) / (np.tan(np.radians(fovy_deg) / 2) * depth_m)


def min_vehicle_px(size: tuple[int, int]) -> float:
    """The smallest on-screen hull diameter [px] the automatic views keep (:data:`MIN_VEHICLE_FRACTION`)."""
    return MIN_VEHICLE_FRACTION * size[0]


class AutoView:
    """A free camera framed on the flight: the box around every vehicle position, the recorded
    references and the waypoints (hulls included, the floor just below), seen from
    ``elevation_deg`` at the distance that fits it (:func:`fit_distance`). If at that distance the
    farthest vehicle would be smaller than :func:`min_vehicle_px`, the camera comes as close as
    that size needs and follows the vehicles' centroid (``follow``), its distance leaving room
    for the vehicles' largest spread about the centroid.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        log,
        qpos_adr: Sequence[int],
        waypoints: Sequence[np.ndarray],
        hull_radius_m: Sequence[float],
        size: tuple[int, int],
        elevation_deg: float,
        azimuth_deg: float = VIEW_AZIMUTH_DEG,
    ):
        self.qpos_adr = list(qpos_adr)
        self.fovy = float(model.vis.global_.fovy)
        w, h = size
        pos = [np.asarray(log.qpos[:, a : a + 3], float) for a in self.qpos_adr] if len(log.qpos) else []
        if log.qpos_initial is not None and len(log.qpos_initial):
            pos.append(np.array([log.qpos_initial[a : a + 3] for a in self.qpos_adr]))
        pts = [p[np.isfinite(p).all(axis=1)] for p in pos]
        pts += [np.asarray(log.ref, float).reshape(-1, 3)] if len(log.ref) else []
        pts += [np.asarray(x, float).reshape(-1, 3) for x in waypoints]
        allp = np.concatenate([p for p in pts if len(p)] or [np.zeros((1, 3))])
        rmax = max(hull_radius_m) if len(hull_radius_m) else DEFAULT_HULL_RADIUS_M
        lo, hi = allp.min(axis=0) - rmax, allp.max(axis=0) + rmax
        lo[2] = max(0.0, lo[2] - FLOOR_VIEW_M)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        self.lookat = (lo + hi) / 2
        self.azimuth, self.elevation = float(azimuth_deg), float(elevation_deg)
        fit = fit_distance(corners, self.lookat, self.azimuth, self.elevation, self.fovy, w / h)
        f, _, _ = _basis(self.azimuth, self.elevation)
        rmin = min(hull_radius_m) if len(hull_radius_m) else DEFAULT_HULL_RADIUS_M
        # farthest from the camera that the smallest vehicle may be for min_vehicle_px
        depth_px = 2.0 * rmin * (h / 2.0) / (np.tan(np.radians(self.fovy) / 2) * min_vehicle_px(size))
        far = float(np.max((allp - self.lookat) @ f))  # how far beyond the look-at point the flight reaches
        self.follow = fit + far > depth_px
        self.distance = fit
        if self.follow and pos:
            # follow the vehicles' centroid, as close as their spread about it allows
            P = np.stack([p[: min(len(q) for q in pos)] for p in pos], axis=1)  # (N, V, 3)
            P = P[np.isfinite(P).all(axis=(1, 2))]
            spread = float(np.max((P - P.mean(axis=1, keepdims=True)) @ f)) if len(P) else 0.0
            self.distance = float(np.clip(depth_px - max(spread, 0.0) - rmin, 0.5, fit))
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.azimuth, self.cam.elevation, self.cam.distance = self.azimuth, self.elevation, self.distance
        self.cam.lookat[:] = self.lookat

    def update(self, qpos: np.ndarray) -> mujoco.MjvCamera:
        if self.follow:
            c = np.mean([qpos[a : a + 3] for a in self.qpos_adr], axis=0)
            if np.all(np.isfinite(c)):
                self.cam.lookat[:] = c
        return self.cam


def sight_blocked(
    camera_pos: np.ndarray, target: np.ndarray, obstacles, clearance_m: float = CHASE_CLEARANCE_M
) -> bool:
    """Whether the segment camera → target passes within ``clearance_m`` of an obstacle (a
    vertical cylinder from the floor to its height), or the camera is inside one.
    """
    if not obstacles:
        return False
    s = np.linspace(0.0, 1.0, SIGHT_SAMPLES)[:, None]
    p = camera_pos + s * (np.asarray(target) - camera_pos)
    p = p[: -max(1, SIGHT_SAMPLES // 12)]  # the last few samples lie within the vehicle itself
    for o in obstacles:
        d = np.hypot(p[:, 0] - o.center[0], p[:, 1] - o.center[1])
        if np.any((d < o.radius + clearance_m) & (p[:, 2] < o.height + clearance_m)):
            return True
    return False


class ChaseView:
    """A free camera tracking one vehicle at its ``chase`` camera's offset, turned about the
    vehicle so that no obstacle stands between them (see :data:`CHASE_TURN_DEG_PER_S`).
    """

    def __init__(
        self, model: mujoco.MjModel, qpos_adr: int, camera_name: str | None, obstacles=(), fps: float = DEFAULT_FPS
    ):
        self.adr = int(qpos_adr)
        self.obstacles = tuple(obstacles)
        dist, elev, az = CHASE_DEFAULT_DISTANCE_M, CHASE_DEFAULT_ELEVATION_DEG, CHASE_DEFAULT_AZIMUTH_DEG
        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name) if camera_name else -1
        if cid >= 0:  # the vehicle's own chase camera: its offset from the vehicle
            off = np.asarray(model.cam_pos[cid], float)
            if np.linalg.norm(off) > 1e-6:
                dist = float(np.linalg.norm(off))
                elev = float(-np.degrees(np.arcsin(np.clip(off[2] / dist, -1, 1))))
                az = float(np.degrees(np.arctan2(-off[1], -off[0])))
        self.default_az = az
        self.azimuth = az
        self.max_turn = CHASE_TURN_DEG_PER_S / fps
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.distance, self.cam.elevation, self.cam.azimuth = dist, elev, az

    def position(self, target: np.ndarray, azimuth_deg: float) -> np.ndarray:
        f, _, _ = _basis(azimuth_deg, self.cam.elevation)
        return np.asarray(target, float) - self.cam.distance * f

    def clear(self, target: np.ndarray, azimuth_deg: float) -> bool:
        return not sight_blocked(self.position(target, azimuth_deg), target, self.obstacles)

    def update(self, qpos: np.ndarray) -> mujoco.MjvCamera:
        target = np.asarray(qpos[self.adr : self.adr + 3], float)
        if not np.all(np.isfinite(target)):
            return self.cam
        goal = self.default_az
        if self.obstacles and not self.clear(target, goal):
            steps = np.arange(1, int(180 / CHASE_AZIMUTH_STEP_DEG) + 1) * CHASE_AZIMUTH_STEP_DEG
            cands = [self.default_az + sgn * d for d in steps for sgn in (1, -1)]
            # the clear azimuth nearest to the default, ties toward the current one
            clear = [a for a in cands if self.clear(target, a)]
            if clear:
                goal = min(clear, key=lambda a: (abs(a - self.default_az), abs(a - self.azimuth)))
        step = float(np.clip(goal - self.azimuth, -self.max_turn, self.max_turn))
        nxt = self.azimuth + step
        if self.obstacles and not self.clear(target, nxt):
            nxt = goal  # turning smoothly would look through the obstacle: cut to the clear view
        self.azimuth = nxt
        self.cam.azimuth = nxt
        self.cam.lookat[:] = target
        return self.cam


# --------------------------------------------------------------------------- rendering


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
            blend_patch(frame, key, INSET_MARGIN_PX, self.height - INSET_MARGIN_PX - key.shape[0])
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


def _label_lines(label: str | Sequence[str]) -> list[str]:
    if isinstance(label, str):
        return [p.strip() for p in label.split(" | ") if p.strip()]
    return [str(x) for x in label]


def _font(px: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=max(KEY_MIN_PX, int(px)))


def blend_patch(frame: np.ndarray, patch: np.ndarray, x: int, y: int) -> None:
    """Alpha-blend an RGBA patch (h, w, 4) uint8 into ``frame`` at column x, row y (clipped)."""
    h, w = patch.shape[:2]
    H, W = frame.shape[:2]
    h, w = min(h, H - y), min(w, W - x)
    if h <= 0 or w <= 0:
        return
    p = patch[:h, :w]
    a = p[..., 3:4].astype(np.float32) / 255.0
    region = frame[y : y + h, x : x + w]
    region[:] = (region * (1.0 - a) + p[..., :3] * a + 0.5).astype(np.uint8)


def make_key(entries: Sequence[tuple[str, np.ndarray]], height_px: int) -> np.ndarray:
    """The key: one row per entry, a swatch of its colour (RGBA 0..1) and its text, on a
    translucent dark box; RGBA (h, w, 4) uint8, drawn once and blended into every frame.
    """
    from PIL import Image, ImageDraw

    px = max(KEY_MIN_PX, int(round(KEY_TEXT_FRACTION * height_px)))
    font = _font(px)
    pad, gap = max(2, px // 3), max(1, px // 4)
    widths = [int(font.getlength(t)) for t, _ in entries] or [0]
    w = pad * 3 + px + max(widths)
    h = pad * 2 + len(entries) * px + max(0, len(entries) - 1) * gap
    img = Image.new("RGBA", (w, h), (0, 0, 0, int(255 * KEY_BG_ALPHA)))
    d = ImageDraw.Draw(img)
    for j, (text, rgba) in enumerate(entries):
        y = pad + j * (px + gap)
        c = tuple(int(255 * v) for v in rgba[:3])
        d.rectangle((pad, y + 1, pad + px - 1, y + px - 2), fill=(*c, 255))
        d.text((pad * 2 + px, y + px // 2), text, fill=(255, 255, 255, 255), font=font, anchor="lm")
    return np.asarray(img, dtype=np.uint8).copy()


def draw_verdict(frame: np.ndarray, verdict: str, text: str | None = None) -> np.ndarray:
    """A campaign tile's verdict: a band across the top of ``frame`` (in place; also returned)
    in the verdict's colour (:data:`VERDICT_RGB`: success green, collision red, diverged amber,
    controller_failed purple, anything else grey), with ``text`` (default: the verdict) in white.
    The campaign calls it on each tile's frames with the run's verdict.
    """
    from PIL import Image, ImageDraw

    H, W = frame.shape[:2]
    bh = min(H, max(VERDICT_MIN_PX, int(round(VERDICT_FRACTION * H))))
    rgb = VERDICT_RGB.get(verdict, VERDICT_OTHER_RGB)
    band = Image.new("RGB", (W, bh), rgb)
    ImageDraw.Draw(band).text(
        (4, bh // 2),
        text if text is not None else verdict.replace("_", " "),
        fill=(255, 255, 255),
        font=_font(int(bh * 0.75)),
        anchor="lm",
    )
    frame[:bh] = np.asarray(band, dtype=np.uint8)
    return frame


def verdict_of(metrics: dict, scheduled: dict | None = None) -> str:
    """A run's verdict from its ``metrics.json``: ``collision`` (any vehicle touched something),
    the exit status when the flight did not complete (``diverged``, ``controller_failed``, ...),
    else ``success`` or ``missed`` by the one success rule of :func:`mjquad.flight.metrics.success`
    (``scheduled``: the waypoints a campaign's cut schedule left, per vehicle).
    """
    from mjquad.flight.metrics import success

    vs = (metrics.get("vehicles") or {}).values()
    if any(v.get("collisions") for v in vs):
        return "collision"
    status = metrics.get("exit_status", "missing")
    if status != "completed":
        return status
    return "success" if success(metrics, scheduled)[0] else "missed"


def verdict_region(shape: tuple[int, ...]) -> tuple[slice, slice]:
    """Rows and columns of the verdict band's plain colour (right of the text) in a frame of ``shape``."""
    H, W = shape[:2]
    bh = min(H, max(VERDICT_MIN_PX, int(round(VERDICT_FRACTION * H))))
    return slice(0, bh), slice(int(W * 0.75), W)


def check_camera(model: mujoco.MjModel, camera: str, views: Sequence[str] = VIEWS) -> None:
    """Raise a one-line ConfigError (``--camera``) unless ``camera`` is one of ``views`` (by
    default the framed views :data:`VIEWS`) or a camera of the compiled ``model``.
    """
    if camera in views or mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) >= 0:
        return
    names = list(dict.fromkeys([*views, *(model.camera(i).name for i in range(model.ncam))]))
    raise ConfigError("--camera", f"no camera named {camera!r} in the model; expected one of {names}")


def make_views(
    model: mujoco.MjModel,
    log,
    qpos_adr: Sequence[int],
    waypoints: Sequence[np.ndarray],
    size: tuple[int, int],
    camera: str,
    chase: str | None,
    hull_radius_m: Sequence[float] | None,
    obstacles=(),
    fps: float = DEFAULT_FPS,
):
    """(main view, inset view or None): each a model camera's name, or an object with
    ``update(qpos) -> MjvCamera`` (:class:`AutoView`, :class:`ChaseView`).

    ``camera``: ``overview`` / ``top`` (framed on the flight), ``chase`` (the first vehicle's
    chase view, full frame, no inset), or a camera name of the model. ``chase``: the inset, a
    vehicle's chase camera name (``<vehicle>/chase``: followed by a :class:`ChaseView` clear of
    the obstacles) or another camera name, None for none.
    """
    hull = list(hull_radius_m) if hull_radius_m is not None else [DEFAULT_HULL_RADIUS_M] * len(qpos_adr)
    names = list(log.vehicle_names)

    def chase_view(name: str | None):
        if name is None:
            return None
        who = name.rsplit("/", 1)[0] if name.endswith("/chase") else None
        if who in names:
            return ChaseView(model, qpos_adr[names.index(who)], name, obstacles, fps)
        check_camera(model, name, views=())  # an inset is a model camera, not one of the framed views
        return name

    if camera in ("overview", "top"):
        elev = OVERVIEW_ELEVATION_DEG if camera == "overview" else TOP_ELEVATION_DEG
        return AutoView(model, log, qpos_adr, waypoints, hull, size, elev), chase_view(chase)
    if camera == "chase":
        return chase_view(f"{names[0]}/chase"), None
    check_camera(model, camera)
    return camera, chase_view(chase)


def render_frames(
    model: mujoco.MjModel,
    log,
    waypoints: Sequence[np.ndarray],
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
    main, inset = make_views(m, log, qpos_adr, waypoints, size, camera, chase, hull_radius_m, obstacles, fps)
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
                    lambda scn, n=n, k=k, q=q: overlay.draw(scn, n, k, q),
                    "\n".join([f"t = {t:5.2f} s", *lines]),
                    key_img,
                    lambda scn, n=n, k=k, q=q: overlay.draw(scn, n, k, q, INSET_TRAIL_S),
                )
        finally:
            if timings is not None:
                timings.update(fr.timings)
                timings["replay"] = replay_s
                timings["frames"] = fr.frames


# --------------------------------------------------------------------------- files


def _write_error(e: BaseException, path: Path) -> OSError:
    """An OSError naming ``path`` for a failed video write (ffmpeg reports a full disk in its
    stderr, which mediapy passes on as a RuntimeError).
    """
    if isinstance(e, OSError) and e.errno:
        return OSError(e.errno, e.strerror, str(path))
    text = str(e)
    if "No space left" in text:
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
    first = next((ln.strip() for ln in text.splitlines() if ln.strip()), type(e).__name__)
    return OSError(errno.EIO, f"writing the video failed ({first[:200]})", str(path))


class GifFrames:
    """The GIF's frames, picked from a video's as they stream by (see :func:`write_video`):
    resized to :data:`GIF_WIDTH_PX` and mapped to one 256-colour palette (that of the first
    frame) as they come, so each costs width × height bytes of memory.
    """

    def __init__(self, video_fps: float):
        self.video_fps = float(video_fps)
        self.frames: list = []
        self._palette = None

    def add(self, i: int, frame: np.ndarray) -> None:
        """Video frame i (shows t = i/video_fps): kept for every GIF time it is nearest to."""
        from PIL import Image

        img = None
        while int(np.floor(len(self.frames) * self.video_fps / GIF_FPS + 0.5)) <= i:
            if img is None:
                img = Image.fromarray(frame)
                if img.width > GIF_WIDTH_PX:
                    img = img.resize(
                        (GIF_WIDTH_PX, max(2, int(round(img.height * GIF_WIDTH_PX / img.width)))),
                        Image.Resampling.LANCZOS,
                    )
                if self._palette is None:
                    self._palette = img.quantize(256, method=Image.Quantize.MEDIANCUT)
                img = img.quantize(palette=self._palette, dither=Image.Dither.NONE)
            self.frames.append(img)

    def save(self, path: Path, duration_s: float) -> None:
        n = max(1, min(len(self.frames), int(round(duration_s * GIF_FPS))))
        first, rest = self.frames[0], self.frames[1:n]
        first.save(path, format="GIF", save_all=True, append_images=rest, duration=int(round(1000 / GIF_FPS)), loop=0)


def write_video(
    frames: Iterable[np.ndarray],
    path: Path,
    fps: float = DEFAULT_FPS,
    gif_path: Path | None = None,
    timings: dict[str, float] | None = None,
    duration_s: float | None = None,
) -> int:
    """Stream frames to an mp4 (mediapy → ffmpeg, H.264) and optionally a GIF; returns the
    frame count.

    The GIF plays at :data:`GIF_FPS` (a whole number of centiseconds per frame), its frame j
    the video's frame nearest to t = j/GIF_FPS, round(duration_s·GIF_FPS) frames (``duration_s``:
    the flight's duration [s]; default: the video's frames' span), so it lasts the flight's
    duration; it is :data:`GIF_WIDTH_PX` wide (or the video's width if smaller).

    Files are written under a temporary name and renamed when complete. ``timings``, if given,
    receives ``encode`` (wall seconds this process spent handing frames to ffmpeg and waiting
    for it) and ``encode_cpu`` (CPU seconds of the ffmpeg process).
    """
    import resource

    import mediapy

    ensure_ffmpeg()
    path = Path(path)
    tmp = tmp_name(path)
    gtmp = tmp_name(Path(gif_path)) if gif_path is not None else None
    gif = GifFrames(fps) if gif_path is not None else None
    count = 0
    writer = None
    enc = 0.0
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        try:
            for fr in frames:
                t0 = time.perf_counter()
                if writer is None:
                    writer = mediapy.VideoWriter(
                        tmp,
                        shape=fr.shape[:2],
                        fps=fps,
                        codec="h264",
                        crf=X264_CRF,
                        ffmpeg_args=["-preset", X264_PRESET],
                    )
                    writer.__enter__()
                writer.add_image(fr)
                enc += time.perf_counter() - t0
                if gif is not None:
                    gif.add(count, fr)
                count += 1
        finally:
            if writer is not None:
                t0 = time.perf_counter()
                writer.__exit__(None, None, None)
                enc += time.perf_counter() - t0
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        if timings is not None:
            timings["encode"] = enc
            timings["encode_cpu"] = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
        if count == 0:
            raise ValueError("no frames to write")
        os.replace(tmp, path)
        if gif is not None:
            gif.save(gtmp, duration_s if duration_s is not None else (count - 1) / fps)
            os.replace(gtmp, gif_path)
    except (RuntimeError, BrokenPipeError, OSError) as e:
        raise _write_error(e, gif_path if (gif_path is not None and path.exists() and count) else path) from None
    finally:
        for p in (tmp, gtmp):
            if p is not None:
                with contextlib.suppress(OSError):
                    os.unlink(p)
    return count


# --------------------------------------------------------------------------- interactive replay


#: GLFW key codes the replay answers to (MuJoCo's viewer passes GLFW's codes to key callbacks).
KEY_SPACE, KEY_RIGHT, KEY_LEFT, KEY_HOME, KEY_END, KEY_PERIOD, KEY_COMMA = 32, 262, 263, 268, 269, 46, 44
#: Scrub step of the arrow keys [s]; the viewer loop's period [s] (about 60 Hz).
SCRUB_S = 1.0
VIEW_PERIOD_S = 1.0 / 60.0
VIEW_HELP = (
    "space: play/pause, left/right: -/+1 s, ',' '.': one physics step back/forward (paused), home/end: start/end"
)


class Replay:
    """Playback state of a saved run: which physics step is shown, playing or paused, scrubbing.

    ``index`` is a physics index as in :func:`frame_indices` (−1 = the initial state, n = the
    state after step n). :meth:`key` is the viewer's key callback, :meth:`advance` moves on by
    wall time when playing (at real time; it pauses at the end), :meth:`apply` sets ``qpos`` and
    what drawing needs (:func:`replay_state`).
    """

    def __init__(self, log):
        self.log = log
        self.last = len(log.qpos) - 1
        self.index = -1
        self.playing = True
        self._carry = 0.0

    @property
    def t(self) -> float:
        """Time shown [s]."""
        return (self.index + 1) * self.log.physics_dt_s

    def seek(self, index: int) -> None:
        self.index = int(min(max(index, -1), self.last))
        self._carry = 0.0

    def key(self, keycode: int) -> None:
        steps = int(round(SCRUB_S / self.log.physics_dt_s))
        if keycode == KEY_SPACE:
            if not self.playing and self.index >= self.last:
                self.seek(-1)  # play again from the start
            self.playing = not self.playing
        elif keycode == KEY_RIGHT:
            self.seek(self.index + steps)
        elif keycode == KEY_LEFT:
            self.seek(self.index - steps)
        elif keycode == KEY_HOME:
            self.seek(-1)
        elif keycode == KEY_END:
            self.seek(self.last)
        elif keycode == KEY_PERIOD and not self.playing:
            self.seek(self.index + 1)
        elif keycode == KEY_COMMA and not self.playing:
            self.seek(self.index - 1)

    def advance(self, wall_dt_s: float) -> None:
        if not self.playing:
            return
        self._carry += wall_dt_s / self.log.physics_dt_s
        n = int(self._carry)
        self._carry -= n
        self.index = min(self.index + n, self.last)
        if self.index >= self.last:
            self.playing = False

    def qpos(self) -> np.ndarray:
        init = self.log.qpos_initial
        if self.index < 0 or not len(self.log.qpos):
            return init if init is not None and len(init) else self.log.qpos[0]
        return self.log.qpos[self.index]

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        replay_state(model, data, self.qpos())
        data.time = self.t


def has_display() -> bool:
    """Whether a window can be opened (an X or Wayland display is set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


#: How long to wait for the viewer's own thread to close its window [s] (it takes a few frames;
#: a process that exits while GLFW tears the window down can crash).
VIEW_CLOSE_TIMEOUT_S = 10.0


def view_run(model: mujoco.MjModel, log, run_dir: Path, once: bool = False) -> Replay:
    """Replay a saved run in MuJoCo's interactive viewer (``mujoco.viewer.launch_passive``)
    until its window is closed; keys as :data:`VIEW_HELP`. ``once``: play it once from the
    start to the end at real time, then close the viewer. Returns the replay as it ended (the
    physics step last shown: ``index``). Raises ConfigError (one line) when there is no
    display, or when mujoco was imported with another backend than :data:`mjquad.VIEWER_GL`.
    """
    from mjquad import VIEWER_GL

    if not has_display():
        raise ConfigError(
            "DISPLAY",
            "no display to open the viewer on (DISPLAY and WAYLAND_DISPLAY are unset); "
            f"run it on a desktop or under `xvfb-run`, or make a video with `mjquad render {run_dir}`",
        )
    if os.environ.get("MUJOCO_GL") != VIEWER_GL:
        raise ConfigError("MUJOCO_GL", f"the viewer needs MUJOCO_GL={VIEWER_GL}, but mujoco was imported in this process with "
                                       f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}; run `mjquad view` in a process of its own")
    import threading

    import mujoco.viewer

    data = mujoco.MjData(model)
    rp = Replay(log)
    rp.apply(model, data)
    print(f"mjquad view: {run_dir} ({len(log.qpos) * log.physics_dt_s:.1f} s); {VIEW_HELP}", file=sys.stderr)
    before = set(threading.enumerate())
    with mujoco.viewer.launch_passive(model, data, key_callback=rp.key) as v:
        last = time.perf_counter()
        while v.is_running():
            now = time.perf_counter()
            rp.advance(now - last)
            last = now
            with v.lock():
                rp.apply(model, data)
            v.sync()
            if once and rp.index >= rp.last:
                break
            time.sleep(VIEW_PERIOD_S)
    # leaving the block closes the window in the viewer's own thread: wait for it to finish
    for t in set(threading.enumerate()) - before:
        t.join(timeout=VIEW_CLOSE_TIMEOUT_S)
    return rp
