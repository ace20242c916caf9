"""The condensed QP of a 12-state hover MPC, per tick, by each QP path of mjquad's core, by OSQP
on the same condensed QP, and by an exact reference (the obstacle flight's tail: ``bench_obstacle``).

**Problem.** The whole vehicle's hover model (states x y z φ θ ψ vx vy vz p q r; inputs thrust
deviation δf [N] and three torques [N m]; zero-order hold at T = 0.02 s), stage cost
‖x − r‖²_Q + ‖u‖²_R and terminal ‖x_N − r‖²_Q over N steps, with |δf| ≤ 2 N, |τ| ≤ 0.05 N m and
|φ|, |θ| ≤ 0.17 rad at every step, flown in closed loop on the linear model for
:data:`TICKS` ticks from hover at the origin towards a reference step to (1, 1, 1) m. The core
penalises moves, so the input is carried as four extra states w(k+1) = u(k) costed as outputs
(:func:`hover_problem`), with Hu = Hp = N: the decision vector has 4N entries, the QP
4N range rows and 2N tilt rows.

**Rows.** mjquad's core (``LinearMPC.solve``: least-squares shortcut, then the QP path) with
``qp_solver = daqp`` (the default) and ``osqp``, each at its default settings, the per-tick
time budget included; OSQP on the same condensed QP (``LinearMPC.condensed_qp``), set up once,
updated and warm-started through its public API at the core's tolerances and iteration limit
(no time budget, no acceptance test: its x is applied whatever its status), called at every tick;
DAQP alone on the same condensed QP, hot-started, its update and solve timed (what the core adds
around its solver is the difference);
and the exact reference, the same problem written from the model equations (not condensed) and
solved by Clarabel (interior point, tolerances 1e-10), whose
closed-loop trajectory the others are compared with (max |position − exact| over the run).
Time: ``time.perf_counter`` around the call, µs, :data:`REPEATS` runs pooled, BLAS single-threaded
(as in a flight). Every run does the same work tick by tick (the loop is deterministic), so the
per-tick minimum over the runs is also given: on a shared machine it removes what the scheduler
added (preemptions of milliseconds), which the pooled percentiles keep. Run: ``.venv/bin/python bench/run_all.py bench_qp``.
"""

from __future__ import annotations

import logging
import os
import time

import numpy as np
import osqp
import scipy.sparse as sp

from mjquad.control.linear_model import LinearModel, hover_model, zoh
from mjquad.control.mpc_core import LinearMPC
from mjquad.control.qp import SolverSettings
from mjquad.control.threads import single_threaded_blas
from mjquad.flight.metrics import merge_solver_stats
from mjquad.model.vehicle import VehicleParams

#: Control period [s] and the problem's limits: thrust deviation [N], torques [N m], tilt [rad].
DT_S = 0.02
F_MAX_N, TAU_MAX_NM, TILT_MAX_RAD = 2.0, 0.05, 0.17
#: Stage weights (x y z φ θ ψ vx vy vz p q r) and the input weight: with these a 1 m step
#: saturates the torques and the tilt for many ticks (the constrained path is what is measured).
HOVER_Q = np.array([10.0, 10.0, 10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1])
HOVER_R = 0.01
#: Closed-loop ticks per run and runs pooled per row (counters in the table summed over runs).
TICKS = 100
REPEATS = 5
#: The targets [µs] per horizon: (median, p95).
TARGETS_US = {20: (20.0, 40.0), 50: (60.0, 120.0)}
#: Bounded ticks on the 12-state problem (core, DAQP path, both horizons): p95 at most this × the
#: median, and the longest tick below this fraction of the control period.
TARGET_TAIL_RATIO = 2.0
TARGET_MAX_FRACTION_OF_PERIOD = 0.25
#: The row of DAQP by itself (the solver's share of the core's time).
DAQP_ALONE = "DAQP alone on the same condensed QP (hot-started; update + solve timed)"


