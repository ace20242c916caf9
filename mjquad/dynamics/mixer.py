"""The mixer (docs/mixer.md): (u, τφ, τθ, τψ) ↔ rotor thrusts (f1, f2, f3, f4).

The wrench is in :class:`~mjquad.control.base.Command`'s order: the thrust, then the torques
about body x, y, z (roll, pitch, yaw), in every argument, return value and allocation matrix.

Rotors in the "+" layout (docs/conventions.md): M1 at (0, −l), M2 at (−l, 0), M3 at (0, +l), M4 at (+l, 0)
in body x-y; M1 and M3 react −c·f about body z, M2 and M4 +c·f. Then

    u  = f1 + f2 + f3 + f4          [N]
    τφ = l·(f3 − f1)                [N m]  roll, about body x
    τθ = l·(f2 − f4)                [N m]  pitch, about body y
    τψ = c·(−f1 + f2 − f3 + f4)     [N m]  yaw, about body z

Saturation. Each f_i must lie in [0, f_max]. A command that can be met is met exactly. When
it cannot, the mixer keeps, in this order: the total thrust u (clamped to [0, 4 f_max]); then
the roll/pitch torque vector (scaled down as a whole, so its direction is kept, and only as far
as no yaw torque at all would make it feasible); then the yaw torque (clamped to the interval
that is left). It reports every saturation; nothing is hidden. The per-step path uses plain
floats.

Any other vehicle (an X layout, a wrench-actuated one, any allocation matrix A read from the
model, see :mod:`mjquad.model.vehicle`) gets a :class:`GeneralMixer` with the same semantics:
exact when the command is feasible; otherwise the thrust first, then the roll/pitch torque
direction, then yaw. :func:`make_mixer` picks the closed form above when the allocation is the
"+" layout's, so those flights are unchanged bit for bit.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from mjquad.model.vehicle import THESIS_ROWS, VehicleParams, max_collective_thrust

__all__ = [
    "THESIS_ROWS",
    "Mixer",
    "make_mixer",
    "GeneralMixer",
]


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
        #: Allocation matrix M: (u, τφ, τθ, τψ) = M @ f.
        self.matrix = np.array(
            [
                [1.0, 1.0, 1.0, 1.0],
                [-l, 0.0, l, 0.0],
                [0.0, l, 0.0, -l],
                [-c, c, -c, c],
            ]
        )
        self._half_inv_l = 0.5 / l
        self._quarter_inv_c = 0.25 / c

    def unmix(self, f: np.ndarray) -> np.ndarray:
        """Rotor thrusts (…, 4) [N] → (u, τφ, τθ, τψ) [N, N m, N m, N m]."""
        return np.asarray(f, dtype=float) @ self.matrix.T

    def mix_unclamped(self, u: float, tau_phi: float, tau_theta: float, tau_psi: float) -> tuple[float, float, float, float]:
        """The exact inverse of :meth:`unmix`, without limits."""
        b = 0.25 * u
        a = tau_phi * self._half_inv_l
        p = tau_theta * self._half_inv_l
        y = tau_psi * self._quarter_inv_c
        return (b - y - a, b + y + p, b - y + a, b + y - p)

    def mix(self, u: float, tau_phi: float, tau_theta: float, tau_psi: float) -> tuple[float, float, float, float, bool]:
        """(u, τφ, τθ, τψ) → (f1, f2, f3, f4, saturated) with the priorities of the module doc.

        Args:
            u: total thrust [N].
            tau_phi: body torque about x (roll) [N m].
            tau_theta: body torque about y (pitch) [N m].
            tau_psi: body torque about z (yaw) [N m].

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


