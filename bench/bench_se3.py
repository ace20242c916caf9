"""Per-tick compute time of the ``se3`` controller (mjquad/control/se3.py) beside ``pd``, flown in
closed loop: the wall time of the controller's ``compute`` per control tick
(``time.perf_counter``, as in ``metrics.json``), on the thesis' square (ardrone) and on heavy-x's
5 m/s circle (52° of tilt: feed-forward of acceleration, jerk and snap). ``se3`` runs its law at
the control rate by default; the row with the attitude loop at the physics rate adds that loop's
cost per physics step (``inner``), which the flight's real-time factor shows.
Run: ``.venv/bin/python bench/run_all.py bench_se3``.
"""

from __future__ import annotations

import os
import statistics

import numpy as np

from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.schema import Scenario, TrajectorySpec, VehicleSpec
from mjquad.simulation.prepare import prepare

REPEATS = 3
#: The large-angle circle [m, m/s, s] (inside heavy-x's envelope: 41 % of its thrust).
CIRCLE_RADIUS_M, CIRCLE_SPEED_MPS, CIRCLE_RAMP_S, CIRCLE_DURATION_S = 2.0, 5.0, 2.0, 12.0


def _circle() -> Scenario:
    tr = TrajectorySpec(kind="circle", center_m=(0.0, 0.0), radius_m=CIRCLE_RADIUS_M, speed_mps=CIRCLE_SPEED_MPS,
                        altitude_m=1.0, ramp_s=CIRCLE_RAMP_S)
    return Scenario(name="circle-5mps", duration_s=CIRCLE_DURATION_S,
                    vehicles=(VehicleSpec("uav1", (CIRCLE_RADIUS_M, 0.0, 1.0), trajectory=tr, vehicle="heavy-x"),))


def _flights(make, spec: str) -> tuple[np.ndarray, float]:
    """(every tick's compute time [s] over REPEATS flights, median real-time factor)."""
    times, rtf = [], []
    for _ in range(REPEATS):
        log, sim = runner.simulate(prepare(make(), spec), progress=False)
        times.append(np.asarray(sim.compute_time_s).ravel())
        rtf.append(len(log.qpos) * log.physics_dt_s / sim.wall_time_s)
    return np.concatenate(times), statistics.median(rtf)


def run() -> str:
    rows = []
    for label, make, spec in (
        ("square, ardrone, `pd`", lambda: scenarios.load_scenario("square"), "pd"),
        ("square, ardrone, `se3`", lambda: scenarios.load_scenario("square"), "se3"),
        ("square, ardrone, `se3[attitude_at_physics_rate=true]`", lambda: scenarios.load_scenario("square"),
         "se3[attitude_at_physics_rate=true]"),
        ("5 m/s circle, heavy-x, `se3`", _circle, "se3"),
    ):
        t, rtf = _flights(make, spec)
        rows.append((label, 1e6 * np.median(t), 1e6 * np.percentile(t, 95), 1e6 * t.max(), rtf))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "## SE(3) geometric controller: compute time per tick",
        "",
        "Command: `.venv/bin/python bench/run_all.py bench_se3`. Wall time of the controller's `compute` per",
        f"control tick (50 Hz), {REPEATS} flights pooled per row; real-time factor of the whole loop (median).",
        "",
        "| flight | median [µs] | p95 [µs] | max [µs] | real-time factor |",
        "|---|---:|---:|---:|---:|",
        *[f"| {a} | {b:.1f} | {c:.1f} | {d:.0f} | {e:.0f}× |" for a, b, c, d, e in rows],
        "",
        f"Load average during the run: {load:.1f} on {os.cpu_count()} cores (the times are wall-clock).",
    ]
    return "\n".join(lines)
