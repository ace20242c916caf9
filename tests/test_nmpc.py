"""``nmpc``: the real-time iteration against a converged optimum, the constraints at every tick,
a failed QP, determinism, the agile targets with and without latency, agreement with ``mpc``
near hover, and every kind of flight (waypoints, the obstacle, the formation).

The flights are short or shared (module fixtures): one heavy-x circle at 5 m/s serves the
tracking bound, the limits and the samples of the converged check.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import logs_equal

from mjquad import control
from mjquad.cli import apply_vehicle_override
from mjquad.control import rti
from mjquad.control.mpc_params import MPC_ATTITUDE_GAINS
from mjquad.control.nmpc import NonlinearMPC
from mjquad.dynamics.rigid_body import RigidBodyModel, quat_to_rotation, state_minus
from mjquad.flight.runner import simulate
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.disturbances import Disturbances
from mjquad.scenario.timing import Timing
from mjquad.simulation.prepare import prepare

#: Settling time excluded from the tracking error [s], the agile benchmark's (campaign.agile).
SETTLE_S = 5.0
#: The agile targets [m rms after SETTLE_S]: heavy-x's 5 m/s circle of R = 2 m (1.62 g, 52° of
#: tilt) to 1/40 of the radius, ardrone's 4 m/s one (39°) to 1/20: the peers' NMPCs track such
#: circles to centimetres, and a lag of one control period at 5 m/s alone is 0.1 m.
HEAVY_X_TARGET_M = 0.05
ARDRONE_TARGET_M = 0.10


def circle(speed_mps: float, vehicle: str, *, latency_s: float = 0.0, duration_s: float | None = None):
    """The agile circle in still air (the benchmark's gusts off), on ``vehicle``, as
    ``mjquad run agile-circle[speed_mps=V] --vehicle NAME --disturb gust_std_mps=0`` flies it."""
    s = apply_vehicle_override(scenarios.load_scenario(f"agile-circle[speed_mps={speed_mps}]"), vehicle)
    timing = Timing(control_latency_s=latency_s) if latency_s else s.timing
    return dataclasses.replace(s, disturbances=Disturbances(), timing=timing, duration_s=duration_s or s.duration_s)


def fly(s, controller: str = "nmpc"):
    prep = prepare(s, controller, 0)
    log, sim = simulate(prep, progress=False)
    return prep, log, sim


def rms_after(log, settle_s: float = SETTLE_S, v: int = 0) -> float:
    m = log.t >= settle_s
    e = np.linalg.norm(log.pos[m, v] - log.ref[m, v], axis=1)
    return float(np.sqrt(np.mean(e**2)))


class Recorder:
    """Wraps RTISolver.iterate: what each tick's iteration started from, and its first input."""

    def __init__(self):
        self.ticks = []

    def __call__(self, orig):
        rec = self

        def iterate(solver, x0, ref):
            start = (solver.x.copy(), solver.u.copy(), solver.u_prev.copy(), np.array(x0, dtype=float).copy(),
                     rti.OcpReference(ref.states.copy(), ref.inputs.copy()))
            res = orig(solver, x0, ref)
            rec.ticks.append((start, solver.u[0].copy(), res.ok))
            return res

        return iterate


def recorded_heavy_circle():
    """heavy-x on the 5 m/s circle, 7 s (2 s after settling), every iteration recorded:
    (prep, log, sim, Recorder)."""
    rec = Recorder()
    mp = pytest.MonkeyPatch()
    mp.setattr(rti.RTISolver, "iterate", rec(rti.RTISolver.iterate))
    try:
        prep, log, sim = fly(circle(5.0, "heavy-x", duration_s=SETTLE_S + 2.0))
    finally:
        mp.undo()
    return prep, log, sim, rec


@pytest.fixture(scope="module")
def heavy_circle():
    return recorded_heavy_circle()


# ------------------------------------------------------------------------ the model's derivatives


def test_linearisation_is_the_models_own_jacobian():
    """The complex-step Jacobians of the RK4 step equal the model's analytic ones (both exact:
    agreement to rounding) at tilted, turning states, on a non-uniform grid."""
    vp = prepare(circle(5.0, "heavy-x"), "nmpc").world.vehicles[0]
    m = RigidBodyModel.from_vehicle(vp)
    rng = np.random.default_rng(1)
    n = 6
    x = np.tile(m.hover_state(), (n, 1))
    x[:, 3:6] = rng.normal(0, 3, (n, 3))
    q = rng.normal(0, 1, (n, 4))
    x[:, 6:10] = q / np.linalg.norm(q, axis=1, keepdims=True)
    x[:, 10:13] = rng.normal(0, 2, (n, 3))
    u = m.hover_input() * rng.uniform(0.5, 1.5, (n, m.input_size))
    dt = np.array([0.02, 0.05, 0.05, 0.1, 0.03, 0.05])
    f, A, B = rti.linearise(m, x, u, dt_s=dt)
    for k in range(n):
        A0, B0 = m.jacobians(x[k], u[k], float(dt[k]))
        assert np.allclose(f[k], m.step(x[k], u[k], float(dt[k]), clip=False), rtol=0, atol=1e-13)
        assert np.allclose(A[k], A0, rtol=0, atol=1e-11) and np.allclose(B[k], B0, rtol=0, atol=1e-11)


# ------------------------------------------------------------------------ against the optimum


def _ipopt_optimum(solver: rti.RTISolver, x0: np.ndarray, ref: rti.OcpReference, u_prev: np.ndarray, guess_u: np.ndarray):
    """The same OCP (module docstring of mjquad.control.rti) solved to convergence by IPOPT,
    with the rigid body written out again in CasADi (an independent transcription)."""
    ca = pytest.importorskip("casadi")
    if not ca.has_nlpsol("ipopt"):  # the acados extra's slimmed casadi replaces the dev extra's
        pytest.skip("this casadi has no IPOPT plugin (the acados extra's); the dev extra's casadi has it")
    m, grid, W = solver.model, solver.grid, solver.weights
    n, nu = solver.n, solver.nu
    I = m.inertia_kgm2
    Iinv = np.linalg.inv(I)
    Bw = m.body_wrench_matrix  # (u, τx, τy, τz) per input

    def rhs(x, u):
        v, q, w = x[3:6], x[6:10], x[10:13]
        wr = ca.mtimes(ca.DM(Bw), u)
        thrust, tau = wr[0], wr[1:4]
        qw, qx, qy, qz = q[0], q[1], q[2], q[3]
        zb = ca.vertcat(2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx**2 + qy**2))
        acc = thrust / m.mass_kg * zb - ca.vertcat(0, 0, m.gravity_mps2)
        qdot = 0.5 * ca.vertcat(-qx * w[0] - qy * w[1] - qz * w[2], qw * w[0] + qy * w[2] - qz * w[1],
                                qw * w[1] - qx * w[2] + qz * w[0], qw * w[2] + qx * w[1] - qy * w[0])
        Iw = ca.mtimes(ca.DM(I), w)
        wdot = ca.mtimes(ca.DM(Iinv), tau - ca.cross(w, Iw))
        return ca.vertcat(v, acc, qdot, wdot)

    def rk4(x, u, h):
        k1 = rhs(x, u)
        k2 = rhs(x + h / 2 * k1, u)
        k3 = rhs(x + h / 2 * k2, u)
        k4 = rhs(x + h * k3, u)
        y = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.vertcat(y[0:6], y[6:10] / ca.norm_2(y[6:10]), y[10:13])

    def minus(x, r):  # x ⊟ r with the attitude Log(q_r⁻¹ ⊗ q)
        q, qr = x[6:10], r[6:10]
        w = qr[0] * q[0] + qr[1] * q[1] + qr[2] * q[2] + qr[3] * q[3]
        v = ca.vertcat(qr[0] * q[1] - qr[1] * q[0] - qr[2] * q[3] + qr[3] * q[2],
                       qr[0] * q[2] + qr[1] * q[3] - qr[2] * q[0] - qr[3] * q[1],
                       qr[0] * q[3] - qr[1] * q[2] + qr[2] * q[1] - qr[3] * q[0])
        nv = ca.sqrt(ca.sumsqr(v) + 1e-30)
        th = 2 * ca.atan2(nv, w) / nv * v
        return ca.vertcat(x[0:6] - r[0:6], th, x[10:13] - r[10:13])

    X = ca.SX.sym("X", 13, n + 1)
    U = ca.SX.sym("U", nu, n)
    mg2 = solver.mg**2
    J, g = 0, [X[:, 0] - x0]
    for k in range(n):
        h = float(grid.dt_s[k])
        g.append(X[:, k + 1] - rk4(X[:, k], U[:, k], h))
        e = minus(X[:, k + 1], ref.states[k + 1])
        wk = h * W.state + (W.terminal if k == n - 1 else 0.0)
        J += ca.dot(e, ca.DM(wk) * e)
        du = U[:, k] - ref.inputs[k]
        J += h / mg2 * ca.dot(du, ca.DM(W.input) * du)
        dr = U[:, k] - (u_prev if k == 0 else U[:, k - 1])
        J += 1.0 / (h * mg2) * ca.dot(dr, ca.DM(W.input_rate) * dr)
    z = ca.vertcat(ca.vec(X), ca.vec(U))
    nlp = {"x": z, "f": J, "g": ca.vertcat(*g)}
    S = ca.nlpsol("S", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-12,
                                      "ipopt.constr_viol_tol": 1e-12, "ipopt.sb": "yes"})
    lbz = np.concatenate([np.full(13 * (n + 1), -np.inf), np.tile(m.input_low, n)])
    ubz = np.concatenate([np.full(13 * (n + 1), np.inf), np.tile(m.input_high, n)])
    xg = np.tile(x0, (n + 1, 1))
    z0 = np.concatenate([xg.reshape(-1), guess_u.reshape(-1)])
    sol = S(x0=z0, lbx=lbz, ubx=ubz, lbg=0, ubg=0)
    assert S.stats()["success"], S.stats()["return_status"]
    zs = np.array(sol["x"]).reshape(-1)
    return zs[13 * (n + 1):].reshape(n, nu)


