"""``pd``: the thesis' saturated PD controller (thesis §3; docs/controllers.md#saturated-pd).

With σ_b(s) = min(max(s, −b), b), in the frame of docs/conventions.md:

    τ̃θ = −σ(k_dθ·θ̇) − σ(k_pθ·(θ − θ_d)) − σ(k_dx·ẋ) − σ(k_px·(x − x_d))
    τ̃φ = −σ(k_dφ·φ̇) − σ(k_pφ·(φ − φ_d)) + σ(k_dy·ẏ) + σ(k_py·(y − y_d))
    τ̃ψ = −σ(k_dψ·ψ̇) − σ(k_pψ·(ψ − ψ_d))
    u  = (m·g + u_z)/(cos φ·cos θ),   u_z = −σ(k_dz·ż) − σ(k_pz·(z − z_d))

with θ_d = φ_d = 0. Horizontal errors and velocities are taken in the yaw-aligned frame.
The position terms are computed at the control rate and held; the attitude terms run at the
physics rate (``inner``). Each σ has its own bound.

Tuning (a cascade reading of the law): the attitude terms make the angle loop a second-order
system with ω_a = √k_pθ ≈ 8 rad/s, ζ ≈ 0.7; in steady flight the position terms then set the
tilt θ ≈ −(σ_dx + σ_px)/k_pθ, so the largest tilt is (b_dx + b_px)/k_pθ = (5.6 + 5.6)/64 rad
= 10.0° (the thesis saw about ±10°), and the effective position loop ẍ = −(g/k_pθ)(k_dx ẋ +
k_px e) has ω_p = √(g·k_px/k_pθ) ≈ 1.0 rad/s, ζ ≈ 0.6, with a cruise speed b_px/k_dx ≈ 0.7 m/s
while σ_px is saturated. The altitude loop has ω_z = 2 rad/s (k_pz = m·ω_z²) on every vehicle: its gains are per kg.

Feed-forward (for a smooth trajectory, :attr:`mjquad.reference.base.Reference.feed_forward`). The
velocity terms act on ẋ − ẋ_r. The reference's acceleration r̈ enters through the same
cascade: the position model ẍ = g·θ, ÿ = −g·φ (hover, yaw-aligned frame) needs the tilt
θ_ff = r̈_x/g, φ_ff = −r̈_y/g to fly r̈ with no error; the attitude P-term −k_pθ·(θ − θ_ff) is
−k_pθ·θ + k_pθ·θ_ff, so the feed-forward adds k_pθ·r̈_x/g to τ̃θ and −k_pφ·r̈_y/g to τ̃φ
[rad/s²], i.e. it is subtracted from the held position terms:

    τ̃θ = … − σ(k_dx·(ẋ − ẋ_r)) − σ(k_px·(x − x_d)) + σ(k_pθ·r̈_x/g)
    τ̃φ = … + σ(k_dy·(ẏ − ẏ_r)) + σ(k_py·(y − y_d)) − σ(k_pφ·r̈_y/g)
    u_z = … + σ(m·r̈_z)

and, the same reading applied to the attitude D-term −k_dθ·(θ̇ − θ̇_ff) with θ̇_ff = r⃛_x/g
(the jerk; taken as the central difference of r̈ over ± one control period, exact to
T²·snap/6), + σ(k_dθ·r⃛_x/g) in τ̃θ and − σ(k_dφ·r⃛_y/g) in τ̃φ, bounded by b_dθ. The attitude
loop θ̈ = −k_dθ(θ̇ − θ̇_ff) − k_pθ(θ − θ_ff) then tracks θ_ff(t) with an error driven only by
θ̈_ff, instead of lagging it by about 2ζ/ω_a = 0.17 s: on the 1 m/s circle of radius 1 m the
tracking error after settling drops from about 0.16 m (acceleration only; the rotating tilt
lags by 0.17 rad, an acceleration error of 0.17 m/s² that the position terms must hold
against) to about 0.02 m (see docs/trajectories.md for the measurements).

The tilt feed-forward is bounded by b_pθ (the attitude P-term's own bound, 20 rad/s²): at
θ = θ_ff the P-term −σ(k_pθ θ) must cancel it, which it can up to b_pθ/k_pθ = 17.9° (r̈ ≈
3 m/s²). The vertical feed-forward has the altitude P-term's bound m·b_pz. On a steady circle
(|r̈| = v²/R) the position error then only has to correct the attitude loop's lag instead of
producing the whole centripetal tilt (e = r̈·k_pθ/(g·k_px) ≈ 1 m at 1 m/s² without it). For a
piecewise-constant reference (waypoints) or a formation's virtual point nothing is added and
the law is the thesis' bit for bit.
"""