def hover_problem(params: VehicleParams, n_steps: int, settings: SolverSettings | None = None) -> tuple[LinearMPC, LinearModel]:
    """The 12-state tracking MPC (see the module docstring) and its augmented discrete model."""
    full = hover_model(params)
    B = full.B.copy()
    B[9:12, 1:4] = np.diag(1.0 / np.array(params.inertia_kgm2))  # torque [N m] → angular acceleration
    Ad, Bd = zoh(full.A, B, DT_S)
    A = np.zeros((16, 16))
    A[:12, :12] = Ad
    model = LinearModel(A, np.vstack([Bd, np.eye(4)]), np.eye(16), DT_S)
    C_tilt = np.zeros((2, 16))
    C_tilt[0, 3] = C_tilt[1, 4] = 1.0
    u_lim = np.array([F_MAX_N, TAU_MAX_NM, TAU_MAX_NM, TAU_MAX_NM])
    mpc = LinearMPC(model, n_steps, n_steps, 1, Q=np.concatenate([HOVER_Q, np.full(4, HOVER_R)]), R=0.0,
                    u_min=-u_lim, u_max=u_lim, y_min=-TILT_MAX_RAD, y_max=TILT_MAX_RAD, C_con=C_tilt, settings=settings)
    return mpc, model


def step_reference(n_steps: int) -> np.ndarray:
    T = np.zeros((n_steps, 16))
    T[:, :3] = 1.0
    return T


class _CondensedOSQP:
    """OSQP on ``condensed_qp``'s problem, set up at the first tick and updated after."""

    def __init__(self, mpc: LinearMPC):
        self.mpc = mpc
        self.solver = None
        self.failures = 0

    def __call__(self, x, u, T) -> np.ndarray:
        P, q, A, l, uu = self.mpc.condensed_qp(x, u, T)
        s = self.mpc.settings
        if self.solver is None:
            self.solver = osqp.OSQP()
            self.solver.setup(sp.csc_matrix(np.triu(P)), q, sp.csc_matrix(A), l, uu, verbose=False, eps_abs=s.eps_abs,
                              eps_rel=s.eps_rel, max_iter=s.max_iter, check_termination=s.check_termination,
                              polishing=False, warm_starting=True)
        else:
            self.solver.update(q=q, l=l, u=uu)
        r = self.solver.solve(raise_error=False)
        if r.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            self.failures += 1
        return np.clip(u + r.x[:4], self.mpc.u_min[0], self.mpc.u_max[0])


class _DaqpAlone:
    """DAQP by itself on ``condensed_qp``'s problem: set up at the first tick, then updated
    (linear term, bounds) and hot-started from its previous active set. Only the update and
    the solve are timed (``t_us``): building the condensed QP is the bench's work, not the
    solver's, so the core's time over this one is what the core adds around its solver.
    """

    def __init__(self, mpc: LinearMPC):
        import daqp

        self.mpc, self.daqp, self.model, self.t_us = mpc, daqp, None, 0.0

    def __call__(self, x, u, T) -> np.ndarray:
        P, q, A, l, uu = self.mpc.condensed_qp(x, u, T)
        t0 = time.perf_counter()
        if self.model is None:
            self.model = self.daqp.Model()
            self.model.setup(P, q, A, uu, l)
            self.model.settings = {"primal_tol": self.mpc.settings.eps_abs, "iter_limit": self.mpc.settings.max_iter}
        else:
            self.model.update(f=q, bupper=uu, blower=l)
        xs, _, _, _ = self.model.solve()
        self.t_us = (time.perf_counter() - t0) * 1e6
        return np.clip(u + xs[:4], self.mpc.u_min[0], self.mpc.u_max[0])


