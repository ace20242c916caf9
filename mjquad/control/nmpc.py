"""``nmpc``: nonlinear MPC on the full rigid-body model by real-time iteration
(docs/controllers.md#nonlinear-mpc-nmpc).

The problem, its grid and the iteration are in :mod:`mjquad.control.rti`; this module is the
controller around them: the reference along the horizon, the latency, the fall-back, the plan.

**Inputs: the actuators themselves.** The OCP decides every rotor's thrust (the vehicle's
actuator controls, :class:`~mjquad.control.base.RotorThrusts`, bypassing the mixer), held over
the control period, with each actuator's ``ctrlrange`` as the bound. The alternative, collective
thrust and body rates tracked by an inner rate loop at the physics rate, is what rpg_mpc does;
it needs a rate loop whose torque demand the OCP cannot see, so its thrust bound has to keep a
margin for it and a saturating flight breaks the prediction exactly when it matters. With the
rotor thrusts as inputs the limits the OCP holds are the ones the plant has, the prediction is
the model the whole plant follows, and there is no loop to tune. The price is the body rates in
the state (13 numbers instead of 10) and an attitude that the control period must resolve: the
first shooting interval is that period, so the input held is the one predicted
(:class:`~mjquad.control.rti.OcpGrid`). Measured on heavy-x's 5 m/s circle
(docs/controllers.md#nonlinear-mpc-nmpc).

**The reference along the horizon.** At each node t_k = t + L + τ_k (L the latency, below):
for a smooth trajectory (:attr:`~mjquad.reference.base.Reference.feed_forward`) its position,
velocity and acceleration a; the attitude whose body z is along a + g e3 with the reference's yaw
(:func:`~mjquad.control.rti.attitude_of_thrust`, flatness), the body rates between consecutive
nodes' attitudes, and the rotor thrusts that hold m|a + g e3| at zero torque. For waypoints and a
formation's virtual point: the position, zero velocity, level at the reference yaw, hover; a
target farther than the cruise speed v_c reaches by a node's time is replaced by the point that
flies toward it from the vehicle at v_c, with that velocity (:func:`reference_along`). v_c is
``cruise_speed_mps``, by default g·tan(tilt_max)·T_h/2: from it the cone's largest acceleration
stops the vehicle within half the horizon (5.8 m/s on ``ardrone`` at 1 s). Without it a step to
a waypoint 9 m away is planned as a jump at whatever the rotors give; flown through a forest by
one RTI step per tick, that plan tumbled the vehicle (109° of tilt) into the floor.

**Latency** (``latency_s``, a multiple of the control period, default 0). A command computed at
t acts from t + L (a ``[timing]`` fixed delay, docs/models.md#delays). With L > 0 the controller
predicts its state at t + L with its model and the inputs it issued over the last L (the ones
the plant is still to apply), and solves the OCP from there; with L = 0 (the default, also when
the plant has a delay: the comparison "without prediction") it solves from the measurement.

**Fall-back.** When the QP fails (an exit flag without a solution, a non-finite step) the step
is not taken and the shifted previous plan is flown: its first input, counted in ``stats()``
(``qp_failures``). After ``nodes`` failures in a row the plan is used up: the controller then
commands the hover thrusts and starts again from hover.

**Back-ends** (``backend``). ``numpy`` (the default, pip alone): the iteration of
:mod:`mjquad.control.rti`, its condensed QP solved by DAQP. ``acados``: the same OCP generated as C
by acados and iterated by its ``SQP_RTI`` with HPIPM (:mod:`mjquad.control.nmpc_acados`; the
``acados`` extra and a C compiler), ``acados_qp`` choosing HPIPM on the stages or on the condensed
QP. Everything around the iteration (the reference, the latency, the fall-back, the plan) is this
module's, for both; their per-tick times are in bench/bench_nmpc_acados.py.

**Obstacles: vertical cylinders only.** Each is one soft row per node, the centre's horizontal
distance to the cylinder's axis at least R + the hull's reach + ``obstacle_margin_m`` (a circle in
the plane, :mod:`mjquad.control.rti`): smooth, with a gradient everywhere outside the axis. A box
has no such smooth distance (its SDF has kinks along the diagonals of its footprint and a
gradient that jumps between faces, which a real-time iteration's one linearisation per tick
follows poorly), and a floating one (a gate's bar) is a 3-D row the OCP does not have: taken as
a circle in the plane it would close the gate it frames. A scenario with a box is refused when
the run is prepared (:func:`~mjquad.control.base.require_cylinders`: a one-line ConfigError, exit
2, nothing written); the sampling planners fly boxes.

**Tuning is physical.** Weights are integrated over time (1/(unit² s)), the inputs' weights are
on thrusts as fractions of the weight m g, the horizon is in seconds, and the tilt cone's default
is the one ``se3`` derives from the thrust-to-weight ratio (:func:`~mjquad.control.se3.tilt_limit_rad`),
so another vehicle or rate needs no retuning.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Any

import numpy as np

from mjquad.control import register
from mjquad.control.base import Controller, ControllerContext, RotorThrusts, require_cylinders
from mjquad.control.nmpc_acados import ACADOS_QP_SOLVERS, AcadosRTISolver, acados_available
from mjquad.control.obstacle_params import hull_reach_m
from mjquad.control.params import check_knobs, knob
from mjquad.control.rti import OcpGrid, OcpReference, OcpWeights, RTISolver, attitude_of_thrust
from mjquad.control.se3 import tilt_limit_rad
from mjquad.dynamics.plant import VehicleState
from mjquad.dynamics.rigid_body import QUAT, STATE_SIZE, RigidBodyModel, quat_log, quat_multiply
from mjquad.errors import ConfigError
from mjquad.reference.base import Reference

__all__ = ["BACKENDS", "NMPCParams", "NonlinearMPC", "reference_along"]

#: The OCP's solvers (``nmpc.backend``): numpy's real-time iteration (:class:`RTISolver`, the
#: default, pip alone) and acados' (:class:`~mjquad.control.nmpc_acados.AcadosRTISolver`, the
#: ``acados`` extra and a C compiler), the same OCP.
BACKENDS = ("numpy", "acados")

#: Two times are the same grid point when they differ by less than this [s] (the latency must be
#: a whole number of control periods, within rounding).
_TIME_TOL_S = 1e-9


@dataclasses.dataclass(frozen=True)
class NMPCParams:
    """The parameters of ``nmpc`` (docs/parameters.md), weights integrated over time."""

    horizon_s: float = knob(1.0, "s", "(0, 10]", doc="prediction horizon T_h")
    nodes: int = knob(20, "-", "[2, 200]", doc="shooting intervals N over the horizon (the first is the control period)")
    q_pos_xy: float = knob(400.0, "1/(m² s)", "[0, inf)", doc="weight on the horizontal position error")
    q_pos_z: float = knob(800.0, "1/(m² s)", "[0, inf)", doc="weight on the vertical position error")
    q_vel: float = knob(40.0, "s/m²", "[0, inf)", doc="weight on the velocity error")
    q_tilt: float = knob(10.0, "1/(rad² s)", "[0, inf)", doc="weight on the roll/pitch error against the reference's attitude")
    q_yaw: float = knob(20.0, "1/(rad² s)", "[0, inf)", doc="weight on the yaw error")
    q_rate: float = knob(0.5, "s/rad²", "[0, inf)", doc="weight on the body-rate error")
    terminal_s: float = knob(0.5, "s", "[0, inf)", doc="terminal weight: the state weights times this")
    r_input: float = knob(1.0, "1/s", "[0, inf)", doc="weight on each rotor's thrust off the reference's, as a fraction of m g")
    r_input_rate: float = knob(0.002, "s", "(0, inf)", doc="weight on each rotor's thrust rate, in m g per second")
    tilt_limit_deg: float | None = knob(None, "deg", "(0, 89]", doc="tilt cone (none: from the thrust-to-weight ratio, as se3)")
    thrust_margin: float = knob(0.8, "-", "(0, 1]", doc="fraction of the largest thrust that holds altitude at the derived tilt cone")
    tilt_cap_deg: float = knob(60.0, "deg", "(0, 89]", doc="cap on the derived tilt cone")
    cruise_speed_mps: float | None = knob(None, "m/s", "(0, inf)", doc="waypoints: fly to a far one at this speed (none: g tan(cone)·horizon/2)")
    obstacle_margin_m: float = knob(0.1, "m", "[0, inf)", doc="clearance kept from each obstacle's surface to the hull")
    slack_penalty: float = knob(1.0e4, "1/unit", "(0, inf)", doc="exact penalty ρ per unit of a soft constraint's violation")
    latency_s: float = knob(0.0, "s", "[0, 1]", doc="the plant's delay the controller predicts over (a multiple of the control period)")
    qp_max_iter: int = knob(1000, "-", "[1, inf)", doc="DAQP's iteration limit per QP")
    backend: str = knob("numpy", "-", None, doc="the OCP's solver: numpy (condensed QP by DAQP) or acados (SQP_RTI with HPIPM; the acados extra)")
    acados_qp: str = knob("partial", "-", None, doc="with backend=acados, HPIPM on the stages (partial) or on the condensed QP (full)")

    def __post_init__(self) -> None:
        check_knobs(self, "nmpc")
        if self.backend not in BACKENDS:
            raise ConfigError("nmpc.backend", f"expected one of {list(BACKENDS)}, got {self.backend!r}")
        if self.acados_qp not in ACADOS_QP_SOLVERS:
            raise ConfigError("nmpc.acados_qp", f"expected one of {list(ACADOS_QP_SOLVERS)}, got {self.acados_qp!r}")

    def weights(self, n_inputs: int) -> OcpWeights:
        """The OCP's :class:`~mjquad.control.rti.OcpWeights` for a vehicle of ``n_inputs`` actuators."""
        s = np.array([self.q_pos_xy, self.q_pos_xy, self.q_pos_z, *(self.q_vel,) * 3,
                      self.q_tilt, self.q_tilt, self.q_yaw, *(self.q_rate,) * 3])
        return OcpWeights(state=s, terminal=s * self.terminal_s, input=np.full(n_inputs, self.r_input),
                          input_rate=np.full(n_inputs, self.r_input_rate), slack=self.slack_penalty)


