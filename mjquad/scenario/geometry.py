"""The scenario's solids and openings: obstacles (vertical cylinders, :class:`Obstacle`, and
oriented boxes, :class:`BoxObstacle`), the one signed distance they share
(:func:`signed_distance_m`), and gates, the rectangular openings a course is flown through in
order (:class:`Gate`, :func:`gate_passages`). Plain numpy: every layer that needs a distance to an
obstacle (validation, the metrics, the figures, the video's framing, a planner's cost) calls
this module instead of writing a formula per shape.

**Two classes, not one with a** ``shape`` **field.** A cylinder is (centre (x, y), radius,
height) standing on the floor; a box is (centre (x, y, z), half-sizes, yaw). One class for both
would give every field a meaning that depends on another (a radius that a box has not, a centre
whose length depends on the shape) and every reader a check of the shape first; two frozen
dataclasses keep the cylinder's fields, defaults, constructor and TOML keys exactly as they
were, and each shape has its own two cross-sections below. A consumer that needs to tell them
apart reads the class attribute ``shape`` (``"cylinder"``, ``"box"``; the TOML key of the same
name).

**One signed distance: a prism's.** Both shapes are prisms along z: a cross-section in the
plane (a disc, a rectangle turned by the yaw) times an interval of heights. The signed distance
of a point to such a prism is exactly

    d = max(h, v)                    if h ≤ 0 or v ≤ 0,
    d = √(h² + v²)                   if h > 0 and v > 0,

with h the signed distance of (x, y) to the cross-section and v that of z to the interval
(:func:`extrude`; for the box this is the standard box SDF ‖max(q, 0)‖ + min(max qᵢ, 0), q = |p_local|
− half-sizes, regrouped). Growing the obstacle by g_h horizontally and g_v vertically (its
Minkowski sum with an upright cylinder of radius g_h and half-height g_v) subtracts g_h from h
and g_v from v, still exactly, because both cross-sections are convex: the distance from a
hull's centre to the obstacle grown by the hull's horizontal and vertical reach is the distance
from that upright bounding cylinder of the hull to the obstacle (never more than the hull's own,
so a clearance computed this way is never overstated).

A cylinder stands on the floor: its v is z − height, its top only. Below its top, the only
surface a point inside it can leave by is the side or the top (its bottom face is flush with the
floor, no free space), so z − height, not the slab's |z − height/2| − height/2, is the depth that
matters; for every point above the floor and outside it the two agree. Its arithmetic is kept in
the order (‖p − c‖ − R) − g_h and (z − g_v) − height, the horizontal gap beside a cylinder and the
vertical gap above it, so that a cylinder's clearance is the same to the last bit wherever h ≤ 0
or v ≤ 0, whichever layer computes it; only beyond a cylinder's top edge (h > 0 and v > 0) is it
the hypotenuse, the exact distance where max(h, v) is a lower bound.

A box floats where its centre puts it (a gate's bar): its v is |z − c_z| − h_z.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar, Sequence

import numpy as np

__all__ = [
    "Obstacle",
    "BoxObstacle",
    "Gate",
    "SHAPES",
    "extrude",
    "signed_distance_m",
    "nearest_distance_m",
    "yaw_quat",
    "gate_passages",
]

#: The obstacle shapes (the TOML key ``shape`` of an ``[[obstacles]]`` entry; a cylinder's is optional).
SHAPES = ("cylinder", "box")


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """A vertical cylinder standing on the floor.

    Attributes:
        center: (x, y) of its axis [m], world frame.
        radius: radius R0 [m], > 0.
        height: height [m], > 0; it stands from z = 0 to z = height.
    """

    center: tuple[float, float]
    radius: float
    height: float = 2.0

    shape: ClassVar[str] = "cylinder"

    @property
    def footprint_radius_m(self) -> float:
        """The radius [m] of the smallest circle about (center[0], center[1]) that holds its footprint."""
        return self.radius

    @property
    def top_m(self) -> float:
        """Its highest z [m]."""
        return self.height

    @property
    def bottom_m(self) -> float:
        """Its lowest z [m]: the floor."""
        return 0.0

    def section_distance_m(self, xy: np.ndarray, *, grow_m: Any = 0.0) -> np.ndarray:
        """Signed distance [m] of points (..., 2) to its disc grown by ``grow_m`` [m] (a number or
        an array broadcast against the points'), (...).
        """
        return np.hypot(xy[..., 0] - self.center[0], xy[..., 1] - self.center[1]) - self.radius - grow_m

    def vertical_distance_m(self, z: np.ndarray, *, grow_m: Any = 0.0) -> np.ndarray:
        """Signed distance [m] of heights z to its top grown by ``grow_m`` (module docstring: it
        stands on the floor).
        """
        return z - grow_m - self.height

    def to_dict(self) -> dict[str, Any]:
        """The ``[[obstacles]]`` table (no ``shape``: a cylinder's file is as it always was)."""
        return {"center": list(self.center), "radius": self.radius, "height": self.height}


@dataclasses.dataclass(frozen=True)
class BoxObstacle:
    """An oriented box: a rectangular block turned about the vertical by its yaw.

    Attributes:
        center: (x, y, z) of its centre [m], world frame.
        half_size: (h_x, h_y, h_z), its half-lengths along its own axes [m], each > 0.
        yaw_deg: the angle [deg] from the world's x axis to its own x axis, about z
            (counter-clockwise seen from above). Kept in degrees, as the file gives it, so that
            a file read and written again is the same file (degrees to radians and back is not
            exact in floating point); :attr:`yaw_rad` is what the geometry uses.
    """

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    yaw_deg: float = 0.0

    shape: ClassVar[str] = "box"

    @property
    def yaw_rad(self) -> float:
        return math.radians(self.yaw_deg)

    @property
    def footprint_radius_m(self) -> float:
        """The radius [m] of the smallest circle about (center[0], center[1]) that holds its footprint."""
        return math.hypot(self.half_size[0], self.half_size[1])

    @property
    def top_m(self) -> float:
        return self.center[2] + self.half_size[2]

    @property
    def bottom_m(self) -> float:
        return self.center[2] - self.half_size[2]

    def local_xy(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points (..., 2) [m] in the box's own horizontal axes, about its centre: (u, w)."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        dx, dy = xy[..., 0] - self.center[0], xy[..., 1] - self.center[1]
        return c * dx + s * dy, -s * dx + c * dy

    def corners_xy(self) -> np.ndarray:
        """The footprint's corners (4, 2) [m], counter-clockwise."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        hx, hy = self.half_size[0], self.half_size[1]
        local = np.array([(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)])
        return np.asarray(self.center[:2]) + local @ np.array([[c, s], [-s, c]])

    def section_distance_m(self, xy: np.ndarray, *, grow_m: Any = 0.0) -> np.ndarray:
        """Signed distance [m] of points (..., 2) to its footprint grown by ``grow_m`` (a rectangle
        with rounded corners), (...): the rectangle's SDF, ‖max(q, 0)‖ + min(max(q_u, q_w), 0).
        """
        u, w = self.local_xy(xy)
        qu, qw = np.abs(u) - self.half_size[0], np.abs(w) - self.half_size[1]
        outside = np.hypot(np.maximum(qu, 0.0), np.maximum(qw, 0.0))
        return outside + np.minimum(np.maximum(qu, qw), 0.0) - grow_m

    def vertical_distance_m(self, z: np.ndarray, *, grow_m: Any = 0.0) -> np.ndarray:
        """Signed distance [m] of heights z to its interval of heights grown by ``grow_m`` each way."""
        return np.abs(z - self.center[2]) - self.half_size[2] - grow_m

    def to_dict(self) -> dict[str, Any]:
        """The ``[[obstacles]]`` table."""
        return {"shape": self.shape, "center": list(self.center), "half_size": list(self.half_size), "yaw_deg": self.yaw_deg}


def extrude(h: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The signed distance to a prism from the signed distances ``h`` to its cross-section and
    ``v`` to its interval of heights (module docstring): max(h, v), or √(h² + v²) where both are
    positive (beyond an edge).
    """
    both = (h > 0.0) & (v > 0.0)
    out = np.maximum(h, v)
    if np.any(both):
        out = np.where(both, np.hypot(np.maximum(h, 0.0), np.maximum(v, 0.0)), out)
    return out


def signed_distance_m(obstacle, points, *, grow_h_m: Any = 0.0, grow_v_m: Any = 0.0) -> np.ndarray:
    """The signed distance [m] from points (..., 3) to the surface of ``obstacle`` grown by
    ``grow_h_m`` horizontally and ``grow_v_m`` vertically (numbers, or arrays of the points' shape
    without the last axis), (...); negative inside. With no growth it is the point's distance to
    the obstacle itself; with a hull's reach, the hull's clearance (module docstring).
    """
    p = np.asarray(points, dtype=float)
    return extrude(obstacle.section_distance_m(p[..., 0:2], grow_m=grow_h_m),
                   obstacle.vertical_distance_m(p[..., 2], grow_m=grow_v_m))


def nearest_distance_m(obstacles: Sequence, points, *, grow_h_m: Any = 0.0, grow_v_m: Any = 0.0) -> np.ndarray:
    """The smallest :func:`signed_distance_m` over ``obstacles`` [m], (...); +inf with none."""
    p = np.asarray(points, dtype=float)
    out = np.full(p.shape[:-1], np.inf)
    for o in obstacles:
        out = np.minimum(out, signed_distance_m(o, p, grow_h_m=grow_h_m, grow_v_m=grow_v_m))
    return out


def yaw_quat(yaw_rad: float) -> tuple[float, float, float, float]:
    """The unit quaternion (w, x, y, z) of a turn by ``yaw_rad`` about z (MuJoCo's order, w first)."""
    return (math.cos(yaw_rad / 2.0), 0.0, 0.0, math.sin(yaw_rad / 2.0))


@dataclasses.dataclass(frozen=True)
class Gate:
    """A rectangular opening in a vertical plane, to be flown through along its normal.

    Attributes:
        center: (x, y, z) of the opening's centre [m], world frame.
        yaw_deg: the direction it is flown through [deg]: its normal n = (cos ψ, sin ψ, 0), from
            the world's x axis about z; the opening spans the lateral axis e = (−sin ψ, cos ψ, 0)
            and z.
        width: the opening's extent along e [m], > 0.
        height: the opening's extent along z [m], > 0.

    A gate is only the opening that is scored (:func:`gate_passages`); its frame, if it has one,
    is obstacles of the scenario like any other (:func:`mjquad.scenario.gates.gate_frame`).
    """

    center: tuple[float, float, float]
    yaw_deg: float
    width: float
    height: float

    @property
    def normal(self) -> np.ndarray:
        """n (3,), the direction it is flown through."""
        a = math.radians(self.yaw_deg)
        return np.array([math.cos(a), math.sin(a), 0.0])

    @property
    def lateral(self) -> np.ndarray:
        """e (3,), along the opening's width (n turned by +90° about z)."""
        a = math.radians(self.yaw_deg)
        return np.array([-math.sin(a), math.cos(a), 0.0])

    def point(self, along_m: float, across_m: float = 0.0, up_m: float = 0.0) -> tuple[float, float, float]:
        """The point c + along·n + across·e + up·z [m]."""
        p = np.asarray(self.center, dtype=float) + along_m * self.normal + across_m * self.lateral
        return (float(p[0]), float(p[1]), float(p[2] + up_m))

    def crossings(self, t_s: np.ndarray, pos_m: np.ndarray) -> np.ndarray:
        """The times [s] at which the path ``pos_m`` (N, 3) [m], sampled at ``t_s`` (N,), crosses
        the gate's plane along n (from behind it to in front) with its point inside the opening
        (|across| ≤ width/2, |up| ≤ height/2; the crossing point interpolated linearly between the
        samples on either side), in order.
        """
        p = np.asarray(pos_m, dtype=float).reshape(-1, 3)
        t = np.asarray(t_s, dtype=float).reshape(-1)
        if len(p) < 2:
            return np.zeros(0)
        rel = p - np.asarray(self.center, dtype=float)
        s = rel @ self.normal
        k = np.flatnonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))
        lam = -s[k] / (s[k + 1] - s[k])
        q = rel[k] + lam[:, None] * (rel[k + 1] - rel[k])
        inside = (np.abs(q @ self.lateral) <= self.width / 2.0) & (np.abs(q[:, 2]) <= self.height / 2.0)
        return (t[k] + lam * (t[k + 1] - t[k]))[inside]

    def to_dict(self) -> dict[str, Any]:
        """The ``[[gates]]`` table."""
        return {"center": list(self.center), "yaw_deg": self.yaw_deg, "width": self.width, "height": self.height}


def gate_passages(gates: Sequence[Gate], t_s: np.ndarray, pos_m: np.ndarray) -> list[float]:
    """The times [s] at which the path passes the gates in their order: gate 0's first crossing
    (:meth:`Gate.crossings`), then gate 1's first after it, and so on, stopping at the first gate
    not passed after the one before (a gate passed out of order is not passed). Its length is the
    number of gates passed in order.
    """
    out: list[float] = []
    after = -math.inf
    for g in gates:
        ts = g.crossings(t_s, pos_m)
        ts = ts[ts > after]
        if not len(ts):
            break
        after = float(ts[0])
        out.append(after)
    return out
