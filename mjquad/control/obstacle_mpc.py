"""``obstacle-mpc``: the position MPC of :mod:`mjquad.control.mpc` with the thesis' obstacle cost
(thesis §6.2; docs/controllers.md) and a softened clearance constraint, for any number of vertical cylinders.

It subclasses :class:`~mjquad.control.mpc.MPCController` and adds, through the core's
:class:`~mjquad.control.mpc_core.ExtraSpec`/:class:`~mjquad.control.mpc_core.ExtraStep`
extensions, a linear cost on ΔU and a fixed block of half-plane rows with one slack per
obstacle. The obstacles are ``ctx.obstacles``, the same objects MuJoCo collides with.

**Distance, counting the vehicle's radius.** For an obstacle j (axis c_j, radius R_j) and a
horizontal position p, the thesis' l_s = ‖p − c_j‖ − R_j is taken from the *hull*, not from the
vehicle's centre:

    l_s(p) = ‖p − c_j‖ − R_j − r_hull,   r_hull = r_v + h_v·sin(α_lim),

r_v and h_v the collision hull's radius and half-height (read from the MJCF, 0.26 m and 0.04 m)
and α_lim the MPC's tilt limit: a hull tilted by α reaches r_v + h_v·sin α from its centre
(:func:`mjquad.flight.metrics.clearance` uses the same bound), so l_s is the clearance that metric
reports, and d_D, d_M and the margin are hull-to-surface gaps. The circles drawn on the xy plot
(:meth:`ObstacleMPCController.danger_radius_m`, :meth:`~ObstacleMPCController.dm_radius_m`) are
where the vehicle's *centre* is when its hull is at that gap: R_j + r_hull + d about c_j. The
cylinders are treated as infinitely tall (a vehicle never plans to fly over one).

**The thesis' cost** (6.19): J = V + L, L = Σ_j Σ_{s=1}^{Np} −a·(l_s(k+s|k) − d_M) over the
predicted steps inside the danger zone (l_s < d_D), 0 outside. Because L is to be minimised,
−a·(l_s − d_M) = a·(d_M − l_s) is "the distance still to go to the second edge d_M", which the
seed says the cost reduces: it is non-negative for every point of the zone only if d_M ≥ d_D, so
d_M < d_D is rejected (the cost would then *reward* entering the zone, with a downward jump of
a·(d_D − d_M) at its edge). Within the zone L's gradient is −a·∇l_s, independent of d_M; d_M sets
the step a·(d_M − d_D) ≥ 0 at the edge and the value of L, not the minimiser of the step's QP.

**Kept a QP** by linearising l_s about the previous step's plan continued (the core's
``shifted_plan()``, predicted with ``predict``; on the first tick the held input, ΔU = 0): with
p̄_s that prediction and n_s = (p̄_s − c_j)/‖p̄_s − c_j‖ the gradient of l_s (the unit vector
from the obstacle's axis), l_s(p_s) ≈ l_s(p̄_s) + n_sᵀ(p_s − p̄_s), and p_s = p_free,s + Θ_s·ΔU
(Θ_s the x, y rows of the core's Θ at step s). The zone membership is taken at p̄_s, so

    L ≈ const + q_duᵀ·ΔU,   q_du = −a · Σ_{j, s: l_s(p̄_s) < d_D} Θ_sᵀ·n_s,

the ``ExtraStep.q_du`` term. The core's unconstrained shortcut stays exact with it.

**Clearance constraint** (softened half-planes). For each obstacle and each step s of
``constraint_times_s`` one row

    n_sᵀ·(p_s − c_j) + σ_j ≥ R_j + r_hull + margin + backoff,   σ_j ≥ 0,

with one slack σ_j per obstacle (shared by its rows: it is the largest violation), costing
w_σ·σ_j² + w_σ1·σ_j. Since ‖p − c‖ ≥ n̄ᵀ(p − c) for any unit n̄, a row met with σ = 0
guarantees the distance, whatever n̄ (the half-plane is an inner approximation of the free
space). The number of rows (obstacles × ``constraint_times_s``) and their non-zero pattern (the
φ_d, θ_d columns of Δu(k+i|k), i < min(s, Hu)) are fixed at reset, so OSQP's structure never
changes. An obstacle is *engaged* from the tick some point of the linearised prediction, or the
vehicle itself, enters its danger zone until the whole prediction is
:data:`RELEASE_HYSTERESIS_M` outside it again; only then are its penalty and rows computed. The
rows of an obstacle that is not engaged get no bounds (inactive), so far from the obstacles the
controller is the plain MPC, the shortcut included. A row keeps the normal OSQP has until the
fresh one has turned by more than :data:`ROW_REFRESH_DEG` (only its bound is updated each tick:
any unit normal gives a valid half-plane, and new row values cost OSQP a KKT refactorisation).
``backoff_m`` tightens the rows by what the model does not see: the inner attitude loop's lag
and the path between control ticks. While an obstacle stays engaged and the last tick's answer
was the QP's, the core is asked to skip the shortcut's test (``try_shortcut``): it would almost
always fail, and the QP's answer is the same minimiser.

**Head-on tie-break.** When start, obstacle and goal are on one line, n_s points straight back
along the path, the half-plane is a wall across it and both L and V pull along the line: the
MPC would brake in front of the obstacle and stay there. Two rules, both deterministic and
continuous in the linearisation point while a side is held, break the symmetry:

1. *Side.* When an obstacle becomes engaged, the direction of travel t (from the vehicle to the
   last point of the reference preview; the velocity if that is shorter than 1 mm; else the
   last one) and a side ς = ±1 are latched for it: the side of the line of travel the vehicle
   is on, ς = sign((p − c)·t⊥) with t⊥ = t turned +90° (left), or the **left** side (ς = +1)
   when that lateral offset is below ``tie_break_offset_m``. Both are held until the obstacle
   is released, so the side cannot flip back and forth. There is a tie to break only when the
   obstacle lies between the vehicle and its target, 0 < (c − p)·t < |target − p|: otherwise
   (an obstacle behind the vehicle, or beyond its target), and from the tick the vehicle is
   abeam of the obstacle, (p − c)·t ≥ 0, its normals are the true gradients (``PASSED``).
2. *Cone.* Let γ_s be the angle of p̄_s − c_j measured from −t towards the side ς. Normals with
   γ_s within [γ_min, 180° − γ_min] (γ_min = ``tie_break_deg``) are the true gradients; those
   closer to the line of travel are turned to γ_min (in front) or 180° − γ_min (behind), and
   those on the other side are mapped linearly onto [γ_min, 180° − γ_min] (γ → γ_min + |γ|/180°
   ·(180° − 2γ_min)), which is continuous in γ. The turned normal gives L a component along ±t⊥
   and makes the half-plane a ramp the tracking cost slides the plan along, towards side ς.
   The rows stay conservative (a turned unit normal is still a valid half-plane): straight in
   front of or behind the obstacle they keep the centre 1/cos γ_min times further away.

**Angles.** The thesis reports angles near ±6° on this flight; the default tilt limit of this
controller is therefore 6° (the MPC's own range constraint, exposed as ``angle_limit_deg``).

**Statistics** (``stats()``, into ``metrics.json`` under ``solver``): the MPC's, plus
``obstacle_penalty_steps`` (ticks where L was non-zero), ``obstacle_engaged_steps``,
``obstacle_constraint_active_steps`` (ticks where a clearance row was binding, within
:data:`ACTIVE_TOL_M`, or its slack positive), ``obstacle_slack_steps`` (ticks with a slack above
:data:`SLACK_TOL_M`), ``max_obstacle_slack_m``, ``obstacle_row_refreshes`` (ticks with new row
values) and ``obstacle_sides`` (per obstacle, the state latched at each engagement: +1 left, −1
right, 2 no tie to break).

**Cylinders only.** The method is the thesis': a clearance to a vertical cylinder's axis, a
circle in the plane, linearised about the plan, with a side latched per obstacle. A box has no
axis to keep a distance from and no side of its own to latch (a gate's bars are four boxes with
one opening between them, to be flown *through*, which no choice of a side per obstacle can
express); supporting it would be another method, not the thesis'. A scenario with a box is
therefore refused when the run is prepared (:func:`~mjquad.control.base.require_cylinders`: a
one-line ConfigError, exit 2, nothing written) rather than flown as if the box were not there.

**Limitations.** Sides are chosen per obstacle: two obstacles whose grown circles
(R + r_hull + margin) overlap across the path, each held to the side of the gap, leave no room,
and the vehicle stops in front of them (the rows hold; it does not collide). A goal inside a
danger zone is never reached exactly: the thesis' L pushes every predicted point out of the zone,
so the vehicle settles where that push and the tracking cost balance.


Its parameters are in :mod:`mjquad.control.obstacle_params`.
"""

