"""Box obstacles and the ``gates`` course (mjquad.scenario.geometry, mjquad.scenario.gates): the
box's signed distance is MuJoCo's own, a box survives a scenario file's round trip, a bad box is a
one-line error naming its field, the gates' openings are open and their heights and yaws differ,
``mppi`` flies the course through every gate in order without contact, the metrics count a gate
that a path goes round as missed, and the controllers that model only cylinders refuse boxes.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types

import mujoco
import numpy as np
import pytest
from conftest import hop_toml, rollouts_on_both_backends

from mjquad.cli import main
from mjquad.errors import ConfigError
from mjquad.flight.metrics import success, vehicle_metrics
from mjquad.model.world import build_scenario_world
from mjquad.scenario import BoxObstacle, Gate, Obstacle, Scenario, VehicleSpec, load_scenario, scenario_from_dict, to_toml
from mjquad.scenario.gates import (
    GATE_APPROACH_M,
    GATE_BAR_M,
    GATE_HULL_RADIUS_M,
    GATE_OPENING_M,
    GATES_GOAL_M,
    GATES_START_M,
    gate_frame,
)
from mjquad.scenario.geometry import gate_passages, nearest_distance_m, signed_distance_m

#: Random points per obstacle at which the signed distance is checked against MuJoCo's.
SDF_POINTS = 200
#: How far beyond a box's faces [m] the points are drawn (and the distance MuJoCo is asked up to):
#: the planners' barrier margin (0.3 m) and more, inside points included.
SDF_REACH_M = 0.5


def _probe_model(world):
    """The compiled scene with a tiny sphere on a mocap body (no contacts), and its geom id."""
    spec = mujoco.MjSpec.from_string(world.to_xml(), assets=world.root.get_assets())
    body = spec.worldbody.add_body(name="probe", mocap=True)
    body.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[PROBE_RADIUS_M, 0, 0], contype=0, conaffinity=0)
    m = spec.compile()
    return m, mujoco.MjData(m), mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "probe")


#: The probe sphere's radius [m]: MuJoCo measures between geoms, so a point is a sphere whose
#: radius is added back.
PROBE_RADIUS_M = 1e-3


def test_the_box_distance_is_mujocos():
    """At random points about every box of the course (outside and inside), the signed distance
    (the prism formula of mjquad.scenario.geometry) against ``mj_geomDistance`` between the box geom
    of the compiled scene and a probe sphere, plus the probe's radius. MuJoCo promises its convex
    distances to ``opt.ccd_tolerance`` (1e-6 m; its sphere–box distance is even closed-form, and
    agrees to rounding): that is the tolerance. The thesis' cylinder is checked likewise, at points
    above the floor (below its top, the bottom face is the floor: mjquad.scenario.geometry)."""
    rng = np.random.default_rng(0)
    for name in ("gates", "obstacle"):
        s = load_scenario(name)
        world = build_scenario_world(s)
        m, d, probe = _probe_model(world)
        tol = float(m.opt.ccd_tolerance)
        worst, inside = 0.0, 0
        for o, gid in zip(s.obstacles, world.obstacle_geom_ids):
            if isinstance(o, BoxObstacle):
                local = rng.uniform(-1.0, 1.0, (SDF_POINTS, 3)) * (np.asarray(o.half_size) + SDF_REACH_M)
                c, sn = math.cos(o.yaw_rad), math.sin(o.yaw_rad)
                pts = np.asarray(o.center) + local @ np.array([[c, sn, 0.0], [-sn, c, 0.0], [0.0, 0.0, 1.0]])
            else:
                lo = np.array([o.center[0] - o.radius - SDF_REACH_M, o.center[1] - o.radius - SDF_REACH_M, 0.0])
                hi = np.array([o.center[0] + o.radius + SDF_REACH_M, o.center[1] + o.radius + SDF_REACH_M, o.height + SDF_REACH_M])
                pts = rng.uniform(lo, hi, (SDF_POINTS, 3))
                horiz = np.hypot(pts[:, 0] - o.center[0], pts[:, 1] - o.center[1]) - o.radius
                pts = pts[-pts[:, 2] < np.maximum(horiz, pts[:, 2] - o.height)]  # not nearer its bottom face
            ours = signed_distance_m(o, pts)
            for p, x in zip(pts, ours):
                d.mocap_pos[0] = p
                mujoco.mj_kinematics(m, d)
                theirs = mujoco.mj_geomDistance(m, d, probe, gid, 2 * SDF_REACH_M, None) + PROBE_RADIUS_M
                worst = max(worst, abs(theirs - x))
            inside += int((ours < 0).sum())
        assert worst <= tol, (name, worst)
        assert inside > 0  # the points inside were checked too


def test_the_scene_has_the_boxes_with_the_cylinders_contacts():
    s = load_scenario("gates")
    world = build_scenario_world(s)
    m = world.model
    assert len(world.obstacle_geom_ids) == len(s.obstacles) == 4 * len(s.gates)
    for o, g in zip(s.obstacles, world.obstacle_geom_ids):
        assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
        np.testing.assert_allclose(m.geom_size[g], o.half_size, atol=1e-12)
        np.testing.assert_allclose(m.geom_pos[g], o.center, atol=1e-12)
        assert m.geom_contype[g] == m.geom_conaffinity[g] == 1  # the cylinders' (mjquad.model.world)
        # the box's own x axis is its yaw's direction
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, m.geom_quat[g])
        np.testing.assert_allclose(R.reshape(3, 3)[:, 0], (math.cos(o.yaw_rad), math.sin(o.yaw_rad), 0.0), atol=1e-12)


# ---------------------------------------------------------------------------- files and errors


def test_a_box_and_a_gate_survive_a_files_round_trip():
    v = VehicleSpec("uav1", (0.0, 0.0, 1.0), ((3.0, 0.0, 1.0),), 5.0)
    box = BoxObstacle((1.5, 1.0, 0.5), (0.2, 0.3, 0.5), 30.0)
    s = Scenario("boxes", 5.0, (v,), obstacles=(Obstacle((1.5, -1.5), 0.2, 1.5), box),
                 gates=(Gate((2.0, 0.0, 1.0), 10.0, 1.6, 1.2),))
    text = to_toml(s.to_dict())
    back = scenario_from_dict(tomllib.loads(text))
    assert back == s and to_toml(back.to_dict()) == text
    d = tomllib.loads(text)
    assert d["obstacles"][0] == {"center": [1.5, -1.5], "radius": 0.2, "height": 1.5}  # a cylinder's table as it was
    assert d["obstacles"][1] == {"shape": "box", "center": [1.5, 1.0, 0.5], "half_size": [0.2, 0.3, 0.5], "yaw_deg": 30.0}
    assert load_scenario("gates") == scenario_from_dict(tomllib.loads(to_toml(load_scenario("gates").to_dict())))


BOX = '[[obstacles]]\nshape = "box"\n'
BAD = [
    ("zero_half_size", BOX + "center = [3.0, 0.0, 1.0]\nhalf_size = [0.2, 0.0, 0.5]\n", "obstacles[0].half_size: expected three positive"),
    ("short_half_size", BOX + "center = [3.0, 0.0, 1.0]\nhalf_size = [0.2, 0.5]\n", "obstacles[0].half_size: expected a list of 3 numbers"),
    ("flat_center", BOX + "center = [3.0, 0.0]\nhalf_size = [0.2, 0.2, 0.5]\n", "obstacles[0].center: expected a list of 3 numbers"),
    ("text_yaw", BOX + 'center = [3.0, 0.0, 1.0]\nhalf_size = [0.2, 0.2, 0.5]\nyaw_deg = "north"\n', "obstacles[0].yaw_deg: expected a number"),
    ("radius_of_a_box", BOX + "center = [3.0, 0.0, 1.0]\nhalf_size = [0.2, 0.2, 0.5]\nradius = 0.2\n", "obstacles[0].radius: unknown key"),
    ("unknown_shape", '[[obstacles]]\nshape = "sphere"\ncenter = [3.0, 0.0, 1.0]\n', "obstacles[0].shape: expected one of 'cylinder', 'box'"),
    ("off_the_floor", BOX + "center = [9.9, 0.0, 1.0]\nhalf_size = [0.2, 0.2, 0.5]\nyaw_deg = 45\n", "obstacles[0]: the box reaches |x| or |y| = 10.18 m"),
    ("under_the_floor", BOX + "center = [3.0, 0.0, 0.2]\nhalf_size = [0.2, 0.2, 0.5]\n", "obstacles[0].center: the box's bottom is at z = -0.3 m"),
    # the start 0.25 m below a box's face: the hull (half-height 0.04 m) clears it, but not 0.03 m below
    ("start_under_a_box", BOX + "center = [0.0, 0.0, 1.5]\nhalf_size = [0.5, 0.5, 0.47]\nyaw_deg = 20\n",
     "vehicles[0].start: the vehicle (radius 0.26 m, half-height 0.04 m) at [0.0, 0.0, 1.0] would be inside obstacles[0] (a box"),
    ("waypoint_in_a_turned_box", BOX + "center = [0.5, 0.62, 1.0]\nhalf_size = [0.5, 0.1, 0.5]\nyaw_deg = 90\n",
     "vehicles[0].waypoints[0]: the vehicle (radius 0.26 m, half-height 0.04 m) at [0.5, 0.0, 1.0] would be inside obstacles[0]"),
    ("gate_width", "[[gates]]\ncenter = [2.0, 0.0, 1.0]\nyaw_deg = 0\nwidth = 0\nheight = 1.0\n", "gates[0].width: expected a positive number"),
    ("gate_missing_yaw", "[[gates]]\ncenter = [2.0, 0.0, 1.0]\nwidth = 1.0\nheight = 1.0\n", "gates[0].yaw_deg: missing required key"),
    ("gate_in_the_floor", "[[gates]]\ncenter = [2.0, 0.0, 0.4]\nyaw_deg = 0\nwidth = 1.0\nheight = 1.0\n", "gates[0].center: the opening spans z = -0.1"),
]


#: A min-snap hop of 2 m whose reference runs through a box between its ends (its start and
#: waypoint are clear of it: the reference's path is checked on its own).
THROUGH_A_BOX = (hop_toml(duration_s=8.0).replace("waypoints = [[0.5, 0.0, 1.0]]\ndwell_s = 2.0\n", "waypoints = [[2.0, 0.0, 1.0]]\n")
                 + 'trajectory = { kind = "min-snap", speed_mps = 0.5 }\n'
                 + BOX + "center = [1.0, 0.0, 1.0]\nhalf_size = [0.05, 0.5, 0.5]\n")
FILES = [(name, hop_toml() + extra, msg) for name, extra, msg in BAD] + [
    ("reference_through_a_box", THROUGH_A_BOX, "vehicles[0].trajectory: the vehicle (radius 0.26 m) would be inside obstacles[0] (a box")]


@pytest.mark.parametrize("name, text, msg", FILES, ids=[b[0] for b in FILES])
def test_a_bad_box_or_gate_is_one_line_naming_its_field(tmp_path, capsys, name, text, msg):
    p = tmp_path / "s.toml"
    p.write_text(text)
    out = tmp_path / "out"
    code = main(["run", str(p), "--out", str(out), "--no-video"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("mjquad: error: "), err
    assert msg in err[0]
    assert not out.exists()


def test_a_start_just_below_a_box_is_accepted(tmp_path):
    """The check is the hull's own: 0.05 m between the hull's centre and the box's face above it is
    room for its 0.04 m half-height (0.03 m is not: the case above)."""
    p = tmp_path / "s.toml"
    p.write_text(hop_toml() + BOX + "center = [0.0, 0.0, 1.5]\nhalf_size = [0.5, 0.5, 0.45]\n")
    from mjquad.simulation.prepare import prepare

    prepare(load_scenario(str(p)), "pd", 0)


# ---------------------------------------------------------------------------- the course


#: The disc swept through each opening [m]: three hull diameters (the forest's corridor).
DISC_DIAMETER_M = 3 * 2 * GATE_HULL_RADIUS_M
#: Points on the disc's rim, and the step of its sweep along the normal [m]. The nearest point of
#: the disc to a bar outside the opening is on its rim; between two rim points the rim is within
#: r·sin(π/M) of one of them, and between two positions of the sweep within half a step: the
#: distance (1-Lipschitz) found at the samples is off by at most the sum.
RIM_POINTS = 360
SWEEP_STEP_M = 0.01


def test_every_opening_lets_a_disc_of_three_hull_diameters_through():
    s = load_scenario("gates")
    r = DISC_DIAMETER_M / 2
    tol = r * math.sin(math.pi / RIM_POINTS) + SWEEP_STEP_M / 2
    phi = np.linspace(0.0, 2 * math.pi, RIM_POINTS, endpoint=False)
    for g in s.gates:
        assert g.width >= DISC_DIAMETER_M and g.height >= DISC_DIAMETER_M
        rim = np.asarray(g.center) + r * (np.cos(phi)[:, None] * g.lateral + np.sin(phi)[:, None] * np.array([0.0, 0.0, 1.0]))
        along = np.arange(-1.0, 1.0 + 1e-9, SWEEP_STEP_M)
        pts = rim[None] + along[:, None, None] * g.normal
        clear = nearest_distance_m(s.obstacles, pts).min()
        assert clear >= (GATE_OPENING_M - DISC_DIAMETER_M) / 2 - tol
        # and the frame is there: a disc 0.2 m wider touches it
        wide = np.asarray(g.center) + (r + 0.2) * (np.cos(phi)[:, None] * g.lateral + np.sin(phi)[:, None] * np.array([0.0, 0.0, 1.0]))
        assert nearest_distance_m(s.obstacles, wide).min() < 0.0


def test_the_gates_differ_in_height_and_yaw_and_face_the_way_through():
    gs = load_scenario("gates").gates
    assert len(gs) == 3
    heights, yaws = [g.center[2] for g in gs], [g.yaw_deg for g in gs]
    assert len(set(heights)) == 3 and len(set(yaws)) == 3
    # each faces the way from the gate before it (the start) to the one after it (the goal): the
    # next gate lies ahead of its plane, the one before behind
    way = [GATES_START_M, *[g.center for g in gs], GATES_GOAL_M]
    for k, g in enumerate(gs):
        assert (np.subtract(way[k + 2], g.center) @ g.normal) > 0 > (np.subtract(way[k], g.center) @ g.normal)
    # the frame's bars are outside the opening: four boxes, each at least 0 from the opening's rectangle
    for g in gs:
        frame = gate_frame(g)
        corners = [g.point(0.0, a * g.width / 2, b * g.height / 2) for a in (-1, 1) for b in (-1, 1)]
        assert len(frame) == 4 and nearest_distance_m(frame, np.array(corners)).min() >= -1e-12


def test_the_reference_runs_through_every_gate_at_no_more_than_the_cruise_speed():
    """The reference (the vehicle's min-snap trajectory) passes every gate in order, and within
    the approach distance of a gate it asks no more than the sampling planners' cruise speed."""
    from mjquad.control.mppi import MPPIParams
    from mjquad.reference.trajectories import reference_for

    s = load_scenario("gates")
    ref = reference_for(s.vehicles[0])
    t = np.arange(0.0, ref.span_s, 0.002)
    pos, vel, _ = ref.sample(t)
    assert len(gate_passages(s.gates, t, pos)) == 3
    speed = np.linalg.norm(vel, axis=1)
    for g in s.gates:
        near = np.linalg.norm(pos - np.asarray(g.center), axis=1) <= GATE_APPROACH_M
        assert near.any() and speed[near].max() <= MPPIParams().cruise_speed_mps
    assert build_scenario_world(s).vehicles[0].radius_m == pytest.approx(GATE_HULL_RADIUS_M)


# ---------------------------------------------------------------------------- the metric


def _fake_log(path: np.ndarray, dt_s: float = 0.002):
    """A log of one vehicle whose centre follows ``path`` (N, 3) level, a sample per physics step."""
    n = len(path)
    qpos = np.zeros((n, 7))
    qpos[:, 0:3], qpos[:, 3] = path, 1.0
    t = dt_s * np.arange(1, n + 1)
    return types.SimpleNamespace(qpos=qpos, pos=path[:, None], ref=path[:, None], t=t, t_phys=t, physics_dt_s=dt_s,
                                 contacts=[], saturated=np.zeros((n, 1), dtype=bool))


def _polyline(points, duration_s: float, step_m: float = 0.002) -> np.ndarray:
    """The polyline through ``points`` at 1 m/s (a point per 2 ms physics step), then its last
    point held to ``duration_s`` (the goal counts once the reference's last segment began)."""
    out = [np.linspace(a, b, max(2, int(np.ceil(np.linalg.norm(np.subtract(b, a)) / step_m))), endpoint=False)
           for a, b in zip(points[:-1], points[1:])]
    path = np.vstack(out)
    return np.vstack([path, np.repeat(np.asarray(points[-1], dtype=float)[None], max(1, round(duration_s / step_m) - len(path)), axis=0)])


def test_the_metrics_count_a_gate_the_path_goes_round_as_missed():
    s = load_scenario("gates")
    vp = build_scenario_world(s).vehicles[0]
    gs = s.gates
    through = [GATES_START_M, *[p for g in gs for p in (g.point(-0.5), g.point(0.5))], GATES_GOAL_M]
    m = vehicle_metrics("uav1", 0, _fake_log(_polyline(through, s.duration_s)), scenario=s, params=vp, qpos_adr=0)
    assert m["gates_total"] == 3 and m["gates_passed"] == 3 and np.all(np.diff(m["gate_times_s"]) > 0)
    assert success({"exit_status": "completed", "vehicles": {"uav1": m}}) == (True, "")
    # round gate 2: its plane crossed 0.5 m beyond its post (outside the opening), the rest as before
    beside = gs[1].width / 2 + 0.5
    around = [GATES_START_M, gs[0].point(-0.5), gs[0].point(0.5), gs[1].point(-0.5, beside), gs[1].point(0.5, beside),
              gs[2].point(-0.5), gs[2].point(0.5), GATES_GOAL_M]
    m = vehicle_metrics("uav1", 0, _fake_log(_polyline(around, s.duration_s)), scenario=s, params=vp, qpos_adr=0)
    assert m["gates_passed"] == 1 and len(m["gate_times_s"]) == 1  # gate 3 after a missed gate 2 is out of order
    ok, why = success({"exit_status": "completed", "vehicles": {"uav1": m}})
    assert not ok and "gates 1/3 passed in order" in why
    # through gate 1 the wrong way: not passed, nor are the ones after it
    back = [gs[0].point(1.0), gs[0].point(-1.0), *[p for g in gs[1:] for p in (g.point(-0.5), g.point(0.5))], GATES_GOAL_M]
    assert vehicle_metrics("uav1", 0, _fake_log(_polyline(back, s.duration_s)), scenario=s, params=vp, qpos_adr=0)["gates_passed"] == 0


# ---------------------------------------------------------------------------- flying it


@pytest.fixture(scope="module")
def gates_flight():
    """The course flown by mppi's numpy back-end at 64 samples (a quarter of its default: the
    openings leave 0.27 m on either side of a centred hull before its barrier's margin), seed 0,
    the scenario's whole 23 s."""
    from mjquad.flight.runner import simulate
    from mjquad.simulation.prepare import prepare

    s = load_scenario("gates")
    prep = prepare(s, "mppi[samples=64]", 0)
    log, sim = simulate(prep, progress=False)
    vp, h = prep.world.vehicles[0], prep.world.handles[0]
    return s, log, sim, vehicle_metrics("uav1", 0, log, scenario=s, params=vp, qpos_adr=h.qpos_adr)


def test_mppi_flies_through_every_gate_in_order_without_contact(gates_flight):
    s, log, sim, m = gates_flight
    assert sim.message == "" and len(log.contacts) == 0 and m["collisions"] == 0
    assert m["min_clearance_m"] > 0.0
    assert m["gates_passed"] == 3 and np.all(np.diff(m["gate_times_s"]) > 0)
    assert success({"exit_status": "completed", "vehicles": {"uav1": m}}) == (True, "")
    # the goal: reached, and no sooner than the path's length at the top speed flown allows
    goal = np.asarray(s.vehicles[0].waypoints[-1])
    assert m["goal_time_s"] is not None
    k = int(np.searchsorted(log.t_phys, m["goal_time_s"]))
    assert np.linalg.norm(log.qpos[k, 0:3] - goal) <= s.reach_tolerance_m
    top = np.linalg.norm(log.vel[:, 0], axis=1).max()
    knots = np.array([s.vehicles[0].start, *[g.center for g in s.gates], goal])
    assert (np.linalg.norm(np.diff(knots, axis=0), axis=1).sum() - s.reach_tolerance_m) / top <= m["goal_time_s"] <= s.duration_s


#: The coasting speed of the back-ends' comparison [m/s].
SPEED_MPS = 0.5


def test_the_mujoco_backend_sees_the_boxes():
    """MuJoCo's distance sensors from the hull to each box against the numpy back-end's analytic
    clearance, the vehicle level and coasting at 0.5 m/s towards gate 1's near post with the hover
    thrust and no rate: the hull is then its upright cylinder on both back-ends, so the two
    clearances differ only by where each back-end has the vehicle when it measures. The numpy
    back-end measures at each period's end; MuJoCo's sensors are evaluated at the start of each
    physics step, so the smallest over a period is one physics step before its end, the distance
    covered in a step (0.5 m/s × 2 ms = 1 mm) farther; plus the two back-ends' positions'
    difference and MuJoCo's distance tolerance."""
    from mjquad.control.base import ControllerContext, Scene
    from mjquad.control.mppi import MPPIController, MPPIParams

    s = load_scenario("gates")
    world = build_scenario_world(s)
    d = mujoco.MjData(world.model)
    g = s.gates[0]
    start = g.point(-0.2, g.width / 2 - 0.7)  # the hull 0.46 m from the post's corner, within the 1 m cutoff
    d.qpos[:] = world.initial_qpos([start])
    h = world.handles[0]
    d.qvel[h.qvel_adr:h.qvel_adr + 3] = SPEED_MPS * g.lateral
    vp = world.vehicles[0]
    ctx = ControllerContext(vp, 0.02, world.model.opt.timestep, world.obstacles, np.random.default_rng(1), scene=Scene(world, d, 0))
    c = MPPIController(MPPIParams(horizon_s=0.3, samples=2))
    c.reset(ctx)
    d.ctrl[list(h.ctrl_adr)] = c.model.hover_input()
    mujoco.mj_forward(world.model, d)
    seqs = np.zeros((2, c.K, 4))
    seqs[:, :, 0] = c.loop.hover_n
    x0 = np.concatenate([np.array(start), SPEED_MPS * g.lateral, [1.0, 0.0, 0.0, 0.0], np.zeros(3)])
    a, b = rollouts_on_both_backends(c, ctx, x0, seqs, cutoff_m=1.0)
    assert np.all(b.clearance_m < 1.0)  # the post is within the cutoff all along: MuJoCo sees it
    assert b.clearance_m[-1, 0] < b.clearance_m[0, 0] - 0.1  # and the vehicle closing on it
    apart = np.abs(a.states[1:, 0:3] - b.states[1:, 0:3]).max()
    step = SPEED_MPS * float(world.model.opt.timestep)
    assert np.abs(a.clearance_m - b.clearance_m).max() <= step + apart + float(world.model.opt.ccd_tolerance)


def test_the_cylinder_controllers_refuse_boxes(tmp_path, capsys):
    from mjquad.simulation.prepare import prepare

    s = load_scenario("gates")
    for controller in ("obstacle-mpc", "nmpc"):
        with pytest.raises(ConfigError) as e:
            prepare(s, controller, 0)
        assert str(e.value).startswith(f"{controller}: models vertical cylinders only, and obstacles[0] is a box")
        assert "\n" not in str(e.value)
    out = tmp_path / "out"
    assert main(["run", "gates", "--controller", "obstacle-mpc", "--out", str(out), "--no-video"]) == 2
    assert not out.exists() and len(capsys.readouterr().err.strip().splitlines()) == 1
    # and the thesis' cylinder is still theirs
    prepare(dataclasses.replace(load_scenario("obstacle"), duration_s=0.1), "obstacle-mpc", 0)


def test_a_box_is_drawn_as_its_turned_footprint_and_a_camera_sees_through_an_opening():
    """The plan view's rectangle is the box's footprint (its sides 2·h_x and 2·h_y, its first side
    along its yaw); the chase camera's line of sight is blocked by a bar and clear through the
    opening (mjquad.video.framing.sight_blocked on the boxes' signed distance)."""
    import matplotlib

    matplotlib.use("Agg")
    from mjquad.figures.data import draw_obstacles
    from mjquad.figures.style import plt
    from mjquad.video.framing import sight_blocked

    box = BoxObstacle((1.0, -2.0, 0.5), (0.4, 0.1, 0.5), 30.0)
    fig, ax = plt.subplots()
    draw_obstacles(ax, [box])
    (patch,) = ax.patches
    xy = patch.get_xy()[:4]
    sides = np.diff(np.vstack([xy, xy[:1]]), axis=0)
    np.testing.assert_allclose(sorted(np.linalg.norm(sides, axis=1)), [0.2, 0.2, 0.8, 0.8], atol=1e-12)
    long = sides[np.argmax(np.linalg.norm(sides, axis=1))]
    assert abs(abs(math.degrees(math.atan2(long[1], long[0]))) % 180.0 - 30.0) < 1e-9
    plt.close(fig)
    s = load_scenario("gates")
    g = s.gates[0]
    target = np.asarray(g.point(1.0))  # the vehicle 1 m past the gate, the camera 2 m before it
    assert not sight_blocked(np.asarray(g.point(-2.0)), target, s.obstacles)
    assert sight_blocked(np.asarray(g.point(-2.0, g.width / 2 + GATE_BAR_M / 2)), np.asarray(g.point(1.0, g.width / 2 + 0.05)),
                         s.obstacles)  # along the post
