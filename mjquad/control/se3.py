"""``se3``: geometric tracking control on SE(3) (docs/controllers.md#se3-geometric-tracking-se3).

The law of [Lee, Leok & McClamroch 2010](references.md) with the trajectory's acceleration, jerk
and snap fed forward, and the desired attitude and its rates built from the thrust vector as
[Mellinger & Kumar 2011](references.md) do. It is the large-angle baseline the peers ship
(RotorPy's ``SE3Control``, crazyflow's Mellinger), in mjquad's frames (docs/conventions.md):
world z up, body FLU, R body → world.

**Position loop** (control rate). With e_x = ξ − r, e_v = ξ̇ − ṙ (world frame) and the reference
acceleration r̈ (zero for waypoints, :attr:`~mjquad.reference.base.Reference.feed_forward`):

    a_fb = −k_x·σ_E(e_x) − k_v·e_v            (horizontal part norm-clipped to A, vertical to A_z)
    F    = m·(a_fb + r̈ + g·e3)                 the desired thrust vector [N], world frame

then saturated (below): F_z within [u_min, u_max], the horizontal part within
F_z·tan(tilt_max) and within √(u_max² − F_z²): the horizontal demand is clipped first, the
altitude keeps priority. σ_E clips the position error (the horizontal part's norm, and the
vertical part) to E = v_c·k_v/k_x: far from a waypoint the P-term then balances the D-term at the
velocity error v_c (``cruise_speed_mps``), so a 4 m waypoint step flies at v_c on every vehicle
(its gains decide only how it arrives), and the sum's bound A = g·tan(``feedback_tilt_deg``) keeps
its acceleration, and the tilt it asks, at most atan(A/g) = 20°.

**Desired attitude** (Mellinger–Kumar): z_B = F/|F|, x_B = y_C × z_B/|y_C × z_B| with
y_C = (−sin ψ_d, cos ψ_d, 0), y_B = z_B × x_B, R_d = [x_B y_B z_B]. Its body rates Ω_d from the
reference jerk ȷ, h_ω = m/|F|·(ȷ − (z_B·ȷ) z_B), ω_x = −h_ω·y_B, ω_y = h_ω·x_B, and ω_z = ẋ_B·y_B
exactly for this construction (with ψ̇_d); Ω̇_d from the snap s the same way (one derivative
more; :func:`desired_frame`). ȷ and s are central differences of r̈ over ± one control period
(as ``pd`` takes its jerk), ψ̇_d and ψ̈_d of ψ_d; the feedback terms' own derivatives are not fed.

**Attitude loop.** With e_R = ½(R_dᵀR − RᵀR_d)^∨, e_Ω = Ω − RᵀR_d Ω_d,

    τ̃ = −K_R e_R − K_Ω e_Ω − (Ω̂ RᵀR_d Ω_d − RᵀR_d Ω̇_d),     u = F·R e3

Lee's moment is M = J·τ̃ + Ω × JΩ; the plant interface adds Ω × JΩ itself (τ = I·τ̃ + ω × Iω,
:func:`mjquad.dynamics.plant.body_torques`), so the command is the angular acceleration above and
the gyroscopic term is not added twice. K_R = diag(ω_R², ω_R², ω_ψ²), K_Ω = diag(2ζ_Rω_R, 2ζ_Rω_R,
2ζ_Rω_ψ): per axis, about the reference, a second-order loop of natural frequency ω [rad/s] and
damping ratio ζ. The diagonal gains keep the almost-global property of regulation: with
V = ½ΩᵀK_R⁻¹Ω + ½tr(I − R_dᵀR), V̇ = −ΩᵀK_R⁻¹K_Ω Ω ≤ 0 (Ψ̇ = e_R·Ω), so every attitude but the
measure-zero set of 180° errors converges (tests/test_se3.py integrates a 170° error). τ̃ is then
clipped to the vehicle's authority (the roll/pitch pair as a vector, keeping its direction, as
the mixer would; yaw by itself): what the rotors can give at hover.

**Gains, derived from the vehicle at reset** (so every built-in vehicle and a user's MJCF fly
without retuning; the numbers for the built-in ones are in docs/controllers.md):

- attitude: ω_R = √(f·α / sin(step)), α the roll/pitch authority [rad/s²]
  (:func:`mjquad.dynamics.envelope.angular_authority`): an attitude step of ``att_step_deg``
  from rest asks K_R·|e_R| = K_R sin(step) = f·α at its start, a fraction f (``att_authority_fraction``)
  of what the rotors give; the D-term opposes the P-term during the step, so that is its peak
  demand. 20° and 0.7 keep the steps of the tracking flights linear and leave 30 % for the yaw and
  the thrust changes. Yaw the same with its own authority, ``yaw_step_deg`` and at most ω_R. Both
  at most 1/:data:`SAMPLING_SEPARATION` of the attitude loop's sampling frequency.
- position: ω_p = ω_R/``separation``: the attitude loop, closed, lags its command by about
  2ζ_R/ω_R; seen from the position loop at ω_p this is a phase lag of 2ζ_R ω_p/ω_R rad, 0.4 rad
  (23°) at a separation of 4 — enough to keep the cascade's damping close to ζ_p (the fitted
  step response in tests/test_se3.py) while the position loop stays as fast as the attitude
  loop lets it. k_x = ω_p², k_v = 2ζ_p ω_p on all three axes (per kg: the law is in m/s²).
- tilt limit: cos(tilt_max) = m g/(margin·u_max): at tilt_max holding the altitude takes
  ``thrust_margin`` of the rotors' largest total thrust, so the rest (20 % by default) is left for
  the torques and for the altitude loop; capped by ``tilt_cap_deg`` (60°: beyond it, holding
  altitude takes twice the weight and d(cos)/dθ = sin θ ≥ 0.87 turns each degree of attitude
  error into 1.5 % of the weight lost vertically). ``angle_limit_deg`` is that limit.

**Rates.** By default the whole law runs at the control rate and is held (zero-order hold);
``attitude_at_physics_rate = true`` runs the attitude loop at every physics step (``inner``), with
R_d and Ω_d propagated between control ticks (R_d ← R_d·exp(Ω̂_d h), Ω_d ← Ω_d + Ω̇_d h) and the
thrust projected on the current body z at each step. Measured, it does not help: on heavy-x's
5 m/s circle both track to 5 mm rms, the fitted step responses agree to 1 %, the square's
flights agree to 1 mm, and the physics-rate loop halves the real-time factor (docs/controllers.md).
The reason is the cap above: ω_R ≤ 2π/(10 T) keeps the hold's delay T/2 at most 18° of phase at
ω_R, and the fed-forward Ω_d, Ω̇_d make the attitude loop track rather than lag.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mjquad.control import register
from mjquad.control.base import Command, Controller, ControllerContext
from mjquad.control.params import check_knobs, knob
from mjquad.dynamics.envelope import angular_authority
from mjquad.dynamics.plant import VehicleState, quat_to_matrix
from mjquad.reference.base import Reference

__all__ = [
    "SAMPLING_SEPARATION",
    "MIN_THRUST_FRACTION",
    "VERTICAL_FEEDBACK_G",
    "SE3Params",
    "Gains",
    "derive_gains",
    "tilt_limit_rad",
    "saturate_thrust",
    "desired_frame",
    "attitude_law",
    "lyapunov",
    "GeometricSE3",
]

#: The attitude loop's natural frequency is at most the sampling frequency 2π/T_att [rad/s] over
#: this [-]: at ω T = 2π/10 the zero-order hold's half-period delay is a phase lag of 18° at ω,
#: the most a loop designed as continuous takes without losing its damping.
SAMPLING_SEPARATION = 10.0
#: Smallest total thrust commanded, as a fraction of the weight [-]: the rotors' thrusts are ≥ 0,
#: so a vehicle at zero thrust has no torque left; 10 % keeps them turning (and the attitude
#: loop working) while the vehicle falls at 0.9 g, e.g. upside down in a recovery.
MIN_THRUST_FRACTION = 0.1
#: Bound of the vertical feedback acceleration, in g [-]: half of g down keeps half the weight
#: on the rotors (their torque authority stays), and up it needs a thrust-to-weight of
#: 1.5/margin, which the built-in vehicles (≥ 1.94) have; a larger altitude error climbs or
#: sinks at the speed A_z/k_v instead of asking the whole thrust range.
VERTICAL_FEEDBACK_G = 0.5

#: Below this rotation [rad] exp(ŵh) is the identity to double precision (1 − cos θ ≈ θ²/2 < 1e-24).
_SMALL_ANGLE_RAD = 1e-12
_IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
_new_tuple = tuple.__new__  # Command(*fields) without the NamedTuple's Python-level __new__


@dataclasses.dataclass(frozen=True)
class SE3Params:
    """The user-facing parameters of ``se3``: shapes of the loops, the gains follow from the vehicle.

    The natural frequencies default to None: derived at reset (module docstring); a value
    overrides the derivation.
    """

    att_step_deg: float = knob(20.0, "deg", "(0, 90]", doc="attitude step whose first demand is att_authority_fraction of the authority (sets ω_R)")
    att_authority_fraction: float = knob(0.7, "-", "(0, 1]", doc="fraction f of the roll/pitch authority that step may ask")
    yaw_step_deg: float = knob(30.0, "deg", "(0, 90]", doc="yaw step whose first demand is that fraction of the yaw authority (sets ω_ψ)")
    zeta_att: float = knob(0.8, "-", "(0, 5]", doc="damping ratio ζ_R of the attitude loops")
    omega_att_radps: float | None = knob(None, "rad/s", "(0, inf)", doc="ω_R of roll/pitch (none: derived from the authority)")
    omega_yaw_radps: float | None = knob(None, "rad/s", "(0, inf)", doc="ω_ψ of yaw (none: derived from the yaw authority)")
    separation: float = knob(4.0, "-", "[1, inf)", doc="ω_R/ω_p: time-scale separation of the position loop")
    zeta_pos: float = knob(0.7, "-", "(0, 5]", doc="damping ratio ζ_p of the position loop")
    omega_pos_radps: float | None = knob(None, "rad/s", "(0, inf)", doc="ω_p of the position loop (none: ω_R/separation)")
    cruise_speed_mps: float = knob(1.0, "m/s", "(0, inf)", doc="speed v_c between far waypoints: the position error is clipped to v_c·k_v/k_x")
    feedback_tilt_deg: float = knob(20.0, "deg", "(0, 80]", doc="bound of the horizontal feedback acceleration, as the tilt g·tan of it")
    thrust_margin: float = knob(0.8, "-", "(0, 1]", doc="fraction of the largest thrust that holds altitude at the tilt limit")
    tilt_cap_deg: float = knob(60.0, "deg", "(0, 89]", doc="cap on the tilt limit that the thrust-to-weight ratio gives")
    attitude_at_physics_rate: bool = knob(False, "-", None, doc="attitude loop at every physics step (false: the law at the control rate, held)")
    jerk_feed_forward: bool = knob(True, "-", None, doc="feed the reference's jerk and snap to Ω_d, Ω̇_d (false: acceleration only)")

    def __post_init__(self) -> None:
        check_knobs(self, "se3")


@dataclasses.dataclass(frozen=True)
class Gains:
    """The gains flown on one vehicle (:func:`derive_gains`).

    Attributes:
        omega_att_radps, omega_yaw_radps, omega_pos_radps: ω_R, ω_ψ, ω_p [rad/s].
        zeta_att, zeta_pos: ζ_R, ζ_p [-].
        tilt_max_rad: the tilt limit [rad].
        acc_fb_max_mps2: A, bound of the horizontal feedback acceleration [m/s²].
        acc_fb_z_max_mps2: A_z, bound of the vertical one [m/s²].
        thrust_min_n, thrust_max_n: the total thrust's range [N].
        authority_radps2: (roll, pitch, yaw) authority at hover [rad/s²].
    """

    omega_att_radps: float
    omega_yaw_radps: float
    omega_pos_radps: float
    zeta_att: float
    zeta_pos: float
    tilt_max_rad: float
    acc_fb_max_mps2: float
    acc_fb_z_max_mps2: float
    thrust_min_n: float
    thrust_max_n: float
    authority_radps2: tuple[float, float, float]

    @property
    def k_r(self) -> tuple[float, float, float]:
        """K_R diagonal [1/s²]."""
        return (self.omega_att_radps**2, self.omega_att_radps**2, self.omega_yaw_radps**2)

    @property
    def k_omega(self) -> tuple[float, float, float]:
        """K_Ω diagonal [1/s]."""
        z = 2.0 * self.zeta_att
        return (z * self.omega_att_radps, z * self.omega_att_radps, z * self.omega_yaw_radps)

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["authority_radps2"] = list(self.authority_radps2)
        d["tilt_max_deg"] = math.degrees(self.tilt_max_rad)
        return d


def tilt_limit_rad(*, thrust_to_weight: float, margin: float, cap_deg: float) -> float:
    """tilt_max with cos(tilt_max) = 1/(margin·T/W) [rad], at most ``cap_deg``; 0 when margin·T/W ≤ 1."""
    r = margin * thrust_to_weight
    t = math.acos(1.0 / r) if r > 1.0 else 0.0
    return min(t, math.radians(cap_deg))


def derive_gains(p: SE3Params, vp, attitude_dt_s: float) -> Gains:
    """The gains of ``p`` on vehicle ``vp`` (:class:`~mjquad.model.vehicle.VehicleParams`) with the
    attitude loop sampled every ``attitude_dt_s`` [s] (module docstring).
    """
    a = angular_authority(vp)
    alpha = min(a["roll"], a["pitch"])
    w_cap = 2.0 * math.pi / attitude_dt_s / SAMPLING_SEPARATION
    w_r = p.omega_att_radps or min(math.sqrt(p.att_authority_fraction * alpha / math.sin(math.radians(p.att_step_deg))), w_cap)
    w_y = p.omega_yaw_radps or min(math.sqrt(p.att_authority_fraction * a["yaw"] / math.sin(math.radians(p.yaw_step_deg))), w_r)
    w_p = p.omega_pos_radps or w_r / p.separation
    g = vp.gravity_mps2
    u_max = vp.thrust_to_weight * vp.hover_thrust_n
    return Gains(
        omega_att_radps=w_r, omega_yaw_radps=w_y, omega_pos_radps=w_p, zeta_att=p.zeta_att, zeta_pos=p.zeta_pos,
        tilt_max_rad=tilt_limit_rad(thrust_to_weight=vp.thrust_to_weight, margin=p.thrust_margin, cap_deg=p.tilt_cap_deg),
        acc_fb_max_mps2=g * math.tan(math.radians(p.feedback_tilt_deg)), acc_fb_z_max_mps2=VERTICAL_FEEDBACK_G * g,
        thrust_min_n=MIN_THRUST_FRACTION * vp.hover_thrust_n, thrust_max_n=u_max,
        authority_radps2=(a["roll"], a["pitch"], a["yaw"]),
    )


def saturate_thrust(f, g: Gains) -> tuple[tuple[float, float, float], bool]:
    """The desired thrust vector F [N] (world) within the vehicle: F_z in [u_min, u_max] first,
    then the horizontal part within F_z·tan(tilt_max) and √(u_max² − F_z²). (F, whether clipped).
    """
    fz = min(max(float(f[2]), g.thrust_min_n), g.thrust_max_n)
    h = math.hypot(float(f[0]), float(f[1]))
    h_max = min(fz * math.tan(g.tilt_max_rad), math.sqrt(max(g.thrust_max_n**2 - fz * fz, 0.0)))
    clipped = fz != float(f[2]) or h > h_max
    s = h_max / h if h > h_max else 1.0
    return (float(f[0]) * s, float(f[1]) * s, fz), clipped


def desired_frame(f, *, mass_kg: float, psi: float, dpsi: float = 0.0, ddpsi: float = 0.0,
                  jerk=None, snap=None) -> tuple[tuple[tuple[float, float, float], ...], tuple[float, float, float],
                                                 tuple[float, float, float]]:
    """(R_d as rows, Ω_d [rad/s], Ω̇_d [rad/s²], both in the desired body frame) of the thrust
    vector F [N] (world), the yaw ψ_d [rad] and its rates [rad/s, rad/s²], and the jerk [m/s³]
    and snap [m/s⁴] of the commanded acceleration (None: zero), Mellinger & Kumar's construction
    (module docstring). Plain floats (a tick's budget is microseconds).

    With u = |F| (F's derivatives taken as m ȷ, m s): ż_B = ω_y x_B − ω_x y_B gives ω_x, ω_y from
    m ȷ = u̇ z_B + u ż_B; ω_z = ẋ_B·y_B with x_B = n/|n|, n = y_C × z_B; one derivative more of
    each gives Ω̇_d.
    """
    fx, fy, fz = float(f[0]), float(f[1]), float(f[2])
    u = math.sqrt(fx * fx + fy * fy + fz * fz)
    z = (fx / u, fy / u, fz / u)
    cy, sy = math.cos(psi), math.sin(psi)
    xc, yc = (cy, sy, 0.0), (-sy, cy, 0.0)
    n = _cross(yc, z)
    nn = math.sqrt(_dot(n, n))
    x = (n[0] / nn, n[1] / nn, n[2] / nn)
    y = _cross(z, x)
    rd = ((x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2]))
    mj = (0.0, 0.0, 0.0) if jerk is None else (mass_kg * float(jerk[0]), mass_kg * float(jerk[1]), mass_kg * float(jerk[2]))
    ms = (0.0, 0.0, 0.0) if snap is None else (mass_kg * float(snap[0]), mass_kg * float(snap[1]), mass_kg * float(snap[2]))
    wx, wy = -_dot(mj, y) / u, _dot(mj, x) / u
    z_dot = _lin(wy, x, -wx, y)
    yc_dot = (-dpsi * xc[0], -dpsi * xc[1], 0.0)
    n_dot = _add(_cross(yc_dot, z), _cross(yc, z_dot))
    wz = _dot(n_dot, y) / nn
    u_dot = _dot(mj, z)
    ax = -(_dot(ms, y) + 2.0 * u_dot * wx) / u + wy * wz
    ay = (_dot(ms, x) - 2.0 * u_dot * wy) / u - wx * wz
    # z̈_B = R_d(Ω̇ × e3 + Ω × (Ω × e3)), ÿ_C = −ψ̈ x_C − ψ̇² y_C, ẏ_B = −ω_z x_B + ω_x z_B
    c3 = -(wx * wx + wy * wy)
    z_ddot = (
        (ay + wx * wz) * x[0] + (-ax + wy * wz) * y[0] + c3 * z[0],
        (ay + wx * wz) * x[1] + (-ax + wy * wz) * y[1] + c3 * z[1],
        (ay + wx * wz) * x[2] + (-ax + wy * wz) * y[2] + c3 * z[2],
    )
    yc_ddot = _lin(-ddpsi, xc, -dpsi * dpsi, yc)
    cz, cd = _cross(yc_dot, z_dot), _cross(yc, z_ddot)
    n_ddot = _add(_cross(yc_ddot, z), (2.0 * cz[0] + cd[0], 2.0 * cz[1] + cd[1], 2.0 * cz[2] + cd[2]))
    y_dot = _lin(-wz, x, wx, z)
    az = (_dot(n_ddot, y) + _dot(n_dot, y_dot)) / nn - _dot(n_dot, y) * _dot(x, n_dot) / (nn * nn)
    return rd, (wx, wy, wz), (ax, ay, az)


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _add(a, b) -> tuple[float, float, float]:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _lin(p: float, a, q: float, b) -> tuple[float, float, float]:
    """p·a + q·b."""
    return (p * a[0] + q * b[0], p * a[1] + q * b[1], p * a[2] + q * b[2])


def attitude_law(r, omega, rd, omega_d, domega_d, k_r, k_omega) -> tuple[float, float, float]:
    """Lee's attitude law as angular accelerations τ̃ [rad/s²] about body x, y, z (no clipping).

    ``r``, ``rd``: rotation matrices (body → world) as 3 rows of 3 floats; ``omega`` [rad/s] body
    rates; ``omega_d`` [rad/s], ``domega_d`` [rad/s²] in the desired frame; ``k_r``, ``k_omega``
    the diagonals of K_R [1/s²], K_Ω [1/s]. Plain floats: this runs at every physics step.
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
    (d00, d01, d02), (d10, d11, d12), (d20, d21, d22) = rd
    # M = R_dᵀ R (M_ij = Σ_k Rd_ki R_kj)
    m00 = d00 * r00 + d10 * r10 + d20 * r20
    m01 = d00 * r01 + d10 * r11 + d20 * r21
    m02 = d00 * r02 + d10 * r12 + d20 * r22
    m10 = d01 * r00 + d11 * r10 + d21 * r20
    m11 = d01 * r01 + d11 * r11 + d21 * r21
    m12 = d01 * r02 + d11 * r12 + d21 * r22
    m20 = d02 * r00 + d12 * r10 + d22 * r20
    m21 = d02 * r01 + d12 * r11 + d22 * r21
    m22 = d02 * r02 + d12 * r12 + d22 * r22
    ex, ey, ez = 0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)  # e_R = ½(M − Mᵀ)^∨
    wdx, wdy, wdz = omega_d
    adx, ady, adz = domega_d
    # RᵀR_d Ω_d = Mᵀ Ω_d, and Mᵀ Ω̇_d
    vx = m00 * wdx + m10 * wdy + m20 * wdz
    vy = m01 * wdx + m11 * wdy + m21 * wdz
    vz = m02 * wdx + m12 * wdy + m22 * wdz
    bx = m00 * adx + m10 * ady + m20 * adz
    by = m01 * adx + m11 * ady + m21 * adz
    bz = m02 * adx + m12 * ady + m22 * adz
    p, q, rr = omega
    kx, ky, kz = k_r
    cx, cy, cz = k_omega
    return (
        -kx * ex - cx * (p - vx) - (q * vz - rr * vy) + bx,
        -ky * ey - cy * (q - vy) - (rr * vx - p * vz) + by,
        -kz * ez - cz * (rr - vz) - (p * vy - q * vx) + bz,
    )


def lyapunov(r: np.ndarray, omega: np.ndarray, rd: np.ndarray, *, k_r) -> float:
    """V = ½ΩᵀK_R⁻¹Ω + ½tr(I − R_dᵀR) of the regulation problem (Ω_d = 0), non-increasing
    under :func:`attitude_law` (module docstring).
    """
    w = np.asarray(omega, dtype=float)
    return 0.5 * float(w @ (w / np.asarray(k_r, dtype=float))) + 0.5 * float(3.0 - np.trace(rd.T @ r))


def _exp_so3(w, h: float) -> tuple[tuple[float, ...], ...]:
    """exp(ŵ h) (Rodrigues) of the rate w [rad/s] over h [s], as rows of floats."""
    th = math.sqrt(_dot(w, w)) * h
    if th < _SMALL_ANGLE_RAD:
        return _IDENTITY
    kx, ky, kz = w[0] * h / th, w[1] * h / th, w[2] * h / th
    s, c = math.sin(th), 1.0 - math.cos(th)
    return (
        (1.0 - c * (ky * ky + kz * kz), -s * kz + c * kx * ky, s * ky + c * kx * kz),
        (s * kz + c * kx * ky, 1.0 - c * (kx * kx + kz * kz), -s * kx + c * ky * kz),
        (-s * ky + c * kx * kz, s * kx + c * ky * kz, 1.0 - c * (kx * kx + ky * ky)),
    )


def _mul(a, b) -> tuple[tuple[float, float, float], ...]:
    """a·b for 3 × 3 matrices as rows of floats."""
    (a0, a1, a2), (a3, a4, a5), (a6, a7, a8) = a
    (b0, b1, b2), (b3, b4, b5), (b6, b7, b8) = b
    return (
        (a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8),
        (a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8),
        (a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8),
    )


@register("se3")
class GeometricSE3(Controller):
    """Geometric tracking control on SE(3) (see the module docstring).

    Args:
        params: :class:`SE3Params` (None: the defaults).

    I/O: ``compute`` takes the measured :class:`~mjquad.dynamics.plant.VehicleState` (position,
    velocity world [m, m/s]; quaternion w first; body rates [rad/s]) and the reference; it returns
    None (attitude at the physics rate, ``inner``) or the held Command (u [N], τ̃ [rad/s²]).
    """

    Params = SE3Params
    uses_blas = False  # 3-vectors and scalar arithmetic

    def __init__(self, params: SE3Params | None = None):
        self.params = params or SE3Params()
        self.inner_loop = bool(self.params.attitude_at_physics_rate)

    def reset(self, ctx: ControllerContext) -> None:
        vp = ctx.params
        self.mass_kg, self.g_mps2 = vp.mass_kg, vp.gravity_mps2
        self.dt_s, self.physics_dt_s = ctx.control_dt_s, ctx.physics_dt_s
        self.gains = derive_gains(self.params, vp, ctx.physics_dt_s if self.inner_loop else ctx.control_dt_s)
        g = self.gains
        self._kx, self._kv = g.omega_pos_radps**2, 2.0 * g.zeta_pos * g.omega_pos_radps
        # σ_E: the P-term k_x·E equals the D-term at the cruise speed, k_v·v_c: far from a waypoint
        # the vehicle flies at v_c whatever its gains (at most, with the bound A on the sum)
        self._e_max_m = self._e_max_z_m = self.params.cruise_speed_mps * self._kv / self._kx
        self._k_r, self._k_w = g.k_r, g.k_omega
        self._a_rp, self._a_yaw = min(g.authority_radps2[:2]), g.authority_radps2[2]
        self._f = (0.0, 0.0, vp.hover_thrust_n)
        self._u_last = vp.hover_thrust_n  # the last thrust commanded [N]
        self._rd = _IDENTITY
        self._wd, self._dwd = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        self._step = self._rd
        self.ticks = self.thrust_clipped_ticks = self.feedback_clipped_ticks = 0
        self.torque_clipped_steps = self.steps = 0
        self.max_tilt_cmd_rad = 0.0

    # -------------------------------------------------------------------------- control tick

    def compute(self, t: float, state: VehicleState, ref: Reference) -> Command | None:
        h, m, grav = self.dt_s, self.mass_kg, self.g_mps2
        psi_d = ref.yaw(t)
        jerk = snap = None
        dpsi = ddpsi = 0.0
        if ref.feed_forward:
            p, v, a = ref.sample((t - h, t, t + h))
            r_pos, r_vel, r_acc = p[1].tolist(), v[1].tolist(), a[1].tolist()
            if self.params.jerk_feed_forward:
                am, a0, ap = a.tolist()
                jerk = [(ap[i] - am[i]) / (2.0 * h) for i in range(3)]
                snap = [(ap[i] - 2.0 * a0[i] + am[i]) / (h * h) for i in range(3)]
                ym, yp = ref.yaw(t - h), ref.yaw(t + h)
                dpsi = _wrap(yp - ym) / (2.0 * h)
                ddpsi = (_wrap(yp - psi_d) - _wrap(psi_d - ym)) / (h * h)
        else:
            r_pos, r_vel, r_acc = ref.position(t).tolist(), ref.velocity(t).tolist(), [0.0, 0.0, 0.0]
        pos, vel = state.pos.tolist(), state.vel.tolist()
        e_v = [vel[i] - r_vel[i] for i in range(3)]
        a_fb, fb_clipped = self._feedback([pos[i] - r_pos[i] for i in range(3)], e_v)
        f = (m * (a_fb[0] + r_acc[0]), m * (a_fb[1] + r_acc[1]), m * (a_fb[2] + r_acc[2] + grav))
        f, clipped = saturate_thrust(f, self.gains)
        self.thrust_clipped_ticks += clipped
        q = state.quat.tolist()
        rq = quat_to_matrix(q[0], q[1], q[2], q[3])
        if not (clipped or fb_clipped):
            # Lee's Ω_c is the derivative of the whole command: the feedback's own jerk
            # −k_x ė_x − k_v ė_v, with ė_v = ξ̈ − r̈ and ξ̈ = u R e3/m − g e3 (the last thrust, the
            # measured attitude); a clipped command is held at its bound, its derivative left out
            k, kx, kv = self._u_last / m, self._kx, self._kv
            acc = (k * rq[0][2], k * rq[1][2], k * rq[2][2] - grav)
            j_fb = [-kx * e_v[i] - kv * (acc[i] - r_acc[i]) for i in range(3)]
            jerk = j_fb if jerk is None else [jerk[i] + j_fb[i] for i in range(3)]
        tilt = math.atan2(math.hypot(f[0], f[1]), f[2])
        if tilt > self.max_tilt_cmd_rad:
            self.max_tilt_cmd_rad = tilt
        self._f, self._rd, self._wd, self._dwd = f, *desired_frame(
            f, mass_kg=m, psi=psi_d, dpsi=dpsi, ddpsi=ddpsi, jerk=jerk, snap=snap)
        self.ticks += 1
        if self.inner_loop:
            self._step = _exp_so3(self._wd, self.physics_dt_s)
            return None
        return self._attitude(rq, tuple(state.omega.tolist()))

    def _feedback(self, e_x, e_v) -> tuple[tuple[float, float, float], bool]:
        """(a_fb [m/s²], whether clipped) of the position error e_x [m] and velocity error
        e_v [m/s]: the clipped PD of the position loop (module docstring).
        """
        kx, kv = self._kx, self._kv
        ex, ey, ez = e_x
        n = math.hypot(ex, ey)
        clipped = False
        if n > self._e_max_m:
            ex, ey, clipped = ex * self._e_max_m / n, ey * self._e_max_m / n, True
        ez = min(max(ez, -self._e_max_z_m), self._e_max_z_m)
        ax, ay, az = -kx * ex - kv * e_v[0], -kx * ey - kv * e_v[1], -kx * ez - kv * e_v[2]
        na, a_max, az_max = math.hypot(ax, ay), self.gains.acc_fb_max_mps2, self.gains.acc_fb_z_max_mps2
        if na > a_max:
            ax, ay, clipped = ax * a_max / na, ay * a_max / na, True
        if abs(az) > az_max:
            az, clipped = math.copysign(az_max, az), True
        self.feedback_clipped_ticks += clipped
        return (ax, ay, az), clipped

    # -------------------------------------------------------------------------- attitude loop

    def _attitude(self, r, omega) -> Command:
        """The attitude law on rotation ``r`` (rows) and body rates ``omega``, clipped to the
        authority, and the thrust F·R e3 within its range.
        """
        tx, ty, tz = attitude_law(r, omega, self._rd, self._wd, self._dwd, self._k_r, self._k_w)
        self.steps += 1
        n = math.hypot(tx, ty)
        if n > self._a_rp:
            tx, ty = tx * self._a_rp / n, ty * self._a_rp / n
            self.torque_clipped_steps += 1
        if tz > self._a_yaw or tz < -self._a_yaw:
            tz = math.copysign(self._a_yaw, tz)
        fx, fy, fz = self._f
        u = fx * r[0][2] + fy * r[1][2] + fz * r[2][2]
        g = self.gains
        u = g.thrust_min_n if u < g.thrust_min_n else (g.thrust_max_n if u > g.thrust_max_n else u)
        self._u_last = u
        return _new_tuple(Command, (u, tx, ty, tz))

    def inner(self, phi: float, theta: float, psi: float, dphi: float, dtheta: float, dpsi: float) -> Command:
        cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
        r = (
            (cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
            (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
            (-st, ct * sf, ct * cf),
        )
        omega = (dphi - st * dpsi, cf * dtheta + sf * ct * dpsi, -sf * dtheta + cf * ct * dpsi)  # W(η)·η̇
        out = self._attitude(r, omega)
        # propagate the desired attitude to the next physics step: R_d ← R_d exp(Ω̂_d h), Ω_d ← Ω_d + Ω̇_d h
        self._rd = _mul(self._rd, self._step)
        h = self.physics_dt_s
        (wx, wy, wz), (ax, ay, az) = self._wd, self._dwd
        self._wd = (wx + ax * h, wy + ay * h, wz + az * h)
        return out

    # -------------------------------------------------------------------------- reporting

    def stats(self) -> dict:
        g = getattr(self, "gains", None)
        return {
            "gains": None if g is None else g.as_dict(),
            "attitude_at_physics_rate": self.inner_loop,
            "control_ticks": getattr(self, "ticks", 0),
            "attitude_steps": getattr(self, "steps", 0),
            "thrust_clipped_ticks": getattr(self, "thrust_clipped_ticks", 0),
            "feedback_clipped_ticks": getattr(self, "feedback_clipped_ticks", 0),
            "torque_clipped_steps": getattr(self, "torque_clipped_steps", 0),
            "max_commanded_tilt_deg": math.degrees(getattr(self, "max_tilt_cmd_rad", 0.0)),
        }

    @property
    def angle_limit_deg(self) -> float | None:
        """The tilt limit [deg] flown (after :meth:`reset`), or the requested cap before."""
        g = getattr(self, "gains", None)
        return math.degrees(g.tilt_max_rad) if g is not None else self.params.tilt_cap_deg

    @property
    def tilt_limit_deg(self) -> float | None:
        """The bound is on the tilt itself (the thrust direction's angle to the vertical), not per axis."""
        return self.angle_limit_deg

    def tilt_limits(self) -> tuple[tuple[str, float], ...]:
        return (("its tilt limit", float(self.angle_limit_deg)),)


def _wrap(a: float) -> float:
    """Angle wrapped to [−π, π) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
