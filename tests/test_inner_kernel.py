"""The fused physics-rate path (mjquad/simulation/inner.py) is the composed one to the bit.

The composed path (quat_to_euler → euler_rates → the controller's ``inner`` → body_torques →
mixer) is the definition; the kernel restates it for speed. Equality is exact, not within a
tolerance: the kernel promises the same floating-point operations in the same order, so any
difference is a defect. The states are drawn over the whole attitude range, with rates up to
20 rad/s so that every bound (D-terms, P-terms, the mixer's) is hit in both directions, yaw errors
that wrap, and the asin clamp at the gimbal pole.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mjquad import control
from mjquad.control.base import AttitudeHold
from mjquad.control.pd import PDGains, attitude_terms
from mjquad.dynamics.mixer import make_mixer
from mjquad.dynamics.plant import body_torques, euler_rates, quat_to_euler
from mjquad.flight import runner
from mjquad.model.world import build_world
from mjquad.scenario.vehicles import resolve_path
from mjquad.simulation.inner import attitude_hold_kernel
from mjquad.simulation.prepare import prepare
from tests.conftest import logs_equal, short_scenario

#: Largest body rate drawn [rad/s]: k_d·ω then exceeds every D-term bound of the default gains.
MAX_RATE_RADPS = 20.0
#: A full inertia tensor [kg m²] (symmetric, positive definite, with products of inertia), for the
#: 9-number form of body_torques.
FULL_INERTIA_KGM2 = (0.0045, 0.0002, -0.0001, 0.0002, 0.0047, 0.00015, -0.0001, 0.00015, 0.008)


def _composed(gains, hold: AttitudeHold, inertia, mix, quat, omega):
    phi, theta, psi = quat_to_euler(*quat)
    dphi, dtheta, dpsi = euler_rates(phi, theta, *omega)
    a_phi, a_theta, a_psi = attitude_terms(gains, phi, theta, psi, dphi, dtheta, dpsi, hold.phi_d, hold.theta_d, hold.psi_d)
    if hold.bias_phi is not None:
        a_phi += hold.bias_phi
    if hold.bias_theta is not None:
        a_theta += hold.bias_theta
    u = hold.lift_n / (math.cos(phi) * math.cos(theta))
    return mix(u, *body_torques(inertia, *omega, a_phi, a_theta, a_psi))


def _draws(rng, n):
    for j in range(n):
        q = rng.normal(size=4)
        if j % 50 == 0:  # at the pole: 2(qw qy − qz qx) = ±1 up to rounding, where asin's argument is clamped
            s = rng.choice([-1.0, 1.0])
            q = np.array([1.0, 0.0, s, 0.0]) + 1e-9 * rng.normal(size=4)
        q /= np.linalg.norm(q)
        omega = rng.uniform(-MAX_RATE_RADPS, MAX_RATE_RADPS, 3) * rng.choice([0.01, 0.1, 1.0])
        yield tuple(q.tolist()), tuple(omega.tolist())


@pytest.mark.parametrize("vehicle", ["ardrone", "heavy-x"])  # the "+" closed-form mixer and the general one
@pytest.mark.parametrize("full_inertia", [False, True])
def test_kernel_equals_the_composed_path_bit_for_bit(vehicle, full_inertia):
    w = build_world(["uav1"], [(0.0, 0.0, 1.0)], vehicle_files=[resolve_path(vehicle)])
    params = w.vehicles[0]
    mix = make_mixer(params).mix
    inertia = FULL_INERTIA_KGM2 if full_inertia else params.inertia_for_plant
    gains = PDGains()
    kernel = attitude_hold_kernel(gains, inertia, mix)
    rng = np.random.default_rng(7)
    hover = params.hover_thrust_n
    branches = set()
    for quat, omega in _draws(rng, 3000):
        biased = rng.random() < 0.5
        hold = AttitudeHold(gains, *rng.uniform(-0.4, 0.4, 2).tolist(), float(rng.uniform(-2 * math.pi, 2 * math.pi)),
                            float(hover * rng.uniform(0.2, 1.8)),
                            float(rng.normal(0, 5)) if biased else None, float(rng.normal(0, 5)) if biased else None)
        ql = [0.0, 0.0, 1.0, *quat]  # a free joint: position, then the quaternion (w first)
        vl = [0.0, 0.0, 0.0, *omega]
        got = kernel(ql, vl, 3, 3, hold)
        want = _composed(gains, hold, inertia, mix, quat, omega)
        assert got == want and all(math.copysign(1, a) == math.copysign(1, b) for a, b in zip(got[:-1], want[:-1])), (quat, omega, hold)
        branches.add(got[-1])
    assert branches == {True, False}  # the draws reached the mixer's saturation and its exact solution


def _hop(ctrl, fused: bool, monkeypatch, **kw):
    s = dataclasses.replace(short_scenario(2.0), vehicles=(dataclasses.replace(short_scenario().vehicles[0], waypoints=((1.5, 0.5, 1.4),)),))
    prep = prepare(s, ctrl)
    if kw:
        prep.controllers = [control.make(ctrl, **kw)]
    if not fused:  # the composed path: the controller's inner at every physics step
        monkeypatch.setattr(type(prep.controllers[0]), "attitude_hold", lambda self: None)
    log, _ = runner.simulate(prep, progress=False)
    monkeypatch.undo()
    return log


@pytest.mark.parametrize("ctrl, kw", [("mpc", {}), ("pd", {"attitude_at_physics_rate": True})])
def test_flight_on_the_fused_path_is_the_composed_flight(ctrl, kw, monkeypatch):
    fused = _hop(ctrl, True, monkeypatch, **kw)
    composed = _hop(ctrl, False, monkeypatch, **kw)
    assert np.ptp(fused.qpos[:, 0]) > 0.5  # the hop flew (more than a third of its 1.5 m in 2 s): the comparison covers a manoeuvre
    assert logs_equal(fused, composed)


def test_a_subclass_with_its_own_inner_loop_is_not_fused():
    mpc_cls = type(control.make("mpc"))

    class Own(mpc_cls):
        def inner(self, phi, theta, psi, dphi, dtheta, dpsi):
            return super().inner(phi, theta, psi, dphi, dtheta, dpsi)

    c = Own()
    c.phi_d = c.theta_d = c.psi_d = 0.0  # attitude_hold returns None before reading any state
    assert c.attitude_hold() is None


def test_an_instance_with_its_inner_replaced_is_not_fused():
    c = control.make("pd", attitude_at_physics_rate=True)
    c.inner = lambda *a: None
    assert c.attitude_hold() is None
