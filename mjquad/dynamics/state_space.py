"""The state of a rigid body and its algebra (docs/models.md#nonlinear-model): the 13 numbers
(p, v, q w-first, ω) and their slices, batched quaternion operations, the 12-number tangent
(error state) with its maps ⊞, ⊟, E(x) and P(x), and the conversions to and from MuJoCo's free
joint. The model that moves such a state is :mod:`mjquad.dynamics.rigid_body`.

Tangent: δx = (δp, δv, δθ, δω), x ⊞ δx = (p + δp, v + δv, q ⊗ Exp(δθ), ω + δω), δθ a rotation
vector in the **body** frame (the frame of MuJoCo's own free-joint tangent).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "STATE_SIZE",
    "TANGENT_SIZE",
    "POS",
    "VEL",
    "QUAT",
    "OMEGA",
    "quat_multiply",
    "quat_exp",
    "quat_log",
    "quat_to_rotation",
    "quat_xi",
    "state_plus",
    "state_minus",
    "tangent_basis",
    "tangent_projection",
    "state_from_mujoco",
    "state_to_mujoco",
    "mujoco_tangent_map",
]

#: Length of the state (p, v, q, ω).
STATE_SIZE = 13
#: Length of the tangent (error) state (δp, δv, δθ, δω).
TANGENT_SIZE = 12
#: Slices of the state.
POS, VEL, QUAT, OMEGA = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13)
#: Component orders (y, z, x) and (z, x, y) of a cross product.
_ROLL1, _ROLL2 = [1, 2, 0], [2, 0, 1]
#: Below this rotation angle [rad] quat_exp/quat_log use their Taylor series (sin x / x etc.).
_SMALL_ANGLE_RAD = 1e-8


# ---------------------------------------------------------------------------- quaternions (batched)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of quaternions (w first), shapes (..., 4)."""
    a, b = np.asarray(a), np.asarray(b)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]  # (indexing is cheaper than moveaxis)
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_exp(rotvec: np.ndarray) -> np.ndarray:
    """Exp: rotation vector θ [rad] (..., 3) → unit quaternion (cos |θ|/2, sin(|θ|/2) θ/|θ|)."""
    rotvec = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(rotvec, axis=-1)
    half = 0.5 * angle
    small = angle < _SMALL_ANGLE_RAD
    scale = np.where(small, 0.5 - angle * angle / 48.0, np.sin(half) / np.where(small, 1.0, angle))
    return np.concatenate([np.cos(half)[..., None], scale[..., None] * rotvec], axis=-1)


def quat_log(q: np.ndarray) -> np.ndarray:
    """Log: unit quaternion (..., 4) → rotation vector [rad] (..., 3), angle in [0, π] (q and −q
    give the same rotation vector).
    """
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0.0, -q, q)
    vec = q[..., 1:]
    s = np.linalg.norm(vec, axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    small = s < _SMALL_ANGLE_RAD
    scale = np.where(small, 2.0 / np.maximum(q[..., 0], _SMALL_ANGLE_RAD), angle / np.where(small, 1.0, s))
    return scale[..., None] * vec


def quat_to_rotation(q: np.ndarray) -> np.ndarray:
    """Rotation matrices R (..., 3, 3), body → world, of unit quaternions (..., 4)."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


#: Ξ(q) as a gather: Ξ[r, c] = sign[r, c]·q[index[r, c]] (the rows below).
_XI_INDEX = np.array([[1, 2, 3], [0, 3, 2], [3, 0, 1], [2, 1, 0]])
_XI_SIGN = np.array([[-1.0, -1.0, -1.0], [1.0, -1.0, 1.0], [1.0, 1.0, -1.0], [-1.0, 1.0, 1.0]])


def _xi(q: np.ndarray) -> np.ndarray:
    """Ξ(q) (..., 4, 3): q ⊗ (0, v) = Ξ(q)·v; for a unit q, Ξᵀ Ξ = I and Ξᵀ q = 0. Its rows are
    (−x, −y, −z), (w, −z, y), (z, w, −x), (−y, x, w), built by one gather and one product.
    """
    return _XI_SIGN * q[..., _XI_INDEX]


def quat_xi(q: np.ndarray) -> np.ndarray:
    """Ξ(q) (..., 4, 3) with q ⊗ (0, v) = Ξ(q)·v: the quaternion's derivative along a body-frame
    rotation vector is ½ Ξ(q), and 2 Ξ(q)ᵀ maps a quaternion change back to one (unit q).
    """
    return _xi(np.asarray(q, dtype=float))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of (3, N) blocks (column-wise; cheaper than np.cross on this layout)."""
    return a[_ROLL1] * b[_ROLL2] - a[_ROLL2] * b[_ROLL1]


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]× (..., 3, 3) with [v]× a = v × a."""
    x, y, z = np.moveaxis(v, -1, 0)
    o = np.zeros_like(x)
    return np.stack([np.stack([o, -z, y], -1), np.stack([z, o, -x], -1), np.stack([-y, x, o], -1)], axis=-2)


# ---------------------------------------------------------------------------- the tangent space


def state_plus(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """x ⊞ δx (..., 13): (p + δp, v + δv, q ⊗ Exp(δθ), ω + δω), δθ in the body frame."""
    x, dx = np.asarray(x, dtype=float), np.asarray(dx, dtype=float)
    out = np.empty(np.broadcast_shapes(x.shape[:-1], dx.shape[:-1]) + (STATE_SIZE,))
    out[..., 0:6] = x[..., 0:6] + dx[..., 0:6]
    out[..., QUAT] = quat_multiply(x[..., QUAT], quat_exp(dx[..., 6:9]))
    out[..., OMEGA] = x[..., OMEGA] + dx[..., 9:12]
    return out


def state_minus(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y ⊟ x (..., 12): the δx with x ⊞ δx = y, δθ = Log(q_x⁻¹ ⊗ q_y) in x's body frame."""
    y, x = np.asarray(y, dtype=float), np.asarray(x, dtype=float)
    qx_inv = x[..., QUAT] * np.array([1.0, -1.0, -1.0, -1.0])
    return np.concatenate(
        [y[..., 0:6] - x[..., 0:6], quat_log(quat_multiply(qx_inv, y[..., QUAT])), y[..., OMEGA] - x[..., OMEGA]], axis=-1
    )


