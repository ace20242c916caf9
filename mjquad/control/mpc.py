"""``mpc``: position MPC (docs/controllers.md#position-mpc) with an inner attitude loop at the physics rate.

**Outer loop**, at the control period T (the scenario's ``control_dt_s``, 50 Hz by default):
the linear MPC of :mod:`mjquad.control.mpc_core` on the position model (A_T, B_T) of docs/models.md,
discretised by zero-order hold at T. Outputs (x, y, z); input u_T = (φ_d, θ_d, δf); the
reference is the schedule's preview r(k+i|k), i = Hw…Hp, so the controller sees each waypoint
switch coming and starts moving before it. The tilt is limited by a **range constraint**
|φ_d|, |θ_d| ≤ ``angle_limit_deg`` and the thrust change by |δf| ≤ ``thrust_delta_fraction``·m·g;
optional slew constraints limit how fast they may change.

**Yaw** (for ψ ≠ 0, the commanded horizontal acceleration is rotated by −ψ before it is mapped
to (φ, θ)). The horizontal model ẍ = g·θ, ÿ = −g·φ is isotropic, so at each tick the MPC
works in the yaw-aligned frame of the measured ψ: positions, velocities and the reference
preview are rotated by −ψ, and its inputs are then directly the body-frame angles — the world
acceleration rotated by −ψ, mapped to (φ, θ). The tilt constraint therefore limits the angles
the vehicle actually flies. The previous input u(k−1) is carried over as the world acceleration
it commanded, rotated into the new frame. With ψ = 0 every rotation is the identity.

**Inner loop**, at every physics step (``inner_loop = True``): the attitude terms of ``pd``
(:func:`mjquad.control.pd.attitude_terms`, gains in a
:class:`~mjquad.control.pd.PDGains`) track (φ_d, θ_d, ψ_d):

    τ̃φ = −σ(k_dφ·φ̇) − σ(k_pφ·(φ − φ_d)),   τ̃θ = −σ(k_dθ·θ̇) − σ(k_pθ·(θ − θ_d)),
    τ̃ψ = −σ(k_dψ·ψ̇) − σ(k_pψ·(ψ − ψ_d)),    u = (m·g + δf)/(cos φ·cos θ),

so the vertical thrust is m·g + δf as the model assumes.

**Trajectory feed-forward** (a reference with :attr:`~mjquad.reference.base.Reference.feed_forward`,
``MPCParams.feed_forward``). The model has position and velocity as its state and the tilt and
thrust change as its input, so the reference's acceleration is an input the MPC can be told in
advance: over the horizon, u_ff(k+i) = (−r̈′_y/g, r̈′_x/g, m·r̈_z), i = 0…Hp−1, where r̈ is the
reference's mean acceleration over the i-th held period, (ṙ(t+(i+1)T) − ṙ(t+iT))/T (with it the
model's velocity prediction of the reference is exact and its position one is exact to
T³·jerk/12 per step), rotated into the yaw-aligned frame (′). The MPC then decides only the
deviation ũ = u − u_ff:

- its model becomes x(k+1) = A x(k) + B (u_ff(k) + ũ(k)); the known part's response from rest,
  Y_ff = G·U_ff (G: the block lower-triangular Toeplitz matrix of C A^l B, built once), is
  moved to the reference, r(k+i|k) − Y_ff(i), so the core's prediction stays exact;
- its cost penalises Δũ, the moves away from the reference's own input, and Δũ = 0 beyond Hu
  keeps the deviation, not the input, constant for the rest of the horizon (holding the input
  itself over 1.9 s of a curve is what makes the preview-only MPC lag);
- the range constraint is shared: u_ff is clipped to ±c (c: the trajectory's largest
  acceleration as a tilt, r̈_h,max/g, and m·r̈_z,max for δf, at most 1 − MIN_FEEDBACK_FRACTION
  of the limit) and ũ gets the range ±(limit − c), so |u| ≤ limit holds at every tick as before
  (the core is rebuilt with those limits at the first tick that sees such a reference);
  slew limits, when set, bound Δũ;
- the reference velocity needs no term of its own: the velocity is part of the predicted state,
  and with u_ff the prediction follows the reference's velocity profile exactly;
- the inner attitude loop's D-term acts on η̇ − η̇_ff, with the feed-forward's tilt rate over the
  period, (u_ff(k+1) − u_ff(k))/T, bounded by b_d: the tilt command of a curve changes all the
  time, and the attitude loop (ω_a = 20 rad/s) would otherwise lag it by 2ζ/ω_a = 0.07 s.

On the 1 m/s circle of radius 1 m the tracking error after settling is about 0.31 m with the
position preview only and about 0.006 m with the feed-forward (docs/trajectories.md).

A composer that adds rows to the core (:class:`~mjquad.control.mpc_core.ExtraSpec`: the obstacle
MPC) linearises them about ``core.predict``, which knows nothing of u_ff: it keeps the position
preview only. For a piecewise-constant reference (waypoints) and a formation's virtual point
nothing changes, bit for bit.

**Fallbacks.** The core falls back to the shifted previous plan when OSQP fails; when even that
is exhausted it reports the safe input, which this controller turns into a *braking hover*:
level attitude plus a velocity damping a = −v/``safe_brake_time_s`` (clipped to the same range
limits), i.e. "stop where you are" rather than coasting on with zero tilt.

``mpc-att`` (:class:`AttitudeMPCController`) is the same position MPC with the inner loop
replaced by a linear MPC on the attitude model (A_R, B_R) at the physics rate.


Its parameters are in :mod:`mjquad.control.mpc_params`, its variants ``mpc-of`` and ``mpc-att`` in
:mod:`mjquad.control.mpc_variants`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from mjquad.control import authority, register
from mjquad.control.base import Command, Controller, ControllerContext
from mjquad.control.linear_model import position_model, with_acceleration_disturbance
from mjquad.control.mpc_core import SOURCE_SAFE, LinearMPC, Solution
from mjquad.control.mpc_params import MIN_FEEDBACK_FRACTION, MPCParams
from mjquad.control.pd import attitude_terms, sat
from mjquad.dynamics.plant import VehicleState
from mjquad.errors import ConfigError
from mjquad.reference.base import Reference

__all__ = [
    "rotate_xy",
    "MPCController",
]




#: ``Command(*fields)`` without the NamedTuple's Python-level ``__new__`` (the same object, built
#: as that ``__new__`` builds it; the inner loop makes one per vehicle and physics step).
_new_tuple = tuple.__new__


def rotate_xy(a: np.ndarray, c: float, s: float) -> np.ndarray:
    """Rotate the first two columns (x, y) of ``a`` (n, ≥ 2) in place by the angle whose cosine
    and sine are (c, s): x′ = c·x − s·y, y′ = c·y + s·x; the other columns stay. Returns ``a``.

    Four column operations (six when c ≠ 1), each element the same two products and one sum as
    ``c*x - s*y`` and ``s*x + c*y`` (a sum does not depend on the order of its terms), so the
    same bits. With c = 1 (|angle| below about 1e-8 rad, e.g. the 1e-17 rad of yaw of a level
    flight) c·x is x and the scaling is skipped.
    """
    x, y = a[:, 0], a[:, 1]
    sy = s * y
    sx = s * x
    if c != 1.0:
        x *= c
        y *= c
    x -= sy
    y += sx
    return a


def _rotate_input(u: np.ndarray, d: float) -> np.ndarray:
    """An input (φ [rad], θ [rad], δf [N]) of the frame of yaw ψ + d in the frame of ψ: the
    horizontal acceleration g·(θ, −φ) it commands, rotated by d.
    """
    if d == 0.0:
        return u
    cd, sd = math.cos(d), math.sin(d)
    ax, ay = u[1], -u[0]
    return np.array([-(sd * ax + cd * ay), cd * ax - sd * ay, u[2]])


def _merge(cls: type, params: Any, overrides: dict[str, Any]) -> Any:
    """``params`` (or the defaults) with fields replaced by ``overrides``."""
    p = params if params is not None else cls()
    if not isinstance(p, cls):
        raise ConfigError("mpc", f"expected {cls.__name__}, got {type(p).__name__}")
    unknown = set(overrides) - {f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise ConfigError("mpc", f"unknown option(s) {sorted(unknown)}; expected fields of {cls.__name__}")
    return dataclasses.replace(p, **overrides) if overrides else p


@register("mpc")
class MPCController(Controller):
    """Position MPC + inner attitude loop (see the module docstring).

    Args:
        params: the parameters (:class:`MPCParams`); the defaults if None.
        **overrides: fields of :class:`MPCParams` to replace, e.g. ``horizon_s=1.0``.

    Attributes (after ``reset``):
        core: the :class:`~mjquad.control.mpc_core.LinearMPC` on (A_T, B_T).
        last: the last step's :class:`~mjquad.control.mpc_core.Solution`.
        applied: (K, 3) every applied u_T = (φ_d [rad], θ_d [rad], δf [N]), one row per tick,
            in the yaw-aligned frame (what the inner loop tracked).
        previous_inputs: (K, 3) the u(k−1) each tick's MPC started from, so that
            applied − previous_inputs is the applied move Δu(k).

    Extending (the obstacle MPC): override :meth:`build_core` to pass an
    :class:`~mjquad.control.mpc_core.ExtraSpec` to the core, and :meth:`extra_step` to supply
    each tick's :class:`~mjquad.control.mpc_core.ExtraStep` (linear cost, row values and bounds,
    typically linearised about ``core.shifted_plan()`` predicted by ``core.predict``).
    """

    inner_loop = True
    Params = MPCParams
    hover_linear = True  # the position model about hover, ẍ = g·θ, ÿ = −g·φ (thesis §2.7)

    def __init__(self, params: MPCParams | None = None, **overrides: Any):
        self.params = _merge(MPCParams, params, overrides)

    # ------------------------------------------------------------------ set-up
    def fit_to_vehicle(self, ctx: ControllerContext) -> None:
        """Set ``fit`` and ``flown``: the parameters as requested where the vehicle has the angular
        authority their inner loop asks, else on a stretched time axis (:mod:`mjquad.control.authority`).
        """
        self.fit = authority.fit(ctx.params, authority.attitude_demand(self.params.attitude))
        self.flown = authority.fit_mpc_params(self.params, self.fit)

    def input_limits(self, ctx: ControllerContext) -> np.ndarray:
        """The range limits of u_T = (φ_d [rad], θ_d [rad], δf [N]), symmetric about 0."""
        p, vp = self.flown, ctx.params
        a = p.angle_limit_rad
        return np.array([a, a, p.thrust_delta_fraction * vp.mass_kg * vp.gravity_mps2])

    def build_core(self, ctx: ControllerContext, u_limit: np.ndarray | None = None, **core_kwargs: Any) -> LinearMPC:
        """The LinearMPC of this controller for a vehicle; ``core_kwargs`` go to LinearMPC.
        ``u_limit`` replaces the range limits of :meth:`input_limits` (the feedback's share
        when a trajectory's feed-forward takes the rest).
        """
        p = self.flown
        vp = ctx.params
        cont = position_model(vp)
        if p.disturbance_gain > 0.0:
            cont = with_acceleration_disturbance(cont)
        model = cont.discretise(ctx.control_dt_s)
        u_lim = self.input_limits(ctx) if u_limit is None else np.asarray(u_limit, dtype=float)
        du_lim = np.full(3, np.inf)
        if p.tilt_slew_degps is not None:
            du_lim[:2] = math.radians(p.tilt_slew_degps) * ctx.control_dt_s
        if p.thrust_slew_n_s is not None:
            du_lim[2] = p.thrust_slew_n_s * ctx.control_dt_s
        self.hp, self.hu = p.steps(ctx.control_dt_s)
        Q, R = p.step_weights(ctx.control_dt_s)
        return LinearMPC(
            model,
            self.hp,
            self.hu,
            p.hw,
            Q=Q,
            R=R,
            u_min=-u_lim,
            u_max=u_lim,
            du_min=-du_lim,
            du_max=du_lim,
            u_safe=np.zeros(3),
            settings=p.solver_settings,
            **core_kwargs,
        )

    def reset(self, ctx: ControllerContext) -> None:
        self.ctx = ctx
        vp = ctx.params
        self.weight_n = vp.mass_kg * vp.gravity_mps2
        self.mass_kg = vp.mass_kg
        self.g = vp.gravity_mps2
        self.dt = ctx.control_dt_s
        self.fit_to_vehicle(ctx)
        self.core = self.build_core(ctx)
        lim = self.core.u_max[0]
        self._u_lim = lim.copy()
        self.phi_d = 0.0  # [rad]
        self.theta_d = 0.0  # [rad]
        self.delta_f = 0.0  # [N]
        self._lift_n = self.weight_n  # m·g + δf [N]
        self.psi_d = 0.0  # [rad]
        self._psi_cmd = 0.0  # yaw [rad] of the frame the held command was computed in
        self.last: Solution | None = None
        self._plan_inputs: tuple | None = None
        self._plan: tuple | None = None
        self._pos_rows: tuple | None = None
        self._applied: list[tuple[float, float, float]] = []
        self._prev: list[tuple[float, float, float]] = []
        self._sources: dict[str, int] = {}
        self._ref_idx = slice(self.flown.hw - 1, None)
        self.d_hat = np.zeros(3)  # disturbance estimate [m/s²], world frame (disturbance_gain > 0)
        self._obs_prev: tuple[np.ndarray, tuple] | None = None  # (velocity, attitude) at tick k−1
        self._ff: bool | None = None  # trajectory feed-forward on; decided at the first tick
        self._ff_prev = np.zeros(3)  # u_ff(k−1) (φ [rad], θ [rad], δf [N]) in the frame of _psi_cmd
        self._ff_resp: np.ndarray | None = None  # this tick's Y_ff, (Hp, 3) [m]
        self._ff_clipped = 0  # ticks whose feed-forward over the horizon was clipped somewhere to its share
        self._ff_rate: tuple[float, float] | None = None  # (φ̇_ff, θ̇_ff) [rad/s] for the inner loop

    # ------------------------------------------------------------------ feed-forward
    def start_feed_forward(self, ref: Reference) -> bool:
        """Decide at the first tick whether this flight uses the trajectory feed-forward (see the
        module docstring) and, if so, rebuild the core with the feedback's share of the range
        and build the response matrix G.
        """
        on = (self.params.feed_forward and ref.feed_forward and self.core.extra is None
              and hasattr(ref, "peak_acceleration_mps2"))
        if not on:
            return False
        lim = self.input_limits(self.ctx)
        a_h, a_z = ref.peak_acceleration_mps2()
        need = np.array([a_h / self.g, a_h / self.g, self.mass_kg * a_z])  # (φ, θ, δf) at the peak
        cap = np.minimum(need, (1.0 - MIN_FEEDBACK_FRACTION) * lim)
        self._ff_cap = cap
        self.core = self.build_core(self.ctx, u_limit=lim - cap)
        self._u_lim = self.core.u_max[0].copy()
        model, hp = self.core.model, self.hp
        Cm = model.C[:3]  # the cost outputs of the position model are the positions
        blocks = np.empty((hp, 3, model.n_inputs))
        Al_B = model.B.copy()
        for l_ in range(hp):  # C A^l B, by recursion
            blocks[l_] = Cm @ Al_B
            Al_B = model.A @ Al_B
        m = model.n_inputs
        G = np.zeros((hp * 3, hp * m))
        for i in range(hp):  # position at step i+1 from the inputs of steps 0..i
            for j in range(i + 1):
                G[3 * i: 3 * i + 3, m * j: m * j + m] = blocks[i - j]
        self._ff_G = G
        self._ff_steps = np.arange(hp + 1, dtype=float)
        return True

    def feed_forward_inputs(self, t: float, ref: Reference, psi: float, *, v: np.ndarray | None = None) -> np.ndarray:
        """u_ff(k+i), i = 0…Hp−1, (Hp, 3) in the yaw-aligned frame of ψ, clipped to its share.

        ``v``: the reference's velocities ṙ(t + i·T), i = 0…Hp [m/s], when the caller has
        sampled them already (:meth:`compute` does, once per tick, with the positions).
        """
        if v is None:
            v = ref.sample(t + self.dt * self._ff_steps)[1]
        a = np.diff(v, axis=0) / self.dt  # mean acceleration over each held period [m/s²]
        c, s = math.cos(psi), math.sin(psi)
        u = np.empty((self.hp, 3))
        u[:, 0] = -(-s * a[:, 0] + c * a[:, 1]) / self.g
        u[:, 1] = (c * a[:, 0] + s * a[:, 1]) / self.g
        u[:, 2] = self.mass_kg * a[:, 2]
        cap = self._ff_cap
        if (np.abs(u) > cap).any():
            self._ff_clipped += 1
            np.clip(u, -cap, cap, out=u)
        return u

    # ------------------------------------------------------------------ outer loop
    def mpc_inputs(self, t: float, state: VehicleState, ref: Reference,
                   *,
                   preview: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x(k), u(k−1) and the reference stack r(k+i|k), i = Hw…Hp, in the yaw-aligned frame.

        ``preview``: r(t + i·T), i = 1…Hp [m], when the caller has sampled it already; else
        ``ref.preview``.
        """
        psi = float(state.euler[2])
        px, py, pz = state.pos.tolist()
        vx, vy, vz = state.vel.tolist()
        r = (ref.preview(t, self.dt, self.hp) if preview is None else preview)[self._ref_idx]
        lam = self.params.disturbance_gain
        if lam > 0.0:
            self.observe(state)
            dx, dy, dz = self.d_hat.tolist()
        if psi == 0.0:
            x = np.array([px, py, pz, vx, vy, vz, dx, dy, dz] if lam > 0.0 else [px, py, pz, vx, vy, vz])
            T = r
        else:
            c, s = math.cos(psi), math.sin(psi)
            x = np.array([c * px + s * py, -s * px + c * py, pz, c * vx + s * vy, -s * vx + c * vy, vz])
            if lam > 0.0:
                x = np.concatenate([x, [c * dx + s * dy, -s * dx + c * dy, dz]])
            T = rotate_xy(r.copy(), c, -s)
        # u(k−1): the held tilt commanded the horizontal acceleration g·(θ, −φ) in the frame of
        # yaw _psi_cmd; the same acceleration in the frame of ψ
        d = self._psi_cmd - psi
        if d == 0.0:
            u_prev = np.array([self.phi_d, self.theta_d, self.delta_f])
        else:
            cd, sd = math.cos(d), math.sin(d)
            ax, ay = self.theta_d, -self.phi_d
            u_prev = np.array([-(sd * ax + cd * ay), cd * ax - sd * ay, self.delta_f])
        return x, u_prev, T

    def thrust_acceleration(self, phi: float, theta: float, psi: float) -> np.ndarray:
        """World acceleration [m/s²] of the thrust the inner loop commands at attitude η,
        u = (m g + δf)/(cos φ cos θ) along body z, minus gravity, with the held δf.
        """
        k = (self.g + self.delta_f / self.mass_kg) / (math.cos(phi) * math.cos(theta))
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        return np.array([k * (cp * st * cf + sp * sf), k * (sp * st * cf - cp * sf), k * ct * cf - self.g])

    def observe(self, state: VehicleState) -> None:
        """Update the disturbance estimate d̂ from this tick's measured state (see MPCParams).

        Over the last period the thrust acceleration is taken as the mean of its values at the
        measured attitudes of both ends, with the δf held over that period.
        """
        eta = tuple(float(a) for a in state.euler)
        if self._obs_prev is not None:
            v0, eta0 = self._obs_prev
            acc = 0.5 * (self.thrust_acceleration(*eta0) + self.thrust_acceleration(*eta))
            v_pred = v0 + self.dt * (acc + self.d_hat)
            self.d_hat = self.d_hat + (self.params.disturbance_gain / self.dt) * (state.vel - v_pred)
        self._obs_prev = (state.vel.copy(), eta)

    def extra_step(self, t: float, x: np.ndarray, u_prev: np.ndarray, T: np.ndarray, state: VehicleState):
        """This tick's :class:`~mjquad.control.mpc_core.ExtraStep` (None here; composers override)."""
        return None

    def try_shortcut(self) -> bool:
        """Whether this tick's solve tries the unconstrained shortcut first (asked after
        :meth:`extra_step`; True here; a composer that expects its rows active says False).
        """
        return True

    def solve_step(self, t: float, x: np.ndarray, u_prev: np.ndarray, T: np.ndarray, state: VehicleState) -> Solution:
        """One MPC step: the core's solve with this tick's extra values (override to swap solvers)."""
        ex = self.extra_step(t, x, u_prev, T, state)
        return self.core.solve(x, u_prev, T, ex, t=t, try_shortcut=self.try_shortcut())

    def compute(self, t: float, state: VehicleState, ref: Reference) -> Command | None:
        if self._ff is None:
            self._ff = self.start_feed_forward(ref)
        if self._ff:  # one evaluation of the trajectory per tick: r(t + i·T) and ṙ(t + i·T), i = 0…Hp
            p, v, _ = ref.sample(t + self.dt * self._ff_steps)
            x, u_prev, T = self.mpc_inputs(t, state, ref, preview=p[1:])
            return self._compute_feed_forward(t, state, ref, x, u_prev, T, float(state.euler[2]), v)
        x, u_prev, T = self.mpc_inputs(t, state, ref)
        psi = float(state.euler[2])
        sol = self.solve_step(t, x, u_prev, T, state)
        u = sol.u
        if sol.source == SOURCE_SAFE:
            u = self.braking_hover(x)
        self._prev.append(tuple(u_prev.tolist()))
        self.hold(u, psi, ref.yaw(t))
        self.last = sol
        self._plan_inputs = (t, x, u_prev, sol.du, psi)
        self._plan = None
        self._sources[sol.source] = self._sources.get(sol.source, 0) + 1
        return None

    def _compute_feed_forward(self, t, state, ref, x, u_prev, T, psi, v=None) -> None:
        """One tick with the trajectory feed-forward: the core decides ũ = u − u_ff against the
        reference less the feed-forward's own response (see the module docstring); ``v`` as
        for :meth:`feed_forward_inputs`.
        """
        U = self.feed_forward_inputs(t, ref, psi, v=v)
        resp = (self._ff_G @ U.reshape(-1)).reshape(self.hp, 3)
        ff_prev = _rotate_input(self._ff_prev, self._psi_cmd - psi)
        du_prev = u_prev - ff_prev
        sol = self.solve_step(t, x, du_prev, T - resp[self._ref_idx], state)
        if sol.source == SOURCE_SAFE:
            u, ff0 = self.braking_hover(x), np.zeros(3)
        else:
            u, ff0 = sol.u + U[0], U[0]
        self._prev.append(tuple(u_prev.tolist()))
        self.hold(u, psi, ref.yaw(t))
        self._ff_prev = ff0
        # the tilt rate of the feed-forward over this period [rad/s], for the inner loop's D-term
        self._ff_rate = None
        if sol.source != SOURCE_SAFE and self.hp > 1:
            self._ff_rate = ((U[1, 0] - U[0, 0]) / self.dt, (U[1, 1] - U[0, 1]) / self.dt)
        self.last = sol
        self._plan_inputs = (t, x, du_prev, sol.du, psi)
        self._ff_resp = resp
        self._plan = None
        self._sources[sol.source] = self._sources.get(sol.source, 0) + 1
        return None

    def planned_positions(self) -> tuple[float, float, np.ndarray] | None:
        """The last tick's predicted positions x̂(k+i|k), i = 1…Hp, in the world frame.

        Computed on request from the stored solve (x, u(k−1), ΔU), rotated back from the
        yaw-aligned frame the MPC worked in.
        """
        if self._plan_inputs is None:
            return None
        if self._plan is None:  # computed once per tick, for however many followers ask
            t, x, u_prev, du, psi = self._plan_inputs
            core = self.core
            if self._pos_rows is None or self._pos_rows[0] is not core:  # the position rows of predict's matrices
                rows = (np.arange(core.hp)[:, None] * core.n + np.arange(3)).reshape(-1)
                self._pos_rows = (core, *(np.ascontiguousarray(M[rows]) for M in (core.Psi, core.Upsilon, core.Theta)),
                                  np.empty(len(rows)))  # and a buffer for the second and third products
            _, Pp, Up, Tp, term = self._pos_rows
            # = predict(x, u_prev, du)[:, 0:3], the same operations on fewer rows (np.dot: the same
            # BLAS product as @, with less of numpy's overhead around it)
            pos = np.dot(Pp, x)
            pos += np.dot(Up, u_prev, out=term)
            pos += np.dot(Tp, du.reshape(-1), out=term)
            pos = pos.reshape(core.hp, 3)
            if self._ff:  # the feed-forward input's own response (u_prev, du: the deviation ũ)
                pos = pos + self._ff_resp
            if psi != 0.0:
                rotate_xy(pos, math.cos(psi), math.sin(psi))
            self._plan = (t, self.dt, pos)
        return self._plan

    def plan_steps(self, ctx: ControllerContext) -> int:
        """Hp: the plan holds the prediction horizon's positions."""
        return self.params.steps(ctx.control_dt_s)[0]

    def plan(self) -> np.ndarray | None:
        """The positions of :meth:`planned_positions` (Hp, 3) [m], world frame."""
        p = self.planned_positions()
        return None if p is None else p[2]

    def braking_hover(self, x: np.ndarray) -> np.ndarray:
        """Level hover that damps the velocity, a = −v/τ, within the range limits (u_T)."""
        tau = self.flown.safe_brake_time_s
        ax, ay, az = -x[3] / tau, -x[4] / tau, -x[5] / tau
        u = np.array([-ay / self.g, ax / self.g, self.mass_kg * az])  # ÿ = −gφ, ẍ = gθ, z̈ = δf/m
        return np.clip(u, -self._u_lim, self._u_lim)

    def hold(self, u: np.ndarray, psi: float, psi_d: float) -> None:
        """Hold u_T = (φ_d, θ_d, δf) for the inner loop (computed in the frame of yaw ψ)."""
        self.phi_d, self.theta_d, self.delta_f = u.tolist()
        self._lift_n = self.weight_n + self.delta_f  # m·g + δf [N], the vertical thrust asked of the inner loop
        self._psi_cmd = psi
        self.psi_d = psi_d
        self._applied.append((self.phi_d, self.theta_d, self.delta_f))

    # ------------------------------------------------------------------ inner loop
    def inner(self, phi: float, theta: float, psi: float, dphi: float, dtheta: float, dpsi: float) -> Command:
        acc_phi, acc_theta, acc_psi = attitude_terms(
            self.flown.attitude, phi, theta, psi, dphi, dtheta, dpsi, self.phi_d, self.theta_d, self.psi_d
        )
        if self._ff_rate is not None:  # the D-term acts on η̇ − η̇_ff (trajectory feed-forward only)
            g = self.flown.attitude
            acc_phi += sat(g.kd_att * self._ff_rate[0], g.b_d_att)
            acc_theta += sat(g.kd_att * self._ff_rate[1], g.b_d_att)
        return _new_tuple(Command, (self._lift_n / (math.cos(phi) * math.cos(theta)), acc_phi, acc_theta, acc_psi))

    # ------------------------------------------------------------------ reporting
    @property
    def applied(self) -> np.ndarray:
        """(K, 3) u_T = (φ_d [rad], θ_d [rad], δf [N]) applied at each tick."""
        return np.array(self._applied, dtype=float).reshape(-1, 3)

    @property
    def previous_inputs(self) -> np.ndarray:
        """(K, 3) u(k−1) as each tick's MPC saw it (the previous command in this tick's frame)."""
        return np.array(self._prev, dtype=float).reshape(-1, 3)

    @property
    def angle_limit_deg(self) -> float:
        """The range constraint on φ_d and θ_d [deg] (drawn on the angle plot), as flown (after
        :meth:`reset`) or requested.
        """
        return getattr(self, "flown", self.params).angle_limit_deg

    def stats(self) -> dict[str, Any]:
        p = getattr(self, "flown", self.params)
        out: dict[str, Any] = self.core.stats() if hasattr(self, "core") else {}
        out["control_ticks"] = len(getattr(self, "_applied", ()))
        out["input_sources"] = dict(sorted(getattr(self, "_sources", {}).items()))
        out["horizons"] = {"hp": getattr(self, "hp", None), "hu": getattr(self, "hu", None), "hw": p.hw,
                           "horizon_s": p.horizon_s, "control_horizon_s": p.control_horizon_s, "control_dt_s": getattr(self, "dt", None)}
        if hasattr(self, "fit"):
            out["attitude_fit"] = self.fit.as_dict()
        if getattr(self, "_ff", None):
            out["feed_forward"] = {"tilt_cap_deg": math.degrees(float(self._ff_cap[1])),
                                   "thrust_cap_n": float(self._ff_cap[2]), "clipped_ticks": self._ff_clipped}
        if p.disturbance_gain > 0.0 and hasattr(self, "d_hat"):
            out["disturbance_estimate_mps2"] = [float(v) for v in self.d_hat]  # at the end of the flight
        return out
