"""Sampling-based MPC (mjquad.control.sampling, mjquad.control.mppi): MPPI's update converges to
the unconstrained MPC's input on a double integrator, the two rollout back-ends agree, a forest
is flown without contact, and a run is bit-reproducible from its seed.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from conftest import rollouts_on_both_backends

from mjquad.control.base import ControllerContext, Scene
from mjquad.control.mppi import MPPIController, MPPIParams
from mjquad.control.sampling import SplinePlanner, effective_sample_size, interpolation_matrix
from mjquad.flight.runner import simulate
from mjquad.model.world import build_scenario_world
from mjquad.scenario import Scenario, VehicleSpec
from mjquad.scenario.builtin import load_scenario
from mjquad.simulation.prepare import prepare

# ---------------------------------------------------------------------------- the planner core

#: The double integrator: p̈ = u, steps of DT_S, horizon K steps, from (p, v) = (1 m, 0).
DT_S, K = 0.1, 5
X0 = np.array([1.0, 0.0])
#: Its stage cost x'Qx + R u² over the K predicted states and inputs.
Q, R = np.diag([10.0, 1.0]), 0.1


def _prediction():
    """(Φ, Γ) with the stacked states X = Φ x0 + Γ U of the double integrator."""
    A = np.array([[1.0, DT_S], [0.0, 1.0]])
    B = np.array([0.5 * DT_S**2, DT_S])
    Phi = np.vstack([np.linalg.matrix_power(A, k + 1) for k in range(K)])
    Gam = np.zeros((2 * K, K))
    for k in range(K):
        for j in range(k + 1):
            Gam[2 * k:2 * k + 2, j] = np.linalg.matrix_power(A, k - j) @ B
    return Phi, Gam


def _mppi_on_double_integrator(n_samples: int, seed: int):
    """MPPI at a fixed temperature iterated from U = 0 on the double integrator: (first input,
    the MPC's first input u*₀, the deviation bound of the sampling statistics).

    J(U) = ½(U − U*)ᵀH(U − U*) + c, so with the Gaussian proposal N(U_k, σ²I) the weights
    exp(−J/λ) make the target a Gaussian of precision P = I/σ² + H/λ and mean
    m_k = P⁻¹(U_k/σ² + H U*/λ): the error e = U − U* contracts by C = P⁻¹/σ² each iteration, and
    the self-normalised importance estimate of m_k errs by ξ with covariance ≈ P⁻¹/ESS (the delta
    method, ESS Kish's effective sample size of the weights). ‖ξ‖² is then about a χ² with K
    degrees of freedom scaled by at most tr(P⁻¹)/ESS, which exceeds 16 times its mean with a
    probability below 10⁻¹⁰ at K = 5: each iteration adds at most 4·√(tr(P⁻¹)/ESS), plus the
    planner's one noiseless sample (the nominal, not drawn from the proposal), which moves the
    mean by at most its weight w₀ times ‖U_k − m_k‖. So ‖e_n‖ ≤ b_n with
    b_n = ‖C‖ b_{n−1} + 4·√(tr(P⁻¹)/ESS_n) + w₀ ‖U_{n−1} − m_{n−1}‖, b_0 = ‖U*‖.
    """
    Phi, Gam = _prediction()
    Qb = np.kron(np.eye(K), Q)
    H = 2.0 * (Gam.T @ Qb @ Gam + R * np.eye(K))
    g = 2.0 * Gam.T @ Qb @ Phi @ X0
    u_star = -np.linalg.solve(H, g)
    sigma = 1.0
    lam = sigma**2 * np.linalg.eigvalsh(H).min() / 3.0  # σ²h/λ ≥ 3 on every direction: C ≤ 1/4
    P = np.eye(K) / sigma**2 + H / lam
    Pinv = np.linalg.inv(P)
    C = Pinv / sigma**2
    planner = SplinePlanner(1, K, DT_S, DT_S, "zero", sigma, -1e9, 1e9, 0.0, np.random.default_rng(seed))
    bound = float(np.linalg.norm(u_star))
    for _ in range(8):
        u_k = planner.knots[:K, 0].copy()
        knots, seqs = planner.sample(n_samples)
        U = seqs[:, :, 0]
        X = Phi @ X0 + U @ Gam.T
        costs = np.einsum("ni,ij,nj->n", X, Qb, X) + R * np.sum(U * U, axis=1)
        w = planner.update(knots, costs, rule="mppi", temperature=lam)
        m = Pinv @ (u_k / sigma**2 + H @ u_star / lam)
        bound = (np.linalg.norm(C, 2) * bound + 4.0 * np.sqrt(np.trace(Pinv) / effective_sample_size(w))
                 + w[0] * np.linalg.norm(u_k - m))
    return float(planner.knots[0, 0]), float(u_star[0]), bound


def test_mppi_first_input_converges_to_the_mpc_input():
    few = _mppi_on_double_integrator(256, seed=0)
    many = _mppi_on_double_integrator(16384, seed=0)
    for u0, u_star0, bound in (few, many):
        assert abs(u0 - u_star0) <= bound
    # the bound is a sampling error, ∝ 1/√ESS and ESS ∝ N: 64 times the samples, 1/8 of the error
    # (a factor 3 of room for the deterministic part and the ESS's own spread)
    assert many[2] < 3.0 / 8.0 * few[2]
    assert many[2] < 0.05 * abs(many[1])


def test_knots_shift_with_time_and_interpolate():
    """The plan re-used a tick later is the same function of time (knots anchored in time)."""
    for kind in ("zero", "cubic"):
        p = SplinePlanner(1, 20, 0.02, 0.1, kind, 1.0, -10, 10, 0.0, np.random.default_rng(0))
        p.knots = np.arange(p.n_knots, dtype=float)[:, None]
        before = p.sequence()[:, 0]
        p.advance(3)
        after = p.sequence()[:, 0]
        np.testing.assert_allclose(after[:17], before[3:], atol=1e-12)
    # Catmull–Rom interpolates its knots and reproduces a straight line between them where it has
    # a neighbour on each side (the first interval's left one is the clamped first knot)
    M = interpolation_matrix(0.0, 20, 0.02, knot_dt_s=0.1, n_knots=6, kind="cubic")
    np.testing.assert_allclose((M @ np.arange(6.0))[5:16], 0.2 * np.arange(5, 16), atol=1e-12)


def test_bad_parameters_are_config_errors():
    from mjquad.errors import ConfigError

    with pytest.raises(ConfigError, match="mppi.backend"):
        MPPIParams(backend="gpu")
    with pytest.raises(ConfigError, match="mppi.spline"):
        MPPIParams(spline="linear")
    w = build_scenario_world(load_scenario("obstacle"))
    ctx = ControllerContext(w.vehicles[0], 0.02, 0.002, w.obstacles)
    with pytest.raises(ConfigError, match="knot_dt_s"):
        MPPIController(MPPIParams(knot_dt_s=0.03)).check(ctx)


# ---------------------------------------------------------------------------- the back-ends


def test_the_two_backends_give_the_same_rollouts():
    """The same command sequences on the shared model (RK4 at the control period) and on the
    MuJoCo scene (semi-implicit Euler at the 2 ms physics step): the mismatch is MuJoCo's own
    integration error. Semi-implicit Euler's position lags the exact one by about ½ h t ā over a
    time t at a mean acceleration ā (its velocity is integrated a step ahead), so over the 0.5 s
    horizon at the largest acceleration a rollout reaches the bound is h·t·a_max, twice that; the
    rotor thrusts, computed at each period's start from the same rates, are the same up to the
    rates' own difference (far below the rate loop's 0.05 s time constant over a period)."""
    s = load_scenario("obstacle")
    world = build_scenario_world(s)
    d = mujoco.MjData(world.model)
    start = (-0.8, 0.0, 1.0)  # 0.39 m from the cylinder's surface: within the sensors' cutoff
    d.qpos[:] = world.initial_qpos([start])
    vp = world.vehicles[0]
    params = MPPIParams(horizon_s=0.5, samples=16)
    ctx = ControllerContext(vp, 0.02, world.model.opt.timestep, world.obstacles, np.random.default_rng(1),
                            scene=Scene(world, d, 0))
    c = MPPIController(params)
    c.reset(ctx)
    d.ctrl[list(world.handles[0].ctrl_adr)] = c.model.hover_input()
    mujoco.mj_forward(world.model, d)
    _, seqs = c.planner.sample(params.samples)
    x0 = np.concatenate([np.array(start), np.zeros(3), [1.0, 0.0, 0.0, 0.0], np.zeros(3)])
    a, b = rollouts_on_both_backends(c, ctx, x0, seqs, cutoff_m=1.0)
    pos_a, pos_b = a.states[:, 0:3], b.states[:, 0:3]
    acc = np.abs(np.diff(a.states[:, 3:6], axis=0)).max() / 0.02
    assert acc > 1.0  # the samples do manoeuvre
    bound = world.model.opt.timestep * params.horizon_s * acc
    assert np.abs(pos_a - pos_b).max() <= bound
    # MuJoCo's distance sensor and the analytic clearance to the cylinder agree to the hull's shape
    # (MuJoCo's hull is the vehicle's collision geom; the analytic one its bounding cylinder,
    # larger by up to its half-height's reach): within the hull's half-height
    fin = np.isfinite(b.clearance_m) & (b.clearance_m < 1.0)
    assert fin.any()
    assert np.abs(b.clearance_m[fin] - a.clearance_m[fin]).max() <= vp.half_height_m + bound


def test_the_closed_loop_rollout_is_the_model_step():
    """RigidBodyModel.rollout_closed_loop (its held-wrench RK4 for a diagonal inertia) is the
    model's own step, repeated: the same arithmetic in another order, equal to rounding (50 steps
    of states of order 1: far below 1e-12)."""
    from mjquad.dynamics.rigid_body import RigidBodyModel

    vp = build_scenario_world(load_scenario("obstacle")).vehicles[0]
    m = RigidBodyModel.from_vehicle(vp)
    rng = np.random.default_rng(2)
    x0 = m.hover_state((0.0, 0.0, 1.0))
    x0[10:13] = (0.5, -0.3, 0.2)
    f = rng.uniform(0.5, 1.5, (50, 4, 8))
    states, _ = m.rollout_closed_loop(x0, lambda k, s: f[k], n_steps=50, dt_s=0.02)
    x = np.repeat(x0[None], 8, axis=0)
    for k in range(50):
        x = m.step(x, f[k].T, 0.02)
        np.testing.assert_allclose(states[k + 1].T, x, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------- flights


@pytest.fixture(scope="module")
def forest_flight():
    """Layout 0 of the forest, flown by mppi at 128 samples for 9 s (the 9 m at its 1 m/s cruise
    speed: the goal's 0.15 m tolerance is reached on the way, before the flight ends)."""
    s = dataclasses.replace(load_scenario("forest[layout=0]"), duration_s=9.0)
    prep = prepare(s, "mppi[samples=128]", 0)
    log, sim = simulate(prep, progress=False)
    return s, prep, log, sim


def test_a_forest_is_flown_without_contact(forest_flight):
    from mjquad.flight.metrics import clearance, tilt_rad

    s, prep, log, sim = forest_flight
    assert sim.message == "" and len(log.contacts) == 0
    q = log.qpos[:, 0:7]
    assert clearance(q[:, 0:3], tilt_rad(q[:, 3:7]), s.obstacles, p=prep.world.vehicles[0]).min() > 0.0
    goal = np.array(s.vehicles[0].waypoints[-1])
    assert np.linalg.norm(log.pos[:, 0] - goal, axis=1).min() <= s.reach_tolerance_m
    # the time to the goal: no earlier than its distance at the top speed flown allows
    from mjquad.flight.metrics import vehicle_metrics

    vp, h = prep.world.vehicles[0], prep.world.handles[0]
    t_goal = vehicle_metrics("uav1", 0, log, scenario=s, params=vp, qpos_adr=h.qpos_adr)["goal_time_s"]
    top = np.linalg.norm(log.vel[:, 0], axis=1).max()
    start = np.array(s.vehicles[0].start)
    assert (np.linalg.norm(goal - start) - s.reach_tolerance_m) / top <= t_goal <= s.duration_s
    # the snapshots of the plan figure: each best rollout starts from where the vehicle was, one
    # tick on (within the top speed times a tick; the model's prediction of that tick is below)
    snaps = sim.controllers[0].sampled_rollouts()
    assert len(snaps) >= int(s.duration_s) - 1
    K = sim.controllers[0].K
    for t, best, sampled in snaps:
        k = int(round(t / s.control_dt_s))
        assert best.shape == (K, 3) and sampled.shape[1:] == (K, 3)
        assert np.linalg.norm(best[0] - log.pos[k, 0]) <= top * s.control_dt_s + 0.02
    # the plan it logs starts where the vehicle is a tick later: the model is the vehicle's
    np.testing.assert_allclose(log.plan[:-1, 0, 0], log.pos[1:, 0], atol=0.02)


def _short(controller: str, seed: int, duration_s: float = 0.3):
    s = dataclasses.replace(load_scenario("forest[layout=0]"), duration_s=duration_s)
    log, _ = simulate(prepare(s, controller, seed), progress=False)
    return log


@pytest.mark.parametrize("controller", ["mppi[samples=16]", "predictive-sampling[samples=16]",
                                        "mppi[samples=4,backend=mujoco]"])
def test_same_seed_same_log(controller):
    a, b, other = _short(controller, 3), _short(controller, 3), _short(controller, 4)
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), f.name
        else:
            assert x == y, f.name
    assert other.thrust.tobytes() != a.thrust.tobytes()  # the noise is the seed's


#: How far a hovering sampling planner may wander from its set point [m]: a third of the reach
#: tolerance (0.15 m), so that a goal once reached is held, not only touched. MPPI's weighted mean
#: random-walks by about σ/√ESS a tick (mppi.NOISE_RATE_FRACTION); at the default rate noise the
#: largest error over seeds 0–5 in 10 s was 1.9 cm, at the former 20 % of the rate bound 6.8 cm.
HOVER_WANDER_M = 0.05


@pytest.mark.parametrize("controller", ["mppi", "predictive-sampling"])
def test_a_hover_is_held(controller):
    hover = VehicleSpec("uav1", (0.0, 0.0, 1.0), ((0.0, 0.0, 1.0),), dwell_s=10.0)
    log, _ = simulate(prepare(Scenario(name="hover", duration_s=10.0, vehicles=(hover,)), controller, 0), progress=False)
    settled = log.t >= 1.0
    assert np.abs(log.pos[settled, 0] - (0.0, 0.0, 1.0)).max() <= HOVER_WANDER_M
