"""``nmpc`` (mjquad/control/nmpc.py, mjquad/control/rti.py): the compute time per tick of the
real-time iteration in closed loop, its QP solved condensed by DAQP against the sparse
multiple-shooting QP solved by OSQP, and the tracking with and without the latency prediction.

Per tick: the wall time of the controller's ``compute`` (``sim.compute_time_s``, as metrics.json
reports it): the reference along the horizon, the shift, the linearisation, the condensing, the
QP and the step. The targets (50 Hz, 1 s in 20 nodes): median ≤ 1 ms, p95 ≤ 2× the median,
max < ¼ of the control period. The anchor: acados' SQP_RTI on a quadrotor NMPC of about 20 nodes
is reported well under a millisecond (compiled C; rpg_mpc, Agilicious).
Run: ``.venv/bin/python bench/run_all.py bench_nmpc``.
"""

from __future__ import annotations

import dataclasses
import os
import time

import daqp
import numpy as np
import osqp
import scipy.sparse as sp

from mjquad.cli import apply_vehicle_override
from mjquad.control import rti
from mjquad.dynamics.rigid_body import state_minus
from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.disturbances import Disturbances
from mjquad.scenario.timing import Timing
from mjquad.simulation.prepare import prepare

#: Settling time excluded from the tracking error [s] (the agile benchmark's).
SETTLE_S = 5.0
#: QPs timed per solver, and repetitions of each (the median is kept).
QP_SAMPLES, QP_REPEATS = 60, 5
#: Flights per timing row, interleaved row by row: this shared machine's speed moves by up to
#: 1.6× between back-to-back runs of the same code, so a row is the pool of its flights, with
#: the range of the flights' own medians beside it.
FLIGHTS = 3


def _circle(speed_mps: float, vehicle: str, *, control_dt_s: float | None = None, latency_s: float = 0.0):
    """The agile circle on ``vehicle`` in still air, at a control period and a plant latency."""
    s = apply_vehicle_override(scenarios.load_scenario(f"agile-circle[speed_mps={speed_mps}]"), vehicle)
    timing = Timing(control_latency_s=latency_s) if latency_s else s.timing
    return dataclasses.replace(s, disturbances=Disturbances(), timing=timing, control_dt_s=control_dt_s or s.control_dt_s)


def _fly(s, spec: str):
    prep = prepare(s, spec, 0)
    log, sim = runner.simulate(prep, progress=False)
    return prep, log, sim


def _rms_after(log) -> float:
    m = log.t >= SETTLE_S
    e = np.linalg.norm(log.pos[m, 0] - log.ref[m, 0], axis=1)
    return float(np.sqrt(np.mean(e**2)))


def _timing_rows() -> list[str]:
    rows = []
    for label, make, spec in (
        ("heavy-x, 5 m/s circle, 50 Hz, 1 s in 20 nodes", lambda: _circle(5.0, "heavy-x"), "nmpc"),
        ("heavy-x, 5 m/s circle, 100 Hz, 1 s in 20 nodes", lambda: _circle(5.0, "heavy-x", control_dt_s=0.01), "nmpc"),
        ("heavy-x, 5 m/s circle, 50 Hz, 1 s in 50 nodes", lambda: _circle(5.0, "heavy-x"), "nmpc[nodes=50]"),
        ("ardrone, 4 m/s circle, 50 Hz, 1 s in 20 nodes", lambda: _circle(4.0, "ardrone"), "nmpc"),
        ("ardrone, the square (waypoint steps), 50 Hz, 1 s in 20 nodes", lambda: scenarios.load_scenario("square"), "nmpc"),
    ):
        ts, meds = [], []
        for _ in range(FLIGHTS):
            prep, log, sim = _fly(make(), spec)
            t = np.asarray(sim.compute_time_s).ravel()
            ts.append(t)
            meds.append(1e6 * np.median(t))
        t = np.concatenate(ts)
        st = prep.controllers[0].stats()
        med, p95, mx = 1e6 * np.median(t), 1e6 * np.percentile(t, 95), 1e6 * t.max()
        period_us = 1e6 * log.control_dt_s
        ok = "yes" if (med <= 1000.0 and p95 <= 2 * med and mx < period_us / 4) else "no"
        rows.append(f"| {label} | {med:.0f} ({min(meds):.0f}–{max(meds):.0f}) | {p95:.0f} | {mx:.0f} | {p95 / med:.2f} | "
                    f"{100.0 * st['qp_daqp_ticks'] / st['ticks']:.0f} % | {st['qp_failures']} | {ok} |")
    return rows


