"""``obstacle-mpc``: the thesis' obstacle flight (thesis §6.2, §8.3), its variants, the linearised
cost, the tie-break, determinism and bad input."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from conftest import logs_equal, short_scenario

from mjquad import control
from mjquad.control.base import ControllerContext
from mjquad.control.mpc import MPCController
from mjquad.control.mpc_params import MPC_ATTITUDE_GAINS
from mjquad.control.obstacle_mpc import PASSED, ObstacleMPCController, thesis_penalty
from mjquad.control.obstacle_params import THESIS_OBSTACLE_ANGLE_DEG, ObstacleParams
from mjquad.dynamics.plant import VehicleState, quat_to_euler
from mjquad.errors import ConfigError
from mjquad.flight import runner
from mjquad.flight.metrics import clearance, tilt_rad
from mjquad.scenario import Obstacle, Scenario, VehicleSpec
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare

MARGIN = ObstacleParams().margin_m


# ---------------------------------------------------------------------- helpers
def fly(scenario, controller):
    """Simulate ``scenario`` with ``controller`` on vehicle 0; (log, metrics, prep)."""
    prep = prepare(scenario, "obstacle-mpc")
    prep.controllers[0] = controller
    log, sim = runner.simulate(prep, progress=False)
    return log, runner.compute_metrics(prep, log, sim), prep


def hull_clearance(log, prep) -> np.ndarray:
    """Clearance [m] from the hull to the nearest obstacle at every physics step (vehicle 0)."""
    a = prep.world.handles[0].qpos_adr
    q = log.qpos[:, a : a + 7]
    return clearance(q[:, 0:3], tilt_rad(q[:, 3:7]), prep.scenario.obstacles, p=prep.world.vehicles[0])


def with_obstacles(*obstacles: Obstacle, start=(-3.0, 0.0), goal=(2.0, 0.0)) -> Scenario:
    """The thesis' obstacle flight (20 s, same physics) with other obstacles or end points."""
    s = scenarios.load_scenario("obstacle")
    v = dataclasses.replace(s.vehicles[0], start=(*start, 1.0), waypoints=((*goal, 1.0),))
    return dataclasses.replace(s, vehicles=(v,), obstacles=tuple(obstacles))


def reach_time(log, prep) -> float | None:
    """First time [s] from which the vehicle stays within reach_tolerance_m of its goal."""
    s = prep.scenario
    goal = np.asarray(s.vehicles[0].waypoints[-1])
    a = prep.world.handles[0].qpos_adr
    inside = np.linalg.norm(log.qpos[:, a : a + 3] - goal, axis=1) <= s.reach_tolerance_m
    if not inside[-1]:
        return None
    k = len(inside) - np.argmin(inside[::-1]) if not inside.all() else 0
    return k * log.physics_dt_s


def assert_safe_arrival(log, m, prep, margin=MARGIN):
    v = m["vehicles"]["uav1"]
    assert m["exit_status"] == "completed"
    assert v["collisions"] == 0, v["collision_partners"]
    assert hull_clearance(log, prep).min() >= margin
    assert v["waypoints_reached"] == v["waypoints_total"] == 1
    assert v["final_error_m"] <= prep.scenario.reach_tolerance_m
    assert reach_time(log, prep) is not None
    assert m["solver"]["fallbacks"] == 0


def attitude_l1_gain(gains=MPC_ATTITUDE_GAINS) -> float:
    """‖h‖₁ of the attitude loop θ_d → θ, h the impulse response of k_p/(s² + k_d·s + k_p).

    For ζ < 1 the impulse response changes sign every half period and each lobe is M_p times
    the one before, so ‖h‖₁ = (1 + M_p)/(1 − M_p), M_p = exp(−πζ/√(1 − ζ²)).
    """
    w = math.sqrt(gains.kp_att)
    zeta = gains.kd_att / (2 * w)
    mp = math.exp(-math.pi * zeta / math.sqrt(1 - zeta * zeta))
    return (1 + mp) / (1 - mp)


@pytest.fixture(scope="module")
def vehicle_params():
    return prepare(short_scenario(), "mpc").world.vehicles[0]


def context(vp, *obstacles: Obstacle) -> ControllerContext:
    return ControllerContext(params=vp, control_dt_s=0.02, physics_dt_s=0.002, obstacles=tuple(obstacles))


def state(yaw: float = 0.0) -> VehicleState:
    z = np.zeros(3)
    return VehicleState(z, z, np.array([0.0, 0.0, yaw]), z, z, np.array([1.0, 0.0, 0.0, 0.0]))


