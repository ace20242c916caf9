"""The nonlinear rigid-body model (mjquad.dynamics.rigid_body, docs/models.md#nonlinear-model):
its tangent space, its analytic Jacobians against finite differences, and one step of it
against MuJoCo's own ``mj_step`` and ``mjd_transitionFD`` on the composed scene, for every
built-in vehicle and two user files (a wrench-actuated quadrotor, a hexarotor); a model with a
10 % mass error fails the same checks."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjquad.dynamics.plant import STATE_ROW_SIZE, euler_to_quat, read_state_into
from mjquad.dynamics.rigid_body import (
    MAX_STEP_S,
    OMEGA,
    QUAT,
    STATE_SIZE,
    TANGENT_SIZE,
    RigidBodyModel,
    mujoco_tangent_map,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_to_rotation,
    state_from_mujoco,
    state_minus,
    state_plus,
    state_to_mujoco,
    tangent_basis,
    tangent_projection,
)
from mjquad.model.world import build_world
from mjquad.scenario.vehicles import BUILTIN

TEST_ASSETS = Path(__file__).resolve().parent / "assets"
VEHICLES = {**{n: b.path for n, b in BUILTIN.items()}, "wrench": TEST_ASSETS / "wrench_quad.xml",
            "hexa": TEST_ASSETS / "hexa_plus.xml"}
#: Where each test vehicle starts [m] (well above the floor: no contact in one step).
START_M = (0.3, -0.2, 1.0)

#: The tilted, turning state: 45° of roll, yawed 0.3 rad, moving, rolling and yawing at 1.5 and
#: 2 rad/s (and pitching at −0.5 rad/s).
TILT_RAD = np.pi / 4
YAW_RAD = 0.3
TURN_VEL_MPS = (1.0, -0.5, 0.3)
TURN_OMEGA_RADPS = (1.5, -0.5, 2.0)
#: The turning state's controls: the hover controls, each changed by this fraction [1] (signs
#: alternating), so that every axis has a torque; clipped to the actuators' limits.
CTRL_PERTURBATION = (0.2, -0.2, 0.1, -0.1, 0.06, -0.06)
#: Mass error of the mismatched model [1].
MASS_ERROR = 1.1

#: Finite-difference step for the model's own Jacobians [state and input units] (centred
#: differences: truncation O(ε²) ≈ 1e-12 times the third derivatives, rounding ≈ 1e-16/ε = 1e-10).
MODEL_FD_EPS = 1e-6
#: Largest |analytic − finite-difference| Jacobian entry, relative to the largest entry of the
#: block (A or B): 100 × the rounding error above.
MODEL_FD_TOL = 1e-8
#: mjd_transitionFD's step (centred), as in mjquad.control.model_check.
MJ_FD_EPS = 1e-6

# One step against mj_step (h = the scene's 2 ms). Against MuJoCo's RK4 integrator both are
# fourth-order methods (in different coordinates: MuJoCo's free-body origin and rotation vector,
# the model's COM and quaternion), so they differ by O(h⁵) ≈ 3e-14 × (fifth derivatives / 120):
# 1e-12 and below here; 1e-10 keeps a margin of 100, and is 10⁵ below Euler's error.
RK4_ONE_STEP_TOL = 1e-10
# Against the scene's semi-implicit Euler: its one-step error is first order,
#   Δp = −h²/2 v̇,  Δθ = −h²/2 ω̇,  Δv = +h²/2 v̈,  Δω = +h²/2 ω̈   (model − MuJoCo, MuJoCo's coordinates),
# about 1e-5 in the turning state. The test computes this leading term from the model itself and
# requires the rest, the O(h³) terms, to be below EULER_RESIDUAL_REL of it: their ratio is about
# h λ / 3 with λ the motion's fastest rate (< 0.012 here; 0.05 admits λ up to 75 1/s).
EULER_RESIDUAL_REL = 0.05
#: Absolute floor of each comparison [SI]: rounding, ε_mach × |x| × a few operations.
ROUNDING_FLOOR = 1e-12

# Jacobians against mjd_transitionFD (Euler at h): theirs differ from the model's by O(h²)
# (2e-5 in A, up to 6e-3 in B of the 27 g vehicle). One step of h and two of h/2, combined as
# 2 J(h/2, h/2) − J(h) (Richardson), cancel that term and leave O(h³): relative to the entries
# (∝ h in B, compared per input column) about (hλ)²/12 ≤ 3e-5 for λ ≤ 10 1/s, and (hλ)³/6 ≤ 1e-6
# absolute in A (whose entries are O(1)). A 10 % mass error changes A by 1.7e-3 and the thrust's
# columns of B by 0.1 %–1 %.
JAC_A_TOL = 1e-6
JAC_B_TOL_REL = 3e-5

#: The step argument: over this horizon [s] from the turning state, RK4 at MAX_STEP_S is this
#: many times closer to the exact flow than MuJoCo's Euler at 2 ms (1e-4 measured for the
#: micro vehicle, the fastest; 1e-5 for the others), against a reference of RK4 at REF_STEP_S.
HORIZON_S = 0.2
REF_STEP_S = 1e-4
STEP_ERROR_RATIO = 1e-3
#: Linear drag coefficient of the drag test [N s/m] and the tolerance of its exponential decay.
DRAG_NSPM = 0.15
DRAG_TOL_MPS = 1e-9


@dataclasses.dataclass
class Case:
    world: object
    model: RigidBodyModel

    @property
    def params(self):
        return self.world.vehicles[0]

    @property
    def handles(self):
        return self.world.handles[0]

    @property
    def h_s(self) -> float:
        return float(self.world.model.opt.timestep)


@pytest.fixture(scope="module")
def cases() -> dict[str, Case]:
    out = {}
    for name, path in VEHICLES.items():
        w = build_world(["uav1"], [START_M], vehicle_files=[path], vehicle_labels=[name])
        out[name] = Case(w, RigidBodyModel.from_vehicle(w.vehicles[0]))
    return out


def state_and_ctrl(model: RigidBodyModel, which: str) -> tuple[np.ndarray, np.ndarray]:
    """The hover state and controls, or the tilted turning state and its controls."""
    u0 = model.hover_input()
    if which == "hover":
        return model.hover_state(START_M), u0
    x = np.zeros(STATE_SIZE)
    x[0:3], x[3:6] = START_M, TURN_VEL_MPS
    x[QUAT] = euler_to_quat(TILT_RAD, 0.0, YAW_RAD)
    x[OMEGA] = TURN_OMEGA_RADPS
    return x, model.clip(u0 * (1.0 + np.array(CTRL_PERTURBATION[: u0.size])))


def mujoco_data(case: Case, x: np.ndarray, ctrl: np.ndarray, model: mujoco.MjModel | None = None) -> mujoco.MjData:
    m = model if model is not None else case.world.model
    h = case.handles
    d = mujoco.MjData(m)
    qpos, qvel = state_to_mujoco(x, case.params.com_m)
    d.qpos[h.qpos_adr : h.qpos_adr + 7] = qpos
    d.qvel[h.qvel_adr : h.qvel_adr + 6] = qvel
    d.ctrl[list(h.ctrl_adr)] = ctrl
    mujoco.mj_forward(m, d)
    return d


def mujoco_state(case: Case, d: mujoco.MjData) -> np.ndarray:
    h = case.handles
    return state_from_mujoco(d.qpos[h.qpos_adr : h.qpos_adr + 7], d.qvel[h.qvel_adr : h.qvel_adr + 6], case.params.com_m)


def mujoco_step(case: Case, x: np.ndarray, ctrl: np.ndarray, *, integrator: str = "euler") -> np.ndarray:
    """One mj_step of the composed scene from the model's state x with ``ctrl``: the state after it."""
    m = case.world.model
    if integrator == "rk4":
        m = copy.deepcopy(m)
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    d = mujoco_data(case, x, ctrl, m)
    mujoco.mj_step(m, d)
    return mujoco_state(case, d)


