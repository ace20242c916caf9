"""Campaign throughput of ``mjquad compare``: runs per minute with 1 and 2 local workers, with
each run's own figures on (``--figures thesis``, the campaign's default: the thesis' four) and
off (``--figures none``), side by side; the scaling efficiency; and the cost of one run beyond
its flight (model build, log, metrics).

The campaign: the `square` flight cut to DURATION_S seconds with wind and gusts, `pd` (and
`mpc` when it is registered) × SEEDS seeds, no video, no report. Each run writes its whole run
directory (log, metrics and, with figures on, the four per-run plots), as in a real campaign.
Throughput is runs per minute of the runs stage (pool start-up included); scaling efficiency =
throughput(w) / (w · throughput(1)) for the same figures setting. The rows are wall-clock on a
shared machine: read them with the load average printed below the table.

The overhead of a run is measured in this process, as a worker flies a job
(:func:`mjquad.flight.runner.run` with ``video=False``): its wall time minus the flight's own
(``Simulator.run``, ``metrics["wall_time_s"]``), the median of OVERHEAD_RUNS runs.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from mjquad import control
from mjquad.campaign import CampaignSpec, run_campaign
from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.disturbances import Disturbances

DURATION_S = 3.0
SEEDS = 4
WORKERS = (1, 2)
#: Per-run figures compared: the campaign's default (the thesis' figures) and none.
FIGURES = ("thesis", "none")
#: Runs whose overhead beyond the flight is measured in this process (per controller and figures setting).
OVERHEAD_RUNS = 5


def _scenario():
    s = scenarios.load_scenario("square")
    return dataclasses.replace(s, duration_s=DURATION_S, disturbances=Disturbances(wind_mps=(1.0, 0.0, 0.0), gust_std_mps=0.3))


def _spec(figures: str) -> CampaignSpec:
    ctrls = tuple(c for c in ("pd", "mpc") if c in control.names())
    return CampaignSpec((_scenario(),), ctrls, tuple(range(SEEDS)), figures=figures)


def _overhead_s(tmp: Path, controller: str, figures: str) -> tuple[float, float]:
    """Median (run wall time, run wall time minus the flight's) [s] of OVERHEAD_RUNS runs."""
    total, extra = [], []
    for i in range(OVERHEAD_RUNS):
        out = tmp / f"over-{controller}-{figures}-{i}"
        t0 = time.perf_counter()
        res = runner.run(_scenario(), controller=controller, out_dir=out, seed=i, video=False, progress=False, figures=figures)
        wall = time.perf_counter() - t0
        total.append(wall)
        extra.append(wall - res.metrics["wall_time_s"])
    return statistics.median(total), statistics.median(extra)


def run() -> str:
    n = len(_spec("none").controllers) * SEEDS
    rows = []
    tmp = Path(tempfile.mkdtemp(prefix="bench-compare-"))
    try:
        for figures in FIGURES:
            for w in WORKERS:
                res = run_campaign(_spec(figures), tmp / f"{figures}-w{w}", workers=w, video=False, report=False, progress=False)
                flights = [json.loads(m.read_text())["wall_time_s"] for m in (tmp / f"{figures}-w{w}").glob("runs/*/*/*/metrics.json")]
                rows.append((figures, w, res.executed, res.runs_wall_s, res.runs_per_minute, sum(flights) / len(flights)))
        labels = _spec("none").labels
        over = {(c, f): _overhead_s(tmp, c, f) for f in FIGURES for c in labels}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    rpm = {(f, w): r for f, w, _, _, r, _ in rows}
    lines = [
        "## Campaign throughput (`mjquad compare`, local process pool)",
        "",
        "Command: `.venv/bin/python bench/run_all.py bench_compare`. Campaign: `square` cut to "
        f"{DURATION_S:g} s with wind 1 m/s and gusts, {', '.join(f'`{c}`' for c in labels)} × {SEEDS} seeds = {n} runs, "
        "each writing its run directory (log, metrics and, with figures on, its four plots), no video; "
        "each campaign twice, with the runs' own figures on (`--figures thesis`, the default) and off (`--figures none`). "
        "Runs stage wall time, pool start-up included.",
        "",
        "| per-run figures | workers | runs | wall time [s] | runs/min | vs figures on | scaling efficiency |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for figures, w, k, wall, r, _ in rows:
        base = rpm[(figures, 1)]
        eff = r / (w * base) if base else float("nan")
        on = rpm[(FIGURES[0], w)]
        lines.append(f"| `{figures}` | {w} | {k} | {wall:.1f} | {r:.1f} | {r / on:.1f}× | {100 * eff:.0f} % |")
    la = os.getloadavg()
    flight_s = statistics.mean(fl for *_, fl in rows)
    lines += [
        "",
        f"Scaling efficiency = throughput(w) / (w · throughput(1)). Load average while measuring: "
        f"{la[0]:.2f} / {la[1]:.2f} / {la[2]:.2f} on {os.cpu_count()} cores; the machine was shared, so below 100 % "
        f"is partly other work. The flight itself (`Simulator.run`) took {flight_s:.2f} s per run on average.",
        "",
        f"One run in this process as a worker flies it (`runner.run(..., video=False)`), median of {OVERHEAD_RUNS}: "
        "its wall time, and its overhead beyond the flight (building the model, writing the log and metrics, and the figures "
        "when on):",
        "",
        "| controller | per-run figures | run [s] | overhead beyond the flight [s] |",
        "|---|---|---:|---:|",
    ]
    for f in FIGURES:
        for c in labels:
            tot, extra = over[(c, f)]
            lines.append(f"| `{c}` | `{f}` | {tot:.2f} | {extra:.2f} |")
    return "\n".join(lines)
