"""What is drawn over the model in a frame: trails, reference paths, waypoints, virtual points,
blob shadows (geoms appended to the scene), the key, and a campaign tile's verdict band.
"""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from mjquad.video.framing import DEFAULT_HULL_RADIUS_M

__all__ = [
    "TRAIL_SPACING_S",
    "TRAIL_MAX_SEGMENTS",
    "INSET_TRAIL_S",
    "TRAIL_WIDTH_PX",
    "PATH_WIDTH_PX",
    "WAYPOINT_RADIUS_M",
    "ACTIVE_WAYPOINT_RADIUS_M",
    "VIRTUAL_POINT_RADIUS_M",
    "PATH_ALPHA",
    "WAYPOINT_RGBA",
    "ACTIVE_ALPHA",
    "VIRTUAL_RGBA",
    "BLOB_SHADOW_RGBA",
    "BLOB_SHADOW_THICKNESS_M",
    "KEY_TEXT_FRACTION",
    "KEY_MIN_PX",
    "KEY_BG_ALPHA",
    "VERDICT_FRACTION",
    "VERDICT_MIN_PX",
    "VERDICT_RGB",
    "VERDICT_OTHER_RGB",
    "vehicle_rgba",
    "Overlay",
    "blend_patch",
    "make_key",
    "draw_verdict",
    "verdict_region",
]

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


#: The key (bottom left: a colour swatch and "name: controller" per vehicle): text height as a
#: fraction of the frame height, at least KEY_MIN_PX; background opacity.
KEY_TEXT_FRACTION = 0.032


KEY_MIN_PX = 9


KEY_BG_ALPHA = 0.6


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


_EYE9 = np.eye(3).ravel()


_ZERO3 = np.zeros(3)


def vehicle_rgba(i: int) -> np.ndarray:
    """Vehicle i's colour (RGBA 0..1, float32): mjquad.figures.style's palette, as in the figures."""
    from matplotlib.colors import to_rgba

    from mjquad.figures.style import color  # local: matplotlib (the figures' palette) only when an overlay is drawn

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

    def draw(self, scene, n: int, k: int, *, qpos: np.ndarray | None = None, trail_s: float | None = None) -> None:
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


def _label_lines(label: str | Sequence[str]) -> list[str]:
    if isinstance(label, str):
        return [p.strip() for p in label.split(" | ") if p.strip()]
    return [str(x) for x in label]


def _font(px: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=max(KEY_MIN_PX, int(px)))


def blend_patch(frame: np.ndarray, patch: np.ndarray, x: int, *, y: int) -> None:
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


def verdict_region(shape: tuple[int, ...]) -> tuple[slice, slice]:
    """Rows and columns of the verdict band's plain colour (right of the text) in a frame of ``shape``."""
    H, W = shape[:2]
    bh = min(H, max(VERDICT_MIN_PX, int(round(VERDICT_FRACTION * H))))
    return slice(0, bh), slice(int(W * 0.75), W)
