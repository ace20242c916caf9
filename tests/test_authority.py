"""The controllers' attitude loops fitted to the vehicle's angular authority.

A vehicle with less authority than a law asks flies the same law on a stretched time axis
(mjquad.control.authority): these tests check the authority it reads, that the built-in vehicles
are flown unchanged, that the rescaled law really is the original one slowed down, and that a
vehicle a hundred times weaker than the AR.Drone-like one flies the square instead of saturating.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from test_mpc_flight import attitude_l1_gain, euler_per_physics_step
from test_pd_square import attitude_overshoot

from mjquad.control import authority, make
from mjquad.control.base import ControllerContext
from mjquad.control.mpc_params import MPC_ATTITUDE_GAINS, MPCParams
from mjquad.control.mpc_variants import AttitudeMPCParams
from mjquad.control.pd import PDGains, sat
from mjquad.flight import runner
from mjquad.model.world import build_world
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.vehicles import resolve_path

WEAK = Path(__file__).parent / "assets" / "weak_moment_quad.xml"


def _params(vehicle: str):
    return build_world(["uav1"], [(0.0, 0.0, 1.0)], vehicle_files=[resolve_path(vehicle)]).vehicles[0]


def test_the_authority_is_the_closed_form_of_the_plus_quadrotor():
    """On the "+" layout a roll torque comes from the pair of rotors on one axis: at hover thrust
    with zero pitch and yaw torque the best is one rotor of the pair at f_max, the other at
    m g/2 − f_max (the other pair at m g/4 each), τ = 2 (f_max − m g/4) l; yaw from all four:
    τ = 4 c (f_max − m g/4). Over I_xx, I_yy, I_zz."""
    p = _params("ardrone")
    a = authority.angular_authority(p)
    spare = p.f_max_n - p.hover_thrust_n / 4
    assert a["roll"] == pytest.approx(2 * spare * p.arm_m / p.inertia_kgm2[0], rel=1e-9)
    assert a["pitch"] == pytest.approx(2 * spare * p.arm_m / p.inertia_kgm2[1], rel=1e-9)
    assert a["yaw"] == pytest.approx(4 * spare * p.yaw_coeff_m / p.inertia_kgm2[2], rel=1e-9)


def test_a_wrench_vehicles_authority_is_its_moment_gear_over_its_inertia():
    a = authority.angular_authority(_params(str(WEAK)))
    assert a["roll"] == pytest.approx(1e-5 / 2.4e-5, rel=1e-9)
    assert a["yaw"] == pytest.approx(1e-5 / 3.2e-5, rel=1e-9)


@pytest.mark.parametrize("vehicle", ["ardrone", "micro-x"])
def test_vehicles_with_the_authority_fly_the_requested_gains_unchanged(vehicle):
    """Where the vehicle gives what the law asks, the flown gains are the requested object itself
    (so the thesis' flights stay bit for bit what they were)."""
    p = _params(vehicle)
    ctx = ControllerContext(params=p, control_dt_s=0.02, physics_dt_s=0.002)
    pd = make("pd")
    pd.reset(ctx)
    assert pd.flown is pd.gains and not pd.fit.scaled
    mpc = make("mpc")
    mpc.reset(ctx)
    assert mpc.flown is mpc.params and not mpc.fit.scaled
    att = make("mpc-att")
    att.reset(ctx)
    assert att.attitude_mpc_flown is att.attitude_mpc


def test_the_heavy_vehicle_slows_only_the_mpc_inner_loop_it_cannot_follow():
    p = _params("heavy-x")
    a = authority.angular_authority(p)
    assert min(a["roll"], a["pitch"]) >= authority.pd_demand(PDGains())[0]  # pd: unchanged
    f = authority.fit(p, authority.attitude_demand(MPC_ATTITUDE_GAINS))
    assert f.time_scale == pytest.approx((min(a["roll"], a["pitch"]) / 70.0) ** 0.25, rel=1e-12) and f.time_scale < 1


def _cascade(g: PDGains, t_end: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The pd's horizontal cascade on its small-angle model, ẍ = g θ, θ̈ = τ̃θ (the law's own
    model: the plant interface makes τ̃ the angular acceleration), from x = −1 m at rest toward 0.
    Classical RK4 at ``dt``; returns times and (x, θ) per step."""
    grav = 9.81

    def f(s):
        x, v, th, w = s
        # the pitch law: τ̃θ = −σ(k_dθ θ̇) − σ(k_pθ θ) − σ(k_dx ẋ) − σ(k_px x), and ẍ = g θ
        acc = -sat(g.kd_att * w, g.b_d_att) - sat(g.kp_att * th, g.b_p_att) - sat(g.kd_xy * v, g.b_d_xy) - sat(g.kp_xy * x, g.b_p_xy)
        return np.array([v, grav * th, w, acc])

    n = int(round(t_end / dt))
    s = np.array([-1.0, 0.0, 0.0, 0.0])
    out = np.empty((n + 1, 2))
    out[0] = s[0], s[2]
    for k in range(n):
        k1 = f(s)
        k2 = f(s + 0.5 * dt * k1)
        k3 = f(s + 0.5 * dt * k2)
        k4 = f(s + dt * k3)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[k + 1] = s[0], s[2]
    return np.arange(n + 1) * dt, out


#: RK4 step of the cascade [s]: 0.02 of the attitude loop's period 2π/ω_a (ω_a = 8 rad/s), and
#: its fastest rate k_dθ = 11 1/s times the step is 0.02, far inside RK4's stability region.
CASCADE_DT_S = 2e-3
#: Agreement of the scaled and the original run, relative to the 1 m step (see the test): both
#: are the same discrete map, so only rounding separates them, a few ε per step that the stable
#: loop does not amplify: 4000 steps × 1e-16 ≤ 1e-12.
RESCALING_ATOL = 1e-12


def test_the_rescaled_law_is_the_original_law_on_a_stretched_time_axis():
    """x'(t) = x(λ t) and θ'(t) = λ² θ(λ t): the claim the rescaling rests on, on the law's own
    model with its saturations active (a 1 m step saturates σ_px).

    The scaled run takes the step dt/λ, so both sample the same points of the original time axis.
    If the gains and bounds are scaled right, every RK4 stage of the scaled run is the
    original's stage with time stretched by 1/λ and θ scaled by λ² (the saturations included:
    each σ's argument and bound scale alike), so the two discrete runs are the same map, not
    only two approximations of the same curve: they agree to rounding (:data:`RESCALING_ATOL`),
    whatever the step. A wrong power of λ on any gain or bound is an error of order one.
    """
    g = PDGains()
    lam = 0.3
    gs = authority.scale_gains(g, lam, 1.0)
    _, ref = _cascade(g, 8.0, CASCADE_DT_S)
    _, sc = _cascade(gs, 8.0 / lam, CASCADE_DT_S / lam)
    assert len(sc) == len(ref)
    assert np.max(np.abs(ref[:, 0])) > 0.5  # it flew the step
    assert np.abs(sc[:, 0] - ref[:, 0]).max() <= RESCALING_ATOL
    assert np.abs(sc[:, 1] - lam**2 * ref[:, 1]).max() <= RESCALING_ATOL * lam**2
    assert gs.max_tilt_rad == pytest.approx(lam**2 * g.max_tilt_rad, rel=1e-12)


def test_the_attitude_mpc_limits_never_exceed_the_vehicles_authority():
    p = _params(str(WEAK))
    f = authority.fit(p, authority.attitude_demand(MPC_ATTITUDE_GAINS))
    a = AttitudeMPCParams().fitted(f)
    assert a.acc_limit_tilt <= min(f.authority_radps2[:2]) and a.acc_limit_yaw <= f.authority_radps2[2]
    assert a.att_horizon_s == pytest.approx(AttitudeMPCParams().att_horizon_s / f.time_scale)


def test_mpc_att_keeps_its_tuned_steps_at_500_hz():
    """The horizons and weights in seconds are the per-step values it was tuned with at 2 ms."""
    a = AttitudeMPCParams()
    assert a.steps(0.002) == (50, 5)
    Q, R = a.step_weights(0.002)
    assert np.allclose(Q, [1.0, 1.0, 0.25], rtol=1e-12) and R == pytest.approx(1e-5, rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["pd", "mpc"])
def test_a_vehicle_with_a_hundredth_of_the_authority_flies_the_square_slowed(controller, tmp_path):
    """Menagerie-Crazyflie-like moments (0.42 rad/s² about roll and pitch, against the 51–70 rad/s²
    the laws ask): before the fit, ``pd`` flew 22 % of its steps saturated and ``mpc`` diverged.
    Fitted, the law is the original one on a time axis stretched by 1/λ (≈ 3.3–3.6), so the
    square's schedule stretched by the same 1/λ must be flown like the original: every waypoint,
    no collision, tilt within λ² of the original bound, and the mixer (almost) never clipping —
    the law asks at most the authority; only the yaw damping term may ask more, which the yaw
    demand leaves out on purpose (1 % of the steps allowed for it)."""
    s = scenarios.load_scenario("square")
    vp = _params(str(WEAK))
    demand = authority.pd_demand(PDGains()) if controller == "pd" else authority.attitude_demand(MPC_ATTITUDE_GAINS)
    lam = authority.fit(vp, demand).time_scale
    assert lam < 0.35  # the vehicle really is weak: this test is about a large stretch
    v = tuple(dataclasses.replace(x, vehicle=str(WEAK), dwell_s=x.dwell_s / lam) for x in s.vehicles)
    s = dataclasses.replace(s, vehicles=v, duration_s=s.duration_s / lam)
    res = runner.run(s, controller=controller, out_dir=tmp_path / "r", video=False, progress=False, figures="none")
    m = res.metrics["vehicles"]["uav1"]
    assert res.metrics["exit_status"] == "completed"
    assert m["waypoints_reached"] == m["waypoints_total"] == 5 and m["collisions"] == 0
    assert m["saturation_fraction"] <= 0.01
    assert res.metrics["solver"]["attitude_fit"]["time_scale"] == pytest.approx(lam)
    if controller == "pd":
        g = PDGains()
        bound = math.degrees(lam**2 * g.max_tilt_rad * (1 + attitude_overshoot(g)))
    else:
        limit = lam**2 * MPCParams().angle_limit_deg
        bound = limit * attitude_l1_gain() + 0.02 * limit
    ang = np.degrees(np.abs(euler_per_physics_step(res.log)[:, :2]))
    assert ang.max() <= bound
