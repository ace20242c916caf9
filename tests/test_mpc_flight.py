"""The ``mpc`` plugin in closed loop in MuJoCo: constraints, fallbacks, the thesis' square."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from mjquad import control
from mjquad.control.mpc import MPCController, rotate_xy
from mjquad.control.mpc_params import MPC_ATTITUDE_GAINS, MPCParams
from mjquad.control.qp import SolverSettings
from mjquad.dynamics.plant import quat_to_euler
from mjquad.errors import ConfigError
from mjquad.flight import runner
from mjquad.reference.base import WaypointSchedule
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare


def fly(scenario, controller, references=None):
    """Simulate ``scenario`` with ``controller`` on vehicle 0; (log, metrics, controller)."""
    prep = prepare(scenario, "mpc")
    prep.controllers[0] = controller
    if references is not None:
        prep.references = references
    log, sim = runner.simulate(prep, progress=False)
    return log, runner.compute_metrics(prep, log, sim), controller


def short_square(duration_s: float):
    """The thesis' square cut to its first ``duration_s`` seconds (same physics and schedule)."""
    return dataclasses.replace(scenarios.load_scenario("square"), duration_s=duration_s)


def euler_per_physics_step(log) -> np.ndarray:
    """(N, 3) Euler angles (φ, θ, ψ) [rad] of vehicle 0 at every physics step."""
    return np.array([quat_to_euler(*q) for q in log.qpos[:, 3:7].tolist()])


def attitude_l1_gain(gains=MPC_ATTITUDE_GAINS) -> float:
    """‖h‖₁ of the linear attitude loop θ_d → θ, h = impulse response of k_p/(s² + k_d s + k_p).

    For ζ < 1, h changes sign every half period and each lobe is M_p times the one before,
    so ‖h‖₁ = (1 + M_p)/(1 − M_p) with the overshoot M_p = exp(−πζ/√(1 − ζ²)).
    """
    w = math.sqrt(gains.kp_att)
    zeta = gains.kd_att / (2 * w)
    assert zeta < 1
    mp = math.exp(-math.pi * zeta / math.sqrt(1 - zeta * zeta))
    return (1 + mp) / (1 - mp)


@pytest.fixture(scope="module")
def square_runs(tmp_path_factory):
    """The full square with the default ``mpc`` (through runner.run, with its figures) and with
    ``pd`` (its metrics and log only: no figures)."""
    s = scenarios.load_scenario("square")
    out = tmp_path_factory.mktemp("square_mpc")
    res = runner.run(s, "mpc", out_dir=out, video=False, progress=False)
    pd = runner.run(s, "pd", out_dir=tmp_path_factory.mktemp("square_pd"), video=False, progress=False, figures="none")
    return res, pd


# ---------------------------------------------------------------------- the square (thesis §8.2)
@pytest.mark.slow
def test_mpc_square_reaches_every_waypoint_without_collision(square_runs):
    res, _ = square_runs
    m = json.loads((res.out_dir / "metrics.json").read_text())
    v = m["vehicles"]["uav1"]
    assert m["exit_status"] == "completed"
    assert v["waypoints_reached"] == v["waypoints_total"] == 5
    assert v["collisions"] == 0
    for key in ("solves", "failures", "fallbacks", "solve_time_median_us", "solve_time_p95_us", "solve_time_max_us", "qp_status_counts"):
        assert key in m["solver"], key
    assert m["solver"]["solves"] == 2500 and m["solver"]["failures"] == 0
    assert {"fig8.5", "fig8.6", "fig8.7", "fig8.8"} <= set(m["figures"])  # the thesis figures, among the standard ones
    for f in m["figures"].values():
        assert (res.out_dir / f).stat().st_size > 0


@pytest.mark.slow
def test_mpc_square_tracks_better_than_pd_on_identical_physics(square_runs):
    res, pd = square_runs
    assert res.metrics["vehicles"]["uav1"]["rmse_m"] < pd.metrics["vehicles"]["uav1"]["rmse_m"]
    np.testing.assert_array_equal(res.log.qpos_initial, pd.log.qpos_initial)


@pytest.mark.slow
def test_mpc_square_tilt_stays_within_the_constraint_plus_the_attitude_loops_error(square_runs):
    """|φ|, |θ| ≤ L·‖h‖₁ at every physics step, L = angle_limit_deg.

    The MPC's range constraint holds |φ_d|, |θ_d| ≤ L exactly. The attitude loop from rest is
    linear while k_p·|θ − θ_d| < b_p and k_d·|θ̇| < b_d, and a linear loop's output is bounded
    by ‖h‖₁ times the bound of its input (‖h‖₁ = 1.096 for ζ = 0.7: 0.96° over a 10° limit).
    The Euler-rate kinematics W(η) ≈ I + O(angle) add a second-order term: 2% of L margin.
    """
    res, _ = square_runs
    limit = MPCParams().angle_limit_deg
    ang = np.degrees(np.abs(euler_per_physics_step(res.log)[:, :2]))
    tol = limit * (attitude_l1_gain() - 1) + 0.02 * limit
    assert ang.max() <= limit + tol
    assert ang.max() >= 0.9 * limit  # the limit is reached: it is what bounds the tilt


