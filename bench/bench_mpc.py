"""Per-step solve time of the ``mpc`` controller on the thesis' square, against two reference
formulations of the same QP that any user could write, flown in closed loop in the same run:

1. **OSQP, sparse (non-condensed)**: the states x(k+1…k+Hp) and inputs u(k…k+Hu−1) are all
   decision variables, the model is a set of equality rows; set up once, then only q (reference,
   u(k−1)) and the bounds of the first dynamics row (A·x(k)) are updated, warm-started, through
   the public ``osqp.OSQP`` API.
2. **CVXPY with parameters**: the same non-condensed problem with x(k), u(k−1) and the
   reference as ``cp.Parameter`` (DPP, compiled once), solved by OSQP at the same tolerances.

All three use the same horizons, weights, limits and inner loop (only the outer solve differs),
and the time measured is the wall time of the controller's ``compute`` per control tick
(``time.perf_counter``), as in ``metrics.json``. Run: ``.venv/bin/python bench/run_all.py bench_mpc``.
"""

from __future__ import annotations

import logging
import os
import time

import numpy as np
import osqp
import scipy.sparse as sp

from mjquad.control.base import ControllerContext
from mjquad.control.mpc import MPCController
from mjquad.control.mpc_core import SOURCE_QP, Solution
from mjquad.control.qp import SolverSettings
from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare

#: The benchmark's targets: median below this per vehicle per step [µs] ...
TARGET_MEDIAN_US = 100.0
#: ... and p95 below this multiple of the median.
TARGET_P95_RATIO = 2.0


class SparseOSQPMPC(MPCController):
    """The same MPC, solved as the non-condensed QP in z = (x_1…x_Hp, u_0…u_{Hu−1})."""

    def reset(self, ctx: ControllerContext) -> None:
        super().reset(ctx)
        core, p = self.core, self.params
        A, B, C = core.model.A, core.model.B, core.model.C
        n, m, hp, hu, hw = core.n, core.m, core.hp, core.hu, core.hw
        nx, nu = hp * n, hu * m
        self._dims = (n, m, hp, hu, hw, nx, nu)
        Q, R = core.Q[0], core.R[0]
        # cost ½zᵀPz + qᵀz: Σ_{i≥Hw} (Cx_i − r_i)ᵀQ(Cx_i − r_i) + Σ_j (u_j − u_{j−1})ᵀR(u_j − u_{j−1})
        Px = sp.block_diag([2 * C.T @ Q @ C if i + 1 >= hw else sp.csc_matrix((n, n)) for i in range(hp)])
        D = sp.eye(hu) - sp.eye(hu, k=-1)  # u_j − u_{j−1}, u_{−1} = u(k−1) goes to q
        Pu = 2 * sp.kron(D.T @ D, sp.csc_matrix(R))
        self._P = sp.triu(sp.block_diag([Px, Pu]), format="csc")
        # dynamics: x_{i+1} − A x_i − B u_{min(i, Hu−1)} = 0, x_0 = x(k) on the right-hand side
        Ax = sp.eye(nx) - sp.kron(sp.eye(hp, k=-1), A)
        sel = np.zeros((hp, hu))
        sel[np.arange(hp), np.minimum(np.arange(hp), hu - 1)] = 1.0
        Au = -sp.kron(sp.csc_matrix(sel), B)
        Aeq = sp.hstack([Ax, Au])
        Ain = sp.hstack([sp.csc_matrix((nu, nx)), sp.eye(nu)])  # range limits on every u_j
        self._A = sp.vstack([Aeq, Ain], format="csc")
        self._l = np.concatenate([np.zeros(nx), core.u_min.ravel()])
        self._u = np.concatenate([np.zeros(nx), core.u_max.ravel()])
        self._QC = np.array([C.T @ Q if i + 1 >= hw else np.zeros((n, C.shape[0])) for i in range(hp)])
        self._R = R
        self._solver = osqp.OSQP()
        s = p.solver
        self._solver.setup(self._P, np.zeros(nx + nu), self._A, self._l, self._u, verbose=False, eps_abs=s.eps_abs, eps_rel=s.eps_rel, max_iter=s.max_iter, warm_starting=True)
        self.qp_failures = 0

    def solve_step(self, t, x, u_prev, T, state) -> Solution:
        n, m, hp, hu, hw, nx, nu = self._dims
        Tfull = np.zeros((hp, 3))
        Tfull[hw - 1 :] = T
        q = np.concatenate([-2 * np.einsum("inp,ip->in", self._QC, Tfull).ravel(), np.zeros(nu)])
        q[nx : nx + m] -= 2 * self._R @ u_prev
        l, u = self._l, self._u
        l[:n] = u[:n] = self.core.model.A @ x
        self._solver.update(q=q, l=l, u=u)
        r = self._solver.solve(raise_error=False)
        if r.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            self.qp_failures += 1
        uu = np.asarray(r.x[nx:]).reshape(hu, m)
        du = np.diff(np.vstack([u_prev, uu]), axis=0)
        u0 = np.clip(uu[0], self.core.u_min[0], self.core.u_max[0])
        return Solution(u0, du, np.zeros(0), SOURCE_QP, r.info.status, int(r.info.iter))


