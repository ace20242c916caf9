"""The vehicle MJCF, the arena and the composed scene."""

import mujoco
import numpy as np
import pytest

from mjquad.dynamics.hover import hover_state
from mjquad.model.world import VEHICLE_XML, build_world
from mjquad.scenario import Obstacle


def test_vehicle_file_holds_only_the_vehicle():
    m = mujoco.MjModel.from_xml_path(str(VEHICLE_XML))
    assert m.njnt == 0  # the free joint belongs on the attachment frame
    assert m.nlight == 0 and not any(m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
    assert m.nu == 4 and m.ncam >= 1


def test_every_element_is_named(one_world):
    m = one_world.model
    for obj, count in [
        (mujoco.mjtObj.mjOBJ_BODY, m.nbody),
        (mujoco.mjtObj.mjOBJ_GEOM, m.ngeom),
        (mujoco.mjtObj.mjOBJ_SITE, m.nsite),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
        (mujoco.mjtObj.mjOBJ_CAMERA, m.ncam),
    ]:
        for i in range(1 if obj == mujoco.mjtObj.mjOBJ_BODY else 0, count):  # body 0 is "world"
            assert mujoco.mj_id2name(m, obj, i), f"unnamed {obj.name} {i}"
    cams = {m.camera(i).name for i in range(m.ncam)}
    assert {"overview", "uav1/chase"} <= cams


def test_visual_and_collision_geoms_are_separate(one_world):
    m = one_world.model
    h = one_world.handles[0]
    colliding = [g for g in h.geom_ids if m.geom_contype[g] or m.geom_conaffinity[g]]
    assert colliding == [h.collision_geom_id]
    assert m.geom_group[h.collision_geom_id] != m.geom_group[[g for g in h.geom_ids if g != h.collision_geom_id][0]]


def test_parameters_read_back_from_the_compiled_model(one_world):
    p = one_world.vehicles[0]
    m = one_world.model
    assert p.mass_kg == pytest.approx(0.42)
    assert p.arm_m == pytest.approx(0.18)
    assert p.f_max_n == 2.0 and p.yaw_coeff_m == pytest.approx(0.016)
    assert 4 * p.f_max_n / (p.mass_kg * 9.81) == pytest.approx(1.94, abs=0.01)  # thrust-to-weight (docs/models.md)
    assert p.radius_m == pytest.approx(0.26)
    # the total mass is what MuJoCo simulates: subtree of the free body
    assert m.body_subtreemass[one_world.handles[0].frame_body_id] == pytest.approx(p.mass_kg)


def test_three_vehicle_scene_names_and_sizes(three_world):
    m = three_world.model
    assert m.nu == 12 and m.nq == 21 and m.nv == 18
    bodies = {m.body(i).name for i in range(m.nbody)}
    for v in ("uav1", "uav2", "uav3"):
        assert f"{v}/core" in bodies
        for k in range(1, 5):
            assert m.actuator(f"{v}/thrust{k}").name == f"{v}/thrust{k}"
            assert m.site(f"{v}/rotor{k}").name == f"{v}/rotor{k}"
    assert m.geom("obstacle0").type == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert [p.name for p in three_world.vehicles] == ["uav1", "uav2", "uav3"]


def test_three_vehicle_scene_steps_one_second_without_warnings(three_world):
    """Bounded pseudo-random rotor thrusts around hover for 1 s: no MuJoCo warning."""
    m = three_world.model
    d = mujoco.MjData(m)
    starts = [(0.0, 0.0, 1.0), (1.0, 0.0, 1.0), (0.0, 1.0, 1.0)]
    hover_state(three_world, d, starts)
    rng = np.random.default_rng(0)
    msgs = []
    mujoco.set_mju_user_warning(msgs.append)
    try:
        hover = three_world.vehicles[0].hover_thrust_n / 4
        for _ in range(500):
            d.ctrl[:] = hover + rng.uniform(-0.01, 0.01, m.nu)
            mujoco.mj_step(m, d)
    finally:
        mujoco.set_mju_user_warning(None)
    assert not msgs and int(d.warning.number.sum()) == 0
    assert np.isfinite(d.qpos).all()


def test_duplicate_vehicle_names_rejected():
    with pytest.raises(ValueError, match="unique"):
        build_world(["a", "a"], [(0, 0, 1), (1, 0, 1)])


def test_physics_step_and_framebuffer_follow_the_request():
    w = build_world(["uav1"], [(0, 0, 1)], physics_dt_s=0.001, render_size=(1280, 720))
    assert w.model.opt.timestep == 0.001
    assert w.model.vis.global_.offwidth >= 1280 and w.model.vis.global_.offheight >= 720


def test_obstacle_geometry_matches_the_scenario():
    w = build_world(["uav1"], [(0, 0, 1)], [Obstacle((1.0, -2.0), 0.3, 1.5)])
    g = w.model.geom("obstacle0")
    np.testing.assert_allclose(g.size[:2], [0.3, 0.75])
    np.testing.assert_allclose(w.model.geom_pos[g.id], [1.0, -2.0, 0.75])