def euler_leading_error(model: RigidBodyModel, x: np.ndarray, ctrl: np.ndarray, h_s: float, com) -> np.ndarray:
    """MuJoCo's semi-implicit Euler one-step error to leading order, model − MuJoCo, in MuJoCo's
    tangent (δp_o, δθ, δv_o, δω): (−h²/2 v̇_o, −h²/2 ω̇, h²/2 v̈_o, h²/2 ω̈), the derivatives of
    MuJoCo's qvel = (v_o, ω) along the model's flow by centred differences over ±h (error O(h⁴))."""
    qv = [state_to_mujoco(model.step(x, ctrl, s), com)[1] for s in (h_s, 0.0, -h_s)]
    h_acc = 0.5 * (qv[0] - qv[2])  # h · q̈ (the acceleration)
    h2_jerk = 0.5 * (qv[0] + qv[2]) - qv[1]  # h²/2 · the acceleration's rate
    return np.concatenate([-0.5 * h_s * h_acc[0:3], -0.5 * h_s * h_acc[3:6], h2_jerk])


def one_step_errors(case: Case, model: RigidBodyModel, which: str) -> tuple[np.ndarray, np.ndarray]:
    """(model − mj_step (Euler) − MuJoCo's leading Euler error, its tolerance), per tangent group
    (δp_o, δθ, δv_o, δω) [m, rad, m/s, rad/s]: the one-step comparison."""
    x, ctrl = state_and_ctrl(case.model, which)
    h = case.h_s
    x_mj = mujoco_step(case, x, ctrl)
    e = np.linalg.solve(mujoco_tangent_map(x_mj, case.params.com_m), state_minus(model.step(x, ctrl, h), x_mj))
    lead = euler_leading_error(model, x, ctrl, h, case.params.com_m)
    res = np.abs(e - lead).reshape(4, 3).max(axis=1)
    tol = EULER_RESIDUAL_REL * np.abs(lead).reshape(4, 3).max(axis=1) + ROUNDING_FLOOR
    return res, tol


