"""Results of a campaign as data: one :class:`Row` per run (:func:`collect`), and the
statistics over the seeds of every (scenario, controller) cell (:func:`aggregate`, grouped
with numpy).

**Success** of a run (:func:`run_success`): the rule of :func:`mjquad.flight.metrics.success` (``exit_status``
``completed``, no collision, every waypoint reached — or, for a trajectory, the tracking error
within tolerance after the settling time), with the waypoints counted only where their turn
began within the flight. A flight shorter than its waypoint schedule (``--duration``) is scored on the
waypoints it scheduled (:func:`scheduled_waypoints`), and the tables say that the schedule was
cut (:func:`schedule_cuts`).

**Statistics.** Metric statistics (mean, sample standard deviation over seeds, min, max, and the
mean's 95 % Student-t interval, :mod:`mjquad.campaign.stats`) are over the *completed* runs
(``n`` of them); the success rate is over all seeds, with its Wilson score interval
(:meth:`Cell.success_interval`). Each controller's paired difference from the baseline
(``CampaignSpec.baseline``) is over the seeds both completed (:attr:`Aggregate.paired`). When every
seed of a cell completed and gave the same run (every metric bit-identical: a scenario without
gusts and sensor noise, flown by a controller that draws no random numbers), the cell is marked
``identical`` and the tables show one value instead of a spread of zero.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from mjquad.campaign.rundir import run_state
from mjquad.campaign.spec import CampaignSpec, run_dir
from mjquad.campaign.stats import Interval, Paired, paired_difference, t_quantile, wilson_interval
from mjquad.errors import ExitStatus, RunState
from mjquad.files import read_metrics
from mjquad.flight.metrics import success
from mjquad.reference.base import WaypointSchedule
from mjquad.scenario import Scenario, VehicleSpec

__all__ = [
    "FORMATION_PARAMETERS",
    "SOLVER_PARAMETERS",
    "UNIT_SUFFIXES",
    "SUCCESS_RATE",
    "metric_unit",
    "scheduled_waypoints",
    "schedule_cuts",
    "run_success",
    "miss_reason",
    "is_timing",
    "run_values",
    "Row",
    "collect",
    "Stat",
    "Cell",
    "Aggregate",
    "metric_order",
    "aggregate",
    "paired_differences",
    "seeds_matter",
    "HEADLINE_METRICS",
    "headline_values",
    "headline_stats",
    "headline_paired",
]

#: Parameters in the ``formation`` block of metrics.json (constants, not results).
FORMATION_PARAMETERS = frozenset({"settling_time_s", "spacing_m", "hull_diameter_m"})
#: Blocks of a controller's stats() that are its settings, not results (left out of the tables).
SOLVER_PARAMETERS = frozenset({"horizons"})
#: The unit of a metric, from the suffix of its name (the project's naming rule), longest first.
UNIT_SUFFIXES = (("_fraction", "1"), ("_radps", "rad/s"), ("_mps", "m/s"), ("_deg", "deg"), ("_rad", "rad"),
                 ("_us", "µs"), ("_m", "m"), ("_s", "s"))
#: The name of the success-rate metric in table.csv (a fraction of the seeds).
SUCCESS_RATE = "success_rate"


def metric_unit(name: str) -> str:
    """SI unit of a metric named by the project's rule (``rmse_m`` → ``m``); '' for counts."""
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return "1" if name == SUCCESS_RATE else ""


# =========================================================================== success of a run
# One rule for runs and campaigns (mjquad.flight.metrics.success); the campaign adds the schedule its
# --duration may have cut.


def scheduled_waypoints(v: VehicleSpec, s: Scenario) -> int:
    """How many of ``v``'s waypoints had their turn within the flight of ``s``: the index
    active at the last physics step, plus one (the reach check of :mod:`mjquad.flight.metrics` looks at
    every physics step while its waypoint is active). A vehicle with a trajectory has no schedule
    of steps (a min-snap curve passes through its waypoints, timed by the curve): all of them.
    """
    if v.trajectory is not None:
        return len(v.waypoints)
    if not v.waypoints:
        return 0
    ticks = round(s.duration_s / s.control_dt_s)
    last_step_start_s = ticks * s.control_dt_s - s.physics_dt_s
    return int(WaypointSchedule(v.waypoints, v.dwell_s).indices(np.array([last_step_start_s]))[0]) + 1


