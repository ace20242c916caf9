"""Fitting the controllers' attitude loops to the vehicle's angular authority.

The attitude laws of ``pd`` and of the MPCs' inner loop command angular accelerations
τ̃ [rad/s²] (the plant interface turns them into torques, τ = I·τ̃ + ω × I·ω). Their gains were
chosen for an AR.Drone-like vehicle, whose rotors can give about 78 rad/s² about roll and pitch
and 7.8 rad/s² about yaw at hover. A vehicle with far less authority (a micro quadrotor whose
moment actuators are weak, say) cannot deliver what the law asks: the mixer then clips the
torques on almost every tick, and the loop that was designed as a linear one with saturations of
its own behaves as a bang-bang one and may diverge.

**The rule.** Let α be the vehicle's authority about an axis (:func:`angular_authority`) and D the
largest angular acceleration the law can command about it (its demand: the sum of its saturation
bounds). Where α ≥ D nothing changes. Where α < D, the law is flown on a **stretched time axis**:
every closed-loop trajectory x(t) becomes x(λ·t) with λ < 1, which is exactly what the same law
with rescaled gains produces, because each term of the law then scales consistently:

- roll/pitch (the horizontal cascade, positions kept): velocities scale by λ, accelerations and so
  the tilt by λ², angular accelerations by λ⁴. So k_pθ ← λ² k_pθ, k_dθ ← λ k_dθ, k_px ← λ⁴ k_px,
  k_dx ← λ³ k_dx, and every angular-acceleration bound ← λ⁴ b (σ_{λ⁴b}(λ⁴s) = λ⁴ σ_b(s)). The
  demand scales by λ⁴, hence **λ = (α/D)^(1/4)**: the slowed law asks exactly the authority there is.
- yaw (a second-order loop of its own): angular accelerations scale by λ_ψ², so k_pψ ← λ_ψ² k_pψ,
  k_dψ ← λ_ψ k_dψ, bounds ← λ_ψ² b, **λ_ψ = (α_ψ/D_ψ)^(1/2)**. The yaw demand is its proportional
  bound alone: yaw is the mixer's last priority, and its damping term adds to the proportional one
  only while the yaw rate carries the vehicle away from its target, a transient the mixer clips.
- the altitude loop is left alone: thrust authority is checked separately (thrust-to-weight).

The time-scaled law keeps its damping ratios and its shape (a step response is the original one,
slower); a vehicle with little authority flies the same flights more slowly, with smaller tilts,
instead of saturating. The MPC's outer loop is scaled the same way (:func:`fit_mpc_params`): its
tilt limit by λ², its tilt slew limit by λ³, its horizons and braking time by 1/λ and its weight on
the tilt rate by 1/λ⁶ (the cost ∫ q e² + r u̇² dt of the stretched plan is the original one's
when r ← r/λ⁶), so its optimum is the original plan, stretched.

The AR.Drone-like and the micro vehicle have the authority every law asks (nothing is scaled,
bit for bit); the heavy X vehicle (67.6 rad/s² about roll and pitch) flies the MPCs' inner loop,
which asks 70 rad/s², slowed by 1 % (λ = 0.991).
"""

from __future__ import annotations

import dataclasses

from mjquad.control.params import derive
from mjquad.dynamics.envelope import angular_authority
from mjquad.model.vehicle import VehicleParams

__all__ = [
    "angular_authority",
    "time_scale",
    "pd_demand",
    "attitude_demand",
    "scale_gains",
    "Fit",
    "fit",
    "fit_mpc_params",
]

def time_scale(authority_radps2: float, demand_radps2: float, power: float) -> float:
    """λ = min(1, α/D)^(1/power) [-]: 4 for the roll/pitch cascade, 2 for yaw (module docstring)."""
    if authority_radps2 >= demand_radps2:
        return 1.0
    return (authority_radps2 / demand_radps2) ** (1.0 / power)


def pd_demand(g) -> tuple[float, float]:
    """(roll/pitch, yaw) demand [rad/s²] of a :class:`~mjquad.control.pd.PDGains` flown by ``pd``:
    the attitude and position bounds together, and the yaw proportional bound.
    """
    return g.b_p_att + g.b_d_att + g.b_p_xy + g.b_d_xy, g.b_p_yaw


def attitude_demand(g) -> tuple[float, float]:
    """(roll/pitch, yaw) demand [rad/s²] of the attitude terms alone (an MPC's inner loop)."""
    return g.b_p_att + g.b_d_att, g.b_p_yaw