# ---------------------------------------------------------------------- the thesis' flight (§8.3)
@pytest.fixture(scope="module")
def head_on(tmp_path_factory):
    """The thesis' head-on flight through runner.run (plots, metrics; no video)."""
    s = scenarios.load_scenario("obstacle")
    res = runner.run(s, "obstacle-mpc", out_dir=tmp_path_factory.mktemp("obstacle_mpc"), video=False, progress=False)
    prep = prepare(s, "obstacle-mpc")  # the same world: hull size and qpos layout
    return res, prep


@pytest.mark.slow
def test_head_on_flight_goes_round_and_reaches_the_goal_with_the_margin(head_on):
    res, prep = head_on
    m = json.loads((res.out_dir / "metrics.json").read_text())
    assert_safe_arrival(res.log, m, prep)
    assert m["vehicles"]["uav1"]["min_clearance_m"] >= MARGIN
    assert reach_time(res.log, prep) < 10.0
    assert {"fig8.9", "fig8.10", "fig8.11", "fig8.12"} <= set(m["figures"])  # the thesis figures, among the standard ones
    for f in m["figures"].values():
        assert (res.out_dir / f).stat().st_size > 0


@pytest.mark.slow
def test_head_on_tie_break_passes_left_without_stalling_or_oscillating(head_on):
    """Left of the direction of travel (+x) is +y; x never backs off before the goal; y rises
    and falls once (a 1 mm dead band at 50 ms), never crossing to the other side."""
    res, _ = head_on
    x, y = res.log.qpos[:, 0], res.log.qpos[:, 1]
    k_pass = int(np.argmax(x > 0.0))
    assert y[k_pass] > 0.4  # abeam of the obstacle on the left
    k_goal = int(np.argmax(x >= 2.0 - 0.15))
    assert k_goal > k_pass > 0
    assert np.diff(x[:k_goal]).min() >= 0.0  # monotone progress: no stall, no backing off
    assert y.min() > -0.05
    ys = y[::25]
    dy = np.diff(ys)
    signs = np.sign(dy[np.abs(dy) > 1e-3])
    assert (np.diff(signs) != 0).sum() <= 3


@pytest.mark.slow
def test_head_on_tilt_stays_within_the_constraint_plus_the_attitude_loops_error(head_on):
    """|φ|, |θ| ≤ L·‖h‖₁ + 2% L at every physics step, L = 6° (the thesis' ≈ ±6°).

    The MPC's range constraint holds |φ_d|, |θ_d| ≤ L exactly; the linear attitude loop from
    rest bounds its output by ‖h‖₁ times its input's bound (‖h‖₁ = 1.096 for ζ = 0.7); the
    Euler-rate kinematics add a second-order term (2% of L), as in tests/test_mpc_flight.py.
    """
    res, _ = head_on
    c = ObstacleMPCController()
    limit = c.angle_limit_deg
    assert limit == THESIS_OBSTACLE_ANGLE_DEG == 6.0
    ang = np.degrees(np.abs(np.array([quat_to_euler(*q) for q in res.log.qpos[:, 3:7].tolist()])[:, :2]))
    assert ang.max() <= limit * attitude_l1_gain() + 0.02 * limit
    assert ang.max() >= 0.9 * limit  # the limit is what bounds the tilt


@pytest.mark.slow
def test_head_on_metrics_count_the_penalty_and_the_constraint(head_on):
    res, _ = head_on
    st = res.metrics["solver"]
    for key in ("solves", "failures", "fallbacks", "qp_solves", "unconstrained_shortcut", "solve_time_median_us", "solve_time_p95_us", "solve_time_max_us", "qp_status_counts"):
        assert key in st, key
    assert st["solves"] == 1000 and st["failures"] == 0
    assert 0 < st["obstacle_penalty_steps"] <= st["obstacle_engaged_steps"] < st["solves"]
    assert 0 < st["obstacle_constraint_active_steps"] <= st["obstacle_engaged_steps"]
    assert st["obstacle_slack_steps"] == 0 and st["max_obstacle_slack_m"] < 1e-4
    assert st["obstacle_sides"] == [[1]]  # latched once, on the left


@pytest.mark.slow
def test_two_runs_give_bit_identical_logs(head_on):
    res, _ = head_on
    log2, _, _ = fly(scenarios.load_scenario("obstacle"), control.make("obstacle-mpc"))
    assert logs_equal(res.log, log2)


