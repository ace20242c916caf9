"""The campaign's results tables (``table.csv``, ``table.md``, ``runs.csv``), built as
:mod:`~mjquad.campaign.document` objects from the runs and their statistics.

``table.*`` and ``runs.csv`` hold no wall-clock number (the same campaign twice gives
byte-identical files); everything timed is in ``timing.*`` (:mod:`~mjquad.campaign.timing_tables`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

from mjquad.campaign.aggregate import (
    SUCCESS_RATE,
    Aggregate,
    Row,
    metric_unit,
    miss_reason,
    schedule_cuts,
    seeds_matter,
)
from mjquad.campaign.document import (
    STATISTICS_SENTENCE,
    Code,
    Column,
    Document,
    Inline,
    Paragraph,
    Section,
    Strong,
    Table,
    cell_columns,
    rate_text,
)
from mjquad.campaign.spec import CampaignSpec
from mjquad.campaign.stats import NO_INTERVAL, T_METHOD, Paired
from mjquad.scenario import Scenario
from mjquad.scenario.disturbances import Disturbances

__all__ = [
    "CI_COLUMNS",
    "results_table",
    "runs_table",
    "rate_column",
    "results_document",
]

def _names(xs: Sequence[str]) -> Paragraph:
    out: list[Inline] = []
    for i, x in enumerate(xs):
        out += ([", "] if i else []) + [Code(x)]
    return tuple(out)

# =========================================================================== the results tables


#: table.csv's interval and paired-difference columns, after ``max``.
CI_COLUMNS = ("ci_low", "ci_high", "ci_method", "baseline", "paired_n", "paired_mean", "paired_ci_low", "paired_ci_high",
              "paired_excludes_zero")


def _paired_cells(p: Paired | None, baseline: str) -> tuple[Any, ...]:
    if p is None:
        return (None,) * 6
    iv = p.interval
    return (baseline, p.n, iv.estimate, iv.low, iv.high, p.excludes_zero)


def results_table(agg: Aggregate) -> Table:
    """table.csv: every metric per scenario × vehicle × controller (long form), the success
    rate first: n, mean, std, min, max, the mean's 95 % interval (``ci_low``, ``ci_high``,
    ``ci_method``: Student t, or Wilson for the success rate; empty bounds for one run) and the
    paired difference from the baseline (``baseline``, ``paired_n`` seeds, ``paired_mean``, its
    t-interval ``paired_ci_low``/``paired_ci_high`` and ``paired_excludes_zero``; empty for the
    baseline itself and for the success rate).
    """
    cols = cell_columns() + (Column("metric", "metric"), Column("unit", "unit"), Column("n", "n", kind="int"),
                              Column("mean", "mean", kind="num"), Column("std", "std", kind="num"),
                              Column("min", "min", kind="num"), Column("max", "max", kind="num"),
                              Column("ci_low", "CI low", kind="num"), Column("ci_high", "CI high", kind="num"),
                              Column("ci_method", "CI method"), Column("baseline", "baseline", kind="code"),
                              Column("paired_n", "paired n", kind="int"), Column("paired_mean", "paired difference", kind="num"),
                              Column("paired_ci_low", "paired CI low", kind="num"), Column("paired_ci_high", "paired CI high", kind="num"),
                              Column("paired_excludes_zero", "paired CI excludes 0", kind="int"))
    rows = []
    for s_name in dict.fromkeys(c.scenario.name for c in agg.cells):
        cells = [c for c in agg.cells if c.scenario.name == s_name]
        for c in cells:
            w = c.success_interval()
            rows.append((c.label, c.vehicle, c.controller, SUCCESS_RATE, metric_unit(SUCCESS_RATE), c.runs,
                         c.succeeded / c.runs, None, None, None, w.low, w.high, w.method) + _paired_cells(None, ""))
        for name in agg.metrics[s_name]:
            for c in cells:
                st = agg.stats.get((s_name, c.controller, name))
                if st is not None:
                    method = T_METHOD if st.ci_low is not None else NO_INTERVAL
                    rows.append((c.label, c.vehicle, c.controller, name, metric_unit(name), st.n, st.mean, st.std, st.min, st.max,
                                 st.ci_low, st.ci_high, method) + _paired_cells(agg.paired.get((s_name, c.controller, name)), agg.baseline))
    return Table(cols, tuple(rows))


def runs_table(rows: Sequence[Row]) -> Table:
    """runs.csv: one row per run."""
    cols = cell_columns() + (Column("seed", "seed", kind="int"), Column("exit_status", "exit status"),
                              Column("success", "success", kind="int"), Column("message", "message"),
                              Column("run_dir", "run directory"))
    return Table(cols, tuple((r.label, r.vehicle, r.controller, r.seed, r.status, r.success, r.message,
                              r.run_dir(Path(".")).as_posix()) for r in rows))


def _disturbances(s: Scenario) -> Paragraph:

    d, ref = s.disturbances.to_dict(), Disturbances().to_dict()
    diff = [f"{k}={json.dumps(v)}" for k, v in d.items() if v != ref[k]]
    return ("Disturbances: ",) + (_names(diff) if diff else ("none",)) + (".",)


def _seeds_text(spec: CampaignSpec) -> str:
    return ", ".join(map(str, spec.seeds))


def _cell_notes(s: Scenario, cells, spec: CampaignSpec) -> list[Paragraph]:
    notes: list[Paragraph] = [_disturbances(s)]
    same = [c.controller for c in cells if c.identical]
    if same:
        why = ("" if seeds_matter(s) else
               " (the scenario has no gusts and no sensor noise, so the seed changes nothing)")
        who: Paragraph = ("every controller",) if len(same) == len(cells) else _names(same)
        notes.append(("The seeds ", _seeds_text(spec), " gave identical runs for ", *who, why,
                      ": one value per metric, its confidence interval of zero width."))
    cuts = schedule_cuts(s)
    if cuts:
        each = ", ".join(f"{v}: {k} of {n}" for v, k, n in cuts)
        notes.append((Strong("Waypoint schedule cut"), f": the flight lasts {s.duration_s:g} s and ends before the "
                      f"waypoint schedule does, so success counts the waypoints whose turn began within it ({each})."))
    return notes


def rate_column() -> Column:
    """The success-rate column (per cent, with its Wilson interval)."""
    return Column("rate", "success rate, 95 % Wilson CI", "%", kind="rate")


def _paired_columns(agg: Aggregate, cells) -> tuple[Column, ...]:
    return tuple(Column(f"{c.controller}-{agg.baseline}", f"{c.controller} − {agg.baseline}", kind="paired")
                 for c in cells if c.controller != agg.baseline)


def results_document(spec: CampaignSpec, agg: Aggregate, rows: Sequence[Row], *, physics: Paragraph) -> Document:
    """table.md (and the results part of the report)."""
    success = Table(
        cell_columns() + (Column("succeeded", "succeeded", kind="fraction"), rate_column()),
        tuple((c.label, c.vehicle, c.controller, (c.succeeded, c.runs), (c.succeeded, c.runs)) for c in agg.cells),
    )
    cut = any(schedule_cuts(s) for s in spec.scenarios)
    sections = [Section(("Success rate",), (("A waypoint schedule is cut short: see the scenario's section.",),) if cut else (),
                        (success,))]
    for s in spec.scenarios:
        cells = [c for c in agg.cells if c.scenario.name == s.name]
        label, vehicle = spec.origin(s)
        others = [c for c in cells if c.controller != agg.baseline]
        cols = ((Column("metric", "metric"), Column("unit", "unit")) + tuple(Column(c.controller, c.controller, kind="stat") for c in cells)
                + _paired_columns(agg, cells))
        body = [("success rate", "%") + tuple(rate_text(c.succeeded, c.runs) for c in cells) + (None,) * len(others)]
        for name in agg.metrics[s.name]:
            body.append((name, metric_unit(name)) + tuple(agg.stats.get((s.name, c.controller, name)) for c in cells)
                        + tuple(agg.paired.get((s.name, c.controller, name)) for c in others))
        title: Paragraph = (Code(label), ", vehicle ", Code(vehicle))
        sections.append(Section(title, tuple(_cell_notes(s, cells, spec)), (Table(cols, tuple(body)),)))
    bad = [r for r in rows if not r.success]
    by_name = {s.name: s for s in spec.scenarios}
    failed = Table(cell_columns() + (Column("seed", "seed", kind="int"), Column("exit_status", "exit status"),
                                      Column("message", "message")),
                   tuple((r.label, r.vehicle, r.controller, r.seed, r.status, r.message or miss_reason(r.metrics, by_name[r.scenario]))
                         for r in bad))
    sections.append(Section(("Runs that did not succeed",), () if bad else (("None.",),), (failed,) if bad else ()))
    intro: list[Paragraph] = [
        ("Controllers: ", *_names(spec.labels), f". Seeds: {_seeds_text(spec)}. Scenarios: ",
         *_names(list(dict.fromkeys(spec.scenario_labels))), ". Vehicles: ",
         *_names(list(dict.fromkeys(spec.origin(s)[1] for s in spec.scenarios))), ". Baseline of the paired differences: ",
         Code(agg.baseline), "."),
        ("Success: exit status ", Code("completed"), ", every waypoint whose turn began within the flight reached (a "
         "trajectory: tracked within tolerance after the settling time" +
         ("; a course of gates: every gate passed in order and the goal reached" if any(s.gates for s in spec.scenarios) else "") +
         "), no collision.", ),
        (STATISTICS_SENTENCE,),
        physics,
    ]
    return Document("Campaign results", tuple(intro), tuple(sections))
