"""One look for every figure mjquad writes (runs, experiments, campaigns).

Figures are sized for a single column of a two-column paper (:data:`COLUMN_WIDTH_IN`, 3.5 in)
with text of at least :data:`FONT_PT` (8 pt) at that size, so they go into a paper unscaled.
The settings live in :data:`RC` and are applied with :func:`figure_style`, a context manager
(``matplotlib.rc_context``): nothing is changed globally, so a user's own matplotlib settings
are untouched by importing or calling mjquad.

Every vehicle and every controller has its own colour **and** its own line style (the figures
stay readable in grey-scale print and for colour-blind readers: the colours are Okabe and Ito's
palette). When several paths are overlaid, the first is drawn widest and each later one
narrower on top (:func:`overlay_width`), so a path that lies under another still shows on both
sides of it.

Files: :func:`save` writes each figure in every requested format (``png``: raster at
:data:`PNG_DPI`; ``pdf``/``svg``: vector), each atomically.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Iterator, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mjquad.errors import ConfigError  # noqa: E402
from mjquad.files import atomic_path  # noqa: E402

__all__ = [
    "COLUMN_WIDTH_IN",
    "PLAN_HEIGHT_IN",
    "SERIES_HEIGHT_IN",
    "PANEL_HEIGHT_IN",
    "FONT_PT",
    "TITLE_PT",
    "PNG_DPI",
    "FORMATS",
    "DEFAULT_FORMATS",
    "PALETTE",
    "LINESTYLES",
    "MARKERS",
    "REFERENCE_COLOR",
    "REFERENCE_STYLE",
    "REFERENCE_WIDTH_PT",
    "PATH_WIDTH_PT",
    "OVERLAY_MAX_WIDTH_PT",
    "OVERLAY_MIN_WIDTH_PT",
    "OBSTACLE_COLOR",
    "GATE_COLOR",
    "ZONE_COLORS",
    "LIMIT_COLOR",
    "SATURATION_COLOR",
    "SATURATION_ALPHA",
    "RC",
    "figure_style",
    "color",
    "linestyle",
    "marker",
    "overlay_width",
    "parse_formats",
    "figure",
    "save",
]

#: Width of one column of a two-column paper [in]; every figure is this wide.
COLUMN_WIDTH_IN = 3.5
#: Heights [in]: a square-ish plan view, a time series, and one panel of a stacked figure.
PLAN_HEIGHT_IN = 3.3
SERIES_HEIGHT_IN = 2.4
PANEL_HEIGHT_IN = 1.25
#: Smallest text size [pt] (tick labels, legends); axis labels and titles are this or larger.
FONT_PT = 8.0
TITLE_PT = 9.0
#: Resolution of the PNG files [dots per inch]: 3.5 in → 1050 px wide, print quality.
PNG_DPI = 300
#: File formats :func:`save` can write, and the default.
FORMATS = ("png", "pdf", "svg")
DEFAULT_FORMATS = ("png",)

#: Okabe–Ito colour-blind-safe palette, in the order vehicles and controllers get them.
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")
#: Line styles, cycled together with the colours (dash patterns in points).
LINESTYLES = ("-", (0, (5, 1.5)), (0, (3, 1, 1, 1)), (0, (1, 1)), (0, (6, 1.5, 1, 1.5, 1, 1.5)))
#: Markers, cycled with the colours (start points, waypoints of a given vehicle).
MARKERS = ("o", "s", "^", "D", "v", "P")
#: The reference (waypoint schedule or moving trajectory): near-black, thin, dotted.
REFERENCE_COLOR = "0.15"
REFERENCE_STYLE = (0, (1.2, 1.2))
REFERENCE_WIDTH_PT = 0.9
#: Flown paths: width of the first (widest) of an overlay [pt] and the step to the next.
PATH_WIDTH_PT = 1.3
OVERLAY_MAX_WIDTH_PT = 2.2
OVERLAY_MIN_WIDTH_PT = 0.8
#: Obstacles, danger zones, limits and shaded saturation intervals.
OBSTACLE_COLOR = "#8C510A"
#: A gate's opening and its number (the frame is drawn as obstacles).
GATE_COLOR = "#1B7837"
ZONE_COLORS = ("#B2182B", "#EF8A62", "#762A83")
LIMIT_COLOR = "0.35"
SATURATION_COLOR = "#F4A582"
SATURATION_ALPHA = 0.45

RC = {
    "font.size": FONT_PT,
    "axes.titlesize": TITLE_PT,
    "axes.labelsize": FONT_PT,
    "xtick.labelsize": FONT_PT,
    "ytick.labelsize": FONT_PT,
    "legend.fontsize": FONT_PT,
    "legend.framealpha": 0.85,
    "legend.handlelength": 2.6,
    "legend.borderaxespad": 0.3,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "axes.linewidth": 0.6,
    "lines.linewidth": PATH_WIDTH_PT,
    "lines.markersize": 4.0,
    "xtick.major.width": 0.6,
    "ytick.major.width": 0.6,
    "figure.dpi": 100,
    "savefig.dpi": PNG_DPI,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.02,
    "pdf.fonttype": 42,  # TrueType in PDF: editable, accepted by publishers
    "svg.fonttype": "none",
    "axes.prop_cycle": matplotlib.cycler(color=list(PALETTE)),
}


@contextlib.contextmanager
def figure_style() -> Iterator[None]:
    """Apply :data:`RC` for the figures made inside the ``with`` block only."""
    with matplotlib.rc_context(RC):
        yield


def color(i: int) -> str:
    """Colour of vehicle (or controller) i."""
    return PALETTE[i % len(PALETTE)]


def linestyle(i: int):
    """Line style of vehicle (or controller) i."""
    return LINESTYLES[i % len(LINESTYLES)]


def marker(i: int) -> str:
    """Marker of vehicle (or controller) i."""
    return MARKERS[i % len(MARKERS)]


def overlay_width(i: int, n: int) -> float:
    """Line width [pt] of path i of n overlaid paths: the first widest, each later one narrower
    (drawn on top), so none hides another.
    """
    if n <= 1:
        return PATH_WIDTH_PT
    return OVERLAY_MAX_WIDTH_PT - (OVERLAY_MAX_WIDTH_PT - OVERLAY_MIN_WIDTH_PT) * i / (n - 1)


def parse_formats(text: str | Sequence[str] | None, field: str = "--figure-format") -> tuple[str, ...]:
    """``"png,pdf"`` (or a sequence) → ("png", "pdf"); unknown formats are a ConfigError."""
    if text is None:
        return DEFAULT_FORMATS
    items = [x.strip().lower() for x in (text.split(",") if isinstance(text, str) else text)]
    items = [x for x in items if x]
    bad = [x for x in items if x not in FORMATS]
    if bad or not items:
        raise ConfigError(field, f"expected a comma-separated list of {', '.join(FORMATS)}, got {text!r}")
    return tuple(dict.fromkeys(items))


def figure(height_in: float = SERIES_HEIGHT_IN, nrows: int = 1, ncols: int = 1, **kw):
    """A figure one column wide (call inside :func:`figure_style`)."""
    return plt.subplots(nrows, ncols, figsize=(COLUMN_WIDTH_IN, height_in), **kw)


def save(fig, path: Path, formats: Sequence[str] = DEFAULT_FORMATS) -> Path:
    """Write ``fig`` as ``path`` with each suffix of ``formats`` (atomically) and close it;
    returns the path of the first format.
    """
    path = Path(path)
    first = None
    try:
        fig.align_ylabels()
        for fmt in formats:
            p = path.with_suffix(f".{fmt}")
            with atomic_path(p) as tmp:
                fig.savefig(tmp, format=fmt, dpi=PNG_DPI)
            first = first or p
    finally:
        plt.close(fig)
    return first