def test_rti_first_input_is_near_the_converged_optimum(heavy_circle):
    """At ticks along heavy-x's 5 m/s circle (after settling), the RTI's one iteration gives a
    first input close to the optimum of the same problem, solved to convergence by IPOPT; and
    the iteration continued at that tick (a Gauss–Newton SQP) converges to that optimum.

    Tolerances: the converged SQP differs from IPOPT's optimum only by its Gauss–Newton
    attitude Jacobian (the identity for the rotation vector's, a relative error of θ²/12 at the
    attitude error θ ≲ 0.03 rad: 10⁻⁴), so 10⁻⁴ of the hover thrust. The RTI is one step from
    the previous tick's shifted solution: its first input is off the optimum by what one period's
    change of the problem leaves after a Gauss–Newton contraction. Bounded here by 0.5 % of the
    hover thrust per rotor, an error that, held for one period, tilts heavy-x by
    0.005·(m g/4)·l·T²/(2 I) ≈ 0.003°: nothing the tracking can see.
    """
    prep, log, sim, rec = heavy_circle
    vp = prep.world.vehicles[0]
    ctrl = prep.controllers[0]
    hover = vp.mass_kg * vp.gravity_mps2 / ctrl.model.input_size
    settle = int(SETTLE_S / log.control_dt_s)
    for k in (settle, settle + 37, settle + 74):
        (xbar, ubar, u_prev, x0, ref), u_rti, ok = rec.ticks[k]
        assert ok
        s = rti.RTISolver(ctrl.model, ctrl.grid, ctrl.solver.weights, shift_s=log.control_dt_s)
        u_star = _ipopt_optimum(s, x0, ref, u_prev, ubar)
        s.x, s.u, s.u_prev = xbar.copy(), ubar.copy(), u_prev.copy()
        s.solve(x0, ref, iterations=30, tol=1e-10)
        assert np.max(np.abs(s.u - u_star)) <= 1e-4 * hover, np.abs(s.u - u_star).max()
        assert np.max(np.abs(u_rti - u_star[0])) <= 0.005 * hover, (u_rti, u_star[0])


