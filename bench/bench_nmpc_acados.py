"""Per-tick compute time of ``nmpc`` with its two back-ends, side by side on one flight: numpy's
real-time iteration (condensed QP by DAQP, the default) and acados' SQP_RTI with HPIPM (the
``acados`` extra; mjquad/control/nmpc_acados.py), HPIPM on the stages condensed into blocks
(partial condensing, nmpc_acados' choice of blocks and, for comparison, every stage kept) and
on the QP condensed whole (full condensing). The flight: heavy-x on the 5 m/s circle of R = 2 m in still
air, 50 Hz, a 1 s horizon in 20 and in 50 nodes. The time per tick is the simulation's own
measurement of the controller's ``compute`` (``sim.compute_time_s``, as in ``metrics.json``):
the reference along the horizon, the shift, the iteration and, for acados, handing its data over;
acados' own time in C per iteration (``time_tot``) is shown beside it. The generated solvers are
built once, in a temporary cache, and that set-up time (code generation and compilation, once per
problem) is reported apart.
Run: ``.venv/bin/python bench/run_all.py bench_nmpc_acados`` in an environment with the extra
(``pip install -e '.[acados]'``); without it the section says so.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time

import numpy as np

from mjquad.cli import apply_vehicle_override
from mjquad.control import nmpc_acados
from mjquad.control.nmpc_acados import acados_available
from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.disturbances import Disturbances
from mjquad.simulation.prepare import prepare

#: Flights per row, interleaved (row after row, then again), pooled.
REPEATS = 4
#: The flight [s] and the settling time excluded from the tracking error [s] (the agile benchmark's).
DURATION_S, SETTLE_S = 10.0, 5.0
#: Node counts over the 1 s horizon.
NODES = (20, 50)
#: (label, the spec's knobs, whether partial condensing keeps every stage): the last row is the
#: choice nmpc_acados.partial_condensing_stages makes, measured against keeping the N stages.
BACKENDS = (("numpy (DAQP)", "", False),
            ("acados, partial condensing (blocks)", ",backend=acados,acados_qp=partial", False),
            ("acados, partial condensing, every stage kept", ",backend=acados,acados_qp=partial", True),
            ("acados, full condensing", ",backend=acados,acados_qp=full", False))


def _circle(duration_s: float):
    """The still-air agile circle on heavy-x, as ``mjquad run agile-circle[speed_mps=5] --vehicle heavy-x
    --disturb gust_std_mps=0`` flies it (bench/bench_nmpc.py's)."""
    s = apply_vehicle_override(scenarios.load_scenario("agile-circle[speed_mps=5.0]"), "heavy-x")
    return dataclasses.replace(s, duration_s=duration_s, disturbances=Disturbances())


def _fly(spec: str, every_stage: bool, duration_s: float = DURATION_S):
    """One flight (prep, log, sim, its wall time [s]); ``every_stage``: partial condensing keeps the
    N stages (no condensing) instead of nmpc_acados' blocks."""
    prep = prepare(_circle(duration_s), spec, 0)
    rule = nmpc_acados.partial_condensing_stages
    if every_stage:
        nmpc_acados.partial_condensing_stages = lambda nodes, n_x, n_u: nodes
    try:
        t0 = time.perf_counter()
        log, sim = runner.simulate(prep, progress=False)
        return prep, log, sim, time.perf_counter() - t0
    finally:
        nmpc_acados.partial_condensing_stages = rule


def _rms_m(log) -> float:
    m = log.t >= SETTLE_S
    e = np.linalg.norm(log.pos[m, 0] - log.ref[m, 0], axis=1)
    return float(np.sqrt(np.mean(e**2)))


def _missing() -> str:
    return "\n".join([
        "## nmpc with acados: compute time per tick",
        "",
        "Not measured: the `acados` extra is not installed in this environment (`pip install -e '.[acados]'`,",
        "with a C compiler). Command: `.venv/bin/python bench/run_all.py bench_nmpc_acados`.",
    ])


def run() -> str:
    if not acados_available():
        return _missing()
    with tempfile.TemporaryDirectory() as cache:
        saved = os.environ.get("XDG_CACHE_HOME")
        os.environ["XDG_CACHE_HOME"] = cache
        try:
            return _run()
        finally:
            if saved is None:
                del os.environ["XDG_CACHE_HOME"]
            else:
                os.environ["XDG_CACHE_HOME"] = saved


def _run() -> str:
    rows_in = [(n, label, f"nmpc[nodes={n}{extra}]", every) for n in NODES for label, extra, every in BACKENDS]
    keys = [(spec, every) for _, _, spec, every in rows_in]
    setup_s = {}
    for key in keys:  # generate and build each acados problem once: a 2-tick flight, cold then warm
        if "acados" in key[0]:
            cold = _fly(*key, duration_s=0.04)[3]
            warm = _fly(*key, duration_s=0.04)[3]
            setup_s[key] = cold - warm
    times = {key: [] for key in keys}
    c_times = {key: [] for key in keys}
    rms, fails = {key: [] for key in keys}, {key: 0 for key in keys}
    for _ in range(REPEATS):
        for key in keys:
            prep, log, sim, _ = _fly(*key)
            times[key].append(np.asarray(sim.compute_time_s).ravel())
            solver = prep.controllers[0].solver
            c_times[key].extend(getattr(solver, "qp_time_s", []))
            rms[key].append(_rms_m(log))
            fails[key] += prep.controllers[0].stats()["qp_failures"]
    rows = []
    for (n, label, _, _), key in zip(rows_in, keys):
        t = 1e3 * np.concatenate(times[key])
        c = f"{1e3 * np.median(c_times[key]):.2f}" if c_times[key] else "–"
        s = f"{setup_s[key]:.1f}" if key in setup_s else "–"
        rows.append(f"| {n} | {label} | {np.median(t):.2f} | {np.percentile(t, 95):.2f} | {t.max():.1f} | {c} | "
                    f"{1e3 * max(rms[key]):.1f} | {fails[key]} | {s} |")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "## nmpc with acados: compute time per tick",
        "",
        "Command: `.venv/bin/python bench/run_all.py bench_nmpc_acados` (with the `acados` extra). heavy-x, 5 m/s circle",
        f"(R = 2 m), still air, 50 Hz, 1 s horizon; {REPEATS} flights of {DURATION_S:.0f} s per row, interleaved, pooled.",
        "Per tick: the simulation's wall time of `nmpc`'s `compute` (`sim.compute_time_s`); acados' C time per",
        "iteration (`time_tot`, its median) beside it; the tracking error after settling (worst flight), the failed",
        "QPs, and the one-off generation and compilation of each acados problem (a cold less a warm 2-tick flight).",
        "",
        "| nodes | back-end | median [ms] | p95 [ms] | max [ms] | acados C median [ms] | rms [mm] | failed QPs | set-up [s] |",
        "|---:|---|---:|---:|---:|---:|---:|---:|---:|",
        *rows,
        "",
        f"Load average during the run: {load:.1f} on {os.cpu_count()} cores (the times are wall-clock).",
    ]
    return "\n".join(lines)