def heavier(case: Case) -> RigidBodyModel:
    return RigidBodyModel.from_vehicle(dataclasses.replace(case.params, mass_kg=MASS_ERROR * case.params.mass_kg))


def random_states(rng: np.random.Generator, n: int) -> np.ndarray:
    x = np.zeros((n, STATE_SIZE))
    x[:, 0:6] = rng.normal(size=(n, 6))
    q = rng.normal(size=(n, 4))
    x[:, QUAT] = q / np.linalg.norm(q, axis=1, keepdims=True)
    x[:, OMEGA] = 2.0 * rng.normal(size=(n, 3))
    return x


# --------------------------------------------------------------------------- the model and its maps


@pytest.mark.parametrize("name", list(VEHICLES))
def test_the_model_is_read_from_the_vehicle_and_hovers(cases, name):
    c = cases[name]
    p, mdl = c.params, c.model
    assert mdl.mass_kg == p.mass_kg and mdl.gravity_mps2 == p.gravity_mps2
    assert np.array_equal(mdl.inertia_kgm2, np.reshape(p.inertia_tensor_kgm2, (3, 3)))
    assert np.array_equal(mdl.com_m, p.com_m) and np.array_equal(mdl.input_matrix, np.array(p.allocation))
    assert np.array_equal(mdl.input_low, [r[0] for r in p.ctrl_range]) and mdl.input_size == len(p.ctrl_range)
    u = mdl.hover_input()
    assert np.all(u >= mdl.input_low) and np.all(u <= mdl.input_high)
    assert np.abs(mdl.dynamics(mdl.hover_state(START_M), u)).max() < 1e-12
    # the wrench form gives the same motion as the actuators, through the allocation
    wrench_model = RigidBodyModel.from_vehicle(p, input_kind="wrench")
    x, ctrl = state_and_ctrl(mdl, "turn")
    assert np.allclose(wrench_model.step(x, mdl.wrench(ctrl), c.h_s), mdl.step(x, ctrl, c.h_s), rtol=0, atol=1e-15)
    assert np.allclose(wrench_model.hover_input(), (p.hover_thrust_n, 0.0, 0.0, 0.0))