def scale_gains(g, lam: float, lam_yaw: float):
    """The :class:`~mjquad.control.pd.PDGains` ``g`` on a time axis stretched by λ (roll/pitch
    cascade) and λ_ψ (yaw); the altitude gains are unchanged. ``g`` itself when both are 1.
    """
    if lam == 1.0 and lam_yaw == 1.0:
        return g
    l2, l3, l4, y2 = lam**2, lam**3, lam**4, lam_yaw**2
    return derive(
        g,
        kp_att=g.kp_att * l2, kd_att=g.kd_att * lam, b_p_att=g.b_p_att * l4, b_d_att=g.b_d_att * l4,
        kp_xy=g.kp_xy * l4, kd_xy=g.kd_xy * l3, b_p_xy=g.b_p_xy * l4, b_d_xy=g.b_d_xy * l4,
        kp_yaw=g.kp_yaw * y2, kd_yaw=g.kd_yaw * lam_yaw, b_p_yaw=g.b_p_yaw * y2, b_d_yaw=g.b_d_yaw * y2,
    )


@dataclasses.dataclass(frozen=True)
class Fit:
    """How a controller's attitude loop was fitted to a vehicle.

    Attributes:
        authority_radps2: (roll, pitch, yaw) authority of the vehicle [rad/s²].
        demand_radps2: (roll/pitch, yaw) demand of the law as requested [rad/s²].
        time_scale: λ of the roll/pitch cascade [-] (1: unchanged).
        time_scale_yaw: λ_ψ of the yaw loop [-] (1: unchanged).
    """

    authority_radps2: tuple[float, float, float]
    demand_radps2: tuple[float, float]
    time_scale: float
    time_scale_yaw: float

    @property
    def scaled(self) -> bool:
        return self.time_scale < 1.0 or self.time_scale_yaw < 1.0

    def as_dict(self) -> dict:
        """For metrics.json: the numbers, and a sentence when the loop was slowed."""
        out = {
            "authority_radps2": {"roll": self.authority_radps2[0], "pitch": self.authority_radps2[1], "yaw": self.authority_radps2[2]},
            "demand_radps2": {"roll_pitch": self.demand_radps2[0], "yaw": self.demand_radps2[1]},
            "time_scale": self.time_scale,
            "time_scale_yaw": self.time_scale_yaw,
        }
        if self.scaled:
            out["note"] = (
                f"the vehicle's angular authority (roll/pitch {min(self.authority_radps2[:2]):.3g}, yaw "
                f"{self.authority_radps2[2]:.3g} rad/s²) is below what the law asks ({self.demand_radps2[0]:.3g}, "
                f"{self.demand_radps2[1]:.3g} rad/s²): it flies on a time axis stretched by "
                f"{1 / self.time_scale:.3g} (roll/pitch) and {1 / self.time_scale_yaw:.3g} (yaw)"
            )
        return out


def fit(params: VehicleParams, demand: tuple[float, float]) -> Fit:
    """The :class:`Fit` of a law with ``demand`` (roll/pitch, yaw) [rad/s²] to a vehicle."""
    a = angular_authority(params)
    lam = time_scale(min(a["roll"], a["pitch"]), demand[0], 4.0)
    lam_yaw = time_scale(a["yaw"], demand[1], 2.0)
    return Fit((a["roll"], a["pitch"], a["yaw"]), (float(demand[0]), float(demand[1])), lam, lam_yaw)


def fit_mpc_params(p, f: Fit):
    """An :class:`~mjquad.control.mpc_params.MPCParams` on the time axis of ``f`` (module docstring):
    its inner attitude gains scaled, its tilt limit ×λ², tilt slew ×λ³, horizons and braking time
    ×1/λ, tilt-rate weight ×1/λ⁶. ``p`` itself when nothing is scaled.
    """
    if not f.scaled:
        return p
    lam = f.time_scale
    return derive(
        p,
        attitude=scale_gains(p.attitude, lam, f.time_scale_yaw),
        angle_limit_deg=p.angle_limit_deg * lam**2,
        tilt_slew_degps=None if p.tilt_slew_degps is None else p.tilt_slew_degps * lam**3,
        horizon_s=p.horizon_s / lam,
        control_horizon_s=p.control_horizon_s / lam,
        safe_brake_time_s=p.safe_brake_time_s / lam,
        r_tilt=p.r_tilt / lam**6,
    )