from __future__ import annotations

import cmath
import dataclasses
import math
from typing import Any

import numpy as np

from mjquad.control import register
from mjquad.control.base import ControllerContext, DangerZone, require_cylinders
from mjquad.control.mpc import MPCController
from mjquad.control.mpc_core import SOURCE_QP, ExtraSpec, ExtraStep, LinearMPC, Solution, any_true, max_of, min_of
from mjquad.control.mpc_params import MPCParams
from mjquad.control.obstacle_params import THESIS_OBSTACLE_ANGLE_DEG, ObstacleMPCParams, ObstacleParams, _split_overrides, hull_reach_m
from mjquad.dynamics.plant import VehicleState
from mjquad.errors import ConfigError
from mjquad.scenario import DEFAULT_CONTROL_DT_S, Obstacle

__all__ = [
    "ACTIVE_TOL_M",
    "SLACK_TOL_M",
    "RELEASE_HYSTERESIS_M",
    "ROW_REFRESH_DEG",
    "PASSED",
    "thesis_penalty",
    "ObstacleMPCController",
]




#: A clearance row counts as binding when within this of its bound [m] (OSQP's eps is 1e-6).
ACTIVE_TOL_M = 1e-5


#: A slack counts as used above this [m] (the core's default acceptance tolerance).
SLACK_TOL_M = 1e-4


