"""The linear models about hover (docs/models.md) and their ZOH discretisation, held against MuJoCo's own Jacobians."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjquad.control.linear_model import (
    LinearModel,
    attitude_model,
    attitude_model_discrete,
    hover_model,
    position_model,
    position_model_discrete,
    zoh,
)
from mjquad.dynamics.hover import hover_state
from mjquad.dynamics.mixer import Mixer
from mjquad.dynamics.plant import body_torques
from mjquad.errors import ConfigError
from mjquad.model.world import build_world

#: Finite-difference step of mjd_transitionFD (centred differences).
FD_EPS = 1e-6


@pytest.fixture(scope="module")
def world():
    return build_world(["uav1"], [(0.0, 0.0, 1.0)], physics_dt_s=0.002)


@pytest.fixture(scope="module")
def mujoco_jacobians(world):
    """A (12, 12), B (12, 4) of one mj_step at hover, w.r.t. the rotor thrusts."""
    m = world.model
    d = mujoco.MjData(m)
    hover_state(world, d, [(0.0, 0.0, 1.0)])
    A = np.zeros((2 * m.nv + m.na, 2 * m.nv + m.na))
    B = np.zeros((2 * m.nv + m.na, m.nu))
    mujoco.mjd_transitionFD(m, d, FD_EPS, True, A, B, None, None)
    return A, B


def input_map(world) -> np.ndarray:
    """d(rotor thrusts)/d(δf, τ̃φ, τ̃θ, τ̃ψ) at hover, through the plant interface and the mixer.

    At hover ω = 0, so τ = I·τ̃ (plant.body_torques), and the mixer is unsaturated, so the map
    is its exact linear inverse (mix_unclamped); both are linear, so unit inputs give the columns.
    """
    p = world.vehicles[0]
    mixer = Mixer(p)
    base = np.array(mixer.mix_unclamped(p.hover_thrust_n, 0.0, 0.0, 0.0))
    J = np.zeros((4, 4))
    for k in range(4):
        v = np.zeros(4)
        v[k] = 1.0
        tphi, ttheta, tpsi = body_torques(p.inertia_kgm2, 0.0, 0.0, 0.0, v[1], v[2], v[3])
        J[:, k] = np.array(mixer.mix_unclamped(p.hover_thrust_n + v[0], tphi, ttheta, tpsi)) - base
    return J


def semi_implicit_euler(Ac: np.ndarray, Bc: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's Euler step for q̇ = v, v̇ = F·q + G·u: v⁺ = v + h(Fq + Gu), q⁺ = q + h·v⁺."""
    n = Ac.shape[0] // 2
    F, G = Ac[n:, :n], Bc[n:]
    I = np.eye(n)
    A = np.block([[I + h * h * F, h * I], [h * F, I]])
    B = np.vstack([h * h * G, h * G])
    return A, B


