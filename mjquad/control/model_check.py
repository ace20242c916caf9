"""The controllers' model of a vehicle checked against MuJoCo's own linearisation.

The MPCs predict with the hover model of :func:`mjquad.control.linear_model.hover_model` (mass,
gravity and the inner loop's angular accelerations τ̃), and the plant turns τ̃ into actuator
controls through the full inertia tensor and the vehicle's mixer. Both rest on what
:mod:`mjquad.model.vehicle` read from the compiled model. :func:`hover_model_error` closes the
loop: it linearises one MuJoCo step of the composed scene at hover (``mujoco.mjd_transitionFD``,
centred differences) and compares it with the hover model stepped the way MuJoCo steps
(semi-implicit Euler), through the mixer's and the plant's exact linear maps at hover.

MuJoCo's tangent state is the free body's origin; the model's is the centre of mass. With the
COM at c in the body frame, at hover δp_com = δp − [c]×δr and δv_com = δv − [c]×δω, a fixed
change of coordinates applied to MuJoCo's Jacobians first.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjquad.control.linear_model import hover_model
from mjquad.dynamics.hover import hover_state
from mjquad.dynamics.mixer import make_mixer
from mjquad.dynamics.plant import body_torques

__all__ = [
    "FD_EPS",
    "MAX_ERROR",
    "hover_model_error",
]

#: Finite-difference step of mjd_transitionFD [state units] (centred differences).
FD_EPS = 1e-6
#: Largest entry-wise difference accepted between the hover model and MuJoCo's Jacobians. Centred
#: differences at ε = 1e-6 have a truncation error O(ε²) and a rounding error of about
#: ε_mach·|x|/ε ≈ 2e-10 per entry (|x| ≈ 1 m of altitude), and the inputs are scaled by the
#: mixer's inverse (up to 1/(arm·f) ~ 1e2–1e4 for the micro vehicle): 1e-6 keeps a margin of
#: 10–100 over both while a wrong mass, inertia, sign or lever arm gives errors of order 1e-3 or more.
MAX_ERROR = 1e-6


def _cross(c: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])


def hover_model_error(world, index: int) -> float:
    """Largest |difference| between MuJoCo's one-step Jacobians of vehicle ``index`` at hover
    (the others hovering too) and the controllers' hover model stepped by semi-implicit Euler,
    both in (δf, τ̃φ, τ̃θ, τ̃ψ) inputs and centre-of-mass coordinates. See the module docstring.
    """
    m = world.model
    p, h = world.vehicles[index], world.handles[index]
    d = mujoco.MjData(m)
    starts = [tuple(float(x) for x in m.qpos0[hh.qpos_adr : hh.qpos_adr + 3]) for hh in world.handles]  # each frame's pos
    hover_state(world, d, starts)
    n = 2 * m.nv + m.na
    A = np.zeros((n, n))
    B = np.zeros((n, m.nu))
    mujoco.mjd_transitionFD(m, d, FD_EPS, True, A, B, None, None)
    rows = [*range(h.qvel_adr, h.qvel_adr + 6), *range(m.nv + h.qvel_adr, m.nv + h.qvel_adr + 6)]
    A_mj = A[np.ix_(rows, rows)]
    B_mj = B[np.ix_(rows, list(h.ctrl_adr))]
    # origin -> centre of mass
    T = np.eye(12)
    C = _cross(np.array(p.com_m))
    T[0:3, 3:6] = -C
    T[6:9, 9:12] = -C
    A_mj = T @ A_mj @ np.linalg.inv(T)
    B_mj = T @ B_mj
    # (δf, τ̃) -> actuator controls at hover: the plant (τ = I τ̃ at ω = 0) and the mixer's inverse
    mixer = make_mixer(p)
    base = np.array(mixer.mix_unclamped(p.hover_thrust_n, 0.0, 0.0, 0.0))
    J = np.zeros((len(h.ctrl_adr), 4))
    for k in range(4):
        v = np.zeros(4)
        v[k] = 1.0
        tphi, ttheta, tpsi = body_torques(p.inertia_for_plant, 0.0, 0.0, 0.0, v[1], v[2], v[3])
        J[:, k] = np.array(mixer.mix_unclamped(p.hover_thrust_n + v[0], tphi, ttheta, tpsi)) - base
    full = hover_model(p)
    hstep = float(m.opt.timestep)
    F, G = full.A[6:, :6], full.B[6:]
    I6 = np.eye(6)
    A_se = np.block([[I6 + hstep * hstep * F, hstep * I6], [hstep * F, I6]])
    B_se = np.vstack([hstep * hstep * G, hstep * G])
    return float(max(np.abs(A_mj - A_se).max(), np.abs(B_mj @ J - B_se).max()))