class CvxpyMPC(MPCController):
    """The same non-condensed MPC in CVXPY with parameters (DPP: compiled once)."""

    def reset(self, ctx: ControllerContext) -> None:
        import cvxpy as cp

        super().reset(ctx)
        core = self.core
        A, B, C = core.model.A, core.model.B, core.model.C
        n, m, hp, hu, hw = core.n, core.m, core.hp, core.hu, core.hw
        self._x0 = cp.Parameter(n)
        self._up = cp.Parameter(m)
        self._r = cp.Parameter((hp - hw + 1, C.shape[0]))
        X = cp.Variable((hp + 1, n))
        U = cp.Variable((hu, m))
        Q, R = core.Q[0], core.R[0]
        cons = [X[0] == self._x0]
        for i in range(hp):
            cons.append(X[i + 1] == A @ X[i] + B @ U[min(i, hu - 1)])
        cons += [U >= np.tile(core.u_min[0], (hu, 1)), U <= np.tile(core.u_max[0], (hu, 1))]
        sQ, sR = np.sqrt(np.diag(Q)), np.sqrt(np.diag(R))
        E = (X[hw:] @ C.T - self._r) @ np.diag(sQ)
        dU = cp.vstack([U[0:1] - cp.reshape(self._up, (1, m), order="C"), U[1:] - U[:-1]]) @ np.diag(sR)
        self._prob = cp.Problem(cp.Minimize(cp.sum_squares(E) + cp.sum_squares(dU)), cons)
        assert self._prob.is_dpp()
        self._U = U
        s = self.params.solver
        self._kw = dict(solver=cp.OSQP, warm_start=True, eps_abs=s.eps_abs, eps_rel=s.eps_rel, max_iter=s.max_iter)
        self.qp_failures = 0

    def solve_step(self, t, x, u_prev, T, state) -> Solution:
        self._x0.value = x
        self._up.value = u_prev
        self._r.value = T
        self._prob.solve(**self._kw)
        if self._prob.status != "optimal":
            self.qp_failures += 1
        uu = self._U.value
        du = np.diff(np.vstack([u_prev, uu]), axis=0)
        u0 = np.clip(uu[0], self.core.u_min[0], self.core.u_max[0])
        return Solution(u0, du, np.zeros(0), SOURCE_QP, self._prob.status, 0)


def _fly(controller):
    s = scenarios.load_scenario("square")
    prep = prepare(s, "mpc")
    prep.controllers[0] = controller
    t0 = time.perf_counter()
    log, sim = runner.simulate(prep, progress=False)
    wall = time.perf_counter() - t0
    m = runner.compute_metrics(prep, log, sim)
    return log, sim.compute_time_s[:, 0] * 1e6, m, wall


def run() -> str:
    logging.getLogger("mjquad.mpc").setLevel(logging.ERROR)
    flights = {}
    for name, c in (
        ("`mpc` (condensed QR shortcut + DAQP, the default)", MPCController()),
        ("`mpc` with `qp_solver = \"osqp\"` (condensed QR shortcut + OSQP)", MPCController(solver=SolverSettings(qp_solver="osqp"))),
        ("OSQP, sparse non-condensed", SparseOSQPMPC()),
        ("CVXPY with parameters (OSQP)", CvxpyMPC()),
    ):
        flights[name] = (_fly(c), c)
    base_log = flights[next(iter(flights))][0][0]
    p = MPCController().params
    rows = []
    for name, ((log, us, m, wall), _c) in flights.items():
        dev = float(np.abs(log.pos - base_log.pos).max())
        v = m["vehicles"]["uav1"]
        rows.append(
            f"| {name} | {np.median(us):.0f} | {np.percentile(us, 95):.0f} | {us.max():.0f} | "
            f"{dev:.2e} | {v['rmse_m']:.3f} | {v['waypoints_reached']}/{v['waypoints_total']} | {wall:.1f} |"
        )
    (_, us, m, _), core_ctrl = flights[next(iter(flights))]
    med, p95 = float(np.median(us)), float(np.percentile(us, 95))
    st = m["solver"]
    ok_med = med < TARGET_MEDIAN_US
    ok_p95 = p95 < TARGET_P95_RATIO * med
    dt = scenarios.load_scenario("square").control_dt_s
    hp, hu = p.steps(dt)
    Q, R = p.step_weights(dt)
    lines = [
        "## Linear MPC (`mpc`) on the square",
        "",
        "Regenerate: `.venv/bin/python bench/run_all.py bench_mpc` (or `make bench`).",
        "",
        f"Horizons: Hp = {hp}, Hu = {hu}, Hw = {p.hw} at a control period of {dt * 1e3:.0f} ms "
        f"({p.horizon_s:.1f} s preview); weights per step q_xy = {Q[0]:g}, q_z = {Q[2]:g} 1/m², "
        f"r_tilt = {R[0]:g} 1/rad², r_thrust = {R[2]:g} 1/N² (q T and r/T of MPCParams' time-integrated weights); tilt limit ±{p.angle_limit_deg}°; OSQP eps_abs = eps_rel = {p.solver.eps_abs:g} (DAQP's primal tolerance the same). "
        "Time: wall time of the controller's `compute` per control tick (2500 ticks, one vehicle), including the reference preview "
        "and the frame rotation; the rows differ only in the outer QP solve. Deviation: max over the flight of |pos − pos_mpc| [m]. "
        f"Load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (the times are wall-clock).",
        "",
        "| formulation | median µs | p95 µs | max µs | max deviation m | rmse m | waypoints | flight wall s |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"`mpc` path split: {st['unconstrained_shortcut']} shortcut steps (unconstrained solution feasible), {st['qp_solves']} DAQP solves "
        f"({st['qp_iterations_total'] / max(1, st['qp_solves']):.1f} iterations on average), {st['fallbacks']} fallbacks.",
        "",
        f"Target median < {TARGET_MEDIAN_US:.0f} µs: **{'met' if ok_med else 'not met'}** ({med:.0f} µs). "
        f"Target p95 < {TARGET_P95_RATIO:g}× median: **{'met' if ok_p95 else 'not met'}** ({p95:.0f} µs = {p95 / med:.2f}× median).",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(run())
