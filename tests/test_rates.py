"""Tuning is physical: the same flight at control periods of 0.01, 0.02 and 0.04 s.

The controllers state their horizons in seconds and their weights as a cost integrated over time
(``MPCParams.steps``, ``MPCParams.step_weights``), the obstacle MPC its clearance rows at times,
and the PD its gains per second² and per kilogram, so a change of the control period changes how
finely the same problem is sampled, not the problem.

Tolerance. A zero-order hold delays the command by T/2 on average, so changing T by ΔT shifts
the closed loop's response by ΔT/2 in time, a position difference of at most v_max·ΔT/2 along
the path; the MPCs sample their prediction at T as well (the control horizon rounded up to whole
periods, the plan held between samples), which shifts their plan by up to another ΔT/2. So the
two flights stay within v_max·|ΔT| of each other; the test allows twice that (v_max measured on the
reference flight: ≈ 1 m/s with ``pd``, ≈ 1.8 m/s with the MPCs, so 2–7 cm), against the 0.15 m
reach tolerance and 4 m legs of the square.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare

REFERENCE_DT_S = 0.02


def _fly(controller: str, dt: float):
    s = dataclasses.replace(scenarios.load_scenario("square"), control_dt_s=dt)
    prep = prepare(s, controller, 0)
    log, sim = runner.simulate(prep, progress=False)
    return log, runner.compute_metrics(prep, log, sim)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["pd", "mpc", "mpc-att", "obstacle-mpc"])
def test_the_same_flight_at_three_control_rates(controller):
    ref_log, ref_m = _fly(controller, REFERENCE_DT_S)
    v_max = float(np.linalg.norm(ref_log.vel[:, 0], axis=1).max())
    for dt in (0.01, 0.04):
        log, m = _fly(controller, dt)
        v = m["vehicles"]["uav1"]
        assert m["exit_status"] == "completed" and v["waypoints_reached"] == v["waypoints_total"] == 5 and v["collisions"] == 0
        n = min(len(log.qpos), len(ref_log.qpos))  # both at the physics rate, the same instants
        dev = float(np.linalg.norm(log.qpos[:n, :3] - ref_log.qpos[:n, :3], axis=1).max())
        assert dev <= 2.0 * v_max * abs(dt - REFERENCE_DT_S), (dt, dev, v_max)
        if controller != "pd":
            h = m["solver"]["horizons"]
            assert h["hp"] * dt == pytest.approx(2.0) and h["hu"] * dt >= 0.1 - 1e-12
