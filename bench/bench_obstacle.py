"""Per-step time of ``obstacle-mpc`` on the thesis' obstacle flight (thesis §8.3), against the
linear MPC's target (median < 100 µs, p95 < 2× median) relaxed by 1.5× for the obstacle terms.

The time is the runner's per-tick wall time of the controller's ``compute``
(``sim.compute_time_s``, ``time.perf_counter``), as in ``metrics.json``. The plain ``mpc`` with
the same 6° tilt limit flies the same flight in the same process for comparison (it collides
with the obstacle and stays pressed against it, with its range constraint active nearly every
tick). A third flight records, per tick, whether an obstacle was engaged (its rows and penalty
computed), to split the time. The flight is deterministic, so tick k does the same work in every
flight: the per-tick minimum over the flights strips most of what the machine adds (another
process, a cache flushed) and shows the controller's own spread between its ticks; it is reported
next to the pooled times. Run: ``.venv/bin/python bench/run_all.py bench_obstacle``.
"""

from __future__ import annotations

import logging
import os

import numpy as np

from mjquad.control.mpc import MPCController
from mjquad.control.obstacle_mpc import ObstacleMPCController
from mjquad.control.obstacle_params import THESIS_OBSTACLE_ANGLE_DEG
from mjquad.control.qp import SolverSettings
from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare

#: The linear MPC's targets (bench_mpc) and the factor allowed the obstacle MPC on top of them.
TARGET_MEDIAN_US = 100.0
TARGET_P95_RATIO = 2.0
ALLOWED_FACTOR = 1.5
#: Flights pooled per controller (1000 ticks each), for steadier percentiles.
FLIGHTS = 3


class _Recording(ObstacleMPCController):
    """``obstacle-mpc`` that notes, per tick, whether any obstacle was engaged."""

    def reset(self, ctx):
        super().reset(ctx)
        self.engaged: list[bool] = []

    def solve_step(self, t, x, u_prev, T, state):
        sol = super().solve_step(t, x, u_prev, T, state)
        self.engaged.append(self._any_rows)
        return sol


def _fly(make):
    s = scenarios.load_scenario("obstacle")
    us, metrics, ctrls = [], [], []
    for _ in range(FLIGHTS):
        prep = prepare(s, "obstacle-mpc")
        c = make()
        prep.controllers[0] = c
        log, sim = runner.simulate(prep, progress=False)
        us.append(sim.compute_time_s[:, 0] * 1e6)
        metrics.append(runner.compute_metrics(prep, log, sim))
        ctrls.append(c)
    return np.concatenate(us), metrics[0], ctrls[0], np.min(us, axis=0)


def _row(name: str, us: np.ndarray, m: dict) -> str:
    v = m["vehicles"]["uav1"]
    st = m["solver"]
    return (
        f"| {name} | {np.median(us):.0f} | {np.percentile(us, 95):.0f} | {us.max():.0f} | "
        f"{st['unconstrained_shortcut']}/{st['qp_solves']} | {v['collisions']} | {v['min_clearance_m']:.3f} | "
        f"{v['waypoints_reached']}/{v['waypoints_total']} |"
    )


def run() -> str:
    logging.getLogger("mjquad.mpc").setLevel(logging.ERROR)
    us, m, c, us_min = _fly(ObstacleMPCController)
    us_osqp, m_osqp, _, _ = _fly(lambda: ObstacleMPCController(solver=SolverSettings(qp_solver="osqp")))
    us_mpc, m_mpc, _, _ = _fly(lambda: MPCController(angle_limit_deg=THESIS_OBSTACLE_ANGLE_DEG))
    us_rec, _, rec, rec_min = _fly(_Recording)
    eng1 = np.array(rec.engaged, dtype=bool)  # per tick of one flight
    eng = np.tile(eng1, FLIGHTS)
    med, p95 = float(np.median(us)), float(np.percentile(us, 95))
    med_min, p95_min = float(np.median(us_min)), float(np.percentile(us_min, 95))
    target = ALLOWED_FACTOR * TARGET_MEDIAN_US
    st = m["solver"]
    o, p = c.obstacle, c.params
    ok_med = med < target
    ok_p95 = p95 < TARGET_P95_RATIO * med
    lines = [
        "## Obstacle MPC (`obstacle-mpc`) on the obstacle flight",
        "",
        "Regenerate: `.venv/bin/python bench/run_all.py bench_obstacle` (or `make bench`).",
        "",
        f"The thesis' head-on flight (start (−3, 0), cylinder R0 = 0.15 m at (0, 0), goal (2, 0), 20 s = 1000 control ticks), "
        f"{FLIGHTS} flights pooled per row. Horizons Hp = {p.steps(0.02)[0]}, Hu = {p.steps(0.02)[1]} at 50 Hz; tilt limit ±{p.angle_limit_deg}°; "
        f"d_D = {o.danger_m} m, d_M = {o.dm_m} m, a = {o.weight_a}, margin = {o.margin_m} m (+ {o.backoff_m} m back-off), "
        f"{len(o.constraint_times_s)} clearance rows per obstacle. Time: wall time of the controller's `compute` per tick (µs).",
        "",
        "| controller | median µs | p95 µs | max µs | shortcut/QP steps | collisions | min clearance m | goal |",
        "|---|---|---|---|---|---|---|---|",
        _row("`obstacle-mpc` (DAQP, the default)", us, m),
        _row("`obstacle-mpc` with `qp_solver = \"osqp\"`", us_osqp, m_osqp),
        _row("`mpc` (same 6° limit, no obstacle terms)", us_mpc, m_mpc),
        "",
        f"Split of the recorded flights: {eng.mean() * 100:.0f}% of the ticks had an obstacle engaged (rows and penalty "
        f"linearised): median {np.median(us_rec[eng]):.0f} µs, p95 {np.percentile(us_rec[eng], 95):.0f} µs; the other ticks: "
        f"median {np.median(us_rec[~eng]):.0f} µs, p95 {np.percentile(us_rec[~eng], 95):.0f} µs. "
        f"Per flight: {st['obstacle_engaged_steps']} engaged ticks, {st['obstacle_penalty_steps']} with the penalty active, "
        f"{st['obstacle_constraint_active_steps']} with a clearance row binding, {st['obstacle_slack_steps']} with slack, "
        f"{st['obstacle_row_refreshes']} row refreshes (new rows of DAQP's M = A·L⁻¹, or an OSQP KKT refactorisation). "
        f"Load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (the times are wall-clock).",
        "",
        f"Per-tick minimum over the {FLIGHTS} flights of the default: median {med_min:.0f} µs, p95 {p95_min:.0f} µs "
        f"= {p95_min / med_min:.2f}× median; engaged ticks median {np.median(rec_min[eng1]):.0f} µs, "
        f"p95 {np.percentile(rec_min[eng1], 95):.0f} µs, the other ticks median {np.median(rec_min[~eng1]):.0f} µs "
        f"(of the recorded flights).",
        "",
        f"Target (linear MPC's, within {ALLOWED_FACTOR:g}×) median < {target:.0f} µs: **{'met' if ok_med else 'not met'}** ({med:.0f} µs). "
        f"p95 < {TARGET_P95_RATIO:g}× median: **{'met' if ok_p95 else 'not met'}** ({p95:.0f} µs = {p95 / med:.2f}× median).",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(run())
