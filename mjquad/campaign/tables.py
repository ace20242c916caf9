"""The campaign's tables, built once as data and rendered to CSV, Markdown and (through the
report's template) HTML.

A :class:`Table` is columns (each with its title and SI unit) and rows of plain values (text,
numbers, None, or a :class:`~mjquad.campaign.aggregate.Stat`); a :class:`Document` is a title,
paragraphs and sections of tables. Text in paragraphs is a sequence of fragments: plain text,
:class:`Code` and :class:`Strong`, which each renderer writes in its own syntax. Every number
a reader sees is formatted by :func:`cell_text` (Markdown and HTML alike: :func:`number_text`,
four significant digits) or :func:`csv_text`.

``table.*`` and ``runs.csv`` hold no wall-clock number (the same campaign twice gives
byte-identical files); everything timed is in ``timing.*``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from pathlib import Path
from typing import Any, Sequence, Union

import numpy as np

from mjquad.campaign.aggregate import (
    SUCCESS_RATE,
    Aggregate,
    Row,
    Stat,
    headline_paired,
    headline_stats,
    metric_unit,
    miss_reason,
    schedule_cuts,
    seeds_matter,
)
from mjquad.campaign.spec import CampaignSpec
from mjquad.campaign.stats import NO_INTERVAL, SIGNIFICANT_MARK, T_METHOD, WILSON_METHOD, Paired, wilson_interval
from mjquad.scenario import Scenario
from mjquad.scenario.disturbances import Disturbances

__all__ = [
    "CSV_DIGITS",
    "MEAN_DIGITS",
    "STD_DIGITS",
    "OVERRUN_MARK",
    "OVERRUN_KEY",
    "Code",
    "Strong",
    "Inline",
    "Paragraph",
    "Column",
    "Table",
    "Section",
    "Document",
    "READABLE_MAX",
    "READABLE_MIN",
    "number_text",
    "stat_text",
    "paired_text",
    "rate_text",
    "STATISTICS_SENTENCE",
    "cell_text",
    "csv_text",
    "to_csv",
    "inline_md",
    "table_md",
    "to_markdown",
    "results_table",
    "runs_table",
    "results_document",
    "TIMING_COLUMNS",
    "timing_values",
    "timing_table",
    "overrun_sentence",
    "timing_document",
    "headline_table",
    "overrun_runs_table",
    "headline_document",
]

#: Significant digits of a number in a CSV file (enough to tell two runs apart).
CSV_DIGITS = 10
#: Significant digits of a mean in the readable tables, and of a standard deviation.
MEAN_DIGITS, STD_DIGITS = 4, 2
#: The mark of a row in which some control tick's compute took longer than the control period,
#: and the timing column that counts such ticks.
OVERRUN_MARK = "⚠"
OVERRUN_KEY = "overrun_ticks"


@dataclasses.dataclass(frozen=True)
class Code:
    """Inline code (a name the user types: scenario, controller, key)."""

    text: str


@dataclasses.dataclass(frozen=True)
class Strong:
    """Emphasised text."""

    text: str


Inline = Union[str, Code, Strong]
Paragraph = tuple[Inline, ...]


@dataclasses.dataclass(frozen=True)
class Column:
    """A column: ``key`` heads it in CSV, ``title`` (with ``[unit]``) in Markdown and HTML.

    ``kind``: ``text``, ``code`` (names), ``int``, ``num`` (a number), ``stat`` (a
    :class:`Stat`: its mean and 95 % interval), ``paired`` (a
    :class:`~mjquad.campaign.stats.Paired` difference), ``percent`` (a fraction shown in per
    cent), ``rate`` (``(k, n)``: the success rate in per cent with its Wilson interval),
    ``fraction`` (``k/n``) or ``overrun`` (a count of ticks over the control period:
    :data:`OVERRUN_MARK` before it when it is not zero).
    """

    key: str
    title: str
    unit: str = ""
    kind: str = "text"

    @property
    def heading(self) -> str:
        return f"{self.title} [{self.unit}]" if self.unit and self.unit != "1" else self.title

    @property
    def numeric(self) -> bool:
        return self.kind in ("int", "num", "stat", "paired", "percent", "rate", "fraction", "overrun")


@dataclasses.dataclass(frozen=True)
class Table:
    """A table: its columns and its rows (one value per column, in the columns' order)."""

    columns: tuple[Column, ...]
    rows: tuple[tuple[Any, ...], ...]
    #: Rows to flag (the report marks them with the ``overrun`` style), one per row, or empty.
    flagged: tuple[bool, ...] = ()

    def is_flagged(self, i: int) -> bool:
        return bool(self.flagged) and self.flagged[i]


@dataclasses.dataclass(frozen=True)
class Section:
    """A section of a document: a title, paragraphs, then tables."""

    title: Paragraph
    paragraphs: tuple[Paragraph, ...] = ()
    tables: tuple[Table, ...] = ()


@dataclasses.dataclass(frozen=True)
class Document:
    """A document (a table file): a title, introductory paragraphs and sections."""

    title: str
    paragraphs: tuple[Paragraph, ...]
    sections: tuple[Section, ...]


# =========================================================================== formatting


def _g(x: float, digits: int) -> str:
    return format(x, f".{digits}g")


#: Numbers at least this large in magnitude, or nonzero and below READABLE_MIN, are written with
#: an exponent in the readable tables; the others in positional notation.
READABLE_MAX, READABLE_MIN = 1e6, 1e-3


def number_text(x: float, digits: int = MEAN_DIGITS) -> str:
    """A number as the readable tables write it: ``digits`` significant digits, in positional
    notation from READABLE_MIN up to READABLE_MAX (70060, not 7.006e+04; 0.003654), else with an
    exponent; no trailing zeros.
    """
    if not math.isfinite(x) or x == 0 or not READABLE_MIN <= abs(x) < READABLE_MAX:
        return _g(x, digits)
    decimals = digits - 1 - math.floor(math.log10(abs(float(_g(x, digits)))))
    text = f"{round(x, decimals):.{max(decimals, 0)}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


#: What the readable tables' numbers are (the intro of table.md and of the report's headline).
STATISTICS_SENTENCE = (
    f"Metrics: the mean over the seeds of the completed runs, and in brackets its {T_METHOD} "
    "(x̄ ± t·s/√n; the sample standard deviation s is in table.csv), the number of completed runs "
    "after it when some did not complete; one run has no interval and shows its value alone, and seeds that gave "
    "identical runs show one value, an interval of zero width. Success rates: per cent of all seeds, with the "
    f"{WILSON_METHOD} interval. A column “C − B” is the paired difference of controller C from the baseline B on "
    f"identical seeds (the seeds both completed): the mean of the per-seed differences with its {T_METHOD}; "
    f"{SIGNIFICANT_MARK} marks an interval that excludes zero (a paired t-test at the 5 % level)."
)


def stat_text(s: Stat) -> str:
    """``mean [ci_low, ci_high]`` (the 95 % t-interval; the value alone for one run or when the
    seeds gave identical runs), `` (n)`` after it when fewer runs completed than the cell has.
    """
    shown = s.ci_low is not None and s.ci_high is not None and not s.identical and s.ci_low != s.ci_high
    text = number_text(s.mean) + (f" [{number_text(s.ci_low)}, {number_text(s.ci_high)}]" if shown else "")
    return text + (f" ({s.n})" if s.n < s.total else "")


def _signed(x: float) -> str:
    return ("+" if x > 0 else "−" if x < 0 else "") + number_text(abs(x))


def paired_text(p: Paired) -> str:
    """``+0.0123 [0.0050, 0.0196] *``: the mean paired difference, its 95 % t-interval, and
    :data:`SIGNIFICANT_MARK` when the interval excludes zero; ``(n = 1)`` without an interval, the
    value alone for a zero-width one (every seed the same difference).
    """
    iv = p.interval
    if iv.low is None or iv.high is None:
        return f"{_signed(iv.estimate)} (n = 1)"
    body = _signed(iv.estimate) if iv.zero_width else f"{_signed(iv.estimate)} [{_signed(iv.low)}, {_signed(iv.high)}]"
    return body + (f" {SIGNIFICANT_MARK}" if p.excludes_zero else "")


def rate_text(k: int, n: int) -> str:
    """A success rate k/n in per cent with its Wilson interval: ``80 [38, 96]``."""
    iv = wilson_interval(k, n)
    return f"{100.0 * iv.estimate:.0f} [{100.0 * iv.low:.0f}, {100.0 * iv.high:.0f}]"


def cell_text(value: Any, column: Column) -> Inline:
    """A cell as a reader sees it (Markdown and HTML)."""
    if value is None:
        return "—"
    if isinstance(value, Stat):
        return stat_text(value)
    if isinstance(value, Paired):
        return paired_text(value)
    if column.kind == "rate":
        return rate_text(*value)
    if column.kind == "code":
        return Code(str(value))
    if column.kind == "percent":
        return f"{100.0 * value:.0f}"
    if column.kind == "fraction":
        return f"{value[0]}/{value[1]}"
    if column.kind == "overrun":
        return f"{OVERRUN_MARK} {value:.0f}" if value else "0"
    if isinstance(value, float):
        return number_text(value)
    return str(value)


def csv_text(value: Any) -> str:
    """A cell as written to CSV (empty for None, 0/1 for a bool, CSV_DIGITS significant digits)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, float):
        return _g(value, CSV_DIGITS)
    return str(value)


def to_csv(table: Table) -> str:
    """The table as CSV text (a header of column keys, then one line per row)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([c.key for c in table.columns])
    for row in table.rows:
        w.writerow([csv_text(v) for v in row])
    return buf.getvalue()


def inline_md(p: Inline | Paragraph) -> str:
    """A fragment or paragraph as Markdown (``|`` escaped, line breaks as spaces)."""
    if isinstance(p, Code):
        return f"`{p.text}`"
    if isinstance(p, Strong):
        return f"**{p.text}**"
    if isinstance(p, str):
        return p.replace("|", "\\|").replace("\n", " ")
    return "".join(inline_md(x) for x in p)


def table_md(t: Table) -> list[str]:
    """The table as Markdown lines (numeric columns right-aligned)."""
    lines = ["| " + " | ".join(inline_md(c.heading) for c in t.columns) + " |",
             "|" + "".join("---:|" if c.numeric else "---|" for c in t.columns)]
    for row in t.rows:
        lines.append("| " + " | ".join(inline_md(cell_text(v, c)) for v, c in zip(row, t.columns)) + " |")
    return lines


def to_markdown(doc: Document) -> str:
    """The document as Markdown text."""
    out = [f"# {doc.title}"]
    for p in doc.paragraphs:
        out += ["", inline_md(p)]
    for s in doc.sections:
        out += ["", f"## {inline_md(s.title)}"]
        for p in s.paragraphs:
            out += ["", inline_md(p)]
        for t in s.tables:
            out += [""] + table_md(t)
    return "\n".join(out) + "\n"


def _names(xs: Sequence[str]) -> Paragraph:
    out: list[Inline] = []
    for i, x in enumerate(xs):
        out += ([", "] if i else []) + [Code(x)]
    return tuple(out)


# =========================================================================== the results tables


def _cell_columns() -> tuple[Column, ...]:
    return (Column("scenario", "scenario", kind="code"), Column("vehicle", "vehicle", kind="code"),
            Column("controller", "controller", kind="code"))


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
    cols = _cell_columns() + (Column("metric", "metric"), Column("unit", "unit"), Column("n", "n", kind="int"),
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
    cols = _cell_columns() + (Column("seed", "seed", kind="int"), Column("exit_status", "exit status"),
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


def _rate_column() -> Column:
    return Column("rate", "success rate, 95 % Wilson CI", "%", kind="rate")


def _paired_columns(agg: Aggregate, cells) -> tuple[Column, ...]:
    return tuple(Column(f"{c.controller}-{agg.baseline}", f"{c.controller} − {agg.baseline}", kind="paired")
                 for c in cells if c.controller != agg.baseline)


def results_document(spec: CampaignSpec, agg: Aggregate, rows: Sequence[Row], *, physics: Paragraph) -> Document:
    """table.md (and the results part of the report)."""
    success = Table(
        _cell_columns() + (Column("succeeded", "succeeded", kind="fraction"), _rate_column()),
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
    failed = Table(_cell_columns() + (Column("seed", "seed", kind="int"), Column("exit_status", "exit status"),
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
         "trajectory: tracked within tolerance after the settling time), no collision.", ),
        (STATISTICS_SENTENCE,),
        physics,
    ]
    return Document("Campaign results", tuple(intro), tuple(sections))


# =========================================================================== timing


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


def _overrun_flags(values: Sequence[float | None]) -> tuple[bool, ...]:
    return tuple(bool(v) for v in values)


def timing_table(rows: Sequence[Row], agg: Aggregate) -> Table:
    """Per scenario × controller over its runs (any exit status): the controllers' compute time
    per control tick (median over the runs of the run medians and of the run p95s, the largest
    run max) [µs], the ticks whose compute took longer than the control period (summed over the
    runs; such rows are flagged), the run's wall time [s] and real-time factor, means.
    """
    vals = timing_values(rows, agg)
    cols = _cell_columns() + (Column("runs", "runs", kind="int"),) + tuple(Column(k, t, u, kind=kind)
                                                                            for k, t, u, _, _, kind in TIMING_COLUMNS)
    body = tuple((c.label, c.vehicle, c.controller, c.runs, *(vals[k][i] for k, *_ in TIMING_COLUMNS)) for i, c in enumerate(agg.cells))
    return Table(cols, body, _overrun_flags(vals[OVERRUN_KEY]))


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


# =========================================================================== the headline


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
    cols = (_cell_columns() + (Column("succeeded", "succeeded", kind="fraction"), _rate_column())
            + tuple(Column(k, t, "m", kind="stat") for k, t in metrics)
            + (Column("tracking_error_m-baseline", f"tracking error − {agg.baseline}", "m", kind="paired"),)
            + tuple(Column(k, t, "µs", kind="num") for k, t in timing)
            + (Column(OVERRUN_KEY, "ticks over the control period", kind="overrun"),))
    body = tuple((c.label, c.vehicle, c.controller, (c.succeeded, c.runs), (c.succeeded, c.runs),
                  *(hs.get((c.scenario.name, c.controller, k)) for k, _ in metrics), hp.get((c.scenario.name, c.controller, "tracking_error_m")),
                  *(tv[k][i] for k, _ in timing), tv[OVERRUN_KEY][i])
                 for i, c in enumerate(agg.cells))
    return Table(cols, body, _overrun_flags(tv[OVERRUN_KEY]))


def overrun_runs_table(rows: Sequence[Row], spec: CampaignSpec) -> Table:
    """The runs in which some control tick's compute took longer than the control period."""
    period = {s.name: s.control_dt_s for s in spec.scenarios}
    cols = _cell_columns() + (Column("seed", "seed", kind="int"), Column(OVERRUN_KEY, "ticks over the control period", kind="overrun"),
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


def headline_document(spec: CampaignSpec, agg: Aggregate, rows: Sequence[Row]) -> Document:
    """What the report leads with: :func:`headline_table`, what its columns mean, what the
    overrun mark means, and the runs that overran the control period.
    """
    table = headline_table(spec, agg, rows)
    over = overrun_runs_table(rows, spec)
    obstacles = any(s.obstacles for s in spec.scenarios)
    intro: list[Paragraph] = [
        ("Success: exit status ", Code("completed"), ", every waypoint whose turn began within the flight reached (a "
         "trajectory: tracked within tolerance), no collision; over all seeds. Tracking error: the RMS distance to the "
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