@pytest.mark.slow
def test_two_runs_give_identical_logs(square_runs):
    res, _ = square_runs
    log2, _, _ = fly(scenarios.load_scenario("square"), control.make("mpc"))
    for f in ("t", "pos", "vel", "euler", "euler_rates", "ref", "command", "thrust", "qpos", "ctrl", "saturated"):
        np.testing.assert_array_equal(getattr(res.log, f), getattr(log2, f), err_msg=f)


# ---------------------------------------------------------------------- constraints in closed loop
@pytest.mark.slow
def test_an_active_range_constraint_holds_at_every_control_tick():
    limit_deg = 4.0
    log, m, c = fly(short_square(14.0), MPCController(angle_limit_deg=limit_deg))
    u = c.applied
    lim = math.radians(limit_deg)
    assert len(u) == 700
    assert np.abs(u[:, :2]).max() <= lim  # exactly: the applied move is clipped into the box
    assert (np.abs(u[:, :2]) >= lim * (1 - 1e-9)).sum() > 50  # active for many ticks
    assert m["solver"]["qp_solves"] > 0 and m["solver"]["failures"] == 0
    assert m["exit_status"] == "completed"


@pytest.mark.slow
def test_an_active_slew_constraint_holds_at_every_control_tick():
    slew = 10.0  # deg/s on φ_d, θ_d: 0.2° per 20 ms tick
    log, m, c = fly(short_square(14.0), MPCController(tilt_slew_degps=slew))
    du = c.applied - c.previous_inputs
    step = math.radians(slew) * 0.02
    assert np.abs(du[:, :2]).max() <= step * (1 + 1e-12)
    # active (at the limit to OSQP's accuracy, eps = 1e-6 rad on a 5e-3 rad step) for many ticks
    assert (np.abs(du[:, :2]) >= step * (1 - 1e-3)).sum() > 20
    assert np.abs(c.applied[:, :2]).max() <= math.radians(10.0)
    assert m["solver"]["failures"] == 0 and m["exit_status"] == "completed"


@pytest.mark.slow
def test_forced_solver_failures_engage_the_fallback_without_a_crash():
    """One OSQP iteration per solve cannot meet a 3° tilt limit: every QP step fails."""
    c = MPCController(angle_limit_deg=3.0, solver=SolverSettings(max_iter=1))
    log, m, c = fly(short_square(8.0), c)
    st = m["solver"]
    assert m["exit_status"] == "completed"
    assert st["failures"] > 0 and st["fallbacks"] == st["failures"]
    assert st["fallbacks"] == st["fallback_shifted"] + st["fallback_safe"]
    assert st["qp_status_counts"].get("max_iter_reached", 0) == st["qp_solves"]
    assert st["input_sources"].get("shifted", 0) + st["input_sources"].get("safe", 0) == st["fallbacks"]
    assert np.abs(c.applied[:, :2]).max() <= math.radians(3.0)  # fallbacks respect the range too
    assert np.isfinite(log.pos).all() and np.abs(log.pos[-1, 0, 2] - 1.0) < 0.5


@pytest.mark.slow
def test_nonzero_yaw_is_handled_in_the_yaw_aligned_frame():
    """With ψ_d = 0.6 rad the vehicle turns and still flies its legs; the tilt limit is on body angles."""
    s = dataclasses.replace(
        scenarios.load_scenario("square"), duration_s=20.0, vehicles=(dataclasses.replace(scenarios.load_scenario("square").vehicles[0], waypoints=((-2.0, -2.0, 1.0), (-2.0, 2.0, 1.0))),)
    )
    v = s.vehicles[0]
    ref = [WaypointSchedule(v.waypoints, v.dwell_s, yaw_rad=0.6)]
    log, m, c = fly(s, MPCController(), references=ref)
    assert m["vehicles"]["uav1"]["waypoints_reached"] == 2
    assert abs(log.euler[-1, 0, 2] - 0.6) < 0.01
    assert np.abs(c.applied[:, :2]).max() <= math.radians(10.0)
    ang = np.degrees(np.abs(euler_per_physics_step(log)[:, :2]))
    assert ang.max() <= 10.0 * (attitude_l1_gain() + 0.02)


# ---------------------------------------------------------------------- parameters
def test_mpc_is_registered_and_exposes_its_angle_limit():
    c = control.make("mpc")
    assert isinstance(c, MPCController) and c.inner_loop
    assert c.angle_limit_deg == 10.0
    assert MPCController(angle_limit_deg=6.0).angle_limit_deg == 6.0