@pytest.mark.slow
def test_plain_mpc_hits_the_obstacle_or_comes_closer_than_the_margin():
    """Without the obstacle terms the same flight fails: the obstacle term is what saves it."""
    log, m, prep = fly(scenarios.load_scenario("obstacle"), MPCController(angle_limit_deg=THESIS_OBSTACLE_ANGLE_DEG))
    v = m["vehicles"]["uav1"]
    assert v["collisions"] > 0 or hull_clearance(log, prep).min() < MARGIN
    log, m, prep = fly(scenarios.load_scenario("obstacle"), control.make("mpc"))
    assert m["vehicles"]["uav1"]["collisions"] > 0


# ---------------------------------------------------------------------- variants
@pytest.mark.slow
def test_travelling_the_other_way_passes_on_its_own_left():
    """The tie-break side is relative to the direction of travel: flying −x, left is −y."""
    log, m, prep = fly(with_obstacles(Obstacle((0.0, 0.0), 0.15, 2.0), start=(2.0, 0.0), goal=(-3.0, 0.0)), ObstacleMPCController())
    assert_safe_arrival(log, m, prep)
    assert log.qpos[:, 1].max() < 0.05 and log.qpos[:, 1].min() < -0.4


@pytest.mark.slow
def test_off_axis_obstacle_is_passed_on_the_near_side():
    """Axis 0.2 m off the straight line (hull + R0 = 0.41 m: the line would hit it): the
    vehicle starts 0.2 m to its right and passes on the right (−y)."""
    log, m, prep = fly(with_obstacles(Obstacle((0.0, 0.2), 0.15, 2.0)), ObstacleMPCController())
    assert_safe_arrival(log, m, prep)
    assert log.qpos[:, 1].max() < 0.05
    assert set(m["solver"]["obstacle_sides"][0]) == {-1}  # every latch: the right


@pytest.mark.slow
def test_two_obstacles_on_the_line_are_both_avoided():
    """One head-on at (−1, 0) and one at (0.8, 0.25), 0.25 m off the line: a slalom."""
    obs = (Obstacle((-1.0, 0.0), 0.15, 2.0), Obstacle((0.8, 0.25), 0.15, 2.0))
    s = with_obstacles(*obs)
    xs = np.linspace(-3.0, 2.0, 501)
    assert all(np.hypot(xs - o.center[0], o.center[1]).min() < o.radius + 0.26 for o in obs)  # a straight line hits both
    log, m, prep = fly(s, ObstacleMPCController())
    assert_safe_arrival(log, m, prep)
    sides = m["solver"]["obstacle_sides"]
    assert set(sides[0]) == {1} and set(sides[1]) == {-1}  # left of the first (tie-break), right of the second


@pytest.mark.slow
def test_the_clearance_constraint_holds_when_the_penalty_alone_is_too_weak():
    log, m, prep = fly(scenarios.load_scenario("obstacle"), ObstacleMPCController(weight_a=1e-3))
    assert_safe_arrival(log, m, prep)
    assert m["solver"]["obstacle_constraint_active_steps"] > 0