def reference_along(ref: Reference, times_s: np.ndarray, *, model: RigidBodyModel, hover: np.ndarray,
                    start_m: np.ndarray | None = None, cruise_speed_mps: float | None = None) -> OcpReference:
    """The OCP's reference at the node times (N + 1,) [s] (module docstring): states (N + 1, 13)
    and the inputs (N, n_u) that hold it.

    For a reference without feed-forward (waypoints, a formation's virtual point) and a cruise
    speed v_c, each node's target is where a point leaving ``start_m`` (the vehicle) at t_0 toward
    it at v_c would be, with that velocity, until it arrives: a far waypoint is then a flight at
    v_c rather than a jump the OCP would fly at whatever the rotors give.
    """
    g = model.gravity_mps2
    n1 = len(times_s)
    states = np.zeros((n1, STATE_SIZE))
    yaw = np.array([ref.yaw(float(t)) for t in times_s])
    if ref.feed_forward:
        p, v, a = ref.sample(times_s)
        f = a + np.array([0.0, 0.0, g])
        q = attitude_of_thrust(f, yaw)
        # body rates between consecutive nodes: Log(q_k⁻¹ ⊗ q_{k+1})/Δt_k, the last one held
        dq = quat_multiply(q[:-1] * np.array([1.0, -1.0, -1.0, -1.0]), q[1:])
        w = quat_log(dq) / np.diff(times_s)[:, None]
        states[:-1, 10:13] = w
        states[-1, 10:13] = w[-1]
        scale = np.linalg.norm(f[:-1], axis=1) / g
    else:
        p = ref.sample(times_s)[0]
        v = np.zeros_like(p)
        if cruise_speed_mps is not None and start_m is not None:
            d = p - start_m
            dist = np.linalg.norm(d, axis=1)
            reach = cruise_speed_mps * (times_s - times_s[0])
            far = dist > reach
            if far.any():
                u = d[far] / dist[far, None]
                p = p.copy()
                p[far] = start_m + u * reach[far, None]
                v[far] = cruise_speed_mps * u
        half = 0.5 * yaw
        q = np.stack([np.cos(half), np.zeros_like(half), np.zeros_like(half), np.sin(half)], axis=1)
        scale = np.ones(n1 - 1)
    states[:, 0:3], states[:, 3:6], states[:, QUAT] = p, v, q
    return OcpReference(states=states, inputs=scale[:, None] * hover[None, :])


