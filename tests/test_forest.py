"""The forest scenario (mjquad.scenario.forest): its layouts are what the benchmark says, every
layout has the corridor its draw claims (checked here on the witness path, independently of the
search that found it), and a bad layout is a one-line error.
"""

from __future__ import annotations

import numpy as np
import pytest

from mjquad.errors import ConfigError
from mjquad.scenario.builtin import load_scenario
from mjquad.scenario.forest import (
    FOREST_CORRIDOR_M,
    FOREST_FIELD_M,
    FOREST_GOAL_M,
    FOREST_HULL_RADIUS_M,
    FOREST_RADIUS_MAX_M,
    FOREST_RADIUS_MIN_M,
    FOREST_START_M,
    FOREST_TREE_GAP_M,
    FOREST_TREES,
    forest_layout,
    surface_distance_m,
)

#: The witness path is checked at this spacing [m]: between two checked points, no point is
#: farther than half of it from one of them, so a clearance of CORRIDOR/2 + SPACING/2 at the
#: points would be needed to prove it between them; the path's own cells are 0.05 m apart and
#: checked at 50 points each, a spacing of 1 mm, and the tolerance below is that 0.5 mm.
CHECK_POINTS_PER_SEGMENT = 50


@pytest.mark.parametrize("layout", range(10))
def test_layout_has_its_trees_and_corridor(layout):
    f = forest_layout(layout)
    if layout == 0:
        again = forest_layout(layout)  # a layout seed is a field
        assert again.trees == f.trees and np.array_equal(again.corridor_m, f.corridor_m)
    trees = f.trees
    assert len(trees) == FOREST_TREES >= 15
    half = FOREST_FIELD_M / 2
    for i, o in enumerate(trees):
        assert FOREST_RADIUS_MIN_M <= o.radius <= FOREST_RADIUS_MAX_M
        assert abs(o.center[0]) + o.radius <= half + 1e-9 and abs(o.center[1]) + o.radius <= half + 1e-9
        for p in trees[i + 1:]:
            assert np.hypot(o.center[0] - p.center[0], o.center[1] - p.center[1]) - o.radius - p.radius >= FOREST_TREE_GAP_M - 1e-3
    path = f.corridor_m
    np.testing.assert_allclose(path[0], FOREST_START_M[:2], atol=1e-9)
    np.testing.assert_allclose(path[-1], FOREST_GOAL_M[:2], atol=1e-9)
    s = np.linspace(0.0, 1.0, CHECK_POINTS_PER_SEGMENT)[:, None, None]
    pts = (path[:-1][None] * (1 - s) + path[1:][None] * s).reshape(-1, 2)
    step = np.linalg.norm(np.diff(path, axis=0), axis=1).max()
    tol = step / CHECK_POINTS_PER_SEGMENT / 2
    assert surface_distance_m(pts, trees).min() >= FOREST_CORRIDOR_M / 2 - tol
    assert np.abs(pts[:, 1]).max() <= half - FOREST_CORRIDOR_M / 2 + 1e-9  # inside the field, not round it


def test_the_corridor_is_sized_for_the_default_vehicle():
    from mjquad.model.world import build_scenario_world

    s = load_scenario("forest")
    assert build_scenario_world(s).vehicles[0].radius_m == pytest.approx(FOREST_HULL_RADIUS_M)
    assert FOREST_CORRIDOR_M == pytest.approx(3 * 2 * FOREST_HULL_RADIUS_M)


def test_layouts_are_parameters():
    a, b = load_scenario("forest[layout=3]"), load_scenario("forest[layout=4]")
    assert a.name == "forest-layout-3" and dict(a.parameters) == {"layout": 3.0}
    assert a.obstacles != b.obstacles
    assert load_scenario("forest").obstacles == load_scenario("forest[layout=0]").obstacles
    with pytest.raises(ConfigError, match="forest.layout.*integer"):
        load_scenario("forest[layout=1.5]")
    with pytest.raises(ConfigError, match="forest.layout"):
        load_scenario("forest[layout=-1]")


def test_a_layout_sweep_is_pooled(tmp_path):
    """``compare forest --sweep layout=0,1`` with pd over 0.5 s (far from the goal, 9 m away):
    cluttered.csv pools the two layouts (2 runs, none at the goal), its success interval is
    Wilson's for 0/2 (upper bound z²/(n + z²) = 0.658 at 95 %), and no agile outputs are made (a
    layout is not a quantity to plot against)."""
    import csv

    from mjquad.cli import main

    out = tmp_path / "c"
    code = main(["compare", "forest", "--controllers", "pd", "--sweep", "layout=0,1", "--seeds", "0", "--duration", "0.5",
                 "--workers", "1", "--out", str(out), "--no-video", "--no-report", "--quiet", "--figures", "none"])
    assert code == 0
    rows = list(csv.DictReader((out / "cluttered.csv").open()))
    assert len(rows) == 1 and rows[0]["controller"] == "pd"
    assert int(rows[0]["runs"]) == 2 and int(rows[0]["succeeded"]) == 0
    z = 1.959963984540054
    assert float(rows[0]["success_ci_low"]) == 0.0
    assert float(rows[0]["success_ci_high"]) == pytest.approx(z * z / (2 + z * z), rel=1e-9)
    assert float(rows[0]["min_clearance_m"]) > 0.0  # 0.5 s from the start, 1.5 m outside the field
    assert (out / "cluttered.md").exists() and not (out / "agile.md").exists()


def test_the_plan_view_labels_the_forests_range_of_radii():
    """A forest's trees differ in radius: the plan view's key gives their range, not the first one's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjquad.figures.data import draw_obstacles

    trees = load_scenario("forest").obstacles
    fig, ax = plt.subplots()
    try:
        draw_obstacles(ax, trees)
        labels = [p.get_label() for p in ax.patches if p.get_label() and not p.get_label().startswith("_")]
    finally:
        plt.close(fig)
    r = [o.radius for o in trees]
    assert min(r) < max(r) and labels == [f"obstacles (R = {min(r):.2f}–{max(r):.2f} m)"]