# ---------------------------------------------------------------------- the linearisation
@pytest.mark.parametrize("vel", [(1.0, 0.0), (0.8, -0.1)])
def test_linearised_cost_term_matches_a_finite_difference_gradient_of_the_thesis_L(vehicle_params, vel):
    """q_du (ExtraStep) = ∇_ΔU L at the linearisation point, L the thesis' (6.19) with l_s from
    the hull; central differences, with the zone membership checked to be the same at ±h.

    The cone tie-break is made negligible (0.01°) so that the normals are the true gradients.
    """
    obs = Obstacle((1.0, 0.3), 0.15, 2.0)
    c = ObstacleMPCController(tie_break_deg=0.01)
    c.reset(context(vehicle_params, obs))
    x = np.array([0.0, 0.0, 1.0, vel[0], vel[1], 0.0])
    u = np.array([0.01, -0.02, 0.0])
    T = np.tile([3.0, 0.0, 1.0], (c.hp, 1))
    ex = c.extra_step(0.0, x, u, T, state())
    assert c.sides[0] == -1  # engaged, held on the right (the vehicle starts right of the axis)
    core = c.core
    o = c.obstacle

    def L(du):
        p = core.predict(x, u, du.reshape(core.hu, core.m))[:, :2]
        return thesis_penalty(p, (obs,), c.r_hull, o.danger_m, o.dm_m, o.weight_a)

    def zone(du):
        p = core.predict(x, u, du.reshape(core.hu, core.m))[:, :2]
        return np.hypot(p[:, 0] - 1.0, p[:, 1] - 0.3) - 0.15 - c.r_hull < o.danger_m

    z0 = np.zeros(core.n_du)
    assert 20 < zone(z0).sum() < core.hp  # many points in the zone, not all
    h = 1e-6
    fd = np.empty(core.n_du)
    for i in range(core.n_du):
        e = np.zeros(core.n_du)
        e[i] = h
        assert (zone(e) == zone(z0)).all() and (zone(-e) == zone(z0)).all()
        fd[i] = (L(e) - L(-e)) / (2 * h)
    assert ex.q_du is not None
    np.testing.assert_allclose(ex.q_du, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    assert np.abs(fd[2::3]).max() < 1e-9 * np.abs(fd).max()  # δf does not move x, y


def test_a_clearance_row_touches_the_distance_at_its_linearisation_point(vehicle_params):
    """Row s: n_sᵀ(p_s − c) ≥ ρ; at ΔU = ΔŪ (here 0) n_sᵀ(p̄_s − c) = |p̄_s − c| (true normals)."""
    obs = Obstacle((1.0, 0.3), 0.15, 2.0)
    c = ObstacleMPCController(tie_break_deg=0.01)
    c.reset(context(vehicle_params, obs))
    x = np.array([0.0, 0.0, 1.0, 1.0, 0.0, 0.0])
    u = np.zeros(3)
    ex = c.extra_step(0.0, x, u, np.tile([3.0, 0.0, 1.0], (c.hp, 1)), state())
    p = c.core.predict(x, u, np.zeros((c.core.hu, 3)))[:, :2]
    steps = np.array(c._steps)
    dist = np.hypot(p[steps - 1, 0] - 1.0, p[steps - 1, 1] - 0.3)
    rho = 0.15 + c.r_hull + c.obstacle.margin_m + c.obstacle.backoff_m
    np.testing.assert_allclose(rho - ex.lower, dist, rtol=1e-10)
    assert ex.rows_du.shape == (len(steps), c.core.n_du) and ex.rows_s.shape == (len(steps), 1)


def test_the_obstacle_terms_are_invariant_under_yaw(vehicle_params):
    """The MPC works in the yaw-aligned frame of ψ: a world rotated by ψ₀ (obstacle and all) seen
    with yaw ψ₀ gives the same inputs x, u, T and must give the same obstacle terms."""
    psi0 = 0.7
    c0, s0 = math.cos(psi0), math.sin(psi0)
    x = np.array([0.0, 0.0, 1.0, 1.0, 0.1, 0.0])
    u = np.array([0.02, 0.01, 0.0])
    T = np.tile([3.0, 0.0, 1.0], (100, 1))
    out = []
    for yaw, centre in ((0.0, (1.0, 0.03)), (psi0, (c0 * 1.0 - s0 * 0.03, s0 * 1.0 + c0 * 0.03))):
        c = ObstacleMPCController()
        c.reset(context(vehicle_params, Obstacle(centre, 0.15, 2.0)))
        ex = c.extra_step(0.0, x, u, T, state(yaw))
        out.append((ex.q_du, ex.lower, ex.rows_du.copy(), int(c.sides[0])))
    for a, b in zip(out[0][:3], out[1][:3]):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    assert out[0][3] == out[1][3] == 1  # 0.03 m off the line: below the offset, the left side


def test_head_on_normals_are_turned_towards_the_held_side(vehicle_params):
    """Straight in front the true gradient is −t (symmetric); held left it is turned by γ_min."""
    c = ObstacleMPCController()
    c.reset(context(vehicle_params, Obstacle((0.0, 0.0), 0.15, 2.0)))
    d = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [-1.0, -1e-9]])
    t = np.array([1.0, 0.0])
    g = math.radians(c.obstacle.tie_break_deg)
    n = c.normals(d, t, 1)
    np.testing.assert_allclose(n[0], [-math.cos(g), math.sin(g)], atol=1e-12)  # in front
    np.testing.assert_allclose(n[1], [math.cos(g), math.sin(g)], atol=1e-12)  # behind
    np.testing.assert_allclose(n[2], [0.0, 1.0], atol=1e-12)  # abeam on the held side: true
    np.testing.assert_allclose(n[3], [0.0, 1.0], atol=1e-12)  # abeam on the other side: lateral
    np.testing.assert_allclose(n[4], n[0], atol=1e-8)  # continuous across the line in front
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    np.testing.assert_allclose(c.normals(d[:3], t, 0), d[:3])  # no side: the true gradients
    # mirrored for the right side
    np.testing.assert_allclose(c.normals(d, t, -1)[:, 1], -n[:, 1], atol=1e-8)