# ------------------------------------------------------------------------ the agile targets


def test_heavy_x_tracks_the_5mps_circle_within_its_limits(heavy_circle):
    """rms ≤ HEAVY_X_TARGET_M after settling; every tick's rotor thrusts within their ctrlrange
    (never clipped by the plant: ``saturated`` stays False) and the tilt within the derived cone."""
    prep, log, sim, rec = heavy_circle
    vp = prep.world.vehicles[0]
    assert rms_after(log) <= HEAVY_X_TARGET_M
    lo, hi = np.array(vp.ctrl_range, dtype=float).T
    assert ((log.ctrl >= lo) & (log.ctrl <= hi)).all() and not log.saturated.any()
    assert prep.controllers[0].stats()["qp_failures"] == 0
    tilt = np.degrees(np.arccos(np.clip(np.cos(log.euler[:, 0, 0]) * np.cos(log.euler[:, 0, 1]), -1, 1)))
    assert tilt.max() <= prep.controllers[0].tilt_limit_deg


def test_ardrone_tracks_the_4mps_circle():
    _, log, _ = fly(circle(4.0, "ardrone", duration_s=SETTLE_S + 2.0))
    assert rms_after(log) <= ARDRONE_TARGET_M


def test_latency_needs_the_prediction():
    """With the plant's command delayed one control period, nmpc predicting over it still meets
    the target; without the prediction the same delay, unmodelled, costs it (one period of phase
    at the attitude loop's bandwidth): its error is larger."""
    s = circle(5.0, "heavy-x", duration_s=SETTLE_S + 2.0, latency_s=0.02)
    _, with_pred, _ = fly(s, "nmpc[latency_s=0.02]")
    _, without, _ = fly(s, "nmpc")
    assert rms_after(with_pred) <= HEAVY_X_TARGET_M
    assert rms_after(without) > rms_after(with_pred)


