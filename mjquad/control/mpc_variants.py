"""The position MPC's two variants: ``mpc-of`` (a disturbance observer: offset-free tracking under
wind, drag or a mass mismatch) and ``mpc-att`` (an attitude MPC as the inner loop).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from mjquad.control import authority, register
from mjquad.control.base import Command, ControllerContext
from mjquad.control.linear_model import attitude_model
from mjquad.control.mpc import MPCController, _merge
from mjquad.control.mpc_core import SOURCE_SAFE, LinearMPC
from mjquad.control.mpc_params import MPCParams, horizon_steps
from mjquad.control.params import check_knobs, derive, knob, knob_like
from mjquad.control.pd import wrap_angle
from mjquad.errors import ConfigError

__all__ = [
    "OFFSET_FREE_GAIN",
    "OffsetFreeMPCParams",
    "OffsetFreeMPCController",
    "AttitudeMPCParams",
    "AttitudeMPCController",
]


#: Observer gain λ of ``mpc-of`` [-]: the estimate's error shrinks by (1 − λ) per tick, a time
#: constant of T/λ = 0.2 s at 50 Hz — fast against the 2 s preview, slow enough that velocity
#: noise of σ_v enters d̂ with only λ·σ_v/T ≈ 0.1 m/s² per 0.02 m/s.
OFFSET_FREE_GAIN = 0.1


@dataclasses.dataclass(frozen=True)
class OffsetFreeMPCParams(MPCParams):
    """:class:`MPCParams` of ``mpc-of``: ``disturbance_gain`` defaults to :data:`OFFSET_FREE_GAIN`."""

    disturbance_gain: float = knob_like(MPCParams, "disturbance_gain", OFFSET_FREE_GAIN)


@register("mpc-of")
class OffsetFreeMPCController(MPCController):
    """``mpc`` with the disturbance observer on (offset-free tracking under wind, drag or a
    mass mismatch); ``disturbance_gain`` defaults to :data:`OFFSET_FREE_GAIN`.
    """

    Params = OffsetFreeMPCParams

    def __init__(self, params: MPCParams | None = None, **overrides: Any):
        if params is None:
            overrides.setdefault("disturbance_gain", OFFSET_FREE_GAIN)
        super().__init__(params, **overrides)


@dataclasses.dataclass(frozen=True)
class AttitudeMPCParams:
    """Parameters of the attitude MPC of ``mpc-att``, run at the physics step h.

    As for :class:`MPCParams`, horizons are in seconds and the weights are those of a cost
    integrated over time (:meth:`steps`, :meth:`step_weights`): q_step = q·h, r_step = r/h. At the
    default h = 2 ms (500 Hz) they are the per-step values the attitude MPC was tuned with:
    Hp = 50, Hu = 5, q = 1 (tilt) and 0.25 (yaw), r = 1e-5.

    Attributes:
        att_horizon_s: prediction horizon [s]; 0.1 s, about twice the 90% rise time it gives on a
            tilt step (0.08 s).
        att_control_horizon_s: control horizon [s].
        q_tilt: weight on φ − φ_d and θ − θ_d [1/(rad² s)].
        q_yaw: weight on ψ − ψ_d [1/(rad² s)].
        r_acc: weight on the rate of τ̃ [s/(rad/s²)²]; 2e-8 gives about 8% overshoot on a tilt
            step (smaller values saturate the torque limit on every step change).
        acc_limit_tilt: range limit on τ̃φ and τ̃θ [rad/s²], within the roll/pitch authority at
            hover of the AR.Drone-like vehicle (≈ 78 rad/s², see :data:`MPC_ATTITUDE_GAINS`).
        acc_limit_yaw: range limit on τ̃ψ [rad/s²] (the rotors' yaw authority is small:
            c·4·(f_max − m g/4)/I_zz ≈ 7.8 rad/s²).

    On another vehicle both limits are at most its authority about the axis, and where the
    authority is below what the position MPC's inner loop asks the whole controller flies on a
    stretched time axis (:mod:`mjquad.control.authority`): then the limits scale by λ⁴, the
    horizons by 1/λ and r_acc by 1/λ⁶, as the position MPC's own parameters do.
    """

    att_horizon_s: float = knob(0.1, "s", "(0, 1]", doc="prediction horizon of the attitude MPC")
    att_control_horizon_s: float = knob(0.01, "s", "(0, 1]", doc="control horizon of the attitude MPC; at most att_horizon_s")
    q_tilt: float = knob(500.0, "1/(rad² s)", "(0, inf)", doc="weight on φ − φ_d and θ − θ_d, integrated over time")
    q_yaw: float = knob(125.0, "1/(rad² s)", "(0, inf)", doc="weight on ψ − ψ_d, integrated over time")
    r_acc: float = knob(2e-8, "s/(rad/s²)²", "(0, inf)", doc="weight on the rate of τ̃, integrated over time")
    acc_limit_tilt: float = knob(70.0, "rad/s²", "(0, inf)", doc="range limit on τ̃φ and τ̃θ (at most the vehicle's authority)")
    acc_limit_yaw: float = knob(6.0, "rad/s²", "(0, inf)", doc="range limit on τ̃ψ (at most the vehicle's authority)")

    def __post_init__(self) -> None:
        check_knobs(self, "mpc-att")
        if self.att_control_horizon_s > self.att_horizon_s:
            raise ConfigError("mpc-att.att_control_horizon_s", f"the control horizon ({self.att_control_horizon_s} s) must "
                                                               f"not exceed the prediction horizon ({self.att_horizon_s} s)")

    def steps(self, dt_s: float) -> tuple[int, int]:
        """(Hp, Hu) [steps] at the physics step ``dt_s`` [s]."""
        return horizon_steps(self.att_horizon_s, self.att_control_horizon_s, dt_s)

    def step_weights(self, dt_s: float) -> tuple[np.ndarray, float]:
        """(Q, R) per step at step ``dt_s`` [s]: q·h on (φ, θ, ψ), r/h on the moves."""
        return np.array([self.q_tilt, self.q_tilt, self.q_yaw]) * dt_s, self.r_acc / dt_s

    def fitted(self, f: authority.Fit) -> "AttitudeMPCParams":
        """These parameters on a vehicle of fit ``f`` (see the class docstring)."""
        lam = f.time_scale
        tilt = min(self.acc_limit_tilt * lam**4, min(f.authority_radps2[:2]))
        yaw = min(self.acc_limit_yaw * f.time_scale_yaw**2, f.authority_radps2[2])
        if not f.scaled and tilt == self.acc_limit_tilt and yaw == self.acc_limit_yaw:
            return self
        return derive(self, acc_limit_tilt=tilt, acc_limit_yaw=yaw, att_horizon_s=self.att_horizon_s / lam,
                      att_control_horizon_s=self.att_control_horizon_s / lam, r_acc=self.r_acc / lam**6)


@register("mpc-att")
class AttitudeMPCController(MPCController):
    """``mpc`` with its inner loop replaced by a linear MPC on (A_R, B_R) at the physics rate.

    The attitude model (docs/models.md#attitude-model) is discretised by ZOH at the physics step; outputs (φ, θ, ψ),
    input τ̃ (range-limited), reference (φ_d, θ_d, ψ_d) held over the horizon. The yaw error is
    wrapped to [−π, π) before it enters the model (state ψ − ψ_d, reference 0). If the attitude
    MPC ever reaches its safe fallback, that physics step uses the saturated PD's attitude terms of
    :class:`MPCController` instead.

    Args:
        params: the position MPC's :class:`MPCParams`.
        attitude_mpc: the attitude MPC's :class:`AttitudeMPCParams`.
        **overrides: fields of :class:`MPCParams` to replace.
    """

    Params = (MPCParams, AttitudeMPCParams)

    def __init__(self, params: MPCParams | None = None, attitude_mpc: AttitudeMPCParams | None = None, **overrides: Any):
        super().__init__(params, **overrides)
        self.attitude_mpc = _merge(AttitudeMPCParams, attitude_mpc, {})

    def reset(self, ctx: ControllerContext) -> None:
        super().reset(ctx)
        a = self.attitude_mpc_flown = self.attitude_mpc.fitted(self.fit)
        lim = np.array([a.acc_limit_tilt, a.acc_limit_tilt, a.acc_limit_yaw])
        hp, hu = a.steps(ctx.physics_dt_s)
        Q, R = a.step_weights(ctx.physics_dt_s)
        self.att_core = LinearMPC(
            attitude_model(ctx.params).discretise(ctx.physics_dt_s),
            hp,
            hu,
            1,
            Q=Q,
            R=R,
            u_min=-lim,
            u_max=lim,
            u_safe=np.zeros(3),
            settings=self.params.solver_settings,
        )
        self._att_ref = np.zeros((hp, 3))
        self._tau = np.zeros(3)
        self._x_att = np.zeros(6)

    def hold(self, u: np.ndarray, psi: float, psi_d: float) -> None:
        super().hold(u, psi, psi_d)
        self._att_ref[:, 0] = self.phi_d
        self._att_ref[:, 1] = self.theta_d

    def inner(self, phi: float, theta: float, psi: float, dphi: float, dtheta: float, dpsi: float) -> Command:
        x = self._x_att
        x[0], x[1], x[2] = phi, theta, wrap_angle(psi - self.psi_d)
        x[3], x[4], x[5] = dphi, dtheta, dpsi
        sol = self.att_core.solve(x, self._tau, self._att_ref)
        if sol.source == SOURCE_SAFE:
            cmd = super().inner(phi, theta, psi, dphi, dtheta, dpsi)
            self._tau = np.array([cmd.acc_phi, cmd.acc_theta, cmd.acc_psi])
            return cmd
        self._tau = tau = sol.u
        u = self._lift_n / (math.cos(phi) * math.cos(theta))
        return Command(u, float(tau[0]), float(tau[1]), float(tau[2]))

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        if hasattr(self, "att_core"):
            out["attitude_mpc"] = self.att_core.stats()
        return out
