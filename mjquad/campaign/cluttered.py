"""The cluttered benchmark's outputs of a campaign whose scenarios are variants of one built-in
by an *unordered* parameter (a layout seed: ``mjquad compare forest --sweep layout=0,...,9``), or
a course of gates (``mjquad compare gates``): each controller's results pooled over the layouts
and seeds (docs/benchmark.md#the-forest, docs/benchmark.md#the-gates).

**Pools.** The scenarios made from one built-in (their label's name) that fly the same vehicle
and differ only in unordered parameters (:attr:`~mjquad.scenario.builtin.ScenarioParameter.ordered`
False) form a pool; an ordered one (a speed) is a sweep of :mod:`mjquad.campaign.agile` instead.
A scenario with gates (a course, ``Scenario.gates``) that is no variant of another is a pool of
its own, pooled over the seeds.

**Per controller and pool**, over all its runs (layouts × seeds):

- the success rate with its 95 % Wilson score interval (:func:`mjquad.campaign.stats.wilson_interval`;
  success as everywhere, :func:`mjquad.flight.metrics.success`: completed, no collision, the goal
  reached);
- the time to the goal (``goal_time_s``) over the runs that reached it, mean and 95 % Student-t
  interval (:func:`~mjquad.campaign.stats.mean_interval`);
- the minimum clearance (``min_clearance_m``, the hull to the nearest obstacle's surface over
  the flight): the smallest over the completed runs, and its mean with the t interval;
- the compute per control tick: the median over the runs of each run's median (``solver.
  solve_time_median_us``), and the ticks whose compute took longer than the control period;
- on a course, the runs whose every vehicle passed every gate in order (``gates_passed`` of
  ``gates_total``), whether or not they then reached the goal.

The paths of all controllers over each field are the campaign's overlay plots
(``plots/<scenario>_xy.png``, :mod:`mjquad.campaign.plots`), listed in the document.

Files: ``cluttered.csv`` (one row per pool and controller), ``cluttered.md``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from mjquad.campaign.aggregate import Aggregate, Row
from mjquad.campaign.document import Code, Column, Document, Paragraph, Section, Table, number_text, rate_text
from mjquad.campaign.spec import CampaignSpec
from mjquad.campaign.stats import T_METHOD, Interval, mean_interval, wilson_interval
from mjquad.scenario import Scenario
from mjquad.scenario.builtin import parameters as scenario_parameters
from mjquad.scenario.builtin import split_scenario_spec

__all__ = [
    "GOAL_METRIC",
    "CLEARANCE_METRIC",
    "Pool",
    "PoolResult",
    "pools",
    "pool_results",
    "cluttered_table",
    "cluttered_document",
]

#: The per-run metrics pooled (metrics.json, per vehicle).
GOAL_METRIC = "goal_time_s"
CLEARANCE_METRIC = "min_clearance_m"


@dataclasses.dataclass(frozen=True)
class Pool:
    """Scenarios of one built-in (``base``) and one vehicle that differ only in the unordered
    parameters ``keys``.
    """

    base: str
    vehicle: str
    keys: tuple[str, ...]
    scenarios: tuple[Scenario, ...]


def pools(spec: CampaignSpec) -> list[Pool]:
    """The campaign's pools (module docstring), in the order the scenarios come; a pool has at
    least two scenarios.
    """
    groups: dict[tuple[str, str, tuple], list[Scenario]] = {}
    keys_of: dict[tuple[str, str, tuple], tuple[str, ...]] = {}
    for s in spec.scenarios:
        label, vehicle = spec.origin(s)
        parsed = split_scenario_spec(label)
        unordered = tuple(p.name for p in scenario_parameters(parsed[0]) if not p.ordered) if parsed is not None else ()
        if parsed is None or not s.parameters or not unordered:
            if s.gates:  # a course on its own: pooled over the seeds
                key = (s.name, vehicle, ("course",))
                groups.setdefault(key, []).append(s)
                keys_of[key] = ()
            continue
        base = parsed[0]
        rest = tuple((k, v) for k, v in s.parameters if k not in unordered)
        key = (base, vehicle, rest)
        groups.setdefault(key, []).append(s)
        keys_of[key] = unordered
    return [Pool(k[0], k[1], keys_of[k], tuple(ms)) for k, ms in groups.items() if len(ms) >= 2 or not keys_of[k]]


def _metric(r: Row, name: str) -> float | None:
    """A completed run's metric: the worst vehicle's (the largest time, the smallest clearance)."""
    xs = [v for k, v in r.values.items() if k.rsplit(".", 1)[-1] == name and k.count(".") <= 1 and not k.startswith("formation.")]
    if not xs:
        return None
    return min(xs) if name == CLEARANCE_METRIC else max(xs)


def _all_gates(r: Row) -> bool:
    """Whether every vehicle of a completed run with gates passed them all in order."""
    vs = [vm for vm in (r.metrics.get("vehicles") or {}).values() if vm.get("gates_total")]
    return r.status == "completed" and bool(vs) and all((vm.get("gates_passed") or 0) >= vm["gates_total"] for vm in vs)


def _solver(r: Row, key: str) -> float | None:
    x = (r.metrics.get("solver") or {}).get(key)
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) else None


@dataclasses.dataclass(frozen=True)
class PoolResult:
    """One controller over a pool (module docstring)."""

    controller: str
    runs: int
    succeeded: int
    goal_time_s: Interval | None
    reached: int
    min_clearance_m: float | None
    clearance_m: Interval | None
    collisions: int
    compute_median_us: float | None
    overrun_ticks: int
    #: On a course: the runs whose every vehicle passed every gate in order (None without gates).
    gates_runs: int | None = None

    @property
    def success(self) -> Interval:
        return wilson_interval(self.succeeded, self.runs)


def pool_results(pool: Pool, rows: Sequence[Row], agg: Aggregate) -> list[PoolResult]:
    """Per controller (the campaign's order), its :class:`PoolResult` over ``pool``."""
    names = {s.name for s in pool.scenarios}
    out = []
    for c in dict.fromkeys(cell.controller for cell in agg.cells):
        mine = [r for r in rows if r.scenario in names and r.controller == c]
        if not mine:
            continue
        times = [x for r in mine if r.success and (x := _metric(r, GOAL_METRIC)) is not None]
        clear = [x for r in mine if (x := _metric(r, CLEARANCE_METRIC)) is not None]
        compute = [x for r in mine if (x := _solver(r, "solve_time_median_us")) is not None]
        over = sum(int(x) for r in mine if (x := _solver(r, "solve_time_overrun_ticks")) is not None)
        collisions = sum(int(v) for r in mine for k, v in r.values.items() if k.rsplit(".", 1)[-1] == "collisions")
        gates = sum(_all_gates(r) for r in mine) if any(s.gates for s in pool.scenarios) else None
        out.append(PoolResult(c, len(mine), sum(r.success for r in mine), mean_interval(times) if times else None, len(times),
                              min(clear) if clear else None, mean_interval(clear) if clear else None, collisions,
                              float(np.median(compute)) if compute else None, over, gates))
    return out


def _iv(iv: Interval | None) -> tuple:
    return (None, None, None) if iv is None else (iv.estimate, iv.low, iv.high)


def cluttered_table(ps: Sequence[Pool], rows: Sequence[Row], agg: Aggregate) -> Table:
    """cluttered.csv: one row per pool and controller."""
    cols = (Column("scenario", "scenario", kind="code"), Column("vehicle", "vehicle", kind="code"),
            Column("controller", "controller", kind="code"), Column("runs", "runs", kind="int"),
            Column("succeeded", "succeeded", kind="int"), Column("success_ci_low", "success CI low", kind="num"),
            Column("success_ci_high", "success CI high", kind="num"), Column("reached", "runs timed to the goal", kind="int"),
            Column(f"{GOAL_METRIC}_mean", "time to goal", "s", kind="num"), Column("goal_ci_low", "CI low", "s", kind="num"),
            Column("goal_ci_high", "CI high", "s", kind="num"), Column("min_clearance_m", "smallest clearance", "m", kind="num"),
            Column("clearance_mean_m", "mean min clearance", "m", kind="num"), Column("clearance_ci_low", "CI low", "m", kind="num"),
            Column("clearance_ci_high", "CI high", "m", kind="num"), Column("collisions", "collisions", kind="int"),
            Column("compute_median_us", "compute per tick, median", "µs", kind="num"),
            Column("overrun_ticks", "ticks over the control period", kind="int"),
            Column("all_gates_runs", "runs through every gate in order", kind="int"))
    body = []
    for p in ps:
        for r in pool_results(p, rows, agg):
            w = r.success
            body.append((p.base, p.vehicle, r.controller, r.runs, r.succeeded, w.low, w.high, r.reached, *_iv(r.goal_time_s),
                         r.min_clearance_m, *_iv(r.clearance_m), r.collisions, r.compute_median_us, r.overrun_ticks, r.gates_runs))
    return Table(cols, tuple(body))


def _ci_text(iv: Interval | None, digits: int = 3) -> str | None:
    if iv is None:
        return None
    ci = f" [{number_text(iv.low, digits)}, {number_text(iv.high, digits)}]" if iv.low is not None and not iv.zero_width else ""
    return f"{number_text(iv.estimate, digits)}{ci}"


def cluttered_document(ps: Sequence[Pool], rows: Sequence[Row], agg: Aggregate) -> Document:
    """cluttered.md: per pool, one row per controller (module docstring)."""
    sections = []
    cols = (Column("controller", "controller", kind="code"), Column("succeeded", "succeeded", kind="text"),
            Column("rate", "success rate, 95 % Wilson CI", "%", kind="text"),
            Column("goal", "time to goal (reached runs), mean [95 % CI]", "s", kind="text"),
            Column("clear_min", "smallest clearance", "m", kind="num"),
            Column("clear", "min clearance per run, mean [95 % CI]", "m", kind="text"),
            Column("collisions", "collisions", kind="int"), Column("compute", "compute per tick, median", "ms", kind="num"),
            Column("over", "ticks over the control period", kind="int"))
    gate_col = (Column("gates", "runs through every gate in order", kind="text"),)
    for p in ps:
        res = pool_results(p, rows, agg)
        course = any(s.gates for s in p.scenarios)
        body = tuple((r.controller, f"{r.succeeded}/{r.runs}", rate_text(r.succeeded, r.runs), _ci_text(r.goal_time_s),
                      r.min_clearance_m, _ci_text(r.clearance_m), r.collisions,
                      None if r.compute_median_us is None else r.compute_median_us / 1e3, r.overrun_ticks)
                     + ((f"{r.gates_runs}/{r.runs}",) if course else ()) for r in res)
        plots = ", ".join(f"plots/{s.name}_xy.png" for s in p.scenarios)
        if p.keys:
            note: Paragraph = (f"{len(p.scenarios)} variants by {', '.join(p.keys)}: ", ", ".join(s.name for s in p.scenarios),
                               f". The paths of all controllers over each field: {plots}.")
        else:
            note = (f"A course of {len(p.scenarios[0].gates)} gates, every run of it. The paths of all controllers through the "
                    f"gates: {plots}.",)
        over = ", ".join(p.keys) if p.keys else "the seeds"
        sections.append(Section((Code(p.base), ", vehicle ", Code(p.vehicle), ": pooled over ", over), (note,),
                                (Table(cols + (gate_col if course else ()), body),)))
    courses = any(s.gates for p in ps for s in p.scenarios)
    intro: tuple[Paragraph, ...] = ((
        "Each controller over all the runs of the variants (layouts × seeds). A run succeeds when it completed, collided with "
        "nothing and reached its goal" + (" (on a course, after passing every gate in order)" if courses else "") +
        "; the rate's interval is the 95 % Wilson score interval. Time to goal: goal_time_s of the "
        f"runs that succeeded, mean with its {T_METHOD}. Clearance: min_clearance_m, the hull to the nearest obstacle's "
        "surface over the flight (negative: inside), the smallest of all runs and the mean over the completed runs. Compute: "
        "the median over the runs of each run's median per-tick compute time." +
        (" Gates: the runs whose every vehicle passed every gate in order (gates_passed = gates_total)." if courses else ""),),)
    return Document("The cluttered benchmark: pooled over the layouts" + (" and seeds" if courses else ""), intro, tuple(sections))