@pytest.mark.parametrize(
    "kw, field",
    [
        (dict(control_horizon_s=2.5), "mpc.control_horizon_s"),
        (dict(horizon_s=0.0), "mpc.horizon_s"),
        (dict(hw=0), "mpc.hw"),
        (dict(q_xy=0.0), "mpc.q_xy"),
        (dict(r_tilt=-1.0), "mpc.r_tilt"),
        (dict(angle_limit_deg=50.0), "mpc.angle_limit_deg"),
        (dict(thrust_delta_fraction=1.0), "mpc.thrust_delta_fraction"),
        (dict(tilt_slew_degps=0.0), "mpc.tilt_slew_degps"),
        (dict(attitude="fast"), "mpc.attitude"),
        (dict(nonsense=1), "mpc"),
    ],
)
def test_bad_parameters_are_config_errors(kw, field):
    with pytest.raises(ConfigError) as e:
        MPCController(**kw)
    assert e.value.field == field


def test_a_first_costed_step_beyond_the_horizon_is_rejected_at_the_control_rate():
    """Hw counts steps, the horizon is in seconds: the check needs the control period."""
    from mjquad.control.mpc_params import MPCParams

    assert MPCParams(hw=150).steps(0.01) == (200, 10)
    with pytest.raises(ConfigError) as e:
        MPCParams(hw=150).steps(0.02)
    assert e.value.field == "mpc.hw" and "Hp = 100" in str(e.value)


def test_stats_before_and_after_reset_are_json_serialisable():
    from mjquad.control.base import ControllerContext
    from mjquad.model.world import build_world

    c = MPCController()
    json.dumps(c.stats())
    w = build_world(["uav1"], [(0.0, 0.0, 1.0)])
    c.reset(ControllerContext(w.vehicles[0], 0.02, 0.002))
    st = c.stats()
    json.dumps(st)
    assert st["solves"] == 0 and st["horizons"]["hp"] == 100


# ---------------------------------------------------------------------- mpc-att (attitude MPC inner loop)
def attitude_mpc_step_overshoot(params=None) -> float:
    """Overshoot [fraction] of the attitude MPC on its own model for a 10° tilt step from rest."""
    from mjquad.control.linear_model import attitude_model
    from mjquad.control.mpc_core import LinearMPC
    from mjquad.control.mpc_variants import AttitudeMPCParams
    from mjquad.model.world import build_world

    a = params or AttitudeMPCParams()
    model = attitude_model(build_world(["uav1"], [(0.0, 0.0, 1.0)]).vehicles[0]).discretise(0.002)
    lim = np.array([a.acc_limit_tilt, a.acc_limit_tilt, a.acc_limit_yaw])
    hp, hu = a.steps(0.002)
    Q, R = a.step_weights(0.002)
    mpc = LinearMPC(model, hp, hu, 1, Q=Q, R=R, u_min=-lim, u_max=lim)
    step = math.radians(10.0)
    x, u, T = np.zeros(6), np.zeros(3), np.tile([step, 0.0, 0.0], (hp, 1))
    peak = 0.0
    for _ in range(500):  # 1 s
        u = mpc.solve(x, u, T).u
        x = model.A @ x + model.B @ u
        peak = max(peak, x[0])
    assert abs(x[0] - step) < 1e-3 * step  # settled
    return peak / step - 1.0


def test_attitude_mpc_tracks_a_tilt_step_with_little_overshoot():
    assert 0.0 <= attitude_mpc_step_overshoot() < 0.10


@pytest.mark.slow
def test_mpc_att_flies_the_square_within_its_tilt_limit():
    """The square with the attitude MPC as inner loop.

    Tilt bound: the attitude MPC overshoots a full tilt step by M < 10% on its own model (test
    above); the range-limited tilt command (|φ_d|, |θ_d| ≤ L) then gives |θ| ≤ L·(1 + M), plus the
    same 2% of L for the Euler kinematics as for ``mpc``.
    """
    s = scenarios.load_scenario("square")
    log, m, c = fly(s, control.make("mpc-att"))
    v = m["vehicles"]["uav1"]
    assert m["exit_status"] == "completed"
    assert v["waypoints_reached"] == 5 and v["collisions"] == 0
    limit = c.angle_limit_deg
    ang = np.degrees(np.abs(euler_per_physics_step(log)[:, :2]))
    assert ang.max() <= limit * (1 + attitude_mpc_step_overshoot() + 0.02)
    att = m["solver"]["attitude_mpc"]
    assert att["solves"] == len(log.qpos) and att["fallbacks"] == 0


def test_the_yaw_rotation_is_the_per_column_formula_bit_for_bit():
    """rotate_xy (the reference by −ψ into the MPC's frame, the plan by +ψ back) gives exactly
    the bits of c·x − s·y and s·x + c·y computed column by column: per element the same two
    products and one sum, and a sum does not depend on the order of its terms. Also at the
    1e-17 rad of yaw of a level flight (cos ψ = 1, where the scaling is skipped); the third
    column is left as it is.
    """
    a = np.random.default_rng(0).normal(size=(50, 3))
    for psi in (0.6, -2.5, 1e-17, -4e-33):
        c, s = math.cos(psi), math.sin(psi)
        got = rotate_xy(a.copy(), c, s)
        assert got[:, 0].tobytes() == (c * a[:, 0] - s * a[:, 1]).tobytes(), psi
        assert got[:, 1].tobytes() == (s * a[:, 0] + c * a[:, 1]).tobytes(), psi
        assert got[:, 2].tobytes() == a[:, 2].tobytes(), psi