class _Exact:
    """The same problem from the model equations (states and inputs as variables, no
    condensing), by Clarabel through CVXPY parameters x(k), u(k−1) (compiled once)."""

    def __init__(self, mpc: LinearMPC):
        import cvxpy as cp

        self.mpc = mpc
        model, N, m = mpc.model, mpc.hp, mpc.m
        self.x0, self.up, self.ref = cp.Parameter(model.n_states), cp.Parameter(m), cp.Parameter((N, model.n_outputs))
        U = cp.Variable((N, m))
        X = cp.Variable((N + 1, model.n_states))
        cons = [X[0] == self.x0]
        cost = 0
        sq = np.sqrt(np.diag(mpc.Q[0]))
        for i in range(N):
            cons += [X[i + 1] == model.A @ X[i] + model.B @ U[i], U[i] >= mpc.u_min[i], U[i] <= mpc.u_max[i],
                     mpc.C_con @ X[i + 1] >= mpc.y_min[i], mpc.C_con @ X[i + 1] <= mpc.y_max[i]]
            cost += cp.sum_squares(cp.multiply(sq, model.C @ X[i + 1] - self.ref[i]))
        self.U = U
        self.prob = cp.Problem(cp.Minimize(cost), cons)

    def __call__(self, x, u, T) -> np.ndarray:
        import cvxpy as cp

        self.x0.value, self.up.value, self.ref.value = x, u, T
        self.prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
        return self.U.value[0]


