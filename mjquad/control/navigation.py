"""A navigation function for a sampling planner's tracking cost: the geodesic distance to a
target around the obstacles, on a grid (docs/controllers.md#sampling-based-mpc-mppi-predictive-sampling).

A sampling planner that scores its rollouts by the straight distance to a goal behind a wall of
obstacles sees every rollout that goes round the wall cost more than one that waits in front of
it: a local minimum the horizon cannot see past (a 1 s horizon at 1 m/s looks 1 m ahead). The
geodesic distance D to the target, the length of the shortest path that keeps out of the
obstacles grown by the hull's reach and the planner's margin, has no such minimum: along the
shortest path it falls at unit rate everywhere but at the target. The planner then scores its
rollouts by D instead of the straight distance (the barrier on the clearance is unchanged).

**Grid.** Cells of :data:`CELL_M` over the arena (|x|, |y| ≤ :data:`~mjquad.scenario.limits.ARENA_LIMIT_M`),
8-connected, each edge weighing its length, times :data:`BLOCKED_FACTOR` where an end lies inside
a grown obstacle: D is then defined everywhere (a rollout that enters a grown obstacle is scored,
and the barrier pays for the entering), and the shortest paths keep out of the obstacles wherever
they can. Dijkstra (scipy.sparse.csgraph) from the target's cell, once per target (a waypoint
schedule's targets, cached); D at a point is bilinear in the cells about it. The vertical
cylinders are taken as infinitely tall: flying over one is not a path.

**Boxes.** The field is planar and cannot tell heights: an obstacle blocks its footprint (grown,
:meth:`~mjquad.scenario.geometry.BoxObstacle.section_distance_m`) when it rises from the floor, its
bottom lower than the growth (no room beneath for the hull and the margin), as every cylinder
does; a box higher up (a gate's bar) can be flown under or over or through, which only the
barrier on the clearance sees, and it does not block. A gate's frame is therefore not a wall here,
and neither is its opening a passage: the gates course gives a trajectory
(:mod:`mjquad.scenario.gates`), which the planners score by the straight distance, not this field.
"""

from __future__ import annotations

import numpy as np

from mjquad.scenario.limits import ARENA_LIMIT_M

__all__ = ["CELL_M", "BLOCKED_FACTOR", "NavigationField"]

#: The grid's cell [m]: a tenth of a metre, below the narrowest gap that the forest's corridor
#: leaves between grown obstacles (1.56 m less twice the 0.3 m margin).
CELL_M = 0.1
#: The factor on an edge's length where an end is inside a grown obstacle [-].
BLOCKED_FACTOR = 10.0
#: Targets cached (a schedule has a few waypoints; a moving target is not cached forever).
_CACHE_SIZE = 16


class NavigationField:
    """Geodesic distances to targets around the obstacles that rise from the floor (module docstring).

    Args:
        obstacles: the cylinders and boxes (:mod:`mjquad.scenario.geometry`).
        grow_m: what each is grown by [m] (the hull's reach and the margin).
    """

    def __init__(self, obstacles, grow_m: float):
        from scipy import sparse  # function-local: only a planner with obstacles needs it

        self.lim = ARENA_LIMIT_M
        n = int(round(2 * self.lim / CELL_M)) + 1
        self.n = n
        xs = -self.lim + CELL_M * np.arange(n)
        gx, gy = np.meshgrid(xs, xs, indexing="ij")
        blocked = np.zeros((n, n), dtype=bool)
        grid = np.stack([gx, gy], axis=-1)
        for o in obstacles:
            if o.bottom_m < grow_m:  # it rises from the floor (module docstring)
                blocked |= o.section_distance_m(grid, grow_m=grow_m) < 0.0
        idx = np.arange(n * n).reshape(n, n)
        rows, cols, w = [], [], []
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
            a = idx[max(0, -di):n - max(0, di), max(0, -dj):n - max(0, dj)]
            b = idx[max(0, di):n - max(0, -di) if di < 0 else n, max(0, dj):n + min(0, dj) if dj < 0 else n]
            a, b = a.ravel(), b.ravel()
            bad = blocked.ravel()[a] | blocked.ravel()[b]
            rows.append(a)
            cols.append(b)
            w.append(CELL_M * np.hypot(di, dj) * np.where(bad, BLOCKED_FACTOR, 1.0))
        r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
        self.graph = sparse.csr_matrix((np.concatenate([ww, ww]), (np.concatenate([r, c]), np.concatenate([c, r]))), shape=(n * n, n * n))
        self._cache: dict[tuple[int, int], np.ndarray] = {}

    def _cell(self, xy) -> tuple[int, int]:
        i = np.clip(np.round((np.asarray(xy, dtype=float) + self.lim) / CELL_M).astype(int), 0, self.n - 1)
        return int(i[0]), int(i[1])

    def field(self, target_xy) -> np.ndarray:
        """D (n, n) [m] to the cell of ``target_xy`` (cached)."""
        from scipy.sparse.csgraph import dijkstra

        key = self._cell(target_xy)
        if key not in self._cache:
            if len(self._cache) >= _CACHE_SIZE:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = dijkstra(self.graph, indices=key[0] * self.n + key[1]).reshape(self.n, self.n)
        return self._cache[key]

    def distance(self, target_xy, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """D [m] at points (x, y) (any shape): bilinear in the grid, plus the straight distance
        from the grid's edge for a point beyond it.
        """
        D = self.field(target_xy)
        cx, cy = np.clip(x, -self.lim, self.lim), np.clip(y, -self.lim, self.lim)
        fx, fy = (cx + self.lim) / CELL_M, (cy + self.lim) / CELL_M
        i, j = np.minimum(fx.astype(int), self.n - 2), np.minimum(fy.astype(int), self.n - 2)
        ax, ay = fx - i, fy - j
        d = ((1 - ax) * (1 - ay) * D[i, j] + ax * (1 - ay) * D[i + 1, j] + (1 - ax) * ay * D[i, j + 1] + ax * ay * D[i + 1, j + 1])
        return d + np.hypot(x - cx, y - cy)
