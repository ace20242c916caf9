"""The campaign's documents as data, and their renderings to CSV and Markdown (the report's
template renders the same objects to HTML).

A :class:`Table` is columns (each with its title and SI unit) and rows of plain values (text,
numbers, None, a :class:`~mjquad.campaign.aggregate.Stat`, a
:class:`~mjquad.campaign.stats.Paired` difference); a :class:`Document` is a title, paragraphs
and sections of tables. Text in paragraphs is a sequence of fragments: plain text, :class:`Code`
and :class:`Strong`, which each renderer writes in its own syntax. Every number a reader sees
is formatted by :func:`cell_text` (Markdown and HTML alike: :func:`number_text`, four
significant digits) or :func:`csv_text`.

The tables built from a campaign's runs are in :mod:`~mjquad.campaign.tables` (results),
:mod:`~mjquad.campaign.timing_tables` (wall clock) and :mod:`~mjquad.campaign.headline` (what
the report leads with).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from typing import Any, Union

from mjquad.campaign.aggregate import Stat
from mjquad.campaign.stats import SIGNIFICANT_MARK, T_METHOD, WILSON_METHOD, Paired, wilson_interval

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
    "cell_columns",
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


def cell_columns() -> tuple[Column, ...]:
    """The columns that name a cell: scenario, vehicle, controller."""
    return (Column("scenario", "scenario", kind="code"), Column("vehicle", "vehicle", kind="code"),
            Column("controller", "controller", kind="code"))