def test_zoh_of_a_double_integrator_is_exact():
    T = 0.02
    Ad, Bd = zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), T)
    np.testing.assert_allclose(Ad, [[1.0, T], [0.0, 1.0]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(Bd, [[T * T / 2], [T]], rtol=1e-13, atol=0)


def test_zoh_matches_the_integral_definition():
    """B_d = ∫₀ᵀ e^{As} ds·B for a non-nilpotent A (Simpson's rule, error ≪ 1e-10)."""
    import scipy.linalg

    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B = np.array([[0.0], [1.0]])
    T = 0.1
    Ad, Bd = zoh(A, B, T)
    np.testing.assert_allclose(Ad, scipy.linalg.expm(A * T), rtol=1e-13)
    s = np.linspace(0.0, T, 201)
    vals = np.array([scipy.linalg.expm(A * si) @ B for si in s])
    w = np.ones(len(s))
    w[1:-1:2], w[2:-1:2] = 4, 2
    integral = (T / 200 / 3) * np.tensordot(w, vals, axes=1)
    np.testing.assert_allclose(Bd, integral, rtol=1e-9)


def test_position_model_is_the_thesis_model(world):
    p = world.vehicles[0]
    T = position_model(p)
    g, m = p.gravity_mps2, p.mass_kg
    np.testing.assert_array_equal(T.A, np.block([[np.zeros((3, 3)), np.eye(3)], [np.zeros((3, 6))]]))
    np.testing.assert_array_equal(T.B[:3], 0.0)
    # ẋ-row (0, g, 0), ẏ-row (−g, 0, 0), ż-row (0, 0, 1/m): u_T = (φ, θ, δf)
    np.testing.assert_array_equal(T.B[3:], [[0.0, g, 0.0], [-g, 0.0, 0.0], [0.0, 0.0, 1.0 / m]])
    np.testing.assert_array_equal(T.C, np.hstack([np.eye(3), np.zeros((3, 3))]))
    R = attitude_model(p)
    np.testing.assert_array_equal(R.A, T.A)
    np.testing.assert_array_equal(R.B, np.vstack([np.zeros((3, 3)), np.eye(3)]))
    assert T.dt_s is None and R.dt_s is None


def test_discrete_models_are_zoh_at_the_control_period(world):
    p = world.vehicles[0]
    T = position_model_discrete(p, 0.02)
    Ad, Bd = zoh(position_model(p).A, position_model(p).B, 0.02)
    np.testing.assert_array_equal(T.A, Ad)
    np.testing.assert_array_equal(T.B, Bd)
    assert T.dt_s == 0.02
    # double integrator per axis: x⁺ = x + T v + T²/2 a, v⁺ = v + T a with a = g θ for x
    g = p.gravity_mps2
    assert T.B[0, 1] == pytest.approx(g * 0.02**2 / 2, rel=1e-13)
    assert T.B[3, 1] == pytest.approx(g * 0.02, rel=1e-13)
    R = attitude_model_discrete(p, 0.002)
    assert R.B[3, 0] == pytest.approx(0.002, rel=1e-13)


def test_continuous_model_matches_mjd_transitionFD_of_the_composed_mjcf(world, mujoco_jacobians):
    """The composed hover models, stepped the way MuJoCo steps, equal MuJoCo's Jacobians.

    MuJoCo's Euler integrator is semi-implicit, so the exact discrete counterpart of the
    continuous model is semi_implicit_euler(A, B, h). Centred differences with ε = 1e-6 have a
    truncation error O(ε²) and a rounding error of about ε_mach·|x|/ε ≈ 2e-10 per entry
    (|x| ≈ 1: the hover altitude); 1e-8 leaves a margin of 50.
    """
    A_mj, B_mj = mujoco_jacobians
    assert A_mj.shape == (12, 12) and B_mj.shape == (12, 4)  # tangent space: 6 velocity coordinates per free joint
    h = float(world.model.opt.timestep)
    full = hover_model(world.vehicles[0])
    A_se, B_se = semi_implicit_euler(full.A, full.B, h)
    np.testing.assert_allclose(A_mj, A_se, rtol=0, atol=1e-8)
    np.testing.assert_allclose(B_mj @ input_map(world), B_se, rtol=0, atol=1e-8)


def test_zoh_model_matches_mjd_transitionFD_to_the_integrators_order(world, mujoco_jacobians):
    """ZOH (exact for the linear model) and MuJoCo's semi-implicit Euler differ at O(h²).

    e^{Ah} = I + Ah + A²h²/2 + …, with A² = [[F, 0], [0, F]]; the Euler step has h²·F in the
    position rows only. So the entries differ by at most h²/2·|F| + O(h³) ≤ h²·max|F|, and
    likewise the inputs by ≤ h²·max|G| (F = the g couplings, G = 1/m and 1).
    """
    A_mj, B_mj = mujoco_jacobians
    h = float(world.model.opt.timestep)
    full = hover_model(world.vehicles[0])
    Ad, Bd = zoh(full.A, full.B, h)
    F, G = full.A[6:, :6], full.B[6:]
    assert np.abs(Ad - A_mj).max() <= h * h * np.abs(F).max()
    assert np.abs(Bd - B_mj @ input_map(world)).max() <= h * h * np.abs(G).max()
    # and the blocks are the position and attitude models' (position rows, then attitude rows)
    T = position_model(world.vehicles[0]).discretise(h)
    R = attitude_model(world.vehicles[0]).discretise(h)
    pos = [0, 1, 2, 6, 7, 8]
    att = [3, 4, 5, 9, 10, 11]
    np.testing.assert_allclose(Ad[np.ix_(pos, pos)], T.A, atol=1e-15)
    np.testing.assert_allclose(Ad[np.ix_(att, att)], R.A, atol=1e-15)
    np.testing.assert_allclose(Bd[np.ix_(att, [1, 2, 3])], R.B, atol=1e-15)
    np.testing.assert_allclose(Bd[np.ix_(pos, [0])], T.B[:, 2:3], atol=1e-15)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(A=np.zeros((2, 3)), B=np.zeros((2, 1)), C=np.zeros((1, 2))), "A"),
        (dict(A=np.zeros((2, 2)), B=np.zeros((3, 1)), C=np.zeros((1, 2))), "B"),
        (dict(A=np.zeros((2, 2)), B=np.zeros((2, 1)), C=np.zeros((1, 3))), "C"),
        (dict(A=np.full((2, 2), np.nan), B=np.zeros((2, 1)), C=np.zeros((1, 2))), "A"),
        (dict(A=np.zeros((2, 2)), B=np.zeros((2, 1)), C=np.zeros((1, 2)), dt_s=-1.0), "dt_s"),
    ],
)
def test_bad_models_are_config_errors(kwargs, field):
    with pytest.raises(ConfigError) as e:
        LinearModel(**kwargs)
    assert e.value.field == field


def test_zoh_rejects_a_bad_period():
    with pytest.raises(ConfigError):
        zoh(np.zeros((1, 1)), np.zeros((1, 1)), 0.0)
    with pytest.raises(ConfigError):
        LinearModel(np.zeros((1, 1)), np.zeros((1, 1)), np.eye(1), 0.1).discretise(0.1)


def test_zoh_is_bit_identical_to_scipy_signal_cont2discrete():
    """:func:`zoh` builds the augmented exponential itself (so a flight need not import
    ``scipy.signal``); on every model a controller discretises (position, attitude, the
    offset-free augmentation, the whole vehicle), of every built-in vehicle, at the physics step
    and the control periods the suite flies, it gives scipy's zero-order hold bit for bit, so
    every flight is unchanged.
    """
    import scipy.signal

    from mjquad.control.linear_model import with_acceleration_disturbance
    from mjquad.model.world import describe_builtin_vehicles

    checked = 0
    for _name, params, _what in describe_builtin_vehicles():
        models = (position_model(params), attitude_model(params), with_acceleration_disturbance(position_model(params)),
                  hover_model(params))
        for model in models:
            n, m = model.B.shape
            for dt in (0.001, 0.002, 0.005, 0.01, 0.02, 0.04, 0.1):
                Ad, Bd = zoh(model.A, model.B, dt)
                Ref_A, Ref_B, *_ = scipy.signal.cont2discrete((model.A, model.B, np.zeros((0, n)), np.zeros((0, m))), dt,
                                                              method="zoh")
                assert np.array_equal(Ad, Ref_A) and np.array_equal(Bd, Ref_B), (model.states, dt)
                checked += 1
    assert checked >= 4 * 7 * 3