def test_mujoco_state_conversions_are_the_com_of_read_state(cases):
    c = cases["heavy-x"]  # its COM is 25 mm above the free body's origin
    assert np.linalg.norm(c.params.com_m) > 0.0
    x, _ = state_and_ctrl(c.model, "turn")
    qpos, qvel = state_to_mujoco(x, c.params.com_m)
    row = np.empty(STATE_ROW_SIZE)
    s = read_state_into(qpos.tolist(), qvel.tolist(), 0, 0, row, tuple(c.params.com_m))
    assert np.allclose(s.pos, x[0:3], atol=1e-15) and np.allclose(s.vel, x[3:6], atol=1e-15)
    assert np.allclose(state_from_mujoco(qpos, qvel, c.params.com_m), x, atol=1e-15)


def test_tangent_space_maps(cases):
    rng = np.random.default_rng(1)
    x = random_states(rng, 20)
    dx = 0.3 * rng.normal(size=(20, TANGENT_SIZE))
    y = state_plus(x, dx)
    assert np.allclose(state_minus(y, x), dx, atol=1e-12)
    assert np.allclose(np.linalg.norm(y[:, QUAT], axis=1), 1.0, atol=1e-15)
    rv = rng.normal(size=(20, 3))
    rv *= 3.0 / np.maximum(np.linalg.norm(rv, axis=1, keepdims=True), 3.0)  # angles below π
    assert np.allclose(quat_log(quat_exp(rv)), rv, atol=1e-12)
    small = 1e-9 * rv  # the series branch
    assert np.allclose(quat_log(quat_exp(small)), small, atol=1e-15)
    assert np.allclose(quat_log(-quat_exp(small)), small, atol=1e-15)  # q and −q: one rotation
    assert np.allclose(tangent_projection(x) @ tangent_basis(x), np.eye(TANGENT_SIZE), atol=1e-15)
    # E is the derivative of ⊞
    eps = 1e-7
    E_fd = np.stack([(state_plus(x, eps * e) - state_plus(x, -eps * e)) / (2 * eps) for e in np.eye(TANGENT_SIZE)], axis=-1)
    assert np.abs(E_fd - tangent_basis(x)).max() < 1e-8
    # R of quaternion products composes
    q1, q2 = x[:3, QUAT], x[3:6, QUAT]
    assert np.allclose(quat_to_rotation(quat_multiply(q1, q2)), quat_to_rotation(q1) @ quat_to_rotation(q2), atol=1e-14)
    # MuJoCo's tangent is the body-frame rotation vector, and T maps it to this module's tangent
    c = cases["heavy-x"]
    m, com = c.world.model, c.params.com_m
    xs, _ = state_and_ctrl(c.model, "turn")
    qpos, qvel = state_to_mujoco(xs, com)
    d_mj = 1e-7 * rng.normal(size=12)  # (δp_o, δθ, δv_o, δω)
    qp = qpos.copy()
    mujoco.mj_integratePos(m, qp, d_mj[0:6], 1.0)
    x_pert = state_from_mujoco(qp, qvel + d_mj[6:12], com)
    assert np.abs(state_minus(x_pert, xs) - mujoco_tangent_map(xs, com) @ d_mj).max() < 1e-13