def test_an_obstacle_beyond_the_target_needs_no_tie_break(vehicle_params):
    c = ObstacleMPCController()
    c.reset(context(vehicle_params, Obstacle((0.95, 0.0), 0.15, 2.0)))
    x = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    c.extra_step(0.0, x, np.zeros(3), np.tile([0.3, 0.0, 1.0], (100, 1)), state())
    assert c.sides[0] == PASSED


def test_danger_and_dm_circles_count_the_hull(vehicle_params):
    c = ObstacleMPCController(danger_m=0.5, dm_m=0.7)
    c.reset(context(vehicle_params, Obstacle((0.0, 0.0), 0.15, 2.0)))
    o = Obstacle((1.0, 1.0), 0.3, 2.0)
    assert c.r_hull == pytest.approx(vehicle_params.radius_m + vehicle_params.half_height_m * math.sin(math.radians(6.0)))
    assert c.danger_radius_m(o) == pytest.approx(0.3 + c.r_hull + 0.5)
    assert c.dm_radius_m(o) == pytest.approx(0.3 + c.r_hull + 0.7)


def test_without_obstacles_it_flies_exactly_like_mpc_with_the_same_parameters():
    s = short_scenario(2.0)
    log_a, _, _ = fly(s, ObstacleMPCController())
    log_b, _, _ = fly(s, MPCController(angle_limit_deg=THESIS_OBSTACLE_ANGLE_DEG))
    assert logs_equal(log_a, log_b)


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kw, field",
    [
        (dict(danger_m=0.6, dm_m=0.5), "obstacle-mpc.dm_m"),
        (dict(danger_m=0.0), "obstacle-mpc.danger_m"),
        (dict(margin_m=0.6), "obstacle-mpc.margin_m"),
        (dict(margin_m=-0.1), "obstacle-mpc.margin_m"),
        (dict(weight_a=0.0), "obstacle-mpc.weight_a"),
        (dict(weight_a=float("nan")), "obstacle-mpc.weight_a"),
        (dict(slack_weight=0.0), "obstacle-mpc.slack_weight"),
        (dict(tie_break_deg=90.0), "obstacle-mpc.tie_break_deg"),
        (dict(constraint_times_s=(0.06, 0.04)), "obstacle-mpc.constraint_times_s"),
        (dict(constraint_times_s=()), "obstacle-mpc.constraint_times_s"),
        (dict(penalty_horizon_s=0), "obstacle-mpc.penalty_horizon_s"),
    ],
)
def test_bad_obstacle_parameters_are_rejected_with_a_one_line_error(kw, field):
    # the dataclass names its own field; the factory the field of a scenario file's controller entry
    key_field = field.replace("obstacle-mpc.", "controller.")
    for make, expected in ((lambda: ObstacleParams(**kw), field), (lambda: control.make("obstacle-mpc", **kw), key_field)):
        with pytest.raises(ConfigError) as e:
            make()
        assert e.value.field == expected and "\n" not in str(e.value)


def test_options_beyond_the_horizon_or_unknown_are_rejected():
    with pytest.raises(ConfigError, match="constraint_times_s") as e:
        ObstacleMPCController(constraint_times_s=(0.02, 2.02))
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="penalty_horizon_s"):
        ObstacleMPCController(horizon_s=1.0, penalty_horizon_s=1.2, constraint_times_s=(0.02, 0.04))
    with pytest.raises(ConfigError, match="unknown option"):
        ObstacleMPCController(d_D=0.5)


def test_obstacles_that_swallow_a_start_or_a_waypoint_or_have_no_radius_are_rejected():
    for obs, start, goal in (
        (Obstacle((-2.8, 0.1), 0.15, 2.0), (-3.0, 0.0), (2.0, 0.0)),  # the hull would be inside
        (Obstacle((2.0, 0.3), 0.15, 2.0), (-3.0, 0.0), (2.0, 0.0)),  # goal within R0 + hull
    ):
        with pytest.raises(ConfigError) as e:
            prepare(with_obstacles(obs, start=start, goal=goal), "obstacle-mpc")
        assert "inside obstacles[0]" in str(e.value) and "\n" not in str(e.value)
    for r in (0.0, -0.1):
        with pytest.raises(ConfigError) as e:
            Scenario("bad", 2.0, (VehicleSpec("uav1", (0.0, 0.0, 1.0)),), obstacles=(Obstacle((3.0, 3.0), r, 2.0),))
        assert "radius" in str(e.value) and "\n" not in str(e.value)