# ------------------------------------------------------------------------ limits, failures, bits


def _hop(controller: str = "nmpc", duration_s: float = 3.0):
    """ardrone from rest to a waypoint 4 m away: the OCP asks for everything the rotors give."""
    s = scenarios.load_scenario("square")
    v = dataclasses.replace(s.vehicles[0], waypoints=((4.0, 0.0, 1.0),), dwell_s=duration_s)
    s = dataclasses.replace(s, duration_s=duration_s, vehicles=(v,))
    return fly(s, controller)


def test_a_saturating_hop_holds_every_limit_at_every_tick():
    """Rotor thrusts at their bounds for part of the hop, never beyond (the plant never clips),
    and the tilt cone held: exceeded at most by the linearisation's second-order remainder over a
    tick, (ω T)²/2 of the cone's cosine at the largest body rate ω."""
    prep, log, _ = _hop()
    vp, c = prep.world.vehicles[0], prep.controllers[0]
    lo, hi = np.array(vp.ctrl_range, dtype=float).T
    assert ((log.ctrl >= lo) & (log.ctrl <= hi)).all() and not log.saturated.any()
    assert np.isclose(log.ctrl, hi).any() or np.isclose(log.ctrl, lo).any(), "the hop saturates a rotor"
    cos_tilt = np.cos(log.euler[:, 0, 0]) * np.cos(log.euler[:, 0, 1])  # body z's world z (Z-Y-X angles)
    w_max = float(np.abs(log.euler_rates).max())
    slack = 0.5 * (w_max * log.control_dt_s) ** 2
    assert cos_tilt.min() >= math.cos(math.radians(c.tilt_limit_deg)) - slack


def test_a_failed_qp_flies_the_shifted_plan(monkeypatch):
    """QPs that fail (injected at ticks 30–34) are counted, the shifted previous plan's first
    input is flown meanwhile, and the flight goes on to the waypoint."""
    calls = {"n": 0}
    orig = rti.RTISolver.solve_qp

    def failing(self, *a):
        calls["n"] += 1
        if 31 <= calls["n"] <= 35:
            return None, -1, 0
        return orig(self, *a)

    monkeypatch.setattr(rti.RTISolver, "solve_qp", failing)
    prep, log, _ = _hop(duration_s=6.0)
    st = prep.controllers[0].stats()
    assert st["qp_failures"] == 5 and st["restarts"] == 0
    # during the failures the inputs come from the plan made at tick 29, shifted: continuous
    jump = np.abs(np.diff(log.ctrl[28:37, 0], axis=0)).max()
    assert np.isfinite(log.ctrl).all() and jump < 0.5 * (prep.world.vehicles[0].ctrl_range[0][1])
    assert np.linalg.norm(log.pos[-1, 0] - np.array([4.0, 0.0, 1.0])) < 0.1


def test_same_seed_same_log():
    _, a, _ = _hop(duration_s=1.0)
    _, b, _ = _hop(duration_s=1.0)
    assert logs_equal(a, b)


def test_latency_must_be_whole_periods():
    from mjquad.errors import ConfigError

    with pytest.raises(ConfigError, match="nmpc.latency_s"):
        prepare(circle(4.0, "ardrone"), "nmpc[latency_s=0.03]", 0)