from __future__ import annotations

import dataclasses
import math

from mjquad.control import authority, register
from mjquad.control.base import Command, Controller, ControllerContext
from mjquad.control.params import check_knobs, knob
from mjquad.dynamics.envelope import LINEAR_MODEL_TILT_DEG
from mjquad.dynamics.plant import VehicleState
from mjquad.reference.base import Reference

__all__ = [
    "PDGains",
    "sat",
    "wrap_angle",
    "attitude_terms",
    "SaturatedPD",
    "TILT_COMMAND_FRACTION",
]


@dataclasses.dataclass(frozen=True)
class PDGains:
    """Gains and saturation bounds of the saturated PD (docs/controllers.md#tuning).

    Angle gains k_p* [1/s²] and k_d* [1/s] produce angular accelerations [rad/s²]; their
    bounds b_* are in rad/s². Horizontal position gains k_px, k_py [rad/(s² m)] and velocity
    gains k_dx, k_dy [rad/(s² m/s)] also produce angular accelerations (bounds in rad/s²).
    Altitude gains are per kilogram of the vehicle, so the altitude loop is the same loop on
    every vehicle: the thrust correction is u_z = −m·(σ(k_dz ż) + σ(k_pz (z − z_d))) with k_pz
    [1/s²] = ω_z², k_dz [1/s] = 2 ζ_z ω_z and their bounds [m/s²] (the thesis' 1.68 N/m, 1.4 N s/m
    and 1.5 N on its 0.42 kg vehicle: ω_z = 2 rad/s, ζ_z = 0.83, bounds 0.36 g).
    """

    kp_att: float = knob(64.0, "1/s²", "(0, inf)", doc="k_pθ = k_pφ: tilt stiffness (ω_a = √k_pθ)")
    kd_att: float = knob(11.0, "1/s", "(0, inf)", doc="k_dθ = k_dφ: tilt damping")
    b_p_att: float = knob(20.0, "rad/s²", "(0, inf)", doc="bound of σ(k_pθ (θ − θ_d))")
    b_d_att: float = knob(20.0, "rad/s²", "(0, inf)", doc="bound of σ(k_dθ θ̇)")
    kp_yaw: float = knob(16.0, "1/s²", "(0, inf)", doc="k_pψ: yaw stiffness")
    kd_yaw: float = knob(8.0, "1/s", "(0, inf)", doc="k_dψ: yaw damping")
    b_p_yaw: float = knob(4.0, "rad/s²", "(0, inf)", doc="bound of σ(k_pψ (ψ − ψ_d))")
    b_d_yaw: float = knob(4.0, "rad/s²", "(0, inf)", doc="bound of σ(k_dψ ψ̇)")
    kp_xy: float = knob(6.5, "rad/(s² m)", "(0, inf)", doc="k_px = k_py: horizontal position gain")
    kd_xy: float = knob(8.0, "rad/(s m)", "(0, inf)", doc="k_dx = k_dy: horizontal velocity gain")
    b_p_xy: float = knob(5.6, "rad/s²", "(0, inf)", doc="bound of σ(k_px e_x)")
    b_d_xy: float = knob(5.6, "rad/s²", "(0, inf)", doc="bound of σ(k_dx ẋ)")
    kp_z: float = knob(4.0, "1/s²", "(0, inf)", doc="k_pz per kg = ω_z² (ω_z = 2 rad/s)")
    kd_z: float = knob(3.333333333333333, "1/s", "(0, inf)", doc="k_dz per kg = 2 ζ_z ω_z (seed: 1.4 N s/m over 0.42 kg)")
    b_p_z: float = knob(3.5714285714285716, "m/s²", "(0, inf)", doc="bound per kg of σ(k_pz e_z) (seed: 1.5 N, 0.42 kg)")
    b_d_z: float = knob(3.5714285714285716, "m/s²", "(0, inf)", doc="bound per kg of σ(k_dz ż)")

    def __post_init__(self) -> None:
        check_knobs(self, "pd")  # each gain and bound against its declaration: positive, finite

    @property
    def max_tilt_rad(self) -> float:
        """Largest steady tilt the position terms can command, (b_dx + b_px)/k_pθ [rad]."""
        return (self.b_d_xy + self.b_p_xy) / self.kp_att