#: An obstacle is released (its side forgotten) when the whole prediction is this much [m]
#: outside its danger zone: hysteresis, so that a prediction grazing the zone's edge does not
#: latch and release it tick after tick.
RELEASE_HYSTERESIS_M = 0.2


#: A clearance row keeps the normal OSQP holds until the fresh one has turned by more than this
#: [deg]: any unit normal gives a valid (conservative) half-plane, so only the bound is updated
#: (cheap), and new row values (a KKT refactorisation on OSQP's next solve) are sent less often.
#: A normal off by 10° asks for 1/cos 10° − 1 = 1.5% more distance (8 mm at 0.55 m).
ROW_REFRESH_DEG = 10.0


#: ``sides`` value of an engaged obstacle the vehicle is abeam of or past (true gradients).
PASSED = 2


#: Shortest reference-preview or velocity vector [m, m/s] that defines a direction of travel.
_MIN_DIRECTION = 1e-3


def thesis_penalty(p_xy: np.ndarray, obstacles, r_hull: float, danger_m: float, dm_m: float, a: float) -> float:
    """The thesis' L (6.19) for predicted positions ``p_xy`` (N, 2) [m] and several obstacles.

    L = Σ_j Σ_s −a·(l_s − d_M) over the points with l_s < d_D, l_s = ‖p_s − c_j‖ − R_j − r_hull.
    """
    p = np.asarray(p_xy, dtype=float).reshape(-1, 2)
    total = 0.0
    for o in obstacles:
        ls = np.hypot(p[:, 0] - o.center[0], p[:, 1] - o.center[1]) - o.radius - r_hull
        inside = ls < danger_m
        total += float(np.sum(-a * (ls[inside] - dm_m)))
    return total