@register("nmpc")
class NonlinearMPC(Controller):
    """Nonlinear MPC by real-time iteration (module docstring).

    Args:
        params: :class:`NMPCParams` (None: the defaults).

    I/O: ``compute`` takes the measured state (its COM position and velocity, quaternion w first,
    body rates) and the reference, and returns the rotor thrusts [N] to hold (RotorThrusts).
    """

    Params = NMPCParams

    def __init__(self, params: NMPCParams | None = None):
        self.params = params or NMPCParams()
        self._tilt_deg: float | None = self.params.tilt_limit_deg

    # ------------------------------------------------------------------ set-up

    def _latency_steps(self, ctx: ControllerContext) -> int:
        n = self.params.latency_s / ctx.control_dt_s
        if abs(n - round(n)) > _TIME_TOL_S / ctx.control_dt_s:
            raise ConfigError("nmpc.latency_s", f"expected a multiple of the control period {ctx.control_dt_s} s, "
                                                f"got {self.params.latency_s} s")
        return int(round(n))

    def check(self, ctx: ControllerContext) -> None:
        p = self.params
        require_cylinders(ctx, self.name)  # its clearance rows are cylinders' (module docstring)
        self._latency_steps(ctx)
        if p.horizon_s - ctx.control_dt_s * p.nodes < -_TIME_TOL_S and p.nodes > 1:
            raise ConfigError("nmpc.nodes", f"expected intervals no shorter than the control period {ctx.control_dt_s} s: "
                                            f"{p.nodes} nodes over {p.horizon_s} s are {p.horizon_s / p.nodes:.4g} s each")
        if ctx.params.allocation is None or ctx.params.ctrl_range is None:
            raise ConfigError("nmpc", f"vehicle {ctx.params.name} has no actuator allocation to predict with")
        if p.backend == "acados" and not acados_available():
            raise ConfigError("nmpc.backend", "acados is not installed: install the extra, pip install 'mjquad[acados]' "
                                              "(it also needs a C compiler, to build the solver it generates)")
        self._tilt_deg = math.degrees(self._tilt_limit_rad(ctx))  # known before the flight: prepare's warnings

    def _tilt_limit_rad(self, ctx: ControllerContext) -> float:
        p, vp = self.params, ctx.params
        if p.tilt_limit_deg is not None:
            return math.radians(p.tilt_limit_deg)
        u_max = float(np.sum(np.array(vp.ctrl_range, dtype=float)[:, 1] * np.array(vp.allocation, dtype=float)[0]))
        return tilt_limit_rad(thrust_to_weight=u_max / (vp.mass_kg * vp.gravity_mps2), margin=p.thrust_margin,
                              cap_deg=p.tilt_cap_deg)

    def reset(self, ctx: ControllerContext) -> None:
        p, vp = self.params, ctx.params
        self.check(ctx)
        self.dt_s = ctx.control_dt_s
        self.model = RigidBodyModel.from_vehicle(vp)
        self.hover = self.model.hover_input()
        self.grid = OcpGrid.build(p.horizon_s, p.nodes, min(self.dt_s, p.horizon_s / p.nodes) if p.nodes > 1 else p.horizon_s)
        tilt = self._tilt_limit_rad(ctx)
        self._tilt_deg = math.degrees(tilt)
        r_hull = hull_reach_m(vp.radius_m, vp.half_height_m, self._tilt_deg)
        obs = np.array([[o.center[0], o.center[1], o.radius + r_hull + p.obstacle_margin_m] for o in ctx.obstacles]).reshape(-1, 3)
        extra = {"qp": p.acados_qp} if p.backend == "acados" else {}
        solver = AcadosRTISolver if p.backend == "acados" else RTISolver
        self.solver = solver(self.model, self.grid, p.weights(self.model.input_size), shift_s=self.dt_s,
                             cos_tilt_min=math.cos(tilt), obstacles=obs, max_iter=p.qp_max_iter, **extra)
        # a far waypoint is flown at v_c = g tan(tilt_max)·T_h/2: from v_c the cone's acceleration
        # stops the vehicle within half the horizon, so every plan ends at rest with room to spare
        self.cruise_speed_mps = (p.cruise_speed_mps if p.cruise_speed_mps is not None
                                 else vp.gravity_mps2 * math.tan(tilt) * p.horizon_s / 2.0)
        self.n_latency = self._latency_steps(ctx)
        self.latency_s = self.n_latency * self.dt_s
        self._issued: collections.deque = collections.deque(maxlen=max(self.n_latency, 1))
        self.n_plan = max(1, int(round(p.horizon_s / self.dt_s)))
        # the plan's times (i + 1)·T from the tick, on the grid that starts at the latency
        plan_t = (np.arange(1, self.n_plan + 1) * self.dt_s - self.latency_s)
        self._plan_t = np.clip(plan_t, 0.0, self.grid.times_s[-1])
        self._t0 = 0.0
        self.ticks = self.qp_failures = self.consecutive_failures = self.restarts = self.daqp_ticks = 0
        self.qp_iterations: list[int] = []
        self._started = False

    # ------------------------------------------------------------------ the tick

    def _state(self, state: VehicleState) -> np.ndarray:
        return np.concatenate([state.pos, state.vel, state.quat, state.omega])

    def compute(self, t: float, state: VehicleState, ref: Reference) -> RotorThrusts:
        x0 = self._state(state)
        s = self.solver
        if not self._started:
            s.initialise(x0, self.hover)
            for _ in range(self.n_latency):
                self._issued.append(self.hover.copy())
            self._started = True
        else:
            s.shift()
        for u in list(self._issued)[-self.n_latency:] if self.n_latency else ():
            x0 = self.model.step(x0, u, self.dt_s)  # the state when this tick's command acts
        self._t0 = t + self.latency_s
        r = reference_along(ref, self._t0 + self.grid.times_s, model=self.model, hover=self.hover, start_m=x0[0:3],
                            cruise_speed_mps=self.cruise_speed_mps)
        res = s.iterate(x0, r)
        self.ticks += 1
        self.qp_iterations.append(res.iterations)
        self.daqp_ticks += res.iterations > 0
        if res.ok:
            self.consecutive_failures = 0
        else:
            self.qp_failures += 1
            self.consecutive_failures += 1
            if self.consecutive_failures >= self.grid.nodes:  # the shifted plan is used up
                s.initialise(x0, self.hover)
                self.restarts += 1
                self.consecutive_failures = 0
        u0 = s.u[0].copy()
        s.u_prev = u0
        if self.n_latency:
            self._issued.append(u0)
        return RotorThrusts(tuple(u0.tolist()))

    # ------------------------------------------------------------------ what it reports

    @property
    def tilt_limit_deg(self) -> float | None:
        return self._tilt_deg

    def tilt_limits(self) -> tuple[tuple[str, float], ...]:
        """Its tilt cone (the full model needs no other bound: no hover-linear limit)."""
        return () if self._tilt_deg is None else (("its tilt cone", float(self._tilt_deg)),)

    def plan_steps(self, ctx: ControllerContext) -> int:
        return max(1, int(round(self.params.horizon_s / ctx.control_dt_s)))

    def _plan_positions(self) -> np.ndarray:
        x = self.solver.x
        ts = self.grid.times_s
        return np.stack([np.interp(self._plan_t, ts, x[:, i]) for i in range(3)], axis=1)

    def plan(self) -> np.ndarray | None:
        if not self._started:
            return None
        return self._plan_positions()

    def planned_positions(self) -> tuple[float, float, np.ndarray] | None:
        if not self._started:
            return None
        return (self._t0 - self.latency_s, self.dt_s, self._plan_positions())

    def stats(self) -> dict[str, Any]:
        # the per-tick compute time is measured by the simulation (metrics.json: solve_time_*)
        return {
            "ticks": self.ticks,
            "qp_failures": self.qp_failures,
            "restarts": self.restarts,
            "qp_iterations_max": int(max(self.qp_iterations, default=0)),
            "qp_daqp_ticks": self.daqp_ticks,
            "nodes": self.params.nodes,
            "horizon_s": self.params.horizon_s,
            "tilt_limit_deg": self._tilt_deg,
            "cruise_speed_mps": self.cruise_speed_mps,
            "latency_s": self.params.latency_s,
        }
