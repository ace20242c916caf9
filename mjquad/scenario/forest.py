"""The cluttered benchmark's field: a ``forest`` of vertical cylinders drawn from a layout seed,
with a collision-free corridor checked when it is drawn (docs/benchmark.md#the-forest).

**The field.** :data:`FOREST_TREES` cylinders ("trees") of radius uniform in
[:data:`FOREST_RADIUS_MIN_M`, :data:`FOREST_RADIUS_MAX_M`], their axes uniform in the
:data:`FOREST_FIELD_M` square about the origin, no two closer than
:data:`FOREST_TREE_GAP_M` surface to surface; the vehicle starts on the field's left
(:data:`FOREST_START_M`) and its goal is on its right (:data:`FOREST_GOAL_M`), so the straight line
between them crosses the whole field.

**The corridor.** A layout is kept only if a disc of diameter
:data:`FOREST_CORRIDOR_M` (three hull diameters of the AR.Drone, the default vehicle: 2 × 0.26 m
× 3) can be moved from the start to the goal without touching a tree, its centre staying within
|y| ≤ ``FIELD/2 − CORRIDOR/2`` (the corridor lies within the field, so it cannot be the way round
it). The check is a breadth-first search on a grid of :data:`CORRIDOR_GRID_M` cells: a cell is
free when its centre is at least CORRIDOR/2 + CORRIDOR_GRID_M/2 from every tree's surface, so every
point of the segment between two neighbouring free centres (within half a cell of one of them) is at least
CORRIDOR/2 from every surface. The path found is kept (:attr:`ForestLayout.corridor_m`) as the
witness a test verifies on its own. A layout without a corridor is drawn again from the same
generator, so a layout seed always gives the same field.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from mjquad.scenario.schema import Obstacle

__all__ = [
    "FOREST_FIELD_M",
    "FOREST_TREES",
    "FOREST_RADIUS_MIN_M",
    "FOREST_RADIUS_MAX_M",
    "FOREST_TREE_HEIGHT_M",
    "FOREST_TREE_GAP_M",
    "FOREST_HULL_RADIUS_M",
    "FOREST_CORRIDOR_M",
    "FOREST_START_M",
    "FOREST_GOAL_M",
    "CORRIDOR_GRID_M",
    "MAX_DRAWS",
    "ForestLayout",
    "surface_distance_m",
    "find_corridor",
    "forest_layout",
]

#: The field's side [m]: the trees stand in |x|, |y| ≤ 3 m.
FOREST_FIELD_M = 6.0
#: How many trees: 16 in 36 m² (one per 2.25 m², about one every 1.5 m), dense enough that a
#: 1.56 m corridor exists in only about one draw in 24 (measured over layouts 0–39: 24 draws on
#: average, 91 at most), so the corridor a kept layout has is a gap to be found, not open ground.
FOREST_TREES = 16
#: The trees' radii [m].
FOREST_RADIUS_MIN_M = 0.1
FOREST_RADIUS_MAX_M = 0.3
#: The trees' height [m]: 3 m, two above the flight altitude; the planners may not fly over them
#: (the barrier of the arena's 4 m ceiling starts within reach of their tops).
FOREST_TREE_HEIGHT_M = 3.0
#: Smallest gap between two trees' surfaces [m]: no tree touches another (a wall of merged
#: trees is not a forest).
FOREST_TREE_GAP_M = 0.1
#: The hull radius the corridor is sized for [m]: the AR.Drone's (the default vehicle, read from
#: its MJCF: 0.26 m; tests/test_forest.py checks they agree).
FOREST_HULL_RADIUS_M = 0.26
#: The corridor's width [m]: three hull diameters.
FOREST_CORRIDOR_M = 3 * 2 * FOREST_HULL_RADIUS_M
#: Start and goal [m]: 1.5 m outside the field on either side, at the hover altitude.
FOREST_START_M = (-4.5, 0.0, 1.0)
FOREST_GOAL_M = (4.5, 0.0, 1.0)
#: The corridor search's cell [m].
CORRIDOR_GRID_M = 0.05
#: Draws of a layout before giving up [-]: each has a corridor with a probability of about 1/24
#: (:data:`FOREST_TREES`), so 2000 draws all fail with a probability of about e⁻⁸³.
MAX_DRAWS = 2000
#: Draws of one tree before the layout is redrawn [-] (rejection for the gap).
_TREE_TRIES = 1000


@dataclasses.dataclass(frozen=True)
class ForestLayout:
    """One drawn field.

    Attributes:
        layout: its seed.
        trees: the cylinders.
        corridor_m: (n, 2) the witness path from the start to the goal [m] (module docstring).
        draws: how many layouts were drawn before this one had a corridor (1: the first).
    """

    layout: int
    trees: tuple[Obstacle, ...]
    corridor_m: np.ndarray
    draws: int


def surface_distance_m(points_xy: np.ndarray, trees) -> np.ndarray:
    """The distance [m] from each point (n, 2) to the nearest tree's surface (n,) (negative inside)."""
    p = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    out = np.full(len(p), np.inf)
    for o in trees:
        np.minimum(out, np.hypot(p[:, 0] - o.center[0], p[:, 1] - o.center[1]) - o.radius, out=out)
    return out


