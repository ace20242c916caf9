"""The formation's geometry: each follower's slot in its target's yaw-aligned frame, the virtual
point a slot gives, and the spacings that keep the slots apart and inside the arena.

The schema's dataclasses call these functions when they are made, so this module takes them as
plain objects (annotated ``Any``: a :class:`~mjquad.scenario.schema.Scenario`, ``Formation`` or
``VehicleSpec`` by its docstrings) and never imports the schema.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from mjquad.scenario.limits import ARENA_LIMIT_M, FORMATION_MARGIN_M

__all__ = [
    "slot_offsets",
    "max_formation_spacing_m",
    "min_formation_spacing_m",
    "SQRT3_2",
    "virtual_point",
]


def slot_offsets(fm: Any) -> dict[str, tuple[str, tuple[float, float]]]:
    """follower → (root, offset) at unit spacing and yaw 0 [m per m of spacing_m].

    The root is the vehicle with waypoints at the end of the follower's chain of targets (the
    leader in the triangle); the offset is where the follower's virtual point sits from the
    root's position when every vehicle of the chain has yaw 0, the yaw every reference holds
    (:meth:`mjquad.reference.base.Reference.yaw`). Slot +1 (the first follower) is (−√3/2, +½), slot
    −1 (−√3/2, −½) from its target (:func:`mjquad.scenario.formation.virtual_point`). The targets must
    form no cycle (:func:`validate` checks that first).
    """
    targets = {f: fm.target_of(f) for f in fm.followers}
    out: dict[str, tuple[str, tuple[float, float]]] = {}
    for f in fm.followers:
        x = y = 0.0
        cur = f
        while cur in targets:
            dx, dy = virtual_point(0.0, 0.0, 0.0, 1.0, 1 if fm.followers.index(cur) == 0 else -1)
            x, y = x + dx, y + dy
            cur = targets[cur]
        out[f] = (cur, (x, y))
    return out


def max_formation_spacing_m(s: Any, paths: Mapping[str, Any] | None = None) -> float:
    """Largest spacing_m [m] for which every follower's virtual point, for its root vehicle at
    its start and at each of its waypoints (yaw 0), lies within ``|x|, |y| <= ARENA_LIMIT_M``.

    Between two waypoints the root flies (about) the straight segment, so the virtual point
    flies the same segment shifted by a fixed offset; the box being convex, its ends inside
    mean all of it is. A root with a trajectory counts the points of ``paths[root]`` (its
    reference at every control tick, (N, 3) [m]) instead, when given. Infinite without a formation.
    """
    fm = s.formation
    best = math.inf
    if fm is None:
        return best
    for root, (ox, oy) in slot_offsets(fm).values():
        v = s.vehicle(root)
        pts = [v.start, *v.waypoints]
        if paths is not None and root in paths:
            P = paths[root]
            pts += [(float(P[:, 0].min()), float(P[:, 1].min())), (float(P[:, 0].max()), float(P[:, 1].max()))]
        for p in pts:
            for c, o in ((p[0], ox), (p[1], oy)):
                if abs(o) > 1e-12:
                    best = min(best, (ARENA_LIMIT_M - math.copysign(1.0, o) * c) / abs(o))
    return best


def min_formation_spacing_m(fm: Any, vehicle_radius_m: float) -> float:
    """Smallest spacing_m [m] that keeps every two vehicles of a formation at least
    2 ``vehicle_radius_m`` + :data:`FORMATION_MARGIN_M` apart (centres) when all sit on their slots.

    Slots are compared within one chain of targets (same root vehicle), at yaw 0; the distances
    scale with spacing_m (in the triangle, and in a chain, the closest pair is l_d apart).
    """
    pts: dict[str, list[tuple[str, tuple[float, float]]]] = {}
    for f, (root, off) in slot_offsets(fm).items():
        pts.setdefault(root, [(root, (0.0, 0.0))]).append((f, off))
    closest = math.inf
    for members in pts.values():
        for i, (_, a) in enumerate(members):
            for _, b in members[i + 1:]:
                closest = min(closest, math.dist(a, b))
    return (2.0 * vehicle_radius_m + FORMATION_MARGIN_M) / closest


SQRT3_2 = math.sqrt(3.0) / 2.0


def virtual_point(x1: float, y1: float, yaw1: float, spacing_m: float, slot: int) -> tuple[float, float]:
    """Virtual point (x′, y′) [m] of a follower in ``slot`` (+1 left/follower 2, −1 right/follower 3)."""
    if slot not in (1, -1):
        raise ValueError(f"slot must be +1 or -1, got {slot}")
    c, s = math.cos(yaw1), math.sin(yaw1)
    back, side = -SQRT3_2 * spacing_m, 0.5 * spacing_m * slot
    return x1 + c * back - s * side, y1 + s * back + c * side
