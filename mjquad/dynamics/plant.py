"""The plant interface (docs/models.md#plant-interface): MuJoCo state → controller state, and τ̃ → body torques.

Conventions (docs/conventions.md): world frame z up; body frame x forward, y left, z up; Euler angles
Z-Y-X, R = Rz(ψ)·Ry(θ)·Rx(φ), η = (φ, θ, ψ); MuJoCo quaternion (qw, qx, qy, qz), w first;
the free joint's angular velocity ω is in the **body** frame, and ω = W(η)·η̇ with

    W(η) = [[1,      0,       −sin θ       ],
            [0,  cos φ,   sin φ·cos θ      ],
            [0, −sin φ,   cos φ·cos θ      ]]

Controllers command angular accelerations τ̃ = (τ̃φ, τ̃θ, τ̃ψ) [rad/s²] about body x, y, z; the
plant turns them into body torques τ = I·τ̃ + ω × (I·ω) [N m]. The functions used on
every physics step work on plain floats.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = [
    "VehicleState",
    "quat_to_euler",
    "euler_to_quat",
    "euler_rates",
    "w_matrix",
    "rotation_matrix",
    "STATE_ROW_SIZE",
    "read_state_into",
    "read_state",
    "quat_to_matrix",
    "body_torques",
    "noisy_state",
]


@dataclasses.dataclass(frozen=True)
class VehicleState:
    """What a controller sees of one vehicle at one instant.

    Attributes (all float64 numpy arrays of shape (3,), or a (4,) quaternion):
        pos: ξ = (x, y, z) [m], world frame.
        vel: ξ̇ [m/s], world frame.
        euler: η = (φ, θ, ψ) [rad], Z-Y-X.
        euler_rates: η̇ [rad/s].
        omega: ω [rad/s], body frame.
        quat: (qw, qx, qy, qz), MuJoCo's convention.
    """

    pos: np.ndarray
    vel: np.ndarray
    euler: np.ndarray
    euler_rates: np.ndarray
    omega: np.ndarray
    quat: np.ndarray

    @property
    def yaw(self) -> float:
        return float(self.euler[2])


def quat_to_euler(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """Unit quaternion (w first) → Z-Y-X Euler angles (φ, θ, ψ) [rad]."""
    phi = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    s = 2.0 * (qw * qy - qz * qx)
    theta = math.asin(1.0 if s > 1.0 else (-1.0 if s < -1.0 else s))
    psi = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return phi, theta, psi


def euler_to_quat(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """Z-Y-X Euler angles [rad] → unit quaternion (qw, qx, qy, qz)."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def euler_rates(phi: float, theta: float, p: float, q: float, r: float) -> tuple[float, float, float]:
    """Body angular velocity ω = (p, q, r) → η̇ = W(η)⁻¹ ω (singular at θ = ±90°)."""
    sphi, cphi = math.sin(phi), math.cos(phi)
    w = sphi * q + cphi * r  # ψ̇·cos θ, used twice
    return p + w * math.tan(theta), cphi * q - sphi * r, w / math.cos(theta)


def w_matrix(phi: float, theta: float) -> np.ndarray:
    """W(η) with ω = W(η)·η̇ for the Z-Y-X convention, η̇ ordered (φ̇, θ̇, ψ̇)."""
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    return np.array([[1.0, 0.0, -sth], [0.0, cphi, sphi * cth], [0.0, -sphi, cphi * cth]])