def test_batches_rollouts_and_inputs(cases):
    c = cases["micro-x"]
    mdl = c.model
    rng = np.random.default_rng(2)
    x = random_states(rng, 7)
    u = mdl.clip(mdl.hover_input() * (1.0 + 0.3 * rng.normal(size=(7, 4))))
    batch = mdl.step(x, u, MAX_STEP_S)
    assert batch.shape == (7, STATE_SIZE)
    for i in range(7):
        assert np.allclose(mdl.step(x[i], u[i], MAX_STEP_S), batch[i], rtol=0, atol=1e-14)  # to rounding (BLAS)
    A, B = mdl.jacobians(x, u, MAX_STEP_S)
    A0, B0 = mdl.jacobians(x[0], u[0], MAX_STEP_S)
    assert A.shape == (7, 12, 12) and B.shape == (7, 12, 4) and A0.shape == (12, 12)
    assert np.allclose(A[0], A0, rtol=0, atol=1e-15) and np.allclose(B[0], B0, rtol=0, atol=1e-15)
    # a rollout is repeated steps; one input row serves every state
    seq = np.stack([u, u[::-1], u])
    traj = mdl.rollout(x, seq, MAX_STEP_S)
    assert traj.shape == (4, 7, STATE_SIZE)
    xk = x
    for k in range(3):
        xk = mdl.step(xk, seq[k], MAX_STEP_S)
        assert np.allclose(traj[k + 1], xk, rtol=0, atol=1e-14)
    assert np.array_equal(mdl.step(x, u[0], MAX_STEP_S), mdl.step(x, np.broadcast_to(u[0], u.shape), MAX_STEP_S))
    # inputs are clipped like MuJoCo's ctrlrange, unless asked not to
    over = np.full(4, 10.0 * mdl.input_high.max())
    assert np.array_equal(mdl.step(x, over, MAX_STEP_S), mdl.step(x, mdl.input_high, MAX_STEP_S))
    assert not np.array_equal(mdl.step(x, over, MAX_STEP_S, clip=False), mdl.step(x, mdl.input_high, MAX_STEP_S))
    with pytest.raises(ValueError, match="13 numbers"):
        mdl.step(np.zeros(12), u[0], MAX_STEP_S)
    with pytest.raises(ValueError, match="4 inputs"):
        mdl.step(x, np.zeros(3), MAX_STEP_S)
    with pytest.raises(ValueError, match="input rows"):
        mdl.step(x, u[:3], MAX_STEP_S)


@pytest.mark.parametrize("inputs", ["actuators", "wrench"])
@pytest.mark.parametrize("name", ["heavy-x", "hexa"])
def test_jacobians_match_finite_differences_of_the_step(cases, name, inputs):
    """The analytic tangent Jacobians of the RK4 step at MAX_STEP_S (random states, linear drag
    on) against centred differences of the step through ⊞ and ⊟."""
    c = cases[name]
    mdl = RigidBodyModel.from_vehicle(c.params, input_kind=inputs, drag_nspm=DRAG_NSPM, wind_mps=(1.0, -2.0, 0.5))
    rng = np.random.default_rng(3)
    n = 6
    x = random_states(rng, n)
    u0 = mdl.hover_input()
    u = u0 + 0.2 * np.abs(u0).max() * rng.normal(size=(n, u0.size))
    A, B = mdl.jacobians(x, u, MAX_STEP_S)
    x_next = mdl.step(x, u, MAX_STEP_S, clip=False)
    A_fd = np.stack([state_minus(mdl.step(state_plus(x, MODEL_FD_EPS * e), u, MAX_STEP_S, clip=False),
                                 mdl.step(state_plus(x, -MODEL_FD_EPS * e), u, MAX_STEP_S, clip=False)) / (2 * MODEL_FD_EPS)
                     for e in np.eye(TANGENT_SIZE)], axis=-1)
    B_fd = np.stack([state_minus(mdl.step(x, u + MODEL_FD_EPS * e, MAX_STEP_S, clip=False),
                                 mdl.step(x, u - MODEL_FD_EPS * e, MAX_STEP_S, clip=False)) / (2 * MODEL_FD_EPS)
                     for e in np.eye(u0.size)], axis=-1)
    assert np.isfinite(x_next).all()
    assert np.abs(A - A_fd).max() <= MODEL_FD_TOL * np.abs(A).max()
    assert np.abs(B - B_fd).max() <= MODEL_FD_TOL * np.abs(B).max()


