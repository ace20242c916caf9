"""``se3``: the geometric tracking controller (mjquad/control/se3.py).

On its own model (no MuJoCo): the attitude law's almost-global convergence and its Lyapunov
function, the desired frame's rates against finite differences. In MuJoCo: a small hover step's
fitted natural frequency and damping against the requested ones, the large-angle circle on
heavy-x, and the thesis' circle, square and formation on ardrone. Flights are shared through
module fixtures.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from mjquad import control
from mjquad.control.base import ControllerContext
from mjquad.control.se3 import GeometricSE3, SE3Params, attitude_law, derive_gains, desired_frame, lyapunov
from mjquad.flight.metrics import TRACKING_SETTLING_S, formation_metrics, tilt_rad
from mjquad.flight.runner import simulate
from mjquad.model.vehicle import VehicleParams
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.limits import ARENA_LIMIT_M
from mjquad.scenario.schema import Scenario, TrajectorySpec, VehicleSpec
from mjquad.simulation.prepare import prepare
from mjquad.simulation.status import Status

CONTROL_DT_S = 0.02
#: The AR.Drone-like "+" vehicle as a hand-written VehicleParams (assets/quadrotor.xml's numbers).
ARDRONE = VehicleParams(name="t", mass_kg=0.42, inertia_kgm2=(0.0045, 0.0045, 0.008), arm_m=0.18, yaw_coeff_m=0.016,
                        f_max_n=2.0, radius_m=0.3, half_height_m=0.1)


# ------------------------------------------------------------------------------------- own model

def _hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _rot(axis, angle):
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = _hat(k)
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K


def _rigid_body(accel, r0, *, t_s, dt_s):
    """RK4 of Ṙ = R Ω̂, Ω̇ = τ̃(R, Ω) from (r0, Ω = 0); R re-orthonormalised each step (SVD).
    Returns the list of (R, Ω)."""
    r, w = r0.copy(), np.zeros(3)
    out = [(r, w)]

    def f(r, w):
        return r @ _hat(w), np.asarray(accel(r, w))

    for _ in range(int(round(t_s / dt_s))):
        k1 = f(r, w)
        k2 = f(r + 0.5 * dt_s * k1[0], w + 0.5 * dt_s * k1[1])
        k3 = f(r + 0.5 * dt_s * k2[0], w + 0.5 * dt_s * k2[1])
        k4 = f(r + dt_s * k3[0], w + dt_s * k3[1])
        r = r + dt_s / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        w = w + dt_s / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        u, _, vt = np.linalg.svd(r)
        r = u @ vt
        out.append((r, w))
    return out


def _angle(r):
    return math.acos(min(max((np.trace(r) - 1.0) / 2.0, -1.0), 1.0))


#: The initial attitude error [rad]: 170°, about an axis with a yaw component (the slowest loop).
ERROR_RAD = math.radians(170.0)
AXIS = (1.0, 1.0, 0.5)
#: Integration: 1 ms (ω_R·h ≈ 0.013, RK4's error per step ~(ω h)⁵ is far below the checks) for
#: 10 s: from 170° the restoring term starts at sin 10° ≈ 0.17 of its peak, and the yaw part's
#: loop (ω_ψ ≈ 2.8 rad/s, ζ = 0.8) decays as e^{−ζ ω_ψ t}, e^{−22} by 10 s.
RK_DT_S, RK_T_S = 0.001, 10.0


def test_attitude_converges_from_170_degrees_and_its_lyapunov_function_decreases():
    g = derive_gains(SE3Params(), ARDRONE, CONTROL_DT_S)
    rd, zero = np.eye(3), (0.0, 0.0, 0.0)
    law = lambda r, w: attitude_law(r.tolist(), w.tolist(), rd.tolist(), zero, zero, g.k_r, g.k_omega)  # noqa: E731
    path = _rigid_body(law, _rot(AXIS, ERROR_RAD), t_s=RK_T_S, dt_s=RK_DT_S)
    v = np.array([lyapunov(r, w, rd, k_r=g.k_r) for r, w in path])
    # V̇ = −ΩᵀK_R⁻¹K_ΩΩ ≤ 0 exactly: numerically V may rise only by RK4's local error (relative
    # 1e-9 of V₀ is orders above it, and far below any real increase)
    assert np.all(np.diff(v) <= 1e-9 * v[0]), np.diff(v).max()
    assert _angle(path[-1][0]) < math.radians(0.1) and v[-1] < 1e-6 * v[0]
    # and it did leave the neighbourhood of the 180° equilibrium, rather than start near 0
    assert _angle(path[0][0]) == pytest.approx(ERROR_RAD)


def test_clipped_law_of_the_controller_also_recovers_from_170_degrees():
    """The law as the controller flies it (τ̃ clipped to the authority, the thrust projected)."""
    c = GeometricSE3()
    c.reset(ControllerContext(ARDRONE, CONTROL_DT_S, 0.002))
    path = _rigid_body(lambda r, w: c._attitude(r.tolist(), tuple(w.tolist()))[1:], _rot(AXIS, ERROR_RAD),
                       t_s=RK_T_S, dt_s=RK_DT_S)
    assert _angle(path[-1][0]) < math.radians(0.1)


def test_desired_rates_are_the_derivatives_of_the_desired_frame():
    """Ω_d and Ω̇_d of :func:`desired_frame` against central differences of R_d(t) on a tilted,
    yawing trajectory: F = m(r̈ + g e3) of a 2 m, 5 m/s circle, ψ_d = 0.4 t + 0.2 sin t."""
    m, rad, w0 = 1.3, 2.0, 2.5

    def at(t):
        c, s = math.cos(w0 * t), math.sin(w0 * t)
        acc = -rad * w0**2 * np.array([c, s, 0.0])
        jerk = rad * w0**3 * np.array([s, -c, 0.0])
        snap = rad * w0**4 * np.array([c, s, 0.0])
        psi, dpsi, ddpsi = 0.4 * t + 0.2 * math.sin(t), 0.4 + 0.2 * math.cos(t), -0.2 * math.sin(t)
        f = m * (acc + np.array([0.0, 0.0, 9.81]))
        rd, wd, dwd = desired_frame(f, mass_kg=m, psi=psi, dpsi=dpsi, ddpsi=ddpsi, jerk=jerk, snap=snap)
        return np.array(rd), np.array(wd), np.array(dwd)

    h = 1e-4  # central differences: error ~h²·(rate³) ≈ 1e-7 of rates of a few rad/s
    for t in (0.3, 1.1, 2.0):
        r0, w0_, dw0 = at(t)
        rm, wm, _ = at(t - h)
        rp, wp, _ = at(t + h)
        sk = r0.T @ (rp - rm) / (2 * h)
        w_num = np.array([sk[2, 1], sk[0, 2], sk[1, 0]])
        np.testing.assert_allclose(w0_, w_num, atol=1e-5)
        np.testing.assert_allclose(dw0, (wp - wm) / (2 * h), atol=1e-4)


def test_gains_follow_the_vehicle():
    """ω_R from the authority, ω_p a factor slower, the tilt limit from the thrust-to-weight."""
    p = SE3Params()
    g = derive_gains(p, ARDRONE, CONTROL_DT_S)
    alpha = min(g.authority_radps2[:2])
    assert g.omega_att_radps**2 * math.sin(math.radians(p.att_step_deg)) == pytest.approx(p.att_authority_fraction * alpha)
    assert g.omega_pos_radps == pytest.approx(g.omega_att_radps / p.separation)
    tw = ARDRONE.thrust_to_weight
    assert math.cos(g.tilt_max_rad) == pytest.approx(1.0 / (p.thrust_margin * tw))
    assert control.make("se3").angle_limit_deg == p.tilt_cap_deg  # before reset: the cap


# ------------------------------------------------------------------------------------- MuJoCo

STEP_M = 0.2
STEP_DURATION_S = 4.0


@pytest.fixture(scope="module")
def step_flights():
    """0.2 m steps in x and in z from hover on ardrone (waypoints: no feed-forward). k_x·0.2 m ≈
    2 m/s² is below the feedback bound g·tan 20° = 3.6 m/s²: the law is linear throughout."""
    out = {}
    for axis in (0, 2):
        goal = [0.0, 0.0, 1.0]
        goal[axis] += STEP_M
        s = Scenario(name="step", duration_s=STEP_DURATION_S,
                     vehicles=(VehicleSpec("uav1", (0.0, 0.0, 1.0), (tuple(goal),), 10.0),))
        p = prepare(s, "se3")
        log, sim = simulate(p, progress=False)
        out[axis] = (log.t, log.pos[:, 0, axis] - goal[axis], p.controllers[0].gains)
    return out


def _second_order(w, z, t):
    """Error of a second-order loop released from −STEP_M at rest (ζ < 1)."""
    wd = w * math.sqrt(1.0 - z * z)
    return -STEP_M * np.exp(-z * w * t) * (np.cos(wd * t) + z * w / wd * np.sin(wd * t))


def test_hover_step_has_the_requested_frequency_and_damping(step_flights):
    """Fit (ω, ζ) and, in x, a dead time τ; compare with the requested ω_p, ζ_p.

    Vertical: the thrust acts directly, so the loop is the requested one sampled at 50 Hz; the
    hold's delay T/2 = 10 ms is a phase of ω_p T/2 ≈ 0.03 rad, a few % on ω and ζ → 10 % / 0.07.
    Horizontal: the tilt comes through the attitude loop, whose closed loop lags its command by
    its first moment 2ζ_R/ω_R (0.13 s here); Ω_d fed from the command's derivative makes that a
    dead time at the step rather than a lag throughout, so a delayed second order fits. The dead
    time's error at ω_p is of order (ω_p/ω_R)² = 1/separation² ≈ 6 % → 10 % on ω, 0.1 on ζ, and
    τ between half and once the attitude lag plus the hold's T/2.
    """
    t, e, g = step_flights[2]
    fz = least_squares(lambda x: _second_order(x[0], x[1], t) - e, x0=[g.omega_pos_radps, g.zeta_pos],
                       bounds=([0.1, 0.05], [50.0, 0.99]))
    assert fz.x[0] == pytest.approx(g.omega_pos_radps, rel=0.10) and fz.x[1] == pytest.approx(g.zeta_pos, abs=0.07)
    t, e, g = step_flights[0]
    lag = 2.0 * g.zeta_att / g.omega_att_radps + CONTROL_DT_S / 2.0
    fx = least_squares(lambda x: _second_order(x[0], x[1], np.maximum(t - x[2], 0.0)) - e,
                       x0=[g.omega_pos_radps, g.zeta_pos, lag], bounds=([0.1, 0.05, 0.0], [50.0, 0.99, 1.0]))
    w, z, tau = fx.x
    assert w == pytest.approx(g.omega_pos_radps, rel=0.10) and z == pytest.approx(g.zeta_pos, abs=0.10)
    assert 0.5 * lag <= tau <= lag
    # and the fit is the response: residual within 1 % of the step
    assert np.sqrt(np.mean(fx.fun**2)) < 0.01 * STEP_M


@pytest.fixture(scope="module")
def heavy_circle():
    """heavy-x on a 2 m circle at 5 m/s (12.5 m/s², 52° of tilt) after a 2 s ramp; 12 s. The
    vehicle's envelope accepts it (41 % of its thrust, mjquad.dynamics.envelope)."""
    tr = TrajectorySpec(kind="circle", center_m=(0.0, 0.0), radius_m=2.0, speed_mps=5.0, altitude_m=1.0, ramp_s=2.0)
    s = Scenario(name="c", duration_s=12.0, vehicles=(VehicleSpec("uav1", (2.0, 0.0, 1.0), trajectory=tr, vehicle="heavy-x"),))
    p = prepare(s, "se3")
    log, sim = simulate(p, progress=False)
    return log, sim, p.controllers[0]


