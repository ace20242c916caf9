"""The campaign's wall-clock tables (``timing.*``): the controllers' compute time per control
tick, the ticks that overran the control period, the runs' wall time and real-time factor.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from mjquad.campaign.aggregate import Aggregate, Row
from mjquad.campaign.document import OVERRUN_KEY, OVERRUN_MARK, Column, Document, Paragraph, Section, Strong, Table, cell_columns
from mjquad.campaign.spec import CampaignSpec

__all__ = [
    "TIMING_COLUMNS",
    "timing_values",
    "overrun_flags",
    "timing_table",
    "overrun_sentence",
    "timing_document",
    "overrun_runs_table",
]



def _reduce(parts: list[np.ndarray], fn) -> list[float | None]:
    """``fn`` of the finite values of each group, None for a group without any."""
    out = []
    for p in parts:
        p = p[np.isfinite(p)]
        out.append(float(fn(p)) if p.size else None)
    return out


def _field(m: dict[str, Any], *path: str) -> float:
    x: Any = m
    for k in path:
        x = x.get(k) if isinstance(x, dict) else None
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) else math.nan


#: The timing table's columns: (key, title, unit, path in metrics.json, reduction over a cell's
#: runs, kind).
TIMING_COLUMNS = (
    ("solve_time_median_us", "median", "µs", ("solver", "solve_time_median_us"), np.median, "num"),
    ("solve_time_p95_us", "p95", "µs", ("solver", "solve_time_p95_us"), np.median, "num"),
    ("solve_time_max_us", "max", "µs", ("solver", "solve_time_max_us"), np.max, "num"),
    (OVERRUN_KEY, "ticks over the control period", "", ("solver", "solve_time_overrun_ticks"), np.sum, "overrun"),
    ("wall_time_s_mean", "run wall time", "s", ("wall_time_s",), np.mean, "num"),
    ("realtime_factor_mean", "real-time factor", "1", ("realtime_factor",), np.mean, "num"),
)


def timing_values(rows: Sequence[Row], agg: Aggregate) -> dict[str, list[float | None]]:
    """Each :data:`TIMING_COLUMNS` key → its value per cell of ``agg`` (in the cells' order),
    over the cell's runs of any exit status.
    """
    cells = [(c.scenario.name, c.controller) for c in agg.cells]
    index = {k: i for i, k in enumerate(cells)}
    g = np.array([index[(r.scenario, r.controller)] for r in rows], dtype=np.intp)
    order = np.argsort(g, kind="stable")
    splits = np.cumsum(np.bincount(g, minlength=len(cells)))[:-1]
    out = {}
    for key, _, _, path, fn, _ in TIMING_COLUMNS:
        v = np.array([_field(r.metrics, *path) for r in rows], dtype=float)
        out[key] = _reduce(np.split(v[order], splits), fn)
    return out


def overrun_flags(values: Sequence[float | None]) -> tuple[bool, ...]:
    """Per row, whether it overran (a nonzero count of ticks over the control period)."""
    return tuple(bool(v) for v in values)


def timing_table(rows: Sequence[Row], agg: Aggregate) -> Table:
    """Per scenario × controller over its runs (any exit status): the controllers' compute time
    per control tick (median over the runs of the run medians and of the run p95s, the largest
    run max) [µs], the ticks whose compute took longer than the control period (summed over the
    runs; such rows are flagged), the run's wall time [s] and real-time factor, means.
    """
    vals = timing_values(rows, agg)
    cols = cell_columns() + (Column("runs", "runs", kind="int"),) + tuple(Column(k, t, u, kind=kind)
                                                                            for k, t, u, _, _, kind in TIMING_COLUMNS)
    body = tuple((c.label, c.vehicle, c.controller, c.runs, *(vals[k][i] for k, *_ in TIMING_COLUMNS)) for i, c in enumerate(agg.cells))
    return Table(cols, body, overrun_flags(vals[OVERRUN_KEY]))


def overrun_sentence(spec: CampaignSpec) -> Paragraph:
    """What the overrun mark means (the control periods of the campaign's scenarios named)."""
    periods = ", ".join(f"{1e3 * p:g} ms" for p in dict.fromkeys(s.control_dt_s for s in spec.scenarios))
    return (Strong(OVERRUN_MARK), f" marks a row in which at least one control tick's compute took longer than the control "
            f"period ({periods}): on this machine that controller would not have kept up in real time. The number after "
            "the mark counts such ticks, summed over the row's runs.")


def timing_document(table: Table, call: Paragraph) -> Document:
    """The timing document: the per-cell timing table and a paragraph on this call."""
    intro = (("Controller compute time per control tick [µs]: median over the runs of each run's median and p95, and "
              "the largest run maximum; ticks over the control period: the control ticks whose compute took longer "
              f"than the control period, summed over the runs ({OVERRUN_MARK}: at least one); run wall time [s] and "
              "real-time factor (simulated / wall seconds), means over the runs."),)
    return Document("Campaign timing (wall clock)", intro, (Section(("Per cell",), (), (table,)), Section(("This call",), (call,))))


def overrun_runs_table(rows: Sequence[Row], spec: CampaignSpec) -> Table:
    """The runs in which some control tick's compute took longer than the control period."""
    period = {s.name: s.control_dt_s for s in spec.scenarios}
    cols = cell_columns() + (Column("seed", "seed", kind="int"), Column(OVERRUN_KEY, "ticks over the control period", kind="overrun"),
                              Column("ticks", "control ticks", kind="int"), Column("solve_time_max_us", "longest compute", "µs", kind="num"),
                              Column("control_dt_ms", "control period", "ms", kind="num"))
    body = []
    for r in rows:
        n = _field(r.metrics, "solver", "solve_time_overrun_ticks")
        if n > 0:
            ticks = _field(r.metrics, "sim_time_s") / period[r.scenario]
            body.append((r.label, r.vehicle, r.controller, r.seed, n, round(ticks) if math.isfinite(ticks) else None,
                         _field(r.metrics, "solver", "solve_time_max_us"), 1e3 * period[r.scenario]))
    return Table(cols, tuple(body), (True,) * len(body))