def test_linear_drag_decays_the_velocity_exponentially(cases):
    c = cases["ardrone"]
    mdl = RigidBodyModel.from_vehicle(c.params, drag_nspm=DRAG_NSPM)
    x = mdl.hover_state(START_M)
    x[3:6] = TURN_VEL_MPS
    steps = 10
    traj = mdl.rollout(x, np.broadcast_to(mdl.hover_input(), (steps, 4)), MAX_STEP_S)
    t = MAX_STEP_S * np.arange(steps + 1)
    exact = np.outer(np.exp(-DRAG_NSPM / mdl.mass_kg * t), TURN_VEL_MPS)
    assert np.abs(traj[:, 0, 3:6] - exact).max() < DRAG_TOL_MPS
    assert RigidBodyModel.from_vehicle(c.params).drag_nspm == 0.0  # off by default


# --------------------------------------------------------------------------- against MuJoCo


@pytest.mark.parametrize("which", ["hover", "turn"])
@pytest.mark.parametrize("name", list(VEHICLES))
def test_one_step_matches_mj_step(cases, name, which):
    """(a) One step of the model (RK4 at the scene's 2 ms) from the state MuJoCo is put in, with
    the same controls: against MuJoCo's RK4 integrator to rounding, and against the scene's own
    semi-implicit Euler to within its leading error term plus O(h³) (module constants)."""
    c = cases[name]
    x, ctrl = state_and_ctrl(c.model, which)
    x_model = c.model.step(x, ctrl, c.h_s)
    assert np.abs(state_minus(x_model, mujoco_step(c, x, ctrl, integrator="rk4"))).max() < RK4_ONE_STEP_TOL
    res, tol = one_step_errors(c, c.model, which)
    assert np.all(res <= tol), f"residual {res} > tolerance {tol} (δp_o, δθ, δv_o, δω)"
    # the comparison is not empty: in the turn MuJoCo's own Euler error is about 1e-5
    raw = np.abs(state_minus(x_model, mujoco_step(c, x, ctrl))).max()
    assert raw < 1e-10 if which == "hover" else 1e-6 < raw < 1e-3


@pytest.mark.parametrize("which", ["hover", "turn"])
@pytest.mark.parametrize("name", list(VEHICLES))
def test_a_ten_percent_mass_error_fails_the_one_step_check(cases, name, which):
    """(c) The same comparison with a model of mass ×1.1: the velocity after one step is off by
    h·(u/m)·(1 − 1/1.1) ≈ 2e-3 m/s, about 100 times MuJoCo's own Euler error."""
    c = cases[name]
    res, tol = one_step_errors(c, heavier(c), which)
    assert np.any(res > 10.0 * tol)
    x, ctrl = state_and_ctrl(c.model, which)
    assert np.abs(state_minus(heavier(c).step(x, ctrl, c.h_s), mujoco_step(c, x, ctrl, integrator="rk4"))).max() > 1e3 * RK4_ONE_STEP_TOL