@register("obstacle-mpc")
class ObstacleMPCController(MPCController):
    """``mpc`` plus the thesis' obstacle cost and softened clearance rows (module docstring).

    Args:
        params: the position MPC's :class:`~mjquad.control.mpc_params.MPCParams`; default: its
            defaults with ``angle_limit_deg`` = :data:`THESIS_OBSTACLE_ANGLE_DEG` (6°).
        obstacle: the obstacle terms' :class:`ObstacleParams`; default: its defaults.
        **overrides: fields of either dataclass to replace (their names are disjoint).

    Attributes (after ``reset``):
        r_hull: the hull's horizontal reach r_hull [m] (counted in every l_s).
        sides: (n_obstacles,) the side held for each obstacle (+1 left, −1 right, 0 none).
        last_extra: the last tick's :class:`~mjquad.control.mpc_core.ExtraStep` (or None).
    """

    Params = (ObstacleMPCParams, ObstacleParams)

    def __init__(self, params: MPCParams | None = None, obstacle: ObstacleParams | None = None, **overrides: Any):
        mpc_over, obs_over = _split_overrides(overrides)
        p = params if params is not None else MPCParams(angle_limit_deg=THESIS_OBSTACLE_ANGLE_DEG)
        if not isinstance(p, MPCParams):
            raise ConfigError("obstacle-mpc.params", f"expected MPCParams, got {type(p).__name__}")
        self.params = dataclasses.replace(p, **mpc_over) if mpc_over else p
        o = obstacle if obstacle is not None else ObstacleParams()
        if not isinstance(o, ObstacleParams):
            raise ConfigError("obstacle-mpc.obstacle", f"expected ObstacleParams, got {type(o).__name__}")
        self.obstacle = dataclasses.replace(o, **obs_over) if obs_over else o
        self._check_steps(DEFAULT_CONTROL_DT_S)

    def _check_steps(self, dt_s: float) -> tuple[int, int]:
        """(Hp, Hu) at control period ``dt_s``; the obstacle's times checked against the horizon and
        turned into steps (``self._steps``, ``self._npen``).
        """
        hp, hu = getattr(self, "flown", self.params).steps(dt_s)
        self._steps, self._npen = self.obstacle.steps_at(dt_s, hp)
        return hp, hu

    # ------------------------------------------------------------------ set-up
    def check(self, ctx: ControllerContext) -> None:
        super().check(ctx)
        require_cylinders(ctx, self.name)  # the method's obstacles are cylinders (module docstring)

    def build_core(self, ctx: ControllerContext, **core_kwargs: Any) -> LinearMPC:
        """The MPC's core with a block of half-plane rows and one slack per obstacle."""
        self._obstacles: tuple[Obstacle, ...] = tuple(ctx.obstacles)
        nob = len(self._obstacles)
        if nob == 0 or "extra" in core_kwargs:
            self._n_rows = 0
            return super().build_core(ctx, **core_kwargs)
        _, hu = self._check_steps(ctx.control_dt_s)
        steps = self._steps
        nc = len(steps)
        nr = nob * nc
        # the structural pattern of a position row at step s: the φ_d, θ_d columns of Δu(k+i|k),
        # i < min(s, Hu) (θ_d moves x, φ_d moves y); δf only moves z
        nd = hu * 3
        pat_one = np.zeros((nc, nd), dtype=bool)
        for r, s in enumerate(steps):
            for i in range(min(s, hu)):
                pat_one[r, 3 * i] = pat_one[r, 3 * i + 1] = True
        spec = ExtraSpec(
            n_vars=nob,
            weight=np.full(nob, float(self.obstacle.slack_weight)),
            lower=np.zeros(nob),
            upper=np.full(nob, np.inf),
            pattern_du=np.tile(pat_one, (nob, 1)),
            pattern_s=np.kron(np.eye(nob, dtype=bool), np.ones((nc, 1), dtype=bool)),
        )
        self._n_rows = nr
        return super().build_core(ctx, extra=spec, **core_kwargs)

    def reset(self, ctx: ControllerContext) -> None:
        super().reset(ctx)
        o, p = self.obstacle, self.flown
        vp = ctx.params
        self.r_hull = hull_reach_m(vp.radius_m, vp.half_height_m, p.angle_limit_deg)
        obs = self._obstacles
        nob = len(obs)
        # 2-D points and vectors are complex numbers x + iy below (a rotation is a product)
        self._cen = np.array([complex(*ob.center) for ob in obs], dtype=complex)
        radii = np.array([ob.radius for ob in obs], dtype=float)
        # l_s = |p − c| − (R + r_hull): centre distances are compared with these radii [m]
        self._rz = (radii + self.r_hull + o.danger_m).tolist()  # the danger zone's edge
        self._rrel = (radii + self.r_hull + o.danger_m + RELEASE_HYSTERESIS_M).tolist()
        self._rho_row = (radii + self.r_hull + o.margin_m + o.backoff_m).tolist()  # rows
        core = self.core
        hp, n, nd = core.hp, core.n, core.n_du
        # the x, y rows of the prediction with the current position as point 0: (Hp + 1)·2 rows
        sel = (np.arange(hp)[:, None] * n + np.arange(2)[None, :]).ravel()
        Psi_xy = np.vstack([np.eye(2, n), core.Psi[sel]])
        Ups_xy = np.vstack([np.zeros((2, core.m)), core.Upsilon[sel]])
        Th_xy = np.vstack([np.zeros((2, nd)), core.Theta[sel]])
        self._check_steps(ctx.control_dt_s)
        self._np = self._npen
        # the penalty's Θᵀ over the points s = 1…Np, with the weight −a folded in: (nd, 2·Np)
        self._ThT_pen_a = np.ascontiguousarray(Th_xy[2 : 2 * self._np + 2].T) * -float(o.weight_a)
        self._cpts = np.asarray(self._steps, dtype=int)  # point index = step s
        self._Th_c = np.ascontiguousarray(Th_xy.reshape(hp + 1, 2, nd)[self._cpts])  # (nc, 2, nd)
        # one product per tick, W·(x, u(k−1), ΔU̅): the linearisation points p̄ (Hp + 1 of them,
        # point 0 the current position) and the free response at the rows' steps
        cp_rows = (2 * self._cpts[:, None] + np.arange(2)[None, :]).ravel()
        self._W = np.vstack([np.hstack([Psi_xy, Ups_xy, Th_xy]),
                             np.hstack([Psi_xy[cp_rows], Ups_xy[cp_rows], np.zeros((len(cp_rows), nd))])])
        self._n_pts = 2 * (hp + 1)
        self._xud = np.zeros(n + core.m + nd)  # (x, u(k−1), shifted plan), written each tick
        self._xud_x, self._xud_u, self._xud_du = self._xud[:n], self._xud[n : n + core.m], self._xud[n + core.m :]
        g0 = math.radians(o.tie_break_deg)
        self._g0, self._s0, self._c0 = g0, math.sin(g0), math.cos(g0)
        self._ns0 = -self._s0
        # the cone's edges relative to u1 = −t: front e^{∓iγ_min}, back e^{∓i(π − γ_min)}
        ef, eb = complex(self._c0, self._s0), complex(-self._c0, self._s0)
        self._edges = {1: (ef.conjugate(), eb.conjugate()), -1: (ef, eb)}
        self._k_wrong = (math.pi - 2.0 * g0) / math.pi  # the other side's angles onto [γ_min, π − γ_min]
        self._cos_refresh = math.cos(math.radians(ROW_REFRESH_DEG))
        nr, nc = self._n_rows, len(self._cpts)
        self.sides = np.zeros(nob, dtype=int)
        self._t_world = [1.0 + 0.0j] * nob  # direction of travel latched per obstacle (world)
        self._t_last = 1.0 + 0.0j  # last direction of travel (world)
        # per obstacle: (fresh normals at the rows' steps, p̄ − c, p_free − c at the rows' steps), and
        # the conj of the normals OSQP's rows have laid out against it (zero against p̄ − c): their
        # product gives, in one call, the refresh test's cosines and the rows' n_heldᵀ(p_free − c)
        npt = self._n_pts // 2
        self._nd_buf = np.empty((nob, 2 * nc + npt), dtype=complex)
        self._held_c = np.zeros((nob, 2 * nc + npt), dtype=complex)
        self._held_ok = [False] * nob
        self._rows_du = np.zeros((nr, nd))
        self._rows_du_c = [self._rows_du[j * nc : (j + 1) * nc].reshape(nc, 1, nd) for j in range(nob)]  # views
        self._rows_s = np.kron(np.eye(nob), np.ones((nc, 1)))  # + σ_j on each row of obstacle j
        self._rows_sent = False
        self._lower = np.full(nr, -np.inf)
        self._lower_c = [self._lower[j * nc : (j + 1) * nc] for j in range(nob)]  # views, per obstacle
        self._q_s = np.full(nob, float(o.slack_linear))
        self.last_extra: ExtraStep | None = None
        self._ocounts = {
            "obstacle_engaged_steps": 0,
            "obstacle_penalty_steps": 0,
            "obstacle_constraint_active_steps": 0,
            "obstacle_slack_steps": 0,
            "obstacle_row_refreshes": 0,
        }
        self._max_slack = 0.0
        self._side_log: list[list[int]] = [[] for _ in range(nob)]
        self._any_rows = False
        self._qp_last = False  # the last tick's answer came from the QP solver

    # ------------------------------------------------------------------ geometry
    def danger_radius_m(self, obstacle: Obstacle) -> float:
        """Radius [m] about the obstacle's axis where the centre is when the hull is at d_D."""
        return float(obstacle.radius + getattr(self, "r_hull", 0.0) + self.obstacle.danger_m)

    def dm_radius_m(self, obstacle: Obstacle) -> float:
        """Radius [m] about the obstacle's axis where the centre is when the hull is at d_M."""
        return float(obstacle.radius + getattr(self, "r_hull", 0.0) + self.obstacle.dm_m)

    def danger_zones(self, obstacle: Obstacle) -> tuple[DangerZone, ...]:
        """d_D (the danger zone: the obstacle cost acts on the predicted steps inside it) and d_M (the
        cost's second edge, d_M ≥ d_D), as gaps from the hull and as radii about the axis.
        """
        return (DangerZone("d_D", self.obstacle.danger_m, self.danger_radius_m(obstacle)),
                DangerZone("d_M", self.obstacle.dm_m, self.dm_radius_m(obstacle)))

    def normals(self, d: np.ndarray, t: np.ndarray, side: int) -> np.ndarray:
        """Unit normals for offsets ``d`` = p̄ − c (N, 2), with the cone tie-break if ``side``.

        Args:
            d: (N, 2) offsets of the linearisation points from the obstacle's axis [m].
            t: (2,) unit direction of travel held for the obstacle.
            side: +1 (left of t), −1 (right), or 0: the true gradients d/|d|.

        Returns:
            (N, 2) unit vectors (a point on the axis itself gets −t, or the cone's front edge).
        """
        dc = np.ascontiguousarray(d, dtype=float).reshape(-1, 2).view(complex)[:, 0]
        dist = np.abs(dc)
        nc = self._normals_c(dc, dist, min_of(dist), complex(t[0], t[1]), side)
        return np.column_stack([nc.real, nc.imag])

    def _normals_c(self, d: np.ndarray, dist: np.ndarray, dmin: float, t: complex, side: int) -> np.ndarray:
        """:meth:`normals` on complex offsets ``d`` with their moduli ``dist`` (smallest ``dmin``)."""
        u1 = -t  # the direction in front of the obstacle
        if dmin == 0.0:  # a point on the axis (never in flight): as if in front
            d = np.where(dist == 0.0, u1 * 1e-300, d)
            dist = np.where(dist == 0.0, 1e-300, dist)
        n = d / dist
        if side == 0:
            return n
        # v = d·conj(u1) = |d|·e^{∓iγ}: γ from u1 towards the held side (u2 = ∓i·u1 for side ±1)
        v = d * u1.conjugate()
        # within γ_min of the line, or beyond (−(s0·|d|) = (−s0)·|d| exactly: one product)
        near = v.imag > dist * self._ns0 if side > 0 else v.imag < dist * self._s0
        if any_true(near):
            edge_f, edge_b = self._edges[side]
            n = np.where(near, np.where(v.real >= 0.0, u1 * edge_f, u1 * edge_b), n)
            wrong = v.imag > 0.0 if side > 0 else v.imag < 0.0
            if any_true(wrong):  # γ ∈ (−π, 0) ↦ γ_min + |γ|/π·(π − 2γ_min), continuous at 0 and ±π
                # γ = −side·arg v < 0 here, so the mapped angle is g = γ_min + side·k·arg v with
                # k = (π − 2γ_min)/π, and the normal u1·e^{−i·side·g} = e^{i(arg u1 − side·γ_min − k·arg v)}
                vw = v[wrong]
                phase = (cmath.phase(u1) - side * self._g0) - self._k_wrong * np.arctan2(vw.imag, vw.real)
                n[wrong] = np.exp(1j * phase)
        return n

    # ------------------------------------------------------------------ the obstacle step
    def extra_step(self, t: float, x: np.ndarray, u_prev: np.ndarray, T: np.ndarray, state: VehicleState) -> ExtraStep | None:
        """Linearise L and the clearance rows about the shifted plan (yaw-aligned frame)."""
        nob = len(self._obstacles)
        if nob == 0:
            return None
        psi = float(state.euler[2])
        rot = complex(math.cos(psi), -math.sin(psi))  # world → the MPC's frame: times e^{−iψ}
        cen = self._cen if psi == 0.0 else self._cen * rot
        self._xud_x[:] = x
        self._xud_u[:] = u_prev
        self.core.shifted_plan(out=self._xud_du)  # zeros before the first plan: the held input
        pf = self._W.dot(self._xud).view(complex)  # .dot: see the products in mpc_core
        # pf: p̄ (npt points, point 0 the current position), then the free response (ΔU = 0) at the
        # rows' nc steps
        npt, nc = self._n_pts // 2, len(self._cpts)
        sides = self.sides
        first = not self._rows_sent
        self._rows_sent = True
        eng: list[tuple[int, np.ndarray, np.ndarray, float]] = []
        for j in range(nob):
            d = np.subtract(pf, cen[j], out=self._nd_buf[j, nc:])[:npt]  # (p̄ − c, p_free − c): p̄ − c
            dist = np.abs(d)
            dmin = min_of(dist)
            sj = sides[j]
            if sj != 0 and dmin > self._rrel[j]:
                sides[j] = 0  # released: the whole prediction is clear of the zone (hysteresis)
                self._held_ok[j] = False
            elif sj == 0 and dmin < self._rz[j]:  # latch the direction of travel and the side
                tw, reach = self._travel_direction(x, T, rot)
                self._t_world[j] = tw
                rel = d[0] * (tw * rot).conjugate()  # (p − c) in the frame of t: ((p − c)·t, (p − c)·t⊥)
                if not 0.0 < -rel.real < reach:
                    sides[j] = PASSED  # not between the vehicle and its target: no tie to break
                else:
                    sides[j] = 1 if (abs(rel.imag) < self.obstacle.tie_break_offset_m or rel.imag > 0.0) else -1
                self._side_log[j].append(int(sides[j]))
            elif sj in (1, -1) and (d[0] * (self._t_world[j] * rot).conjugate()).real >= 0.0:
                sides[j] = PASSED  # abeam: from here on the true gradients
            if sides[j] != 0:
                eng.append((j, d, dist, dmin))
        if not eng:
            self._any_rows = False
            ex = ExtraStep(rows_s=self._rows_s) if first else None
            self.last_extra = ex
            return ex
        self._ocounts["obstacle_engaged_steps"] += 1
        lower = self._lower
        if len(eng) < nob:  # the rows of an engaged obstacle are all written below
            lower.fill(-np.inf)
        q_du = None
        rows_changed = False
        npen, cp = self._np, self._cpts
        for j, d, dist, dmin in eng:
            tj = self._t_world[j] * rot
            nrm = self._normals_c(d, dist, dmin, tj, int(sides[j]) if sides[j] != PASSED else 0)
            # penalty: the predicted points s = 1…Np inside the zone (membership at p̄)
            zone = dist[1 : npen + 1] < self._rz[j]
            if any_true(zone):
                g = nrm[1 : npen + 1] * zone
                qj = self._ThT_pen_a.dot(g.view(float))
                q_du = qj if q_du is None else q_du + qj
            # clearance rows: n_sᵀ(p_free,s + Θ_s·ΔU − c) + σ_j ≥ ρ, with the normals OSQP holds.
            # One product (see reset) gives both the fresh normals' cosines to the held ones and the
            # rows' n_heldᵀ(p_free,s − c); after a refresh, again with the new held normals
            buf = self._nd_buf[j]
            nr = nrm.take(cp, out=buf[:nc])
            hc = self._held_c[j]
            pr = (buf * hc).real
            if not self._held_ok[j] or min_of(pr[:nc]) < self._cos_refresh:
                np.conjugate(nr, out=hc[:nc])
                hc[nc + npt :] = hc[:nc]
                self._held_ok[j] = True
                # row c: n_cᵀ·Θ_c, a stack of (1, 2)·(2, nd) products written into the rows in place
                np.matmul(nr.view(float).reshape(nc, 1, 2), self._Th_c, out=self._rows_du_c[j])
                rows_changed = True
                pr = (buf * hc).real
            np.subtract(self._rho_row[j], pr[nc + npt :], out=self._lower_c[j])
        if q_du is not None:
            self._ocounts["obstacle_penalty_steps"] += 1
        if rows_changed:
            self._ocounts["obstacle_row_refreshes"] += 1
        self._any_rows = True
        ex = ExtraStep(
            q_du=q_du,
            q_s=self._q_s,
            rows_du=self._rows_du if rows_changed else None,
            rows_s=self._rows_s if first else None,
            lower=lower,
        )
        self.last_extra = ex
        return ex

    def _travel_direction(self, x: np.ndarray, T: np.ndarray, rot: complex) -> tuple[complex, float]:
        """Unit direction of travel (world frame) and the distance to the target along it [m].

        Towards the last point of the reference preview; if that is closer than 1 mm, the
        velocity's direction (distance 0: the target is reached); else the last direction.
        """
        end = np.asarray(T)[-1]
        vx, vy = end[0] - x[0], end[1] - x[1]
        nv = math.hypot(vx, vy)
        reach = nv
        if nv <= _MIN_DIRECTION:
            vx, vy, reach = x[3], x[4], 0.0
            nv = math.hypot(vx, vy)
        if nv > _MIN_DIRECTION:
            self._t_last = complex(vx / nv, vy / nv) / rot  # MPC frame → world
        return self._t_last, reach

    def try_shortcut(self) -> bool:
        """False while an obstacle stays engaged and the last answer was the QP's: the next is
        too (its rows move little in a tick), so the shortcut's test would be work thrown away.
        """
        return not (self._any_rows and self._qp_last)

    def solve_step(self, t: float, x: np.ndarray, u_prev: np.ndarray, T: np.ndarray, state: VehicleState) -> Solution:
        sol = super().solve_step(t, x, u_prev, T, state)
        self._qp_last = sol.source == SOURCE_QP
        if self._any_rows and not sol.fallback:
            smax = max_of(sol.s)
            # the rows' values at this answer, as the core checked them (its last block of rows);
            # rows of obstacles not engaged have lower = −inf: lower − val = −inf never binds
            val = self.core.row_values[-self._n_rows :]
            # val − lower ≤ tol for some row, as max(lower − val) ≥ −tol (a − b = −(b − a) exactly)
            binding = max_of(self._lower - val) >= -ACTIVE_TOL_M or smax > SLACK_TOL_M
            self._ocounts["obstacle_constraint_active_steps"] += binding
            if smax > SLACK_TOL_M:
                self._ocounts["obstacle_slack_steps"] += 1
            self._max_slack = max(self._max_slack, smax)
        return sol

    # ------------------------------------------------------------------ reporting
    def stats(self) -> dict[str, Any]:
        out = super().stats()
        if hasattr(self, "_ocounts"):
            out.update(self._ocounts)
            out["max_obstacle_slack_m"] = self._max_slack
            out["obstacle_sides"] = [list(s) for s in self._side_log]
            o = self.obstacle
            out["obstacle_params"] = {
                "danger_m": o.danger_m,
                "dm_m": o.dm_m,
                "weight_a": o.weight_a,
                "margin_m": o.margin_m,
                "backoff_m": o.backoff_m,
                "slack_weight": o.slack_weight,
                "r_hull_m": self.r_hull,
                "angle_limit_deg": self.flown.angle_limit_deg,
            }
        return out