def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """R = Rz(ψ)·Ry(θ)·Rx(φ), body → world."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf],
        ]
    )


#: Layout of one recorded state row: pos 0:3, vel 3:6, euler 6:9, euler_rates 9:12,
#: omega 12:15, quat 15:19.
STATE_ROW_SIZE = 19


def read_state_into(ql: list, vl: list, qpos_adr: int, qvel_adr: int, row: np.ndarray,
                    com: tuple[float, float, float] | None = None) -> VehicleState:
    """Fill ``row`` (STATE_ROW_SIZE,) from qpos/qvel lists and return a state viewing it.

    The position and velocity are those of the vehicle's centre of mass: the free body's origin
    and velocity, plus R·c and R·(ω × c) when the COM sits at ``com`` = c (body frame) off the
    origin (None: at the origin, nothing to add).

    The returned arrays are read-only views of ``row`` (the simulation log), so a controller
    cannot alter what was recorded.
    """
    a, b = qpos_adr, qvel_adr
    qw, qx, qy, qz = ql[a + 3], ql[a + 4], ql[a + 5], ql[a + 6]
    p, q, r = vl[b + 3], vl[b + 4], vl[b + 5]
    phi, theta, psi = quat_to_euler(qw, qx, qy, qz)
    dphi, dtheta, dpsi = euler_rates(phi, theta, p, q, r)
    x, y, z, vx, vy, vz = ql[a], ql[a + 1], ql[a + 2], vl[b], vl[b + 1], vl[b + 2]
    if com is not None:
        cx, cy, cz = com
        R = quat_to_matrix(qw, qx, qy, qz)
        wx, wy, wz = q * cz - r * cy, r * cx - p * cz, p * cy - q * cx  # ω × c, body frame
        x += R[0][0] * cx + R[0][1] * cy + R[0][2] * cz
        y += R[1][0] * cx + R[1][1] * cy + R[1][2] * cz
        z += R[2][0] * cx + R[2][1] * cy + R[2][2] * cz
        vx += R[0][0] * wx + R[0][1] * wy + R[0][2] * wz
        vy += R[1][0] * wx + R[1][1] * wy + R[1][2] * wz
        vz += R[2][0] * wx + R[2][1] * wy + R[2][2] * wz
    row[:] = (x, y, z, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi, p, q, r, qw, qx, qy, qz)
    v = row.view()
    v.flags.writeable = False
    return VehicleState(v[0:3], v[3:6], v[6:9], v[9:12], v[12:15], v[15:19])


def read_state(qpos: np.ndarray, qvel: np.ndarray, qpos_adr: int, qvel_adr: int) -> VehicleState:
    """One vehicle's :class:`VehicleState` from MuJoCo's qpos/qvel (free joint)."""
    return read_state_into(qpos.tolist(), qvel.tolist(), qpos_adr, qvel_adr, np.empty(STATE_ROW_SIZE))


def quat_to_matrix(qw: float, qx: float, qy: float, qz: float) -> tuple[tuple[float, float, float], ...]:
    """Rotation matrix (body → world) of a unit quaternion (w first), as nested tuples."""
    return (
        (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
        (2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)),
        (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)),
    )


def body_torques(
    inertia: tuple[float, ...],
    p: float,
    q: float,
    r: float,
    acc_phi: float,
    acc_theta: float,
    acc_psi: float,
) -> tuple[float, float, float]:
    """τ = I·τ̃ + ω × (I·ω) [N m] about body (x, y, z) through the centre of mass.

    ``inertia`` is the diagonal (Ixx, Iyy, Izz) [kg m²] of a diagonal tensor, or the full tensor
    (9 numbers, row-major) when it has products of inertia.

    Returns (τφ, τθ, τψ) = torques about body x, y, z.
    """
    if len(inertia) == 9:
        i = inertia
        hx = i[0] * p + i[1] * q + i[2] * r  # I·ω
        hy = i[3] * p + i[4] * q + i[5] * r
        hz = i[6] * p + i[7] * q + i[8] * r
        return (
            i[0] * acc_phi + i[1] * acc_theta + i[2] * acc_psi + (q * hz - r * hy),
            i[3] * acc_phi + i[4] * acc_theta + i[5] * acc_psi + (r * hx - p * hz),
            i[6] * acc_phi + i[7] * acc_theta + i[8] * acc_psi + (p * hy - q * hx),
        )
    ix, iy, iz = inertia
    return (
        ix * acc_phi + (iz - iy) * q * r,
        iy * acc_theta + (ix - iz) * r * p,
        iz * acc_psi + (iy - ix) * p * q,
    )


def noisy_state(s: VehicleState, noise: np.ndarray) -> VehicleState:
    """``s`` with additive noise (12,) on (pos, vel, euler, euler_rates); ω and the quaternion
    are recomputed from the noisy angles and rates so the state stays self-consistent.
    """
    pos = s.pos + noise[0:3]
    vel = s.vel + noise[3:6]
    eta = s.euler + noise[6:9]
    rates = s.euler_rates + noise[9:12]
    omega = w_matrix(float(eta[0]), float(eta[1])) @ rates
    quat = np.array(euler_to_quat(float(eta[0]), float(eta[1]), float(eta[2])))
    return VehicleState(pos, vel, eta, rates, omega, quat)
