"""The plant interface: Euler angles and rates from MuJoCo's state, τ̃ → torques (docs/models.md#plant-interface)."""

import math

import mujoco
import numpy as np
import pytest

from mjquad.dynamics.hover import hover_state
from mjquad.dynamics.plant import body_torques, euler_rates, euler_to_quat, quat_to_euler, read_state, rotation_matrix, w_matrix

RNG = np.random.default_rng(7)
ANGLES = [tuple(RNG.uniform([-1.2, -1.2, -3.1], [1.2, 1.2, 3.1])) for _ in range(50)]


@pytest.mark.parametrize("eta", ANGLES[:20])
def test_zyx_convention_matches_mujoco(eta):
    phi, theta, psi = eta
    q = np.array(euler_to_quat(phi, theta, psi))
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    np.testing.assert_allclose(mat.reshape(3, 3), rotation_matrix(phi, theta, psi), atol=1e-12)
    # R = Rz(psi) Ry(theta) Rx(phi)
    rz = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    ry = np.array([[math.cos(theta), 0, math.sin(theta)], [0, 1, 0], [-math.sin(theta), 0, math.cos(theta)]])
    rx = np.array([[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]])
    np.testing.assert_allclose(rz @ ry @ rx, rotation_matrix(phi, theta, psi), atol=1e-12)
    np.testing.assert_allclose(quat_to_euler(*q), eta, atol=1e-12)


@pytest.mark.parametrize("eta", ANGLES[20:35])
def test_w_maps_euler_rates_to_body_rates(eta):
    """ω (body) from the numerical derivative of R(η(t)) equals W(η)·η̇, and euler_rates inverts it."""
    eta = np.array(eta)
    deta = RNG.normal(0, 1.0, 3)
    h = 1e-6
    r0 = rotation_matrix(*(eta - h * deta))
    r1 = rotation_matrix(*(eta + h * deta))
    rdot = (r1 - r0) / (2 * h)
    skew = rotation_matrix(*eta).T @ rdot  # [ω]x in the body frame
    omega = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
    np.testing.assert_allclose(w_matrix(eta[0], eta[1]) @ deta, omega, atol=1e-8)
    np.testing.assert_allclose(euler_rates(eta[0], eta[1], *omega), deta, atol=1e-7)


def test_read_state_from_mujoco(one_world):
    m = one_world.model
    d = mujoco.MjData(m)
    hover_state(one_world, d, [(1.0, 2.0, 1.5)])
    eta = (0.1, -0.2, 0.7)
    d.qpos[3:7] = euler_to_quat(*eta)
    d.qvel[:] = [0.3, -0.4, 0.5, 0.2, -0.1, 0.05]
    s = read_state(d.qpos, d.qvel, 0, 0)
    np.testing.assert_allclose(s.pos, [1.0, 2.0, 1.5])
    np.testing.assert_allclose(s.vel, [0.3, -0.4, 0.5])
    np.testing.assert_allclose(s.euler, eta, atol=1e-12)
    np.testing.assert_allclose(w_matrix(*eta[:2]) @ s.euler_rates, [0.2, -0.1, 0.05], atol=1e-12)
    assert not s.pos.flags.writeable  # controllers cannot alter the recorded state


def test_angular_acceleration_command_is_realised_by_mujoco(one_world):
    """τ = I·τ̃ + ω×(I·ω) applied as body torque gives ω̇ = τ̃ in MuJoCo, at any attitude and rate."""
    m = one_world.model
    d = mujoco.MjData(m)
    p = one_world.vehicles[0]
    for _ in range(10):
        hover_state(one_world, d, [(0.0, 0.0, 1.0)])
        d.qpos[3:7] = euler_to_quat(*RNG.uniform(-0.5, 0.5, 3))
        w = RNG.normal(0, 2.0, 3)
        d.qvel[3:6] = w
        d.ctrl[:] = 0
        acc = RNG.normal(0, 5.0, 3)
        tau = body_torques(p.inertia_kgm2, *w, *acc)
        d.qfrc_applied[:] = 0
        d.qfrc_applied[3:6] = tau  # free-joint rotational dofs are body-frame torques
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.qacc[3:6], acc, atol=1e-9)