_ZERO3 = (0.0, 0.0, 0.0)  # the reference velocity when feed-forward is off [m/s]

#: Fraction of the attitude P-term's bound b_pθ that the held tilt command (position terms and
#: feed-forward together, as a vector in the yaw-aligned frame) may use [-]. The attitude loop
#: θ̈ = −σ(k_dθ θ̇) − σ(k_pθ θ) + u has an equilibrium only while |u| < b_pθ: above it the
#: saturated P-term cannot hold the tilt and the vehicle rotates on at θ̇ ≈ (|u| − b_pθ)/k_dθ
#: until it flips (the 3 m/s circle did, before this bound). 0.9 leaves the P-term the 4.6 %
#: overshoot of its ζ = 0.7 step response and some more for the coupling of the axes at the
#: bound, so the tilt settles linearly at |u|/k_pθ ≤ 0.9·b_pθ/k_pθ = 16.1° with the default
#: gains. The thesis' waypoint flights never reach it (|u| ≤ √2·(b_dx + b_px) = 15.8 < 18 rad/s²),
#: so they are unchanged bit for bit.
TILT_COMMAND_FRACTION = 0.9


def sat(s: float, b: float) -> float:
    """σ_b(s) = min(max(s, −b), b)."""
    return b if s > b else (-b if s < -b else s)