def mujoco_jacobians(case: Case, x: np.ndarray, ctrl: np.ndarray, h_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """mjd_transitionFD of the composed scene at timestep h_s, at x and ctrl: (A, B) of the
    vehicle's rows in MuJoCo's tangent (δp_o, δθ, δv_o, δω), and MuJoCo's next state."""
    m = copy.deepcopy(case.world.model)
    m.opt.timestep = h_s
    d = mujoco_data(case, x, ctrl, m)
    n = 2 * m.nv + m.na
    A, B = np.zeros((n, n)), np.zeros((n, m.nu))
    mujoco.mjd_transitionFD(m, d, MJ_FD_EPS, True, A, B, None, None)
    hd = case.handles
    rows = [*range(hd.qvel_adr, hd.qvel_adr + 6), *range(m.nv + hd.qvel_adr, m.nv + hd.qvel_adr + 6)]
    mujoco.mj_step(m, d)
    return A[np.ix_(rows, rows)], B[np.ix_(rows, list(hd.ctrl_adr))], mujoco_state(case, d)


def in_model_tangent(case: Case, A: np.ndarray, B: np.ndarray, x0: np.ndarray, x1: np.ndarray, x_at: np.ndarray):
    """MuJoCo's (A, B) from x0 to x1 in this module's tangent, the output moved to the tangent at
    x_at (the model's next state: the rotation vectors of two attitudes O(h²) apart differ by a rotation)."""
    com = case.params.com_m
    T1 = mujoco_tangent_map(x1, com)
    move = np.eye(TANGENT_SIZE)
    move[6:9, 6:9] = quat_to_rotation(quat_multiply(x_at[QUAT] * (1, -1, -1, -1), x1[QUAT]))
    return move @ T1 @ A @ np.linalg.inv(mujoco_tangent_map(x0, com)), move @ T1 @ B


def richardson_mujoco_jacobians(case: Case, x: np.ndarray, ctrl: np.ndarray, x_at: np.ndarray):
    """2·J(two steps of h/2) − J(one step of h) from mjd_transitionFD, in the model's tangent at x_at."""
    h = case.h_s
    A1, B1, x1 = mujoco_jacobians(case, x, ctrl, h)
    Ah, Bh = in_model_tangent(case, A1, B1, x, x1, x_at)
    Aa, Ba, xa = mujoco_jacobians(case, x, ctrl, h / 2)
    Ab, Bb, xb = mujoco_jacobians(case, xa, ctrl, h / 2)
    Ac, Bc = in_model_tangent(case, Ab @ Aa, Ab @ Ba + Bb, x, xb, x_at)
    return 2.0 * Ac - Ah, 2.0 * Bc - Bh, (Ah, Bh)


@pytest.mark.parametrize("which", ["hover", "turn"])
@pytest.mark.parametrize("name", list(VEHICLES))
def test_jacobians_match_mjd_transitionFD(cases, name, which):
    """(b) The model's tangent Jacobians of one 2 ms step against MuJoCo's (mjd_transitionFD,
    mapped from the free body's origin to the COM), the first-order Euler term removed by
    Richardson extrapolation; a model of mass ×1.1 fails."""
    c = cases[name]
    x, ctrl = state_and_ctrl(c.model, which)
    A, B = c.model.jacobians(x, ctrl, c.h_s)
    A_mj, B_mj, (A_raw, B_raw) = richardson_mujoco_jacobians(c, x, ctrl, c.model.step(x, ctrl, c.h_s))
    col_scale = np.abs(B).max(axis=0)  # each input's own scale (a thrust's and a torque's differ)
    assert np.abs(A - A_mj).max() < JAC_A_TOL
    assert np.all(np.abs(B - B_mj).max(axis=0) < JAC_B_TOL_REL * col_scale)
    assert np.abs(A - A_raw).max() > 10 * JAC_A_TOL  # the extrapolation is what makes them agree
    A2, B2 = heavier(c).jacobians(x, ctrl, c.h_s)
    assert np.abs(A2 - A_mj).max() > 100 * JAC_A_TOL
    assert np.any(np.abs(B2 - B_mj).max(axis=0) > 10 * JAC_B_TOL_REL * col_scale)


def test_rk4_at_its_largest_step_is_more_accurate_than_mujoco_at_2ms(cases):
    """The step argument (module docstring): over 0.2 s of the turn, RK4 at MAX_STEP_S is
    1000 times closer to the exact flow than MuJoCo's own Euler at 2 ms, for every built-in vehicle."""
    for name in BUILTIN:
        c = cases[name]
        x, ctrl = state_and_ctrl(c.model, "turn")
        m = c.world.model
        d = mujoco_data(c, x, ctrl)
        mujoco.mj_step(m, d, nstep=int(round(HORIZON_S / c.h_s)))
        ref = c.model.rollout(x, np.broadcast_to(ctrl, (int(round(HORIZON_S / REF_STEP_S)), ctrl.size)), REF_STEP_S)[-1, 0]
        x_rk4 = c.model.rollout(x, np.broadcast_to(ctrl, (int(round(HORIZON_S / MAX_STEP_S)), ctrl.size)), MAX_STEP_S)[-1, 0]
        err_mj = np.abs(state_minus(mujoco_state(c, d), ref)).reshape(4, 3).max(axis=1)
        err_rk4 = np.abs(state_minus(x_rk4, ref)).reshape(4, 3).max(axis=1)
        assert np.all(err_rk4 < STEP_ERROR_RATIO * err_mj), (name, err_rk4, err_mj)