def schedule_cuts(s: Scenario) -> list[tuple[str, int, int]]:
    """(vehicle, waypoints scheduled within the flight, waypoints) of every vehicle whose
    schedule the flight cuts short.
    """
    return [(v.name, k, len(v.waypoints)) for v in s.vehicles if (k := scheduled_waypoints(v, s)) < len(v.waypoints)]


def _scheduled(s: Scenario) -> dict[str, int]:
    return {v.name: scheduled_waypoints(v, s) for v in s.vehicles}


def run_success(m: dict[str, Any], s: Scenario) -> bool:
    """:func:`mjquad.flight.metrics.success` of the run, scored on the waypoints its flight scheduled;
    a vehicle of the scenario missing from the metrics fails it.
    """
    if any(v.name not in (m.get("vehicles") or {}) for v in s.vehicles):
        return False
    return success(m, _scheduled(s))[0]


def miss_reason(m: dict[str, Any], s: Scenario) -> str:
    """Why a run did not succeed (per vehicle: missed waypoints, tracking error, collisions)."""
    return success(m, _scheduled(s))[1]


# =========================================================================== one row per run


def _num(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def is_timing(key: str) -> bool:
    """A wall-clock number (left to the timing table; it differs between two identical runs)."""
    return "time" in key


def _solver_values(prefix: str, block: Any, out: dict[str, float]) -> None:
    """A ``solver`` block's counters as ``<prefix>.<key>`` (one level of nested counters, e.g.
    ``<prefix>.qp_status_counts.solved``); settings and wall-clock numbers left out.
    """
    if not isinstance(block, dict):
        return
    for k, v in block.items():
        if is_timing(k) or k in SOLVER_PARAMETERS:
            continue
        if _num(v):
            out[f"{prefix}.{k}"] = float(v)
        elif isinstance(v, dict):
            for kk, vv in v.items():
                if _num(vv) and not is_timing(kk):
                    out[f"{prefix}.{k}.{kk}"] = float(vv)


def run_values(m: dict[str, Any]) -> dict[str, float]:
    """The deterministic numeric metrics of one run's metrics.json, flattened.

    Per vehicle (prefixed ``<vehicle>.`` when the scenario has several): every number of
    :mod:`mjquad.flight.metrics`; ``formation.*``; ``solver.*`` counters (the run's block: summed over
    vehicles; one level of nested counters such as ``solver.qp_status_counts.solved``); with
    several vehicles, each vehicle's own counters too (``<vehicle>.solver.*``); ``sim_time_s``.
    Wall-clock numbers (anything named ``*time*`` in a solver block, ``wall_time_s``,
    ``realtime_factor``) are left to the timing table.
    """
    out: dict[str, float] = {}
    if _num(m.get("sim_time_s")):
        out["sim_time_s"] = float(m["sim_time_s"])
    veh = m.get("vehicles") or {}
    multi = len(veh) > 1
    for vname, vm in veh.items():
        for k, v in vm.items():
            if k not in ("controller", "solver") and _num(v):
                out[f"{vname}.{k}" if multi else k] = float(v)
    for k, v in (m.get("formation") or {}).items():
        if k in FORMATION_PARAMETERS:
            continue
        if _num(v):
            out[f"formation.{k}"] = float(v)
        elif k == "followers" and isinstance(v, dict):
            for f, fv in v.items():
                for kk, vv in fv.items():
                    if _num(vv):
                        out[f"formation.{f}.{kk}"] = float(vv)
    _solver_values("solver", m.get("solver"), out)
    if multi:
        for vname, vm in veh.items():
            _solver_values(f"{vname}.solver", vm.get("solver"), out)
    return out


@dataclasses.dataclass(frozen=True)
class Row:
    """One run of a campaign, as the tables see it.

    Attributes:
        scenario: the scenario's name (the run directory's).
        label: the scenario column (the scenario it was made from).
        vehicle: the vehicle column.
        controller: the controller's label.
        seed: the run's seed.
        state: whether the run directory holds a result.
        status: the run's exit status label when it is finished, else the state's word.
        message: the run's message (why it stopped), or why it is not finished.
        success: :func:`run_success`.
        values: :func:`run_values` of a completed run (empty otherwise).
        metrics: the run's metrics.json (a stand-in with ``exit_status`` when there is none).
    """

    scenario: str
    label: str
    vehicle: str
    controller: str
    seed: int
    state: RunState
    status: str
    message: str
    success: bool
    values: dict[str, float]
    metrics: dict[str, Any]

    def run_dir(self, root: Path) -> Path:
        return run_dir(root, self.scenario, self.controller, seed=self.seed)


def collect(root: Path, spec: CampaignSpec) -> list[Row]:
    """One row per run of the spec (in spec order): status, success, values. A run that is not
    finished (:func:`~mjquad.campaign.rundir.run_state`) is no result: its status says
    ``io_error``, ``missing``, ``unfinished`` or ``unreadable``, its message why.
    """
    rows = []
    for s in spec.scenarios:
        label, vehicle = spec.origin(s)
        for seed in spec.seeds:
            for c in spec.labels:
                state, why = run_state(run_dir(root, s.name, c, seed=seed))
                m = read_metrics(run_dir(root, s.name, c, seed=seed)) if state is RunState.FINISHED else None
                if m is None:
                    state = RunState.UNREADABLE if state is RunState.FINISHED else state
                    m = {"exit_status": state.value, "message": why}
                status = str(m.get("exit_status"))
                rows.append(Row(s.name, label, vehicle, c, seed, state, status, str(m.get("message") or ""),
                                run_success(m, s), run_values(m) if status == ExitStatus.COMPLETED.label else {}, m))
    return rows


# =========================================================================== statistics over seeds


@dataclasses.dataclass(frozen=True)
class Stat:
    """A metric of one cell over its seeds: ``n`` completed runs of ``total``; ``std`` is None
    for a single run; ``identical``: every seed of the cell gave the same run; ``ci_low``,
    ``ci_high``: the mean's 95 % Student-t interval (None for a single run; zero width when the
    values are equal).
    """

    n: int
    total: int
    mean: float
    std: float | None
    min: float
    max: float
    identical: bool = False
    ci_low: float | None = None
    ci_high: float | None = None


@dataclasses.dataclass(frozen=True)
class Cell:
    """One (scenario, controller) of a campaign, over its seeds."""

    scenario: Scenario
    label: str
    vehicle: str
    controller: str
    runs: int
    succeeded: int
    identical: bool

    def success_interval(self) -> Interval:
        """The success rate over all seeds with its 95 % Wilson score interval."""
        return wilson_interval(self.succeeded, self.runs)


@dataclasses.dataclass(frozen=True)
class Aggregate:
    """Every cell (scenario-major, controllers in spec order), the metric names of each
    scenario in a stable order, the statistics ``stats[(scenario, controller, metric)]``, and
    ``paired[(scenario, controller, metric)]``: the paired difference (controller − ``baseline``)
    over the seeds both completed, for every controller but the baseline.
    """

    cells: tuple[Cell, ...]
    metrics: dict[str, tuple[str, ...]]
    stats: dict[tuple[str, str, str], Stat]
    baseline: str = ""
    paired: dict[tuple[str, str, str], Paired] = dataclasses.field(default_factory=dict)

    def cell(self, scenario: str, controller: str) -> Cell:
        return next(c for c in self.cells if c.scenario.name == scenario and c.controller == controller)


def metric_order(names: Sequence[str]) -> list[str]:
    """Metric names in a stable order: per-vehicle metrics first (as metrics.json lists them),
    then formation, the run's solver counters, each vehicle's solver counters, and the rest.
    """
    index = {k: i for i, k in enumerate(dict.fromkeys(names))}
    group = {"formation": 1, "solver": 2, "sim_time_s": 4}

    def key(k: str) -> tuple[int, int]:
        parts = k.split(".")
        return (3 if len(parts) > 2 and parts[1] == "solver" else group.get(parts[0], 0)), index[k]

    return sorted(index, key=key)


def aggregate(rows: Sequence[Row], spec: CampaignSpec) -> Aggregate:
    """Statistics of every metric per (scenario, controller) over the completed seeds, grouped
    with numpy (one pass over all values: counts, sums and extremes per group).
    """
    cells_keys = [(s.name, c) for s in spec.scenarios for c in spec.labels]
    cell_index = {k: i for i, k in enumerate(cells_keys)}
    names = list(dict.fromkeys(k for r in rows for k in r.values))
    name_index = {k: i for i, k in enumerate(names)}
    K = max(1, len(names))
    row_cell = np.array([cell_index[(r.scenario, r.controller)] for r in rows], dtype=np.intp)
    C = len(cells_keys)
    runs = np.bincount(row_cell, minlength=C)
    succeeded = np.bincount(row_cell, weights=[r.success for r in rows], minlength=C).astype(int)
    completed = np.bincount(row_cell, weights=[bool(r.values) for r in rows], minlength=C).astype(int)
    # long form: one (group, value) per metric of every completed run; group = cell * K + metric
    group = np.array([cell_index[(r.scenario, r.controller)] * K + name_index[k] for r in rows for k in r.values], dtype=np.intp)
    value = np.array([v for r in rows for v in r.values.values()], dtype=float)
    stats: dict[tuple[str, str, str], Stat] = {}
    spread = np.zeros(C, dtype=bool)  # a cell some metric of which differs between seeds
    if value.size:
        keys, inv = np.unique(group, return_inverse=True)
        n = np.bincount(inv)
        mean = np.bincount(inv, weights=value) / n
        dev = value - mean[inv]
        ss = np.bincount(inv, weights=dev * dev)
        std = np.sqrt(ss / np.maximum(n - 1, 1))
        order = np.argsort(inv, kind="stable")
        starts = np.concatenate(([0], np.cumsum(n)[:-1]))
        lo = np.minimum.reduceat(value[order], starts)
        hi = np.maximum.reduceat(value[order], starts)
        # a group of equal values: its mean is that value and its spread none, exactly (sum / n
        # may miss the value by an ulp, (0.1 + 0.1 + 0.1) / 3 = 0.10000000000000002, and leave a
        # standard deviation of 1e-17 in the tables)
        same = lo == hi
        mean = np.where(same, lo, mean)
        std = np.where(same, 0.0, std)
        # the mean's 95 % t-interval, x̄ ± t_{0.975, n−1}·s/√n (mjquad.campaign.stats); none for n = 1
        half = np.where(n > 1, t_quantile(np.maximum(n - 1, 1)) * std / np.sqrt(n), np.nan)
        gcell = keys // K
        differs = (lo != hi) | (n != completed[gcell])
        spread = np.bincount(gcell, weights=differs, minlength=C) > 0
    statuses: dict[int, set[str]] = {}
    for i, r in zip(row_cell, rows):
        statuses.setdefault(int(i), set()).add(r.status)
    # identical: several seeds, every one completed with the same status and every metric bit-equal
    identical = [runs[i] > 1 and completed[i] == runs[i] and len(statuses.get(i, ())) == 1 and not spread[i] for i in range(C)]
    if value.size:
        for g, cnt, mu, sd, a, b, h in zip(keys, n, mean, std, lo, hi, half):
            ci, k = divmod(int(g), K)
            sc, c = cells_keys[ci]
            many = cnt > 1
            stats[(sc, c, names[k])] = Stat(int(cnt), int(runs[ci]), float(mu), float(sd) if many else None,
                                            float(a), float(b), bool(identical[ci]),
                                            float(mu - h) if many else None, float(mu + h) if many else None)
    cells = []
    for s in spec.scenarios:
        label, vehicle = spec.origin(s)
        for c in spec.labels:
            i = cell_index[(s.name, c)]
            cells.append(Cell(s, label, vehicle, c, int(runs[i]), int(succeeded[i]), bool(identical[i])))
    metrics = {s.name: tuple(metric_order([k for r in rows if r.scenario == s.name for k in r.values])) for s in spec.scenarios}
    return Aggregate(tuple(cells), metrics, stats, spec.baseline, paired_differences(rows, spec.baseline))


def paired_differences(rows: Sequence[Row], baseline: str) -> dict[tuple[str, str, str], Paired]:
    """(scenario, controller, metric) → the paired difference of the metric, controller −
    ``baseline``, over the seeds of the scenario whose runs both completed
    (:func:`mjquad.campaign.stats.paired_difference`); every controller but the baseline.
    """
    per: dict[tuple[str, str, str], dict[int, float]] = {}
    for r in rows:
        for k, v in r.values.items():
            per.setdefault((r.scenario, r.controller, k), {})[r.seed] = v
    out = {}
    for (sc, c, k), x in per.items():
        base = per.get((sc, baseline, k))
        if c == baseline or base is None:
            continue
        p = paired_difference(x, base)
        if p is not None:
            out[(sc, c, k)] = p
    return out


def seeds_matter(s: Scenario) -> bool:
    """The scenario draws random numbers from the seed (gusts or sensor noise)."""
    return s.disturbances.gust_std_mps > 0.0 or s.disturbances.noise_on


# =========================================================================== headline metrics
# What the report leads with, per run, from its values (:func:`run_values`): the tracking error
# and the clearance of the worst vehicle, so that one number stands for a multi-vehicle flight.

#: Headline metric → (the per-vehicle metric it is made of, how the vehicles are combined).
HEADLINE_METRICS = {"tracking_error_m": ("rmse_m", max), "clearance_m": ("min_clearance_m", min)}


def headline_values(values: dict[str, float]) -> dict[str, float]:
    """A completed run's headline metrics (:data:`HEADLINE_METRICS`): the largest of its
    vehicles' RMS distances to the reference [m] and the smallest of their clearances to an
    obstacle [m] (absent without obstacles); empty for a run that did not complete.
    """
    out = {}
    for name, (metric, combine) in HEADLINE_METRICS.items():
        # a vehicle's own metric: "rmse_m" (one vehicle) or "<vehicle>.rmse_m", not formation.* or solver.*
        xs = [v for k, v in values.items() if k.rsplit(".", 1)[-1] == metric and k.count(".") <= 1 and not k.startswith("formation.")]
        if xs:
            out[name] = float(combine(xs))
    return out


def headline_stats(rows: Sequence[Row], spec: CampaignSpec, agg: Aggregate) -> dict[tuple[str, str, str], Stat]:
    """Statistics over the seeds of :func:`headline_values`, keyed (scenario, controller,
    headline metric), by the same rule as :func:`aggregate` (completed runs; a cell whose seeds
    gave identical runs marked so).
    """
    derived = [dataclasses.replace(r, values=headline_values(r.values)) for r in rows]
    stats = aggregate(derived, spec).stats
    return {k: dataclasses.replace(st, identical=agg.cell(k[0], k[1]).identical) for k, st in stats.items()}


def headline_paired(rows: Sequence[Row], spec: CampaignSpec) -> dict[tuple[str, str, str], Paired]:
    """The paired differences from the baseline of :func:`headline_values`, keyed (scenario,
    controller, headline metric), by the rule of :func:`paired_differences`.
    """
    return paired_differences([dataclasses.replace(r, values=headline_values(r.values)) for r in rows], spec.baseline)