def wrap_angle(a: float) -> float:
    """Angle wrapped to [−π, π) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def attitude_terms(
    g: PDGains, phi: float, theta: float, psi: float, dphi: float, dtheta: float, dpsi: float,
    phi_d: float, theta_d: float, psi_d: float,
) -> tuple[float, float, float]:
    """The attitude terms of the saturated PD, (τ̃φ, τ̃θ, τ̃ψ) [rad/s²] tracking (φ_d, θ_d, ψ_d).

    −σ(k_d·η̇) − σ(k_p·(η − η_d)) per axis, the yaw error wrapped to [−π, π).
    Shared by ``pd`` (with φ_d = θ_d = 0 and its position terms added) and the MPCs' inner loop.
    """
    return (
        -sat(g.kd_att * dphi, g.b_d_att) - sat(g.kp_att * (phi - phi_d), g.b_p_att),
        -sat(g.kd_att * dtheta, g.b_d_att) - sat(g.kp_att * (theta - theta_d), g.b_p_att),
        -sat(g.kd_yaw * dpsi, g.b_d_yaw) - sat(g.kp_yaw * wrap_angle(psi - psi_d), g.b_p_yaw),
    )


@register("pd")
class SaturatedPD(Controller):
    """The saturated PD of docs/controllers.md#saturated-pd (see the module docstring).

    Args:
        gains: the gains and bounds (:class:`PDGains`).
        attitude_at_physics_rate: run the attitude terms at every physics step (True) or
            compute the whole law at the control rate and hold it (False, the default).
            The default is a digital implementation of the continuous law: the attitude loop's
            bandwidth (ω_a ≈ 8 rad/s) is about 1/40 of the 50 Hz sampling rate (314 rad/s),
            where a zero-order hold adds only ≈ 5° of phase lag at ω_a; the flights agree
            within the reach tolerance and it runs about twice as fast (see BENCHMARKS.md).
        feed_forward: use the reference's velocity and acceleration (see the module docstring);
            False treats every reference as positions only (ẋ_r = 0, no acceleration term),
            for comparison.
        tilt_rate_feed_forward: with ``feed_forward``, also feed the tilt rate θ̇_ff = jerk/g
            to the attitude D-term (see the module docstring); False: the acceleration only.
    """

    Params = PDGains
    uses_blas = False  # scalar arithmetic only
    hover_linear = True  # the cascade reads ẍ = g·θ (thesis §3)

    def __init__(self, gains: PDGains | None = None, attitude_at_physics_rate: bool = False, feed_forward: bool = True,
                 tilt_rate_feed_forward: bool = True):
        self.gains = gains or PDGains()
        self.inner_loop = bool(attitude_at_physics_rate)
        self.feed_forward = bool(feed_forward)
        self.jerk = bool(tilt_rate_feed_forward)

    def reset(self, ctx: ControllerContext) -> None:
        m = ctx.params.mass_kg
        self.weight_n = m * ctx.params.gravity_mps2
        self.mass_kg, self.g = m, ctx.params.gravity_mps2
        self.jerk_step_s = ctx.control_dt_s  # half-width of the central difference of r̈ [s]
        g = self.gains
        # the altitude loop on this vehicle [N/m, N s/m, N]: the gains per kg times its mass
        self._kp_z, self._kd_z, self._b_p_z, self._b_d_z = m * g.kp_z, m * g.kd_z, m * g.b_p_z, m * g.b_d_z
        # the attitude cascade fitted to the vehicle's angular authority (mjquad.control.authority):
        # the requested gains where the vehicle can give what they ask, else the same law slowed
        self.fit = authority.fit(ctx.params, authority.pd_demand(g))
        self.flown = authority.scale_gains(g, self.fit.time_scale, self.fit.time_scale_yaw)
        self.u_pitch = 0.0  # held σ_dx + σ_px [rad/s²]
        self.u_roll = 0.0  # held σ_dy + σ_py [rad/s²]
        self.u_z = 0.0  # held altitude correction [N]
        self.psi_d = 0.0
        self.ticks = 0

    def position_terms(self, state: VehicleState, r_pos, r_vel, psi_d: float, r_acc=None, r_jerk=None) -> None:
        """Update the held position terms from the measured state and the reference.

        The velocity terms act on the velocity error ẋ − ẋ_r: with the waypoint schedule
        ẋ_r = 0 and this is exactly the thesis' law; a moving reference (a formation virtual
        point) supplies its velocity as feed-forward (docs/controllers.md#leader-follower-formation). ``r_acc`` [m/s²], when given,
        adds the acceleration feed-forward of the module docstring.
        """
        g = self.flown
        psi = float(state.euler[2])
        c, s = math.cos(psi), math.sin(psi)
        ex = float(state.pos[0] - r_pos[0])
        ey = float(state.pos[1] - r_pos[1])
        vx, vy = float(state.vel[0] - r_vel[0]), float(state.vel[1] - r_vel[1])
        # errors and velocities in the yaw-aligned frame (rotate world by -psi)
        exb, eyb = c * ex + s * ey, -s * ex + c * ey
        vxb, vyb = c * vx + s * vy, -s * vx + c * vy
        self.u_pitch = sat(g.kd_xy * vxb, g.b_d_xy) + sat(g.kp_xy * exb, g.b_p_xy)
        self.u_roll = sat(g.kd_xy * vyb, g.b_d_xy) + sat(g.kp_xy * eyb, g.b_p_xy)
        self.u_z = -sat(self._kd_z * float(state.vel[2] - r_vel[2]), self._b_d_z) - sat(self._kp_z * float(state.pos[2] - r_pos[2]), self._b_p_z)
        if r_acc is not None:
            ax, ay = float(r_acc[0]), float(r_acc[1])
            k = g.kp_att / self.g  # [rad/s² per m/s²]: k_pθ·θ_ff with θ_ff = a/g
            self.u_pitch -= sat(k * (c * ax + s * ay), g.b_p_att)
            self.u_roll -= sat(k * (-s * ax + c * ay), g.b_p_att)
            self.u_z += sat(self.mass_kg * float(r_acc[2]), self._b_p_z)
            if r_jerk is not None:
                jx, jy = float(r_jerk[0]), float(r_jerk[1])
                kd = g.kd_att / self.g  # [rad/s² per m/s³]: k_dθ·θ̇_ff with θ̇_ff = jerk/g
                self.u_pitch -= sat(kd * (c * jx + s * jy), g.b_d_att)
                self.u_roll -= sat(kd * (-s * jx + c * jy), g.b_d_att)
        # the tilt command as a vector, within TILT_COMMAND_FRACTION of the P-term's bound
        # (its direction kept: the vehicle saturates and lags instead of flipping)
        b = TILT_COMMAND_FRACTION * g.b_p_att
        norm = math.hypot(self.u_pitch, self.u_roll)
        if norm > b:
            self.u_pitch *= b / norm
            self.u_roll *= b / norm
        self.psi_d = psi_d

    def compute(self, t: float, state: VehicleState, ref: Reference) -> Command | None:
        if not self.feed_forward:
            self.position_terms(state, ref.position(t), _ZERO3, ref.yaw(t))
        elif ref.feed_forward:
            h = self.jerk_step_s
            p, v, a = ref.sample((t - h, t, t + h))
            self.position_terms(state, p[1], v[1], ref.yaw(t), a[1], (a[2] - a[0]) / (2.0 * h) if self.jerk else None)
        else:
            self.position_terms(state, ref.position(t), ref.velocity(t), ref.yaw(t))
        self.ticks += 1
        if self.inner_loop:
            return None
        e, r = state.euler, state.euler_rates
        return self.inner(float(e[0]), float(e[1]), float(e[2]), float(r[0]), float(r[1]), float(r[2]))

    def inner(self, phi: float, theta: float, psi: float, dphi: float, dtheta: float, dpsi: float) -> Command:
        a_phi, a_theta, a_psi = attitude_terms(self.flown, phi, theta, psi, dphi, dtheta, dpsi, 0.0, 0.0, self.psi_d)
        u = (self.weight_n + self.u_z) / (math.cos(phi) * math.cos(theta))
        return Command(u, a_phi + self.u_roll, a_theta - self.u_pitch, a_psi)

    def stats(self) -> dict:
        return {"control_ticks": self.ticks, "attitude_fit": self.fit.as_dict()}

    @property
    def angle_limit_deg(self) -> float:
        """Largest steady tilt per axis the saturation bounds allow [deg] (drawn on the angle plot),
        of the gains flown (after :meth:`reset`) or requested.
        """
        return math.degrees(getattr(self, "flown", self.gains).max_tilt_rad)

    def tilt_limits(self) -> tuple[tuple[str, float], ...]:
        # its bound on the tilt itself (not the position terms' 10° per axis, which the
        # feed-forward adds to), and the hover-linear model
        return (("its tilt bound", self.tilt_limit_deg), ("its hover-linear model", LINEAR_MODEL_TILT_DEG))

    @property
    def tilt_limit_deg(self) -> float:
        """Largest tilt the law commands [deg]: the held tilt command's bound
        (:data:`TILT_COMMAND_FRACTION` of b_pθ) over k_pθ, of the gains flown or requested.
        """
        g = getattr(self, "flown", self.gains)
        return math.degrees(TILT_COMMAND_FRACTION * g.b_p_att / g.kp_att)