@functools.lru_cache(maxsize=64)
def make_mixer(params: VehicleParams) -> "Mixer | GeneralMixer":
    """The mixer for a vehicle: the "+" closed form (:class:`Mixer`) when the vehicle's
    allocation is exactly that layout's (rotor order, signs, equal arms, limits [0, f_max]),
    else the :class:`GeneralMixer` of its allocation matrix. Mixers hold no state, so one per
    vehicle is shared (cached: the general one solves two small LPs when it is made).
    """
    if params.allocation is None:
        return Mixer(params)
    if (params.layout == "+" and len(params.allocation[0]) == 4
            and all(lo == 0.0 and hi == params.f_max_n for lo, hi in params.ctrl_range)):
        closed = Mixer(params)
        if np.array_equal(np.array(params.allocation), closed.matrix):
            return closed
    return GeneralMixer(np.array(params.allocation), np.array(params.ctrl_range))


class GeneralMixer:
    """Allocation for any vehicle with m ≥ 4 actuators: w = A @ f, lo ≤ f ≤ hi.

    w = (u, τφ, τθ, τψ) [N, N m, N m, N m]; A (4 × m, rank 4) from the model (rows in that order). The exact solution
    is the minimum-norm one, A⁺w (for m = 4 the only one); for m > 4, when it leaves the limits,
    the null space of A is used: a small linear program (scipy's HiGHS) finds the distribution
    within the limits closest to A⁺w in the 1-norm, still exact. Priorities when w is not
    feasible at all (the same as :class:`Mixer`):

    1. u is clamped to [u_min, u_max], the total thrusts reachable with zero torque;
    2. the roll/pitch torque vector is scaled by the largest s in [0, 1] for which some yaw torque
       makes the command feasible (direction kept);
    3. the yaw torque is clamped to the interval that is then left.

    With f = f_u + s f_rp + y f_y (f_u = A⁺(u, 0, 0, 0), f_rp = A⁺(0, τφ, τθ, 0),
    f_y = A⁺(0, 0, 0, 1)), each actuator's range bounds y between two lines in s, so step 2 is the
    smallest crossing of those lines, exactly, and step 3 a clamp. For m > 4 steps 2 and 3 stay in
    this minimum-norm family (conservative: the null space could sometimes give a little more).
    """

    def __init__(self, allocation: np.ndarray, ctrl_range: np.ndarray):
        A = np.asarray(allocation, dtype=float)
        if A.ndim != 2 or A.shape[0] != 4 or A.shape[1] < 4 or np.linalg.matrix_rank(A) < 4:
            raise ValueError(f"GeneralMixer needs a 4 x m allocation of rank 4 (m >= 4), got shape {A.shape}")
        self.m = A.shape[1]
        #: Allocation matrix A: (u, τφ, τθ, τψ) = A @ f.
        self.matrix = A
        At = A[list(THESIS_ROWS)]  # the rows in the order the arithmetic below is written in
        self._thesis_matrix = At
        inv_t = np.linalg.inv(At) if self.m == 4 else np.linalg.pinv(At)
        #: A⁺ (m × 4): its columns for (u, τφ, τθ, τψ).
        self.inv = inv_t[:, list(THESIS_ROWS)]
        self.lo = np.asarray(ctrl_range, dtype=float)[:, 0].copy()
        self.hi = np.asarray(ctrl_range, dtype=float)[:, 1].copy()

        rng = np.stack([self.lo, self.hi], axis=1)
        self.u_max = max_collective_thrust(A, rng)
        self.u_min = -max_collective_thrust(-A, rng)
        self._inv = inv_t.tolist()
        self._lo = self.lo.tolist()
        self._hi = self.hi.tolist()
        self._f_u = inv_t[:, 0].tolist()
        self._f_y = inv_t[:, 1].tolist()
        self.f_max_n = float(self.hi.max())

    def unmix(self, f: np.ndarray) -> np.ndarray:
        """Actuator controls (…, m) → (u, τφ, τθ, τψ)."""
        return np.asarray(f, dtype=float) @ self.matrix.T

    def mix_unclamped(self, u: float, tau_phi: float, tau_theta: float, tau_psi: float) -> tuple[float, ...]:
        """The minimum-norm exact inverse of :meth:`unmix` (A⁺w), without limits."""
        w = (u, tau_psi, tau_theta, tau_phi)  # the thesis' order of the rows of self._inv
        return tuple(r[0] * w[0] + r[1] * w[1] + r[2] * w[2] + r[3] * w[3] for r in self._inv)

    def _null_space_fit(self, w: tuple[float, ...], f0: tuple[float, ...]) -> list[float] | None:
        """m > 4: the f within the limits with A f = w closest to f0 in the 1-norm, or None
        (w in the thesis' order (u, τψ, τθ, τφ), as the rows of the LP).
        """
        from scipy.optimize import linprog

        m = self.m
        # variables f (m) and t (m) with t >= |f - f0|: minimise sum t
        c = np.concatenate([np.zeros(m), np.ones(m)])
        eye = np.eye(m)
        A_ub = np.block([[eye, -eye], [-eye, -eye]])
        b_ub = np.concatenate([np.array(f0), -np.array(f0)])
        A_eq = np.hstack([self._thesis_matrix, np.zeros((4, m))])
        bounds = [(lo, hi) for lo, hi in zip(self._lo, self._hi)] + [(0, None)] * m
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=np.array(w), bounds=bounds, method="highs")
        if res.status != 0:
            return None
        return [min(max(x, lo), hi) for x, lo, hi in zip(res.x[:m].tolist(), self._lo, self._hi)]

    def mix(self, u: float, tau_phi: float, tau_theta: float, tau_psi: float) -> tuple:
        """(u, τφ, τθ, τψ) → (f1, …, fm, saturated), see the class docstring."""
        lo, hi, inv, m = self._lo, self._hi, self._inv, self.m  # inv: columns (u, τψ, τθ, τφ)
        f = self.mix_unclamped(u, tau_phi, tau_theta, tau_psi)
        if all(lo[i] <= f[i] <= hi[i] for i in range(m)):
            return (*f, False)
        if m > 4:
            g = self._null_space_fit((u, tau_psi, tau_theta, tau_phi), f)
            if g is not None:
                return (*g, False)
        uc = min(max(u, self.u_min), self.u_max)
        fu = [c * uc for c in self._f_u]
        frp = [inv[i][2] * tau_theta + inv[i][3] * tau_phi for i in range(m)]
        fy = self._f_y
        # y bounds per actuator: lo_i <= fu_i + s frp_i + y fy_i <= hi_i
        lows, highs, s_max = [], [], 1.0
        for i in range(m):
            a_lo, a_hi = lo[i] - fu[i], hi[i] - fu[i]
            if fy[i] == 0.0:  # a constraint on s alone: a_lo <= s frp_i <= a_hi (holds at s = 0)
                if frp[i] > 0.0:
                    s_max = min(s_max, a_hi / frp[i])
                elif frp[i] < 0.0:
                    s_max = min(s_max, a_lo / frp[i])
                continue
            k = fy[i]
            lines = ((a_lo / k, -frp[i] / k), (a_hi / k, -frp[i] / k))  # (value at s = 0, slope)
            lo_line, hi_line = (lines[0], lines[1]) if k > 0 else (lines[1], lines[0])
            lows.append(lo_line)
            highs.append(hi_line)
        for l0, l1 in lows:  # need l0 + l1 s <= h0 + h1 s for every pair
            for h0, h1 in highs:
                gap0, slope = h0 - l0, h1 - l1  # gap(s) = gap0 + slope s >= 0, gap0 >= 0
                if slope < 0.0:
                    s_max = min(s_max, gap0 / -slope)
        s_max = max(0.0, s_max)
        y_lo = max((l0 + l1 * s_max for l0, l1 in lows), default=-math.inf)
        y_hi = min((h0 + h1 * s_max for h0, h1 in highs), default=math.inf)
        y = min(max(tau_psi, y_lo), y_hi) if y_lo <= y_hi else 0.5 * (y_lo + y_hi)
        out = [min(max(fu[i] + s_max * frp[i] + y * fy[i], lo[i]), hi[i]) for i in range(m)]  # clip rounding
        return (*out, True)