def _closed_loop(step, model: LinearModel, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(times [µs] per tick, positions (TICKS, 3)) of ``step(x, u, T) -> u`` in closed loop."""
    T = step_reference(n_steps)
    x, u = np.zeros(16), np.zeros(4)
    us, pos = np.empty(TICKS), np.empty((TICKS, 3))
    perf = time.perf_counter
    inner = hasattr(step, "t_us")  # a step that times its own solver call
    for k in range(TICKS):
        t0 = perf()
        u = step(x, u, T)
        us[k] = step.t_us if inner else (perf() - t0) * 1e6
        x = model.A @ x + model.B @ u
        pos[k] = x[:3]
    return us, pos


def _params() -> VehicleParams:
    from mjquad.model.world import build_world

    return build_world(["uav1"], [(0.0, 0.0, 1.0)], physics_dt_s=0.002).vehicles[0]


def _core_step(mpc: LinearMPC):
    return lambda x, u, T: mpc.solve(x, u, T).u


def run() -> str:
    logging.getLogger("mjquad.mpc").setLevel(logging.ERROR)
    vp = _params()
    rows, verdicts = [], []
    with single_threaded_blas():
        for N in (20, 50):
            exact_mpc, model = hover_problem(vp, N)
            _, exact_pos = _closed_loop(_Exact(exact_mpc), model, N)  # the reference trajectory
            contenders = {}
            for name in ("daqp", "osqp"):
                runs, stats = [], []
                for _ in range(REPEATS):
                    core, _ = hover_problem(vp, N, SolverSettings(qp_solver=name))
                    runs.append(_closed_loop(_core_step(core), model, N))
                    stats.append(core.stats())
                contenders[f"mjquad core, `qp_solver = \"{name}\"`"] = (runs, merge_solver_stats(stats))
            runs, failures = [], 0
            for _ in range(REPEATS):
                mpc, _ = hover_problem(vp, N)
                step = _CondensedOSQP(mpc)
                runs.append(_closed_loop(step, model, N))
                failures += step.failures
            contenders["OSQP on the same condensed QP (every tick)"] = (runs, {"qp_solves": TICKS * REPEATS, "fallbacks": failures})
            runs = []
            for _ in range(REPEATS):
                mpc, _ = hover_problem(vp, N)
                runs.append(_closed_loop(_DaqpAlone(mpc), model, N))
            contenders[DAQP_ALONE] = (runs, {})
            runs = [_closed_loop(_Exact(exact_mpc), model, N)]
            contenders["exact reference (Clarabel, 1e-10)"] = (runs, {})
            per_tick_min: dict[str, float] = {}
            tails: dict[str, tuple[float, float]] = {}  # p95 / median, max [µs]
            for name, (rr, st) in contenders.items():
                us = np.concatenate([r[0] for r in rr])
                # each run does the same work tick by tick (deterministic): the per-tick minimum
                # over runs removes what the scheduler added (preemption on a shared machine)
                us_min = np.min([r[0] for r in rr], axis=0)
                dev = max(float(np.abs(r[1] - exact_pos).max()) for r in rr)
                split = f"{st['qp_solves']} QP, {st.get('fallbacks', 0)} not solved (applied anyway)" if st else "–"
                if "qp_overruns" in st:
                    split = (f"{st['unconstrained_shortcut']} shortcut, {st['qp_solves']} QP ({st['qp_iterations_max']} it. max), "
                             f"{st['qp_overruns']} overruns, {st['fallbacks']} fallbacks")
                rows.append(f"| {N} | {name} | {np.median(us):.1f} | {np.percentile(us, 95):.1f} | {us.max():.0f} | "
                            f"{np.median(us_min):.1f} / {np.percentile(us_min, 95):.1f} | {dev:.1e} | {split} |")
                per_tick_min[name] = float(np.median(us_min))
                tails[name] = (float(np.percentile(us, 95) / np.median(us)), float(us.max()))
                if name.startswith("mjquad core") and "daqp" in name:
                    tm, tp = TARGETS_US[N]
                    med, p95 = float(np.median(us)), float(np.percentile(us, 95))
                    fmed, fp95 = float(np.median(us_min)), float(np.percentile(us_min, 95))
                    verdicts.append(f"N = {N}: median ≤ {tm:.0f} µs **{'met' if med <= tm else 'not met'}** ({med:.1f} µs; "
                                    f"per-tick minimum {fmed:.1f} µs), p95 ≤ {tp:.0f} µs **{'met' if p95 <= tp else 'not met'}** "
                                    f"({p95:.1f} µs; per-tick minimum {fp95:.1f} µs)")
            ratio, worst = tails['mjquad core, `qp_solver = "daqp"`']
            cap = TARGET_MAX_FRACTION_OF_PERIOD * DT_S * 1e6
            verdicts.append(f"N = {N}: bounded ticks: p95 ≤ {TARGET_TAIL_RATIO:g}× median **{'met' if ratio <= TARGET_TAIL_RATIO else 'not met'}** "
                            f"({ratio:.2f}×; DAQP alone on the same QP: {tails[DAQP_ALONE][0]:.2f}×, the ticks where the active set "
                            f"changes), max < {TARGET_MAX_FRACTION_OF_PERIOD:g} of the control period ({cap:.0f} µs) "
                            f"**{'met' if worst < cap else 'not met'}** ({worst:.0f} µs)")
            core = per_tick_min['mjquad core, `qp_solver = "daqp"`']
            verdicts.append(f"N = {N}: the core's DAQP path takes {core / per_tick_min[DAQP_ALONE]:.2f}× DAQP alone on the same "
                            f"condensed QP (medians of the per-tick minimum, {core:.1f} / {per_tick_min[DAQP_ALONE]:.1f} µs): what "
                            "the core adds is the shortcut's least squares, the acceptance test and the bookkeeping")
    load = os.getloadavg()[0]
    lines = [
        "## QP paths on the 12-state hover MPC (`bench_qp`)",
        "",
        "Regenerate: `.venv/bin/python bench/run_all.py bench_qp` (or `make bench`).",
        "",
        f"12-state hover model, T = {DT_S * 1e3:.0f} ms, |δf| ≤ {F_MAX_N:g} N, |τ| ≤ {TAU_MAX_NM:g} N m, |φ|, |θ| ≤ {TILT_MAX_RAD:g} rad, "
        f"Q = diag({', '.join(f'{q:g}' for q in HOVER_Q)}), R = {HOVER_R:g}·I; a reference step from hover to (1, 1, 1) m, "
        f"{TICKS} closed-loop ticks on the linear model, {REPEATS} runs pooled (the reference: one). Time per tick of the call [µs]; "
        f"deviation: max |position − the exact closed loop's| [m]. Load average during the run: {load:.1f} on {os.cpu_count()} cores.",
        "",
        "| N | path | median µs | p95 µs | max µs | per-tick min over runs: median / p95 µs | max deviation m | steps |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "Targets (DAQP path of the core; the obstacle flight's are in its own section):",
        "",
        *[f"- {t}" for t in verdicts],
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(run())