def test_heavy_x_flies_the_5_mps_circle(heavy_circle):
    log, sim, c = heavy_circle
    assert sim.status is Status.COMPLETED
    m = log.t >= TRACKING_SETTLING_S
    err = np.linalg.norm(log.pos[m, 0] - log.ref[m, 0], axis=1)
    assert np.sqrt(np.mean(err**2)) <= 0.10
    tilt = tilt_rad(log.qpos[:, 3:7])
    # the circle needs atan(12.5/9.81) = 51.9°; the limit flown is 60° (the cap; heavy-x's
    # thrust-to-weight of 4 would allow 72°)
    assert np.degrees(tilt.max()) <= 60.0
    assert c.stats()["gains"]["tilt_max_deg"] == pytest.approx(60.0)


@pytest.fixture(scope="module")
def ardrone_flights():
    out = {}
    for name in ("circle", "square"):
        p = prepare(scenarios.load_scenario(name), "se3")
        out[name] = simulate(p, progress=False)
    return out


def _inside_arena(log):
    pos = log.pos.reshape(len(log.t), -1, 3)
    return np.abs(pos[..., :2]).max() < ARENA_LIMIT_M and pos[..., 2].min() > 0.0


def test_ardrone_circle(ardrone_flights):
    """The built-in 1 m/s circle: 1 m/s² and its jerk fed forward; the residual error is the
    cascade's transient from the ramp, decayed by 5 s (a few ms of ω_p⁻¹ = 0.3 s time constants)."""
    log, sim = ardrone_flights["circle"]
    assert sim.status is Status.COMPLETED and _inside_arena(log)
    m = log.t >= TRACKING_SETTLING_S
    err = np.linalg.norm(log.pos[m, 0] - log.ref[m, 0], axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.02  # pd's tilt-rate feed-forward reaches 0.02 m here


def test_ardrone_square(ardrone_flights):
    """4 m steps, 10 s each: reached, and the feedback bound keeps the tilt near atan(A/g) = 20°
    (the attitude loop's overshoot on top: at most a few degrees)."""
    log, sim = ardrone_flights["square"]
    assert sim.status is Status.COMPLETED and _inside_arena(log)
    s = scenarios.load_scenario("square")
    wps, dwell = np.array(s.vehicles[0].waypoints), s.vehicles[0].dwell_s
    for i, wp in enumerate(wps):
        k = np.searchsorted(log.t, dwell * (i + 1)) - 1  # the end of its dwell: settled (≫ 4/ζω_p)
        assert np.linalg.norm(log.pos[k, 0] - wp) < 0.05
    assert np.degrees(tilt_rad(log.qpos[:, 3:7]).max()) < 25.0


FORMATION_S = 30.0


@pytest.fixture(scope="module")
def formation_flight():
    """The thesis' triangle with se3 on all three vehicles, the first three leader waypoints."""
    s = dataclasses.replace(scenarios.load_scenario("formation"), duration_s=FORMATION_S)
    p = prepare(s, "se3")
    log, sim = simulate(p, progress=False)
    return log, sim, p


def test_formation_keeps_spacing(formation_flight):
    log, sim, p = formation_flight
    assert sim.status is Status.COMPLETED and _inside_arena(log)
    fm = formation_metrics(log, p.scenario, p.world)
    # a follower tracks a virtual point that jumps with its leader's 1–4 m waypoint steps: its
    # error is the leader's transient, bounded by ~ the leader's cruise speed v_c = 1 m/s
    # times the follower loop's lag 2ζ_p/ω_p ≈ 0.45 s; the hulls never touch
    assert fm["rms_error_m"] < 0.25
    assert fm["min_separation_m"] > fm["hull_diameter_m"]
