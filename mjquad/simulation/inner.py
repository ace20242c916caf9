"""The fused physics-rate path of an :class:`~mjquad.control.base.AttitudeHold` inner loop.

At every physics step a vehicle whose controller has an inner loop goes from MuJoCo's
quaternion and body rates to its rotor thrusts through five functions:
:func:`~mjquad.dynamics.plant.quat_to_euler`, :func:`~mjquad.dynamics.plant.euler_rates`, the
controller's ``inner`` (for the thesis' cascade :func:`~mjquad.control.pd.attitude_terms` and the
thrust u = lift/(cos φ cos θ)), :func:`~mjquad.dynamics.plant.body_torques` and the mixer. In
CPython most of the time of that path is calls, tuples and attribute reads, not arithmetic: the
formation's three vehicles spend more time there than in ``mj_step`` (BENCHMARKS.md, the loop's
profile).

:func:`attitude_hold_kernel` is that path written out as one function with the gains bound as
locals, for a controller that declares its inner loop as an ``AttitudeHold``
(``mpc``, ``obstacle-mpc``, ``pd`` with ``attitude_at_physics_rate``). It performs the same
floating-point operations in the same order as the five functions, so the flight is the same to
the bit; ``tests/test_inner_kernel.py`` checks that against the composed functions over random
states, every saturation branch included, and the thesis' flights keep their logs. The composed
functions stay the definition (and the path of every other inner loop); change both together.
"""

from __future__ import annotations

import math
from typing import Callable

from mjquad.control.base import AttitudeHold

__all__ = ["attitude_hold_kernel"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi


def attitude_hold_kernel(gains, inertia: tuple[float, ...], mix: Callable) -> Callable:
    """The fused path for one vehicle: ``kernel(ql, vl, q0, w0, hold)`` → the mixer's output
    (f1, …, fm, saturated) for the quaternion at ``ql[q0:q0 + 4]`` (w first), the body rates at
    ``vl[w0:w0 + 3]`` [rad/s] and the :class:`AttitudeHold` ``hold`` (whose ``gains`` must be
    ``gains``).

    Args:
        gains: the hold's attitude gains (read once, here).
        inertia: what :func:`~mjquad.dynamics.plant.body_torques` takes: the diagonal (3) or
            the full tensor (9) [kg m²].
        mix: the vehicle's mixer, (u, τφ, τθ, τψ) → (f1, …, fm, saturated).
    """
    kd, bd, kp, bp = gains.kd_att, gains.b_d_att, gains.kp_att, gains.b_p_att
    kdy, bdy, kpy, bpy = gains.kd_yaw, gains.b_d_yaw, gains.kp_yaw, gains.b_p_yaw
    atan2, asin, sin, cos, tan = math.atan2, math.asin, math.sin, math.cos, math.tan
    full = len(inertia) == 9
    if full:
        i0, i1, i2, i3, i4, i5, i6, i7, i8 = inertia
    else:
        ix, iy, iz = inertia
        izy, ixz, iyx = iz - iy, ix - iz, iy - ix

    def kernel(ql: list, vl: list, q0: int, w0: int, hold: AttitudeHold) -> tuple:
        _, phi_d, theta_d, psi_d, lift, b_phi, b_theta = hold
        # quat_to_euler
        qw, qx, qy, qz = ql[q0], ql[q0 + 1], ql[q0 + 2], ql[q0 + 3]
        phi = atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
        s = 2.0 * (qw * qy - qz * qx)
        theta = asin(1.0 if s > 1.0 else (-1.0 if s < -1.0 else s))
        psi = atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        # euler_rates
        p, q, r = vl[w0], vl[w0 + 1], vl[w0 + 2]
        sphi, cphi = sin(phi), cos(phi)
        w = sphi * q + cphi * r
        dphi, dtheta, dpsi = p + w * tan(theta), cphi * q - sphi * r, w / cos(theta)
        # attitude_terms: −σ(k_d η̇) − σ(k_p (η − η_d)) per axis, the yaw error wrapped
        x = kd * dphi
        a = bd if x > bd else (-bd if x < -bd else x)
        x = kp * (phi - phi_d)
        b = bp if x > bp else (-bp if x < -bp else x)
        acc_phi = -a - b
        x = kd * dtheta
        a = bd if x > bd else (-bd if x < -bd else x)
        x = kp * (theta - theta_d)
        b = bp if x > bp else (-bp if x < -bp else x)
        acc_theta = -a - b
        x = kdy * dpsi
        a = bdy if x > bdy else (-bdy if x < -bdy else x)
        x = kpy * ((psi - psi_d + _PI) % _TWO_PI - _PI)
        b = bpy if x > bpy else (-bpy if x < -bpy else x)
        acc_psi = -a - b
        if b_phi is not None:
            acc_phi += b_phi
        if b_theta is not None:
            acc_theta += b_theta
        u = lift / (cos(phi) * cos(theta))
        # body_torques: τ = I·τ̃ + ω × (I·ω)
        if full:
            hx = i0 * p + i1 * q + i2 * r
            hy = i3 * p + i4 * q + i5 * r
            hz = i6 * p + i7 * q + i8 * r
            return mix(u, i0 * acc_phi + i1 * acc_theta + i2 * acc_psi + (q * hz - r * hy),
                       i3 * acc_phi + i4 * acc_theta + i5 * acc_psi + (r * hx - p * hz),
                       i6 * acc_phi + i7 * acc_theta + i8 * acc_psi + (p * hy - q * hx))
        return mix(u, ix * acc_phi + izy * q * r, iy * acc_theta + ixz * r * p, iz * acc_psi + iyx * p * q)

    return kernel
