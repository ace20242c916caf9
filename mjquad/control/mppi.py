"""``mppi`` and ``predictive-sampling``: sampling-based MPC on the full nonlinear model
(docs/controllers.md#sampling-based-mpc-mppi-predictive-sampling).

Each control tick draws N control sequences around the previous plan (shifted in time), rolls
each out over the horizon on a model of the vehicle, scores it, and updates the plan: MPPI
(Williams et al. 2017) takes the exponentially weighted mean, predictive sampling (Howell et al.
2022, MJPC's default planner) the best sample. The spline, the noise and the two updates are in
:mod:`mjquad.control.sampling`; this module is the quadrotor: what is sampled, how it is rolled
out, what it costs.

**What is sampled: the thrust and the body rates, with a rate loop inside the rollout.**
Sampling the m rotor thrusts directly asks the noise to find attitude manoeuvres: a rotor pair's
difference is an angular *acceleration*, so white noise on it is a random walk of the rate and a
random walk of a random walk of the attitude, and almost every sample tumbles within the horizon
(at 77.6 rad/s² of the AR.Drone's roll authority, a 10 % noise on one rotor over 0.1 s tilts it
by 4°, and it has 50 such steps a second). The usual quadrotor MPPI (Williams et al., Pravitra et
al. 2020) samples the thrust u_z [N] and the body rates ω_c [rad/s] instead, and closes
a rate loop inside the rollout:

    τ̃ = K_ω (ω_c − ω),    τ = I τ̃ + ω × I ω,    f = clip(A⁺ (u_z / cos θ, τ), ctrlrange)

with A the vehicle's allocation (its body rows) and A⁺ its pseudo-inverse (the inverse for four
rotors), θ the tilt (cos θ at least :data:`MIN_COS_TILT`), evaluated at each control step's start and held for the step, exactly as the vehicle
then flies it: ``compute`` returns the rotor thrusts f of the plan's first step at the measured
state (:class:`~mjquad.control.base.RotorThrusts`). The inputs reach the actuators through this
parameterisation only, so every rotor thrust the planner considers, and every one it commands, is
within that actuator's ``ctrlrange``; u and ω_c are clipped to their own bounds as they are
sampled. A sampled rate sequence now maps to the attitude by one integration, and the sampled thrust u_z
is the thrust's *vertical* component, to the vertical acceleration directly, whatever the tilt.
The rate noise tilts every sample at random; sampled as the collective thrust, each tilt would
also cost the sample lift (cos θ < 1), coupling the two inputs' noise.

The loop's gain is K_ω = 1/``rate_time_constant_s`` (0.05 s: 2.5 control periods at 50 Hz, so
the loop sampled at the control rate has K_ω h = 0.4, close to its continuous response, and 20
times faster than the position motion it serves). The rate bounds follow from the vehicle: a
rate step from rest of ω_max asks K_ω ω_max of angular acceleration, set to
``rate_authority_fraction`` of the vehicle's authority at hover
(:func:`mjquad.dynamics.envelope.angular_authority`) on each axis: 2.7 rad/s roll/pitch and
0.27 rad/s yaw on the AR.Drone, whose yaw authority is ten times weaker. The thrust range is
from :data:`MIN_THRUST_FRACTION` of hover to the rotors' sum.

**Two rollout back-ends** (``backend``):

- ``numpy``: the shared nonlinear model (:class:`mjquad.dynamics.rigid_body.RigidBodyModel`),
  vectorised over the N samples, RK4 at the control period. Obstacles are the scenario's
  cylinders and boxes, taken analytically (their signed distance,
  :func:`mjquad.scenario.geometry.signed_distance_m`); the other vehicles are where the
  simulation has them at the tick, moving on at their velocity then.
- ``mujoco``: the composed scene itself, a copy of the simulation's MuJoCo model with a
  ``distance`` sensor (``mj_geomDistance``) from this vehicle's collision hull to every obstacle
  and to every other vehicle's hull, stepped by ``mujoco.rollout`` on a persistent thread pool
  from the simulation's full physics state at the tick (rotor lag, the other vehicles and their
  held controls included), one control period per call, the rate loop evaluated between calls.
  The clearance is then MuJoCo's own (the smallest over each period's physics steps); the
  floor and the arena's bounds are taken from the rolled-out position as on the numpy back-end.
  This is MJPC's way: the planner samples the simulator. It costs N·K·(physics steps per
  period) MuJoCo steps a tick.

**Cost** of a rollout, a sum over its K steps of the rate ℓ times h, plus a terminal term:

    ℓ = w_p H(‖p − r‖_xy) + w_z (z − r_z)² + w_v ‖v − ṙ‖² + w_s max(0, ‖v‖ − v_c)² + w_ψ 2(1 − cos(ψ − ψ_r))
        + w_u ((u − u_hover)/u_hover)² + w_ω ‖ω_c‖² + w_Δ ‖Δ(u/u_hover, ω_c)/h‖²
        + Σ_obstacles, vehicles, floor, ceiling, walls  [w_c (max(0, m − d)/m)² + w_x·[d < 0]]

‖p − r‖_xy is the geodesic distance around the obstacles for a waypoint schedule
(:mod:`mjquad.control.navigation`, ``navigation``; the straight one for a trajectory, whose
reference moves on, and without obstacles): scored by the straight distance, every rollout
that goes round a wall of trees costs more than one that waits in front of it. H is the
pseudo-Huber loss of scale 1 m, 2(√(1 + e²) − 1) (quadratic near the reference, linear
beyond it, so a far goal pulls with a bounded force and the speed term w_s bounds how fast it is
approached: ``cruise_speed_mps``). The altitude has a quadratic term of its own: inside the
horizontal distance's norm a height error would be almost free while the goal is far (its
gradient scales with e_z/‖e‖), and the vehicle would sag. d is a signed distance from the vehicle's hull: to an obstacle's surface
(the obstacle grown by the hull's horizontal reach r + h_v sin(tilt) and its vertical reach
h_v cos(tilt) + r sin(tilt), the centre's signed distance to that: beside a cylinder the
horizontal gap, above it the vertical one; about a box its exact distance, as
:func:`mjquad.flight.metrics.clearance` counts it); to another
vehicle's hull (centre distance less both radii); to the floor and ceiling and the arena's walls
(:data:`mjquad.scenario.limits.ARENA_LIMIT_M`). The barrier is smooth (C¹) and zero beyond the
margin m = ``clearance_margin_m``; a contact costs w_x per second on top, six times the largest
tracking cost (161/s at 9 m from the goal), so that no tracking gain buys a collision. The terminal term is
``terminal_weight`` seconds of the tracking terms at the last step. Weights are per second: a
horizon's cost does not change with the control period.

**The plan** (``Log.plan``): MPPI's weighted mean of the rollouts' positions (predictive
sampling: the best rollout's), one row per control step. :meth:`MPPIController.rollouts` gives
the last tick's best rollout and a few samples.

**Seeded.** The noise is drawn from the context's generator (the run's seed), so the same
scenario, controller and seed give bit-identical logs.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from mjquad.control import register
from mjquad.control.base import Controller, ControllerContext, RotorThrusts
from mjquad.control.mppi_rollouts import MIN_COS_TILT, MIN_THRUST_FRACTION, MujocoRollout, NumpyRollout, RateLoop, Rollouts, hull_reach
from mjquad.control.navigation import NavigationField
from mjquad.control.params import check_knobs, knob
from mjquad.control.sampling import SPLINE_KINDS, UPDATES, SplinePlanner, adaptive_temperature, effective_sample_size
from mjquad.dynamics.plant import VehicleState
from mjquad.dynamics.rigid_body import RigidBodyModel
from mjquad.errors import ConfigError
from mjquad.reference.base import Reference
from mjquad.scenario.limits import ARENA_LIMIT_M

__all__ = [
    "BACKENDS",
    "MIN_THRUST_FRACTION",
    "HUBER_SCALE_M",
    "NOISE_THRUST_FRACTION",
    "NOISE_RATE_FRACTION",
    "ROLLOUTS_SHOWN",
    "MPPIParams",
    "RateLoop",
    "Rollouts",
    "NumpyRollout",
    "MujocoRollout",
    "MPPIController",
    "PredictiveSamplingParams",
    "PredictiveSamplingController",
    "MIN_COS_TILT",
    "CUTOFF_PAD_M",
    "CEILING_M",
    "ROLLOUT_SNAPSHOT_S",
]

#: The rollout back-ends (module docstring).
BACKENDS = ("numpy", "mujoco")
#: The default noise σ of the thrust's knots, as a fraction of hover [-], and of the rates', as a
#: fraction of their bounds [-], per update rule. MPPI's new plan is a weighted mean of the
#: samples, so each tick it moves by about σ/√ESS at random (ESS the weights' effective sample
#: size, about 80 of 256 at the default temperature), a random walk that the cost pulls back only
#: as far as the cost's spread lets the weights see it. The spread is the rate noise's: the
#: sideways motion it causes costs far more than a few centimetres of height, so the thrust's
#: knots wander. Measured hovering at 1 m for 10 s (seeds 0–5, 256 samples, the largest |z − 1|
#: after the first second): σ_ω = 20 % of the rate bound, 6.8 cm; 10 %, 1.9 cm; 4 %, 0.3 cm.
#: Halving it costs the forest nothing: 10/10 layouts reached without contact either way, the
#: time to goal 7.57 s against 7.43 s, and 10/10 of the gates (docs/benchmark.md), since the
#: geodesic cost, not the noise, chooses the gap. Predictive sampling keeps the noiseless nominal
#: whenever it is the best sample, so its noise only explores (hovering, it held within 0.01 mm)
#: and keeps 20 %.
NOISE_THRUST_FRACTION = 0.05
NOISE_RATE_FRACTION = {"mppi": 0.1, "best": 0.2}
#: The pseudo-Huber scale of the position cost [m]: quadratic within about 1 m of the
#: reference, linear beyond (module docstring).
HUBER_SCALE_M = 1.0
#: The clearance is computed up to the margin plus this [m] (beyond, the barrier is zero and
#: the distance is reported as the cutoff: MuJoCo's distance sensor's ``cutoff``).
CUTOFF_PAD_M = 0.5
#: Every this many seconds [s] of flight the tick's best and sampled rollouts are kept for the
#: plan figure (:meth:`MPPIController.sampled_rollouts`): 25 snapshots of a 25 s flight, 0.1 MB.
ROLLOUT_SNAPSHOT_S = 1.0
#: Sampled rollouts kept besides the best one (:meth:`MPPIController.rollouts`).
ROLLOUTS_SHOWN = 8
#: Above this height [m] is the ceiling of the arena (the simulation's z limit is 5 m: 1 m of room).
CEILING_M = 4.0


@dataclasses.dataclass(frozen=True)
class MPPIParams:
    """The user-facing parameters of ``mppi`` and ``predictive-sampling`` (module docstring).

    The default horizon, 0.5 s: with the geodesic tracking cost the horizon has to see only the
    next trees, not the gap far ahead; over the forest's ten layouts 0.5 s and 1 s both reached
    every goal without contact, 0.5 s at half the compute (docs/benchmark.md#the-forest).
    """

    samples: int = knob(256, "-", "[2, 100000]", doc="N, control sequences sampled per tick (one of them the previous plan)")
    horizon_s: float = knob(0.5, "s", "[0.1, 5]", doc="T, the horizon the sequences span")
    knot_dt_s: float = knob(0.1, "s", "(0, 1]", doc="Δ, the spline's knot spacing (a whole number of control periods)")
    spline: str = knob("cubic", "-", None, doc="interpolation of the knots: zero (zero-order hold) or cubic (Catmull–Rom)")
    update: str = knob("mppi", "-", None, doc="mppi (weighted mean) or best (predictive sampling)")
    temperature: float = knob(0.3, "-", "(0, inf)", doc="λ over the costs' spread (median − min): the adaptive MPPI temperature")
    backend: str = knob("numpy", "-", None, doc="rollouts on the shared nonlinear model (numpy) or the MuJoCo scene (mujoco)")
    noise_thrust_n: float | None = knob(None, "N", "(0, inf)", doc="σ of the thrust u_z's knots (none: 5 % of hover)")
    noise_rate_radps: float | None = knob(None, "rad/s", "(0, inf)",
                                          doc="σ of the roll and pitch rates' knots (none: 10 % of their bound with the mppi update, 20 % with best)")
    noise_yaw_rate_radps: float | None = knob(None, "rad/s", "(0, inf)",
                                              doc="σ of the yaw rate's knots (none: 10 % of its bound with the mppi update, 20 % with best)")
    rate_time_constant_s: float = knob(0.05, "s", "(0, 1]", doc="1/K_ω, the time constant of the rate loop inside the rollout")
    rate_authority_fraction: float = knob(0.7, "-", "(0, 1]", doc="fraction of the angular authority a rate step from rest asks (the rate bounds)")
    navigation: bool = knob(True, "-", None, doc="score a waypoint by the geodesic distance around the obstacles (false: the straight one)")
    cruise_speed_mps: float = knob(1.0, "m/s", "(0, inf)", doc="v_c, above which speed is penalised")
    clearance_margin_m: float = knob(0.3, "m", "(0, inf)", doc="m, the hull-to-surface gap where the clearance barrier starts")
    position_weight: float = knob(10.0, "1/(m s)", "[0, inf)", doc="w_p of the position error's pseudo-Huber loss")
    altitude_weight: float = knob(30.0, "1/(m² s)", "[0, inf)", doc="w_z of the squared altitude error")
    velocity_weight: float = knob(0.2, "s/m²", "[0, inf)", doc="w_v of the squared velocity error")
    speed_weight: float = knob(20.0, "s/m²", "[0, inf)", doc="w_s of the squared speed above v_c")
    yaw_weight: float = knob(1.0, "1/s", "[0, inf)", doc="w_ψ of the yaw error 2(1 − cos e_ψ)")
    thrust_weight: float = knob(0.5, "1/s", "[0, inf)", doc="w_u of the thrust's squared relative change from hover")
    rate_weight: float = knob(0.05, "s/rad²", "[0, inf)", doc="w_ω of the squared rate command")
    smoothness_weight: float = knob(1e-4, "s", "[0, inf)", doc="w_Δ of the squared rate of change of the commands")
    clearance_weight: float = knob(100.0, "1/s", "[0, inf)", doc="w_c of the clearance barrier at full penetration of the margin")
    collision_weight: float = knob(1000.0, "1/s", "[0, inf)", doc="w_x per second of contact (with an obstacle, another hull, the floor or a wall)")
    terminal_weight: float = knob(0.5, "s", "[0, inf)", doc="the terminal cost: this many seconds of the tracking terms at the horizon's end")

    def __post_init__(self) -> None:
        check_knobs(self, "mppi")
        for key, allowed in (("spline", SPLINE_KINDS), ("update", UPDATES), ("backend", BACKENDS)):
            if getattr(self, key) not in allowed:
                raise ConfigError(f"mppi.{key}", f"expected one of {', '.join(allowed)}, got {getattr(self, key)!r}")


@register("mppi")
class MPPIController(Controller):
    """Sampling-based MPC (module docstring).

    Args:
        params: :class:`MPPIParams` (None: the defaults).

    I/O: ``compute`` takes the measured state and the reference and returns the actuators'
    controls (:class:`~mjquad.control.base.RotorThrusts`) of the plan's first step.
    """

    Params = MPPIParams

    def __init__(self, params: MPPIParams | None = None):
        self.params = params or MPPIParams()

    @property
    def rule(self) -> str:
        return self.params.update

    def _steps(self, ctx: ControllerContext) -> int:
        return max(1, int(round(self.params.horizon_s / ctx.control_dt_s)))

    def check(self, ctx: ControllerContext) -> None:
        ratio = self.params.knot_dt_s / ctx.control_dt_s
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise ConfigError(f"{self.name}.knot_dt_s", f"expected a whole number of control periods ({ctx.control_dt_s:g} s), "
                                                        f"got {self.params.knot_dt_s:g} s")
        if ctx.params.allocation is None:
            raise ConfigError(self.name, f"vehicle {ctx.params.name} has no allocation to sample its inputs through")

    def plan_steps(self, ctx: ControllerContext) -> int:
        return self._steps(ctx)

    def reset(self, ctx: ControllerContext) -> None:
        self.check(ctx)
        p = self.params
        self.dt_s = ctx.control_dt_s
        self.K = self._steps(ctx)
        self.model = RigidBodyModel.from_vehicle(ctx.params)
        self.loop = lp = RateLoop.of(p, self.model, ctx.params)
        fr = NOISE_RATE_FRACTION[p.update]
        sigma = np.array([p.noise_thrust_n or NOISE_THRUST_FRACTION * lp.hover_n,
                          p.noise_rate_radps or fr * lp.rate_max_radps[0],
                          p.noise_rate_radps or fr * lp.rate_max_radps[1],
                          p.noise_yaw_rate_radps or fr * lp.rate_max_radps[2]])
        low = np.concatenate([[lp.thrust_min_n], -lp.rate_max_radps])
        high = np.concatenate([[lp.thrust_max_n], lp.rate_max_radps])
        self.planner = SplinePlanner(4, self.K, self.dt_s, p.knot_dt_s, p.spline, sigma, low, high,
                                     np.array([lp.hover_n, 0.0, 0.0, 0.0]), ctx.rng)
        cutoff = p.clearance_margin_m + CUTOFF_PAD_M
        if p.backend == "mujoco":
            self.backend = MujocoRollout(lp, ctx, self.dt_s, cutoff_m=cutoff)
        else:
            self.backend = NumpyRollout(self.model, lp, ctx, self.dt_s, cutoff_m=cutoff)
        self.radius_m, self.half_height_m = ctx.params.radius_m, ctx.params.half_height_m
        grow = self.radius_m + self.half_height_m + p.clearance_margin_m
        self.nav = NavigationField(ctx.obstacles, grow) if (p.navigation and ctx.obstacles) else None
        self._tick = None
        self._plan = None
        self._best = self._shown = None
        self._snapshots: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._snapshot_ticks = max(1, int(round(ROLLOUT_SNAPSHOT_S / self.dt_s)))
        self._u_last = np.array([lp.hover_n, 0.0, 0.0, 0.0])
        self.ticks = 0
        self.collision_free_ticks = 0
        self.ess_sum = 0.0
        self.min_planned_clearance_m = math.inf

    # -------------------------------------------------------------------------- the tick

    def compute(self, t: float, state: VehicleState, ref: Reference) -> RotorThrusts:
        tick = int(round(t / self.dt_s))
        if self._tick is not None and tick > self._tick:
            self.planner.advance(tick - self._tick)
        self._tick = tick
        x0 = np.concatenate([state.pos, state.vel, state.quat, state.omega])
        knots, seqs = self.planner.sample(self.params.samples)
        roll = self.backend.rollout(x0, seqs)
        costs = self.cost(roll, seqs, t=t, ref=ref)
        lam = adaptive_temperature(costs, self.params.temperature)
        w = self.planner.update(knots, costs, rule=self.rule, temperature=lam)
        pos = roll.states[1:, 0:3]  # (K, 3, N)
        self._plan = np.einsum("kin,n->ki", pos, w)
        best = int(np.argmin(costs))
        self._best = pos[:, :, best].copy()
        self._shown = pos[:, :, 1:1 + ROLLOUTS_SHOWN].transpose(2, 0, 1).copy()
        if tick % self._snapshot_ticks == 0:
            self._snapshots.append((t, self._best, self._shown))
        first = np.clip(self.planner.sequence()[0], self.planner.low, self.planner.high)
        self._u_last = first
        f = self.loop.controls(x0[:, None], first[:, None])[:, 0]
        self.ticks += 1
        self.ess_sum += effective_sample_size(w)
        c = float(roll.clearance_m[:, best].min())
        self.min_planned_clearance_m = min(self.min_planned_clearance_m, c)
        self.collision_free_ticks += bool(np.all(roll.clearance_m[:, best] > 0.0))
        return RotorThrusts(tuple(f.tolist()))

    def cost(self, roll: Rollouts, seqs: np.ndarray, *, t: float, ref: Reference) -> np.ndarray:
        """The cost (N,) of each rollout (module docstring)."""
        p, h = self.params, self.dt_s
        S = roll.states[1:]  # (K, 13, N)
        times = t + h * np.arange(1, self.K + 1)
        r_pos, r_vel, _ = ref.sample(times)
        r_yaw = np.array([ref.yaw(float(x)) for x in times])
        pos, vel, q = S[:, 0:3], S[:, 3:6], S[:, 6:10].transpose(1, 0, 2)  # q: (4, K, N)
        err = pos - r_pos[:, :, None]
        e = self._horizontal_distance(pos, r_pos, ref)
        track = p.position_weight * 2.0 * HUBER_SCALE_M ** 2 * (np.sqrt(1.0 + (e / HUBER_SCALE_M) ** 2) - 1.0)
        track += p.altitude_weight * err[:, 2] ** 2
        track += p.velocity_weight * np.sum((vel - r_vel[:, :, None]) ** 2, axis=1)
        yaw = np.arctan2(2.0 * (q[0] * q[3] + q[1] * q[2]), 1.0 - 2.0 * (q[2] ** 2 + q[3] ** 2))
        track += p.yaw_weight * 2.0 * (1.0 - np.cos(yaw - r_yaw[:, None]))
        speed = np.linalg.norm(vel, axis=1)
        ell = track + p.speed_weight * np.maximum(speed - p.cruise_speed_mps, 0.0) ** 2
        u = seqs.transpose(1, 2, 0)  # (K, 4, N)
        hover = self.loop.hover_n
        ell += p.thrust_weight * ((u[:, 0] - hover) / hover) ** 2 + p.rate_weight * np.sum(u[:, 1:4] ** 2, axis=1)
        scaled = np.concatenate([u[:, 0:1] / hover, u[:, 1:4]], axis=1)
        prev = np.concatenate([[self._u_last[0] / hover], self._u_last[1:4]])[None, :, None]
        du = np.diff(np.concatenate([np.broadcast_to(prev, (1, 4, u.shape[2])), scaled], axis=0), axis=0) / h
        ell += p.smoothness_weight * np.sum(du ** 2, axis=1)
        # the clearance barrier: obstacles and other vehicles, the floor, the ceiling, the walls
        reach_h, reach_v = hull_reach(q, self.radius_m, self.half_height_m)
        gaps = [roll.clearance_m, pos[:, 2] - reach_v, CEILING_M - (pos[:, 2] + reach_v),
                ARENA_LIMIT_M - (np.maximum(np.abs(pos[:, 0]), np.abs(pos[:, 1])) + reach_h)]
        m = p.clearance_margin_m
        for d in gaps:
            ell += p.clearance_weight * (np.maximum(m - d, 0.0) / m) ** 2 + p.collision_weight * (d < 0.0)
        total = h * ell.sum(axis=0) + p.terminal_weight * track[-1]
        return np.where(np.isfinite(total), total, np.inf)

    def _horizontal_distance(self, pos: np.ndarray, r_pos: np.ndarray, ref: Reference) -> np.ndarray:
        """(K, N) the horizontal distance [m] of positions (K, 3, N) to the reference (K, 3): the
        geodesic one around the obstacles for a waypoint schedule when ``navigation`` is on, else
        the straight one.
        """
        if self.nav is None or ref.feed_forward:
            return np.hypot(pos[:, 0] - r_pos[:, 0, None], pos[:, 1] - r_pos[:, 1, None])
        out = np.empty(pos.shape[0:1] + pos.shape[2:])
        targets, which = np.unique(r_pos[:, 0:2], axis=0, return_inverse=True)
        for i, target in enumerate(targets):
            rows = which.ravel() == i
            out[rows] = self.nav.distance(target, pos[rows, 0], pos[rows, 1])
        return out

    # -------------------------------------------------------------------------- reporting

    def plan(self) -> np.ndarray | None:
        return self._plan

    def planned_positions(self) -> tuple[float, float, np.ndarray] | None:
        if self._plan is None:
            return None
        return self._tick * self.dt_s, self.dt_s, self._plan

    def rollouts(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The last tick's best rollout (K, 3) and :data:`ROLLOUTS_SHOWN` sampled ones (n, K, 3) [m]."""
        if self._best is None:
            return None
        return self._best, self._shown

    def sampled_rollouts(self) -> tuple[tuple[float, np.ndarray, np.ndarray], ...]:
        """The snapshots kept every :data:`ROLLOUT_SNAPSHOT_S` of the flight (t, best (K, 3),
        sampled (n, K, 3)), for the plan figure.
        """
        return tuple(getattr(self, "_snapshots", ()))

    def stats(self) -> dict[str, Any]:
        ticks = getattr(self, "ticks", 0)
        return {
            "samples": self.params.samples,
            "update": self.rule,
            "backend": self.params.backend,
            "control_ticks": ticks,
            "mean_effective_samples": self.ess_sum / ticks if ticks else None,
            "best_rollout_collision_free_ticks": getattr(self, "collision_free_ticks", 0),
            "min_planned_clearance_m": (self.min_planned_clearance_m if ticks and math.isfinite(self.min_planned_clearance_m)
                                        else None),
        }


@dataclasses.dataclass(frozen=True)
class PredictiveSamplingParams(MPPIParams):
    """``predictive-sampling``: ``mppi``'s parameters with the best-sample update."""

    update: str = knob("best", "-", None, doc="mppi (weighted mean) or best (predictive sampling)")


@register("predictive-sampling")
class PredictiveSamplingController(MPPIController):
    """Predictive sampling (Howell et al. 2022): the best of N noisy splines, no weighting; the
    rest is ``mppi``'s (module docstring).
    """

    Params = PredictiveSamplingParams

    def __init__(self, params: MPPIParams | None = None):
        super().__init__(params or PredictiveSamplingParams())