# ------------------------------------------------------------------------ near hover: the thesis' MPC


def test_near_hover_it_agrees_with_mpc():
    """On the square, nmpc with mpc's weights (its 2 s horizon, its position weights, its tilt-rate
    weight on the body rates, its thrust-rate weight shared by the four rotors, its 10° tilt)
    flies the path mpc flies. The one difference of the models is mpc's inner attitude loop,
    whose lag τ = 2ζ/ω_a delays its tilt; with nmpc's node interval h the two differ by about a
    time shift of τ + h/2, at most v_max·(τ + h/2) in position, v_max the square's top speed."""
    s = scenarios.load_scenario("square")
    vp = prepare(s, "mpc").world.vehicles[0]
    mg = vp.mass_kg * vp.gravity_mps2
    mpc = control.make("mpc")
    r_rate = 4.0 * mpc.params.r_thrust * mg**2  # u̇² = (Σ ḟ_i)² = 16 ḟ² = 4 Σ ḟ_i² at equal rates
    spec = (f"nmpc[horizon_s={mpc.params.horizon_s},nodes=20,q_pos_xy={mpc.params.q_xy},q_pos_z={mpc.params.q_z},"
            f"q_vel=0,q_tilt=0,q_rate={mpc.params.r_tilt},terminal_s=0,r_input=0,r_input_rate={r_rate},"
            f"tilt_limit_deg={mpc.params.angle_limit_deg},cruise_speed_mps=100]")  # mpc has no cruise speed: none binds
    _, a, _ = fly(s, "mpc")
    prep, b, _ = fly(s, spec)
    g = MPC_ATTITUDE_GAINS
    tau = 2.0 * (g.kd_att / (2.0 * math.sqrt(g.kp_att))) / math.sqrt(g.kp_att)
    h = prep.controllers[0].grid.dt_s[1]
    v_max = float(np.linalg.norm(a.vel[:, 0], axis=1).max())
    d = np.linalg.norm(a.pos[:, 0] - b.pos[:, 0], axis=1)
    assert np.sqrt(np.mean(d**2)) <= v_max * (tau + h / 2), (np.sqrt(np.mean(d**2)), v_max * (tau + h / 2))


# ------------------------------------------------------------------------ every kind of flight


def test_the_obstacle_flight_keeps_its_clearance():
    """The obstacle flight: the goal reached without contact, the hull's clearance at least the
    margin less the linearisation's slack over one node (the soft row is linear in p about the
    plan: the circle's sagitta v²h²/(8R) at the flight's speed v and node interval h)."""
    s = scenarios.load_scenario("obstacle")
    prep, log, sim = fly(s)
    c = prep.controllers[0]
    ob = s.obstacles[0]
    centre = np.linalg.norm(log.pos[:, 0, :2] - np.array(ob.center), axis=1)
    from mjquad.control.obstacle_params import hull_reach_m

    vp = prep.world.vehicles[0]
    gap = centre - ob.radius - hull_reach_m(vp.radius_m, vp.half_height_m, c.tilt_limit_deg)
    v = float(np.linalg.norm(log.vel[:, 0, :2], axis=1).max())
    h = float(c.grid.dt_s[1])
    assert not log.contacts
    assert gap.min() >= c.params.obstacle_margin_m - v**2 * h**2 / (8 * ob.radius)
    assert np.linalg.norm(log.pos[-1, 0] - np.array(s.vehicles[0].waypoints[-1])) < 0.1


def test_formation_leader_and_followers():
    """nmpc as the leader (its plan is the followers' preview) and as both followers, over the
    first two legs: everyone completes, the followers hold their slots."""
    s = scenarios.load_scenario("formation")
    s = dataclasses.replace(s, duration_s=20.0)
    prep, log, _ = fly(s)
    assert log.exit_status.name == "COMPLETED"
    assert log.plan is not None and np.isfinite(log.plan[:, 0]).all()
    for v in (1, 2):
        assert rms_after(log, settle_s=2.0, v=v) < 0.2
    assert not log.contacts


