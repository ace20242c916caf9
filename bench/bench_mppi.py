"""Per-tick compute of the sampling planners (mjquad/control/mppi.py) in closed loop on the
forest (layout 0), for both rollout back-ends: the shared nonlinear model vectorised in numpy
over the samples, and the composed MuJoCo scene stepped by ``mujoco.rollout`` on a thread pool.
The wall time of the controller's ``compute`` per control tick (``time.perf_counter``, as in
``metrics.json``) against the 20 ms control period, and the rollouts' throughput: sample-steps
(one sample advanced by one control period) per second of compute.
Run: ``.venv/bin/python bench/run_all.py bench_mppi``.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare

#: Flight lengths [s]: the numpy rows fly the forest's first 4 s (into the trees), the MuJoCo rows
#: its first second (each of their ticks costs up to a second).
NUMPY_FLIGHT_S, MUJOCO_FLIGHT_S = 4.0, 1.0
NUMPY_SAMPLES = (64, 256, 512, 1024)
MUJOCO_SAMPLES = (4, 8, 16, 32)
HORIZON_S = 0.5  # the default
CONTROL_DT_S = 0.02


def _ticks(spec: str, duration_s: float) -> np.ndarray:
    s = dataclasses.replace(scenarios.load_scenario("forest[layout=0]"), duration_s=duration_s)
    _, sim = runner.simulate(prepare(s, spec), progress=False)
    return np.asarray(sim.compute_time_s).ravel()[1:]  # the first tick builds the navigation field


def run() -> str:
    steps = round(HORIZON_S / CONTROL_DT_S)
    rows = []
    for backend, samples, dur in ([("numpy", n, NUMPY_FLIGHT_S) for n in NUMPY_SAMPLES]
                                  + [("mujoco", n, MUJOCO_FLIGHT_S) for n in MUJOCO_SAMPLES]):
        t = _ticks(f"mppi[backend={backend},samples={samples},horizon_s={HORIZON_S:g}]", dur)
        med = float(np.median(t))
        rows.append((backend, samples, 1e3 * med, 1e3 * float(np.percentile(t, 95)), float(np.mean(t > CONTROL_DT_S)),
                     samples * steps / med))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "## Sampling-based MPC (`mppi`): compute per tick",
        "",
        "Command: `.venv/bin/python bench/run_all.py bench_mppi`. Wall time of `mppi`'s `compute` per control",
        f"tick (50 Hz, period 20 ms) flying the forest (layout 0), horizon {HORIZON_S:g} s ({steps} steps); the",
        f"numpy rows over its first {NUMPY_FLIGHT_S:g} s, the MuJoCo rows over its first {MUJOCO_FLIGHT_S:g} s; the",
        "first tick (which builds the navigation field) left out. Throughput: samples × horizon steps per",
        f"second of compute. {os.cpu_count()} cores, load average {load:.1f} when measured.",
        "",
        "| back-end | samples | median [ms] | p95 [ms] | ticks over 20 ms | sample-steps/s |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for b, n, med, p95, over, thr in rows:
        lines.append(f"| {b} | {n} | {med:.1f} | {p95:.1f} | {100 * over:.0f} % | {thr:,.0f} |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    print(run())
