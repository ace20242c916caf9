"""Where the cameras look: the automatically framed overview or top view (every vehicle large
enough, followed when the flight is too wide), the chase inset with its line of sight kept clear,
and the views a run asks for.
"""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from mjquad.errors import ConfigError
from mjquad.scenario.geometry import signed_distance_m

__all__ = [
    "DEFAULT_SIZE",
    "DEFAULT_FPS",
    "DEFAULT_CAMERA",
    "VIEWS",
    "OVERVIEW_ELEVATION_DEG",
    "TOP_ELEVATION_DEG",
    "VIEW_AZIMUTH_DEG",
    "FRAME_MARGIN",
    "MIN_VEHICLE_FRACTION",
    "FLOOR_VIEW_M",
    "DEFAULT_HULL_RADIUS_M",
    "INSET_FRACTION",
    "INSET_MARGIN_PX",
    "INSET_BORDER_PX",
    "CHASE_DEFAULT_AZIMUTH_DEG",
    "CHASE_DEFAULT_DISTANCE_M",
    "CHASE_DEFAULT_ELEVATION_DEG",
    "CHASE_TURN_DEG_PER_S",
    "CHASE_CLEARANCE_M",
    "CHASE_AZIMUTH_STEP_DEG",
    "SIGHT_SAMPLES",
    "fit_distance",
    "vehicle_pixels",
    "min_vehicle_px",
    "AutoView",
    "sight_blocked",
    "ChaseView",
    "check_camera",
    "make_views",
]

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
    *,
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


def vehicle_pixels(hull_radius_m: float, depth_m: float, height_px: int, *, fovy_deg: float) -> float:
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
        fit = fit_distance(corners, self.lookat, self.azimuth, elevation_deg=self.elevation, fovy_deg=self.fovy, aspect=w / h)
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
    camera_pos: np.ndarray, target: np.ndarray, obstacles, *, clearance_m: float = CHASE_CLEARANCE_M
) -> bool:
    """Whether the segment camera → target passes within ``clearance_m`` of an obstacle (a
    vertical cylinder from the floor to its height, or a box; their signed distance,
    :func:`mjquad.scenario.geometry.signed_distance_m`), or the camera is inside one.
    """
    if not obstacles:
        return False
    s = np.linspace(0.0, 1.0, SIGHT_SAMPLES)[:, None]
    p = camera_pos + s * (np.asarray(target) - camera_pos)
    p = p[: -max(1, SIGHT_SAMPLES // 12)]  # the last few samples lie within the vehicle itself
    return any(np.any(signed_distance_m(o, p, grow_h_m=clearance_m, grow_v_m=clearance_m) < 0.0) for o in obstacles)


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
    *,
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
