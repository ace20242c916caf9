"""The mixer (docs/mixer.md), against its own inverse and against MuJoCo's actuators."""

import mujoco
import numpy as np
import pytest

from mjquad.dynamics.hover import hover_state
from mjquad.dynamics.mixer import Mixer


@pytest.fixture
def mixer(one_world):
    return Mixer(one_world.vehicles[0])


def test_round_trip_exact_when_unsaturated(mixer):
    rng = np.random.default_rng(1)
    fmax = mixer.f_max_n
    for _ in range(500):
        f = rng.uniform(0.05 * fmax, 0.95 * fmax, 4)
        u, tphi, tth, tpsi = mixer.unmix(f)
        *g, sat = mixer.mix(u, tphi, tth, tpsi)
        assert not sat
        np.testing.assert_allclose(g, f, rtol=0, atol=1e-12)


def test_outputs_always_in_range_and_saturation_reported(mixer):
    rng = np.random.default_rng(2)
    fmax = mixer.f_max_n
    for _ in range(2000):
        cmd = rng.normal(0, [6.0, 0.6, 0.6, 0.1])  # (u, τφ, τθ, τψ)
        *f, sat = mixer.mix(*cmd)
        f = np.array(f)
        assert np.all(f >= 0.0) and np.all(f <= fmax)
        achieved = mixer.unmix(f)
        if not sat:  # an unsaturated command is met exactly
            np.testing.assert_allclose(achieved, cmd, atol=1e-12)
        else:  # saturation is reported only when something had to give
            assert not np.allclose(achieved, cmd, atol=1e-12)


def test_priority_thrust_then_roll_pitch_then_yaw(mixer):
    fmax = mixer.f_max_n
    u = 2.0 * fmax  # half of the total range: most room for torques
    # a roll torque that fits, with a yaw torque that does not fit on top of it
    tphi = 0.8 * fmax * mixer.arm_m  # f3 - f1 = 0.8 fmax: fits (each rotor moves 0.4 fmax from 0.5 fmax)
    tpsi = 4 * mixer.c_m * fmax  # far more yaw than possible
    *f, sat = mixer.mix(u, tphi, 0.0, tpsi)
    got = mixer.unmix(np.array(f))
    assert sat
    assert got[0] == pytest.approx(u, abs=1e-12)  # thrust kept
    assert got[1] == pytest.approx(tphi, abs=1e-12)  # roll kept
    assert got[2] == pytest.approx(0.0, abs=1e-12)  # no pitch appears
    assert 0 < got[3] < tpsi  # yaw reduced, same sign


def test_roll_pitch_scaled_as_a_vector(mixer):
    fmax = mixer.f_max_n
    u = 3.0 * fmax  # room per rotor: fmax - 0.75 fmax = 0.25 fmax
    tphi, tth = 2.0 * mixer.arm_m, 1.0 * mixer.arm_m  # a = 1.0, p = 0.5 N: both beyond the room
    *f, sat = mixer.mix(u, tphi, tth, 0.0)
    got = mixer.unmix(np.array(f))
    assert sat
    assert got[0] == pytest.approx(u, abs=1e-12)
    assert got[1] / got[2] == pytest.approx(tphi / tth, rel=1e-12)  # direction kept
    assert max(f) == pytest.approx(fmax, abs=1e-12)  # the limit is used fully


def test_thrust_clamped_to_range(mixer):
    *f, sat = mixer.mix(10 * mixer.f_max_n, 0, 0, 0)
    assert sat and f == [mixer.f_max_n] * 4
    *f, sat = mixer.mix(-1.0, 0, 0, 0)
    assert sat and f == [0.0] * 4


def test_mujoco_actuators_produce_the_mixer_wrench(one_world, mixer):
    """qfrc_actuator at a level pose (body = world axes) equals the allocation matrix times f."""
    m = one_world.model
    d = mujoco.MjData(m)
    h = one_world.handles[0]
    rng = np.random.default_rng(3)
    for _ in range(20):
        hover_state(one_world, d, [(0.0, 0.0, 1.0)])
        f = rng.uniform(0, mixer.f_max_n, 4)
        d.ctrl[list(h.ctrl_adr)] = f
        mujoco.mj_forward(m, d)
        qf = d.qfrc_actuator[h.qvel_adr : h.qvel_adr + 6]  # force (world), torque (body) at the COM
        u, tphi, tth, tpsi = mixer.unmix(f)
        np.testing.assert_allclose(qf[:3], [0, 0, u], atol=1e-12)
        np.testing.assert_allclose(qf[3:], [tphi, tth, tpsi], atol=1e-12)


def test_pure_yaw_gives_no_roll_or_pitch_in_mujoco(one_world, mixer):
    """The classic sign bug: a yaw command must only yaw the vehicle."""
    m = one_world.model
    d = mujoco.MjData(m)
    hover_state(one_world, d, [(0.0, 0.0, 1.0)])
    p = one_world.vehicles[0]
    *f, sat = mixer.mix(p.hover_thrust_n, 0.0, 0.0, 0.02)
    assert not sat
    h = one_world.handles[0]
    d.ctrl[list(h.ctrl_adr)] = f
    for _ in range(250):  # 0.5 s
        mujoco.mj_step(m, d)
    w = d.qvel[h.qvel_adr + 3 : h.qvel_adr + 6]
    assert abs(w[0]) < 1e-9 and abs(w[1]) < 1e-9
    # yaw rate = tau / Izz * t, positive for a positive yaw torque
    assert w[2] == pytest.approx(0.02 / p.inertia_kgm2[2] * 0.5, rel=1e-9)


def test_equal_hover_thrusts_hold_the_vehicle_still(one_world):
    m = one_world.model
    d = mujoco.MjData(m)
    hover_state(one_world, d, [(0.5, -0.5, 1.0)])
    p = one_world.vehicles[0]
    assert 4 * d.ctrl[0] == pytest.approx(p.mass_kg * 9.81, rel=1e-15)
    q0 = d.qpos.copy()
    for _ in range(500):  # 1 s
        mujoco.mj_step(m, d)
    # exact force balance: any drift is rounding, many orders below a millimetre
    assert np.max(np.abs(d.qpos - q0)) < 1e-9
    assert np.max(np.abs(d.qvel)) < 1e-9