def _record_qps(s, spec: str):
    """The QPs of a flight: the condensed one as DAQP gets it, and the data of the sparse one."""
    seen = []
    orig_iterate = rti.RTISolver.iterate
    orig_solve = rti.RTISolver.solve_qp

    def iterate(self, x0, ref):
        xbar, ubar = self.x.copy(), self.u.copy()
        xbar[0] = x0
        f, A, B = rti.linearise(self.model, xbar[:-1], ubar, dt_s=self.grid.dt_s)
        seen.append({"A": A, "B": B, "d": state_minus(f, xbar[1:]), "e0": state_minus(xbar[1:], ref.states[1:]),
                     "xbar": xbar, "ubar": ubar, "uref": ref.inputs, "uprev": self.u_prev.copy(), "solver": self})
        return orig_iterate(self, x0, ref)

    def solve_qp(self, H, g, A, bup, blo):
        seen[-1]["condensed"] = (H.copy(), g.copy(), A.copy(), bup.copy(), blo.copy())
        return orig_solve(self, H, g, A, bup, blo)

    rti.RTISolver.iterate, rti.RTISolver.solve_qp = iterate, solve_qp
    try:
        _fly(s, spec)
    finally:
        rti.RTISolver.iterate, rti.RTISolver.solve_qp = orig_iterate, orig_solve
    step = max(1, len(seen) // QP_SAMPLES)
    return seen[::step][:QP_SAMPLES]


def _sparse_qp(q: dict):
    """The multiple-shooting QP in (δx_1..N, δu_0..N−1) of the same problem: P, c, A, l, u."""
    s: rti.RTISolver = q["solver"]
    n, nu, nt = s.n, s.nu, 12
    nx_all = n * nt
    W = s._w
    P_u = np.diag(s._r_in) + s._D.T @ (s._r_rate[:, None] * s._D)
    P = sp.block_diag([sp.diags(W), sp.csc_matrix(P_u)], format="csc")
    rate = s._D @ q["ubar"].reshape(-1)
    rate[:nu] -= q["uprev"]
    c = np.concatenate([W * q["e0"].reshape(-1), s._r_in * (q["ubar"] - q["uref"]).reshape(-1) + s._D.T @ (s._r_rate * rate)])
    # dynamics: δx_{k+1} − A_k δx_k − B_k δu_k = d_k
    rows = []
    Ax = sp.lil_matrix((nx_all, nx_all))
    Au = sp.lil_matrix((nx_all, n * nu))
    for k in range(n):
        Ax[k * nt:(k + 1) * nt, k * nt:(k + 1) * nt] = np.eye(nt)
        if k:
            Ax[k * nt:(k + 1) * nt, (k - 1) * nt:k * nt] = -q["A"][k]
        Au[k * nt:(k + 1) * nt, k * nu:(k + 1) * nu] = -q["B"][k]
    rows.append(sp.hstack([Ax, Au]))
    lo, hi = [q["d"].reshape(-1)], [q["d"].reshape(-1)]
    rows.append(sp.hstack([sp.csc_matrix((n * nu, nx_all)), sp.eye(n * nu)]))
    lo.append(s.lo - q["ubar"].reshape(-1))
    hi.append(s.hi - q["ubar"].reshape(-1))
    return P, c, sp.vstack(rows, format="csc"), np.concatenate(lo), np.concatenate(hi)


def _qp_rows() -> list[str]:
    rows = []
    for label, s, spec in (("heavy-x, 5 m/s circle", _circle(5.0, "heavy-x"), "nmpc"),
                           ("ardrone, the square", scenarios.load_scenario("square"), "nmpc")):
        qps = _record_qps(s, spec)
        t_daqp, t_osqp, t_build, active = [], [], [], 0
        for q in qps:
            H, g, A, bup, blo = q["condensed"]
            best = np.inf
            for _ in range(QP_REPEATS):
                t0 = time.perf_counter()
                z, _, flag, info = daqp.solve(H, g, A, bup, blo)
                best = min(best, time.perf_counter() - t0)
            t_daqp.append(best)
            active += info["iterations"] > 0
            t0 = time.perf_counter()
            P, c, Asp, l, u = _sparse_qp(q)
            t_build.append(time.perf_counter() - t0)
            best = np.inf
            for _ in range(QP_REPEATS):
                t0 = time.perf_counter()
                m = osqp.OSQP()
                m.setup(P, c, Asp, l, u, verbose=False, eps_abs=1e-6, eps_rel=1e-6, polishing=False)
                m.solve()
                best = min(best, time.perf_counter() - t0)
            t_osqp.append(best)
        rows.append(f"| {label} | {len(qps)} | {1e6 * np.median(t_daqp):.0f} | {1e6 * np.median(t_osqp):.0f} | "
                    f"{1e6 * np.median(t_build):.0f} | {100.0 * active / len(qps):.0f} % |")
    return rows


def _accuracy_rows() -> list[str]:
    rows = []
    for label, veh, speed in (("heavy-x, 5 m/s", "heavy-x", 5.0), ("ardrone, 4 m/s", "ardrone", 4.0)):
        a = _rms_after(_fly(_circle(speed, veh), "nmpc")[1])
        b = _rms_after(_fly(_circle(speed, veh, latency_s=0.02), "nmpc")[1])
        c = _rms_after(_fly(_circle(speed, veh, latency_s=0.02), "nmpc[latency_s=0.02]")[1])
        rows.append(f"| {label} | {a:.4f} | {b:.4f} | {c:.4f} |")
    return rows


def run() -> str:
    timing = _timing_rows()
    qps = _qp_rows()
    acc = _accuracy_rows()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return "\n".join([
        "## Nonlinear MPC (`nmpc`): compute time per tick, its QP, its latency",
        "",
        "Command: `.venv/bin/python bench/run_all.py bench_nmpc`. Wall time of `nmpc`'s `compute` per control tick",
        f"(the whole real-time iteration: reference, shift, linearisation, condensing, QP, step), {FLIGHTS} flights per row",
        "pooled (in brackets the range of the flights' own medians: this machine's speed moves between runs), still",
        "air. Targets at 50 Hz with 1 s in 20 nodes: median ≤ 1 ms, p95 ≤ 2× median, max < ¼ of the period.",
        "DAQP ticks: the share of ticks whose QP had an active constraint (the others are exact by one Cholesky",
        "solve, mjquad/control/rti.py). Anchor: acados' compiled SQP_RTI, reported well under 1 ms for ~20 nodes;",
        "the acados back-end is measured side by side in its own section (`bench_nmpc_acados`).",
        "",
        "| flight | median [µs] | p95 [µs] | max [µs] | p95/median | DAQP ticks | QP failures | targets met |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
        *timing,
        "",
        "The QP of one tick, condensed (81 variables, DAQP) against the same problem in its sparse multiple-shooting",
        "form (320 variables, OSQP: set up and solved each tick, as the matrices change every tick; its assembly",
        f"in scipy.sparse timed apart), on QPs recorded along each flight, each timed best of {QP_REPEATS}, median over the QPs:",
        "",
        "| flight | QPs | DAQP condensed [µs] | OSQP sparse [µs] | sparse assembly [µs] | with an active constraint |",
        "|---|---:|---:|---:|---:|---:|",
        *qps,
        "",
        "Tracking error after 5 s [m rms], still air, without and with the plant's command delayed one control period",
        "(`[timing] control_latency_s = 0.02`), nmpc without and with its prediction over it (`latency_s = 0.02`):",
        "",
        "| circle | no latency | 20 ms, not predicted | 20 ms, predicted |",
        "|---|---:|---:|---:|",
        *acc,
        "",
        f"Load average during the run: {load:.1f} on {os.cpu_count()} cores (the times are wall-clock).",
    ])
