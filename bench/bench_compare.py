"""Campaign throughput of ``mjquad compare``: runs per minute with 1 and 2
local workers, and the scaling efficiency.

The campaign: the `square` flight cut to DURATION_S seconds with wind and gusts, `pd` (and
`mpc` when it is registered) × SEEDS seeds, no video, no report. Each run writes its whole run
directory (log, metrics, the four per-run plots), as in a real campaign. Throughput is runs per
minute of the runs stage (pool start-up included); scaling efficiency = throughput(2) /
(2 · throughput(1)). The rows are wall-clock on a shared machine: read them with the load
average printed below the table.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
from pathlib import Path

import mjquad  # noqa: F401
from mjquad import control
from mjquad.campaign import CampaignSpec, run_campaign
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.disturbances import Disturbances

DURATION_S = 3.0
SEEDS = 4
WORKERS = (1, 2)


def _spec() -> CampaignSpec:
    s = scenarios.load_scenario("square")
    s = dataclasses.replace(s, duration_s=DURATION_S, disturbances=Disturbances(wind_mps=(1.0, 0.0, 0.0), gust_std_mps=0.3))
    ctrls = tuple(c for c in ("pd", "mpc") if c in control.names())
    return CampaignSpec((s,), ctrls, tuple(range(SEEDS)))


def run() -> str:
    spec = _spec()
    n = len(spec.controllers) * len(spec.seeds)
    rows = []
    tmp = Path(tempfile.mkdtemp(prefix="bench-compare-"))
    try:
        for w in WORKERS:
            res = run_campaign(spec, tmp / f"w{w}", workers=w, video=False, report=False, progress=False)
            rows.append((w, res.executed, res.runs_wall_s, res.runs_per_minute))
            if w == 1:
                flights = [json.loads(m.read_text())["wall_time_s"] for m in (tmp / "w1").glob("runs/*/*/*/metrics.json")]
                flight_s = sum(flights) / len(flights)
                per_run_s = res.runs_wall_s / res.executed
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    base = rows[0][3]
    lines = [
        "## Campaign throughput (`mjquad compare`, local process pool)",
        "",
        "Command: `.venv/bin/python bench/run_all.py bench_compare`. Campaign: `square` cut to "
        f"{DURATION_S:g} s with wind 1 m/s and gusts, {', '.join(f'`{c}`' for c in spec.labels)} × {SEEDS} seeds = {n} runs, "
        "each writing its full run directory (log, metrics, four plots), no video. Runs stage wall time, pool start-up included.",
        "",
        "| workers | runs | wall time [s] | runs/min | scaling efficiency |",
        "|---:|---:|---:|---:|---:|",
    ]
    for w, k, wall, rpm in rows:
        eff = rpm / (w * base) if base else float("nan")
        lines.append(f"| {w} | {k} | {wall:.1f} | {rpm:.1f} | {100 * eff:.0f} % |")
    la = os.getloadavg()
    lines += [
        "",
        f"Scaling efficiency = throughput(w) / (w · throughput(1)). Load average while measuring: "
        f"{la[0]:.2f} / {la[1]:.2f} / {la[2]:.2f} on {os.cpu_count()} cores; the machine was shared, so below 100 % "
        f"is partly other work. With 1 worker a run took {per_run_s:.2f} s, of which the flight itself "
        f"(`Simulator.run`) {flight_s:.2f} s; the rest is building the model, writing the log and the four "
        "per-run plots, and the pool's start-up.",
    ]
    return "\n".join(lines)
