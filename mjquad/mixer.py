"""The mixer (SPEC §2): (u, τψ, τθ, τφ) ↔ rotor thrusts (f1, f2, f3, f4).

Rotors in the "+" layout of SPEC §2: M1 at (0, −l), M2 at (−l, 0), M3 at (0, +l), M4 at (+l, 0)
in body x-y; M1 and M3 react −c·f about body z, M2 and M4 +c·f. Then

    u  = f1 + f2 + f3 + f4          [N]
    τψ = c·(−f1 + f2 − f3 + f4)     [N m]  yaw, about body z
    τθ = l·(f2 − f4)                [N m]  pitch, about body y
    τφ = l·(f3 − f1)                [N m]  roll, about body x

Saturation. Each f_i must lie in [0, f_max]. A command that can be met is met exactly. When
it cannot, the mixer keeps, in this order: the total thrust u (clamped to [0, 4 f_max]); then
the roll/pitch torque vector (scaled down as a whole, so its direction is kept, and only as far
as no yaw torque at all would make it feasible); then the yaw torque (clamped to the interval
that is left). It reports every saturation; nothing is hidden. The per-step path uses plain
floats.
"""

from __future__ import annotations

import numpy as np

from mjquad.model.world import VehicleParams


class Mixer:
    """Allocation for one vehicle.

    Args:
        params: the vehicle's parameters (arm l [m], yaw coefficient c [m], f_max [N]).
    """

    def __init__(self, params: VehicleParams):
        self.arm_m = params.arm_m
        self.c_m = params.yaw_coeff_m
        self.f_max_n = params.f_max_n
        l, c = self.arm_m, self.c_m
        #: Allocation matrix M: (u, τψ, τθ, τφ) = M @ f.
        self.matrix = np.array(
            [
                [1.0, 1.0, 1.0, 1.0],
                [-c, c, -c, c],
                [0.0, l, 0.0, -l],
                [-l, 0.0, l, 0.0],
            ]
        )
        self._half_inv_l = 0.5 / l
        self._quarter_inv_c = 0.25 / c

    def unmix(self, f: np.ndarray) -> np.ndarray:
        """Rotor thrusts (…, 4) [N] → (u, τψ, τθ, τφ) [N, N m, N m, N m]."""
        return np.asarray(f, dtype=float) @ self.matrix.T

    def mix_unclamped(self, u: float, tau_psi: float, tau_theta: float, tau_phi: float) -> tuple[float, float, float, float]:
        """The exact inverse of :meth:`unmix`, without limits."""
        b = 0.25 * u
        a = tau_phi * self._half_inv_l
        p = tau_theta * self._half_inv_l
        y = tau_psi * self._quarter_inv_c
        return (b - y - a, b + y + p, b - y + a, b + y - p)

    def mix(self, u: float, tau_psi: float, tau_theta: float, tau_phi: float) -> tuple[float, float, float, float, bool]:
        """(u, τψ, τθ, τφ) → (f1, f2, f3, f4, saturated) with the priorities of the module doc.

        Args:
            u: total thrust [N].
            tau_psi, tau_theta, tau_phi: body torques about z, y, x [N m].

        Returns:
            The four rotor thrusts in [0, f_max] [N] and whether any limit was active.
        """
        fmax = self.f_max_n
        sat = False
        b = 0.25 * u
        if b < 0.0:
            b, sat = 0.0, True
        elif b > fmax:
            b, sat = fmax, True
        a = tau_phi * self._half_inv_l  # f3 - f1 = 2a
        p = tau_theta * self._half_inv_l  # f2 - f4 = 2p
        y = tau_psi * self._quarter_inv_c  # (f2 + f4) - (f1 + f3) = 4y
        # f1, f3 = b - y -+ a and f2, f4 = b + y +- p all lie in [0, fmax] iff
        # lo <= y <= hi with lo = max(b + |a| - fmax, |p| - b), hi = min(b - |a|, fmax - b - |p|).
        # Such a y exists iff |a| <= fmax/2, |p| <= fmax/2 and |a| + |p| <= 2 min(b, fmax - b);
        # otherwise roll/pitch are scaled down together by the largest s that makes it exist.
        aa, pp = abs(a), abs(p)
        s = 1.0
        if aa > 0.5 * fmax:
            s = 0.5 * fmax / aa
        if pp > 0.5 * fmax and 0.5 * fmax / pp < s:
            s = 0.5 * fmax / pp
        both = aa + pp
        room = 2.0 * (b if b < fmax - b else fmax - b)
        if both > room and room / both < s:
            s = room / both
        if s < 1.0:
            a *= s
            p *= s
            aa *= s
            pp *= s
            sat = True
        lo = b + aa - fmax
        t = pp - b
        if t > lo:
            lo = t
        hi = b - aa
        t = fmax - b - pp
        if t < hi:
            hi = t
        if y > hi:
            y, sat = hi, True
        elif y < lo:
            y, sat = lo, True
        f1 = b - y - a
        f2 = b + y + p
        f3 = b - y + a
        f4 = b + y - p
        # rounding can leave a thrust a few ulp outside the range: clip without flagging
        f1 = 0.0 if f1 < 0.0 else (fmax if f1 > fmax else f1)
        f2 = 0.0 if f2 < 0.0 else (fmax if f2 > fmax else f2)
        f3 = 0.0 if f3 < 0.0 else (fmax if f3 > fmax else f3)
        f4 = 0.0 if f4 < 0.0 else (fmax if f4 > fmax else f4)
        return f1, f2, f3, f4, sat
