"""What the campaign's report leads with (:func:`headline_document`): one row per scenario,
vehicle and controller with the success rate, the tracking error (and clearance), its paired
difference from the baseline and the compute time per tick, and the runs that overran the
control period.
"""

from __future__ import annotations

from typing import Sequence

from mjquad.campaign.aggregate import Aggregate, Row, headline_paired, headline_stats
from mjquad.campaign.document import OVERRUN_KEY, STATISTICS_SENTENCE, Code, Column, Document, Paragraph, Section, Table, cell_columns
from mjquad.campaign.spec import CampaignSpec
from mjquad.campaign.tables import rate_column
from mjquad.campaign.timing_tables import overrun_flags, overrun_runs_table, overrun_sentence, timing_values

__all__ = [
    "headline_table",
    "headline_document",
]

def headline_table(spec: CampaignSpec, agg: Aggregate, rows: Sequence[Row]) -> Table:
    """One row per scenario × vehicle × controller: success (with its Wilson interval), tracking
    error [m] (mean and t-interval), clearance [m] (a column only when some scenario has
    obstacles), the tracking error's paired difference from the baseline, compute time per tick
    [µs] (median, p95, max) and the ticks over the control period; rows with such ticks flagged.
    """
    hs = headline_stats(rows, spec, agg)
    tv = timing_values(rows, agg)
    obstacles = any(s.obstacles for s in spec.scenarios)
    metrics = (("tracking_error_m", "tracking error (RMS)"),) + ((("clearance_m", "clearance (min)"),) if obstacles else ())
    timing = (("solve_time_median_us", "compute per tick: median"), ("solve_time_p95_us", "p95"), ("solve_time_max_us", "max"))
    hp = headline_paired(rows, spec)
    cols = (cell_columns() + (Column("succeeded", "succeeded", kind="fraction"), rate_column())
            + tuple(Column(k, t, "m", kind="stat") for k, t in metrics)
            + (Column("tracking_error_m-baseline", f"tracking error − {agg.baseline}", "m", kind="paired"),)
            + tuple(Column(k, t, "µs", kind="num") for k, t in timing)
            + (Column(OVERRUN_KEY, "ticks over the control period", kind="overrun"),))
    body = tuple((c.label, c.vehicle, c.controller, (c.succeeded, c.runs), (c.succeeded, c.runs),
                  *(hs.get((c.scenario.name, c.controller, k)) for k, _ in metrics), hp.get((c.scenario.name, c.controller, "tracking_error_m")),
                  *(tv[k][i] for k, _ in timing), tv[OVERRUN_KEY][i])
                 for i, c in enumerate(agg.cells))
    return Table(cols, body, overrun_flags(tv[OVERRUN_KEY]))


def headline_document(spec: CampaignSpec, agg: Aggregate, rows: Sequence[Row]) -> Document:
    """What the report leads with: :func:`headline_table`, what its columns mean, what the
    overrun mark means, and the runs that overran the control period.
    """
    table = headline_table(spec, agg, rows)
    over = overrun_runs_table(rows, spec)
    obstacles = any(s.obstacles for s in spec.scenarios)
    intro: list[Paragraph] = [
        ("Success: exit status ", Code("completed"), ", every waypoint whose turn began within the flight reached (a "
         "trajectory: tracked within tolerance" +
         ("; a course of gates: every gate passed in order and the goal reached" if any(s.gates for s in spec.scenarios) else "") +
         "), no collision; over all seeds. Tracking error: the RMS distance to the "
         "reference over the flight [m], the worst vehicle's where there are several" +
         ("; clearance: the smallest distance between a vehicle's hull and an obstacle's surface [m] (— without obstacles)"
          if obstacles else "") +
         f". Baseline of the paired differences: {agg.baseline}. " + STATISTICS_SENTENCE,),
        ("Compute per tick [µs]: the controllers' wall time per control tick on the machine that ran the campaign; "
         "median over the runs of each run's median and p95, and the largest run maximum.",),
        overrun_sentence(spec),
    ]
    sections = [Section(("Per scenario and controller",), (), (table,))]
    if over.rows:
        sections.append(Section(("Runs over the control period",), (), (over,)))
    return Document("Results at a glance", tuple(intro), tuple(sections))
