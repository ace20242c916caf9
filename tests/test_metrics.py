"""Metrics against independent computations."""

import mujoco
import numpy as np
import pytest

from mjquad.dynamics.plant import euler_to_quat
from mjquad.flight.metrics import clearance, tilt_rad
from mjquad.model.world import build_world
from mjquad.scenario import Obstacle

POSES = [
    ((-1.0, 0.0, 1.0), (0.0, 0.0, 0.0)),
    ((-0.6, 0.2, 1.0), (0.0, 0.0, 0.0)),
    ((0.3, -0.5, 0.5), (0.0, 0.0, 1.0)),
    ((-0.7, 0.0, 1.0), (0.2, 0.0, 0.0)),
    ((-0.7, 0.0, 1.0), (0.0, -0.25, 0.3)),
    ((0.2, 0.5, 2.1), (0.0, 0.0, 0.0)),
    ((0.0, 0.0, 2.3), (0.1, 0.1, 0.0)),
]


@pytest.mark.parametrize("pos, eta", POSES)
def test_clearance_never_overstates_mujoco_geom_distance(pos, eta):
    """Analytic hull-to-cylinder clearance vs MuJoCo's own distance between the collision geoms:
    equal when the vehicle is level beside the obstacle, a lower bound otherwise."""
    o = Obstacle((0.0, 0.0), 0.15, 2.0)
    w = build_world(["uav1"], [(-1.0, 0.0, 1.0)], [o])
    m, d = w.model, mujoco.MjData(w.model)
    d.qpos[:7] = (*pos, *euler_to_quat(*eta))
    mujoco.mj_forward(m, d)
    exact = mujoco.mj_geomDistance(m, d, w.handles[0].collision_geom_id, w.obstacle_geom_ids[0], 10.0, np.zeros(6))
    ours = clearance(np.array([pos]), tilt_rad(d.qpos[None, 3:7]), [o], p=w.vehicles[0])[0]
    assert ours <= exact + 1e-9
    if eta[:2] == (0.0, 0.0) and pos[2] < 2.0:
        assert ours == pytest.approx(exact, abs=1e-9)
    # conservative by at most the tilt's effect on the hull's reach (r(1-cos a) + h sin a)
    # or, above the top, by the corner (max vs hypot of the two gaps)
    a = float(tilt_rad(d.qpos[None, 3:7])[0])
    r, h = w.vehicles[0].radius_m, w.vehicles[0].half_height_m
    assert exact - ours <= max(r * (1 - np.cos(a)) + h * np.sin(a) + r * np.sin(a), 0.02) + 1e-9


def test_tilt_is_the_angle_between_body_and_world_z():
    for eta in [(0.1, 0.0, 0.0), (0.0, -0.2, 2.0), (0.15, 0.1, -1.0)]:
        q = np.array(euler_to_quat(*eta))
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q)
        assert tilt_rad(q[None])[0] == pytest.approx(np.arccos(mat[8]), abs=1e-12)