def tangent_basis(x: np.ndarray) -> np.ndarray:
    """E(x) = ∂(x ⊞ δx)/∂δx at δx = 0, (..., 13, 12): identity blocks and ½ Ξ(q) for δθ."""
    x = np.asarray(x, dtype=float)
    E = np.zeros(x.shape[:-1] + (STATE_SIZE, TANGENT_SIZE))
    idx = np.arange(3)
    E[..., idx, idx] = 1.0
    E[..., 3 + idx, 3 + idx] = 1.0
    E[..., QUAT, 6:9] = 0.5 * _xi(x[..., QUAT])
    E[..., 10 + idx, 9 + idx] = 1.0
    return E


def tangent_projection(x: np.ndarray) -> np.ndarray:
    """P(x) = ∂(y ⊟ x)/∂y at y = x, (..., 12, 13): identity blocks and 2 Ξ(q)ᵀ for δθ
    (P·E = I; a full-state Jacobian J (13 × 13) is P(y)·J·E(x) in the tangent).
    """
    x = np.asarray(x, dtype=float)
    P = np.zeros(x.shape[:-1] + (TANGENT_SIZE, STATE_SIZE))
    idx = np.arange(3)
    P[..., idx, idx] = 1.0
    P[..., 3 + idx, 3 + idx] = 1.0
    P[..., 6:9, QUAT] = 2.0 * np.swapaxes(_xi(x[..., QUAT]), -1, -2)
    P[..., 9 + idx, 10 + idx] = 1.0
    return P


# ---------------------------------------------------------------------------- MuJoCo's free joint


def state_from_mujoco(qpos: np.ndarray, qvel: np.ndarray, com_m) -> np.ndarray:
    """The state (..., 13) of a free joint's qpos (..., 7) and qvel (..., 6) (the free body's
    origin and its velocity, world frame; q; ω body), with the COM at ``com_m`` [m] (3,) in the
    free body's frame: p = p_o + R c, v = v_o + R (ω × c).
    """
    qpos, qvel = np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)
    c = np.asarray(com_m, dtype=float)
    R = quat_to_rotation(qpos[..., 3:7])
    x = np.empty(np.broadcast_shapes(qpos.shape[:-1], qvel.shape[:-1]) + (STATE_SIZE,))
    x[..., POS] = qpos[..., 0:3] + R @ c
    x[..., VEL] = qvel[..., 0:3] + (R @ np.cross(qvel[..., 3:6], c)[..., None])[..., 0]
    x[..., QUAT] = qpos[..., 3:7]
    x[..., OMEGA] = qvel[..., 3:6]
    return x


def state_to_mujoco(x: np.ndarray, com_m) -> tuple[np.ndarray, np.ndarray]:
    """(qpos (..., 7), qvel (..., 6)) of a free joint whose body has its COM at ``com_m`` [m]:
    the inverse of :func:`state_from_mujoco`.
    """
    x = np.asarray(x, dtype=float)
    c = np.asarray(com_m, dtype=float)
    R = quat_to_rotation(x[..., QUAT])
    qpos = np.concatenate([x[..., POS] - R @ c, x[..., QUAT]], axis=-1)
    qvel = np.concatenate([x[..., VEL] - (R @ np.cross(x[..., OMEGA], c)[..., None])[..., 0], x[..., OMEGA]], axis=-1)
    return qpos, qvel


def mujoco_tangent_map(x: np.ndarray, com_m) -> np.ndarray:
    """T(x) (..., 12, 12), the map from MuJoCo's free-joint tangent δx_mj to this module's δx = T·δx_mj.

    MuJoCo's tangent is δx_mj = (δp_o, δθ, δv_o, δω), in ``mjd_transitionFD``'s order: the free
    body origin's position, the rotation vector in the body frame, the origin's velocity, ω.
    At the state x:

        δp = δp_o − R [c]× δθ,   δv = δv_o − R [ω × c]× δθ − R [c]× δω,   δθ, δω unchanged.

    MuJoCo's one-step Jacobians (A_mj, B_mj) from x to x⁺ become T(x⁺) A_mj T(x)⁻¹ and T(x⁺) B_mj.
    """
    x = np.asarray(x, dtype=float)
    c = np.asarray(com_m, dtype=float)
    R = quat_to_rotation(x[..., QUAT])
    T = np.zeros(x.shape[:-1] + (TANGENT_SIZE, TANGENT_SIZE))
    eye = np.eye(3)
    T[..., 0:3, 0:3] = eye  # δp ← δp_o
    T[..., 0:3, 3:6] = -R @ _skew(c)  # δp ← δθ
    T[..., 3:6, 6:9] = eye  # δv ← δv_o
    T[..., 3:6, 3:6] = -R @ _skew(np.cross(x[..., OMEGA], c))  # δv ← δθ
    T[..., 3:6, 9:12] = -R @ _skew(c)  # δv ← δω
    T[..., 6:9, 3:6] = eye  # δθ
    T[..., 9:12, 9:12] = eye  # δω
    return T