def test_plan_is_the_prediction():
    """The plan logged at a tick is what the model predicts from that tick's state under the
    plan's own inputs, within what the rest of the iteration changes (the gaps it closes)."""
    prep, log, _ = _hop(duration_s=1.0)
    c = prep.controllers[0]
    assert log.plan.shape[2] == round(c.params.horizon_s / log.control_dt_s)
    x = c.solver.x
    xr = np.empty_like(x)
    xr[0] = x[0]
    for k in range(c.grid.nodes):
        xr[k + 1] = c.model.step(xr[k], c.solver.u[k], float(c.grid.dt_s[k]))
    # after one RTI step the gaps are second order in the step: centimetres over the horizon
    assert np.abs(state_minus(xr, x)[:, 0:3]).max() < 0.05


def test_registered_and_documented():
    assert "nmpc" in control.names() and control.get("nmpc") is NonlinearMPC


def test_attitude_of_thrust_points_body_z_along_the_thrust():
    """The flatness attitude: body z along f; with f vertical, the pure yaw; its body x has no
    component along the yawed frame's y (the tilt is the smallest rotation from the yawed e3)."""
    rng = np.random.default_rng(2)
    f = rng.normal(size=(40, 3))
    f[:, 2] += 4.0
    yaw = rng.uniform(-math.pi, math.pi, 40)
    R = quat_to_rotation(rti.attitude_of_thrust(f, yaw))
    assert np.allclose(R[:, :, 2], f / np.linalg.norm(f, axis=1, keepdims=True), atol=1e-14)
    Rv = quat_to_rotation(rti.attitude_of_thrust(np.tile([0.0, 0.0, 9.81], (40, 1)), yaw))
    assert np.allclose(Rv[:, 0, 0], np.cos(yaw), atol=1e-14) and np.allclose(Rv[:, 1, 0], np.sin(yaw), atol=1e-14)
    # R = R_z(ψ) R_t with R_t a rotation about a horizontal axis (the smallest from e3 to z'):
    # such a rotation's xy block is symmetric
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.zeros((40, 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
    Rt = np.swapaxes(Rz, 1, 2) @ R
    assert np.allclose(Rt[:, 0, 1], Rt[:, 1, 0], atol=1e-13)  # a rotation about a horizontal axis from e3


def test_too_many_nodes_for_the_rate_is_refused():
    """Intervals shorter than the control period cannot hold the plant's input: a ConfigError
    naming nmpc.nodes (exit 2 from the command line), before anything flies."""
    from mjquad.errors import ConfigError

    with pytest.raises(ConfigError, match="nmpc.nodes"):
        prepare(circle(4.0, "ardrone"), "nmpc[horizon_s=0.5,nodes=40]", 0)


def test_a_reference_beyond_the_cone_warns():
    """A 10° cone on the 4 m/s circle (39° of tilt): prepare warns, naming nmpc's cone."""
    from mjquad.errors import MjquadWarning

    with pytest.warns(MjquadWarning, match="tilt cone"):
        prepare(circle(4.0, "ardrone"), "nmpc[tilt_limit_deg=10]", 0)


def test_a_far_waypoint_is_flown_at_the_cruise_speed():
    """A waypoint 9 m away is a flight at v_c (default g·tan(cone)·T_h/2, from which the cone
    stops the vehicle within half the horizon), not a jump: the speed stays within 10 % of v_c (the
    reference's own velocity is v_c; the tracking overshoots it by a fraction of the velocity
    error the weights allow), the tilt within the cone, and the waypoint is reached."""
    s = scenarios.load_scenario("square")
    v = dataclasses.replace(s.vehicles[0], waypoints=((9.0, 0.0, 1.0),), dwell_s=5.0)
    prep, log, _ = fly(dataclasses.replace(s, duration_s=5.0, vehicles=(v,)))
    c = prep.controllers[0]
    g = prep.world.vehicles[0].gravity_mps2
    assert c.cruise_speed_mps == pytest.approx(g * math.tan(math.radians(c.tilt_limit_deg)) * c.params.horizon_s / 2)
    assert np.linalg.norm(log.vel[:, 0], axis=1).max() <= 1.1 * c.cruise_speed_mps
    cos_tilt = np.cos(log.euler[:, 0, 0]) * np.cos(log.euler[:, 0, 1])
    slack = 0.5 * (float(np.abs(log.euler_rates).max()) * log.control_dt_s) ** 2  # as in the saturating hop
    assert cos_tilt.min() >= math.cos(math.radians(c.tilt_limit_deg)) - slack
    assert np.linalg.norm(log.pos[-1, 0] - np.array([9.0, 0.0, 1.0])) < 0.05