def find_corridor(trees, start_xy, goal_xy, *, width_m: float = FOREST_CORRIDOR_M,
                  half_width_y_m: float | None = None, cell_m: float = CORRIDOR_GRID_M) -> np.ndarray | None:
    """A path (n, 2) [m] from ``start_xy`` to ``goal_xy`` whose every point is at least
    ``width_m``/2 from every tree's surface, with |y| ≤ ``half_width_y_m`` (default: the field's
    half-width less width/2), by breadth-first search on a grid (module docstring); None if there is none.
    """
    hy = FOREST_FIELD_M / 2 - width_m / 2 if half_width_y_m is None else half_width_y_m
    x0, x1 = float(start_xy[0]), float(goal_xy[0])
    nx = int(round((x1 - x0) / cell_m)) + 1
    ny = int(math.floor(hy / cell_m))
    xs = x0 + cell_m * np.arange(nx)
    ys = cell_m * np.arange(-ny, ny + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    free = (surface_distance_m(np.stack([gx.ravel(), gy.ravel()], axis=1), trees)
            >= width_m / 2 + cell_m / 2).reshape(gx.shape)
    s = (0, int(round((float(start_xy[1]) + ny * cell_m) / cell_m)))
    g = (nx - 1, int(round((float(goal_xy[1]) + ny * cell_m) / cell_m)))
    if not (free[s] and free[g]):
        return None
    from scipy import ndimage  # function-local: only drawing a forest needs it

    labels, _ = ndimage.label(free)  # 4-connected components, in C: most draws end here
    if labels[s] != labels[g]:
        return None
    parent = {s: s}
    todo = deque([s])
    while todo:
        c = todo.popleft()
        if c == g:
            break
        i, j = c
        for n in ((i + 1, j), (i, j + 1), (i, j - 1), (i - 1, j)):
            if 0 <= n[0] < nx and 0 <= n[1] < len(ys) and n not in parent and free[n]:
                parent[n] = c
                todo.append(n)
    if g not in parent:
        return None
    path = [g]
    while path[-1] != s:
        path.append(parent[path[-1]])
    return np.array([(xs[i], ys[j]) for i, j in reversed(path)])


def _draw(rng: np.random.Generator) -> tuple[Obstacle, ...] | None:
    trees: list[Obstacle] = []
    half = FOREST_FIELD_M / 2
    for _ in range(FOREST_TREES):
        for _ in range(_TREE_TRIES):
            r = float(rng.uniform(FOREST_RADIUS_MIN_M, FOREST_RADIUS_MAX_M))
            c = (float(rng.uniform(-half + r, half - r)), float(rng.uniform(-half + r, half - r)))
            if all(math.hypot(c[0] - o.center[0], c[1] - o.center[1]) >= r + o.radius + FOREST_TREE_GAP_M for o in trees):
                trees.append(Obstacle((round(c[0], 4), round(c[1], 4)), round(r, 4), FOREST_TREE_HEIGHT_M))
                break
        else:
            return None
    return tuple(trees)


def forest_layout(layout: int) -> ForestLayout:
    """The field of layout seed ``layout`` (module docstring)."""
    rng = np.random.default_rng(int(layout))
    for k in range(1, MAX_DRAWS + 1):
        trees = _draw(rng)
        if trees is None:
            continue
        path = find_corridor(trees, FOREST_START_M[:2], FOREST_GOAL_M[:2])
        if path is not None:
            return ForestLayout(int(layout), trees, path, k)
    raise RuntimeError(f"no forest layout with a corridor in {MAX_DRAWS} draws of seed {layout}")
