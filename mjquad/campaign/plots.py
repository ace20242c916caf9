"""Overlay plots of a campaign: per scenario, every controller's xy path on one figure and the
distance to the reference over time (one panel per vehicle); the chosen seed bold, the others
faint. A campaign that sweeps a scenario parameter also gets ``error_vs_speed.png``
(:func:`write_sweep_plot`): the tracking error against the parameter, one line per controller
with its 95 % confidence band, a panel per scenario and vehicle.

Every title is wrapped to the figure's width (:func:`wrap_title`) and laid out with
``constrained_layout``, so no text reaches past the figure's edge (tests/test_campaign_figures.py
checks every text artist's extent).
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Sequence

import numpy as np

from mjquad.campaign.physics import load_arrays
from mjquad.campaign.spec import CampaignSpec, run_dir
from mjquad.files import atomic_path

__all__ = [
    "VEHICLE_STYLES",
    "MAIN_LW",
    "FAINT_LW",
    "MAIN_ERROR_LW",
    "FAINT_ERROR_LW",
    "FAINT_ALPHA",
    "TITLE_CHAR_WIDTH_EM",
    "BAND_ALPHA",
    "LOG_SCALE_RATIO",
    "LOG_FLOOR_FRACTION",
    "SWEEP_PANEL_IN",
    "SWEEP_PLOT",
    "wrap_title",
    "write_overlay_plots",
    "write_sweep_plot",
    "plot_captions",
]

#: Line styles of the vehicles of a scenario, in order.
VEHICLE_STYLES = ("-", "--", ":", "-.")
#: Line widths [pt] of the chosen seed's paths and of the other seeds', the same for the
#: error curves, and the other seeds' opacity.
MAIN_LW, FAINT_LW = 1.5, 0.6
MAIN_ERROR_LW, FAINT_ERROR_LW = 1.3, 0.5
FAINT_ALPHA = 0.35
#: The widest average glyph of the figures' sans-serif font, in em (DejaVu Sans' capitals and
#: digits are about 0.6–0.7 em; lower case about 0.55): a title wrapped at the figure's width over
#: this many em per character fits whatever its letters.
TITLE_CHAR_WIDTH_EM = 0.7
#: The opacity of a confidence band, and the ratio of the largest to the smallest error above
#: which the sweep plot's error axis is logarithmic (errors from millimetres to metres).
BAND_ALPHA = 0.18
LOG_SCALE_RATIO = 20.0
#: On a logarithmic error axis, its floor as a fraction of the smallest positive value drawn: a
#: band whose t-interval reaches below zero (few seeds, a large spread) runs down to it.
LOG_FLOOR_FRACTION = 0.5
#: One panel of the sweep plot (width, height) [in].
SWEEP_PANEL_IN = (3.5, 2.6)
#: The sweep plot's file stem (in plots/).
SWEEP_PLOT = "error_vs_speed"


def wrap_title(text: str, width_in: float, font_pt: float) -> str:
    """``text`` broken into lines (at spaces, then hyphens, a long name anywhere) that fit
    ``width_in`` at ``font_pt`` (:data:`TITLE_CHAR_WIDTH_EM` per character).
    """
    chars = max(8, math.floor(width_in * 72.0 / (TITLE_CHAR_WIDTH_EM * font_pt)))
    return "\n".join(textwrap.wrap(text, chars, break_on_hyphens=True, break_long_words=True)) or text


def _save_fig(fig, path: Path, plt, dpi: int) -> None:
    """Save a figure atomically (temporary name, then rename) and close it (the figure is laid
    out by its own ``constrained_layout``).
    """
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format="png")
    finally:
        plt.close(fig)


def write_overlay_plots(root: Path, spec: CampaignSpec, seed: int) -> dict[str, str]:
    """``plots/<scenario>_xy.png`` and ``plots/<scenario>_error.png`` for every scenario;
    returns what was written, by name.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjquad.figures import style  # local: matplotlib only when the plots are drawn
    from mjquad.figures.data import COLORS, DPI, FIGSIZE_IN  # local: as above
    from mjquad.figures.paths import plot_paths_overlay  # local: as above

    root = Path(root)
    (root / "plots").mkdir(exist_ok=True)
    out: dict[str, str] = {}
    seeds = [seed] + [x for x in spec.seeds if x != seed]
    faint = ", other seeds faint" if len(seeds) > 1 else ""
    for s in spec.scenarios:
        logs: dict[str, list[tuple[int, dict[str, np.ndarray]]]] = {}
        for c in spec.labels:
            for sd in seeds:
                a = load_arrays(run_dir(root, s.name, c, seed=sd) / "log.npz", ("t", "pos", "ref"))
                if a is not None and "pos" in a:
                    logs.setdefault(c, []).append((sd, a))
        names = [v.name for v in s.vehicles]
        # the xy overlay in the figures' style: distinct colour and line style per controller,
        # the first drawn widest so that no path hides another; the reference sampled from a log
        paths = [(c, a["pos"], sd == seed) for c in spec.labels for sd, a in logs.get(c, [])]
        main_logs = [a for c in spec.labels for sd, a in logs.get(c, []) if sd == seed and "ref" in a]
        refs = [main_logs[0]["ref"][:, vi] for vi in range(len(names))] if main_logs else []
        p = plot_paths_overlay(root / "plots" / f"{s.name}_xy.png",
                               wrap_title(f"{s.name}: xy paths (seed {seed}{faint})", style.COLUMN_WIDTH_IN, style.TITLE_PT),
                                     paths, refs=refs, waypoints=[np.array(v.waypoints) for v in s.vehicles],
                                     obstacles=s.obstacles, gates=s.gates)
        out[f"plot {s.name} xy"] = str(p)
        V = len(names)
        with style.figure_style():
            fig, axes = plt.subplots(V, 1, figsize=(FIGSIZE_IN[0], max(FIGSIZE_IN[1], 2.2 * V)), sharex=True, squeeze=False,
                                     layout="constrained")
            _error_axes(fig, axes, s, spec, logs, seed, faint, names, COLORS)
        p = root / "plots" / f"{s.name}_error.png"
        _save_fig(fig, p, plt, DPI)
        out[f"plot {s.name} error"] = str(p)
    return out


def _error_axes(fig, axes, s, spec: CampaignSpec, logs, seed: int, faint: str, names: list[str], colors) -> None:
    """The distance-to-reference panels of one scenario (one per vehicle); the title over them all."""
    from mjquad.figures import style  # local: matplotlib only when the plots are drawn

    V = len(names)
    for vi in range(V):
        ax = axes[vi, 0]
        for ci, c in enumerate(spec.labels):
            col = colors[ci % len(colors)]
            for sd, a in logs.get(c, []):
                if vi >= a["pos"].shape[1]:
                    continue
                main = sd == seed
                e = np.linalg.norm(a["pos"][:, vi] - a["ref"][:, vi], axis=1)
                ax.plot(a["t"], e, color=col, lw=MAIN_ERROR_LW if main else FAINT_ERROR_LW, alpha=1.0 if main else FAINT_ALPHA,
                        label=c if main else None)
        ax.set_ylabel(f"{names[vi]} error [m]" if V > 1 else "error [m]")
        if vi == 0 and ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(wrap_title(f"{s.name}: distance to the reference (seed {seed}{faint})", fig.get_figwidth(), style.TITLE_PT),
                 fontsize=style.TITLE_PT)


def write_sweep_plot(path: Path, sweeps: Sequence, results: Sequence[dict], *, controllers: Sequence[str]) -> Path:
    """``error_vs_speed.png``: per sweep (:class:`~mjquad.campaign.agile.ParameterSweep`) a panel
    (scenarios across, vehicles down), in it one line per controller: the mean tracking error
    against the swept value with its 95 % band (none for one run), a filled marker where every
    seed succeeded and an open one where some failed, and the scenarios' tracking tolerance
    dashed. ``results``: per sweep, controller → its points
    (:func:`~mjquad.campaign.agile.point_results`).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjquad.campaign.agile import AGILE_METRIC, parameter_title  # local: the agile outputs only when drawn
    from mjquad.figures import style  # local: matplotlib only when the plots are drawn

    scen = list(dict.fromkeys(sw.label for sw in sweeps))
    veh = list(dict.fromkeys(sw.vehicle for sw in sweeps))
    with style.figure_style():
        fig, axes = plt.subplots(len(veh), len(scen), figsize=(SWEEP_PANEL_IN[0] * len(scen), SWEEP_PANEL_IN[1] * len(veh)),
                                 squeeze=False, layout="constrained")
        used = np.zeros((len(veh), len(scen)), dtype=bool)
        for sw, res in zip(sweeps, results):
            i, j = veh.index(sw.vehicle), scen.index(sw.label)
            used[i, j] = True
            ax = axes[i, j]
            lines = []
            for ci, c in enumerate(controllers):
                pts = [r for r in res.get(c, []) if r.rms is not None]
                if pts:
                    lines.append((ci, c, pts))
            tols = sorted({p.scenario.reach_tolerance_m for p in sw.points})
            pos = [x for _, _, pts in lines for r in pts for x in (r.rms.estimate, r.rms.low) if x is not None and x > 0] + tols
            log = bool(pos) and max(pos) / min(pos) > LOG_SCALE_RATIO
            floor = LOG_FLOOR_FRACTION * min(pos) if pos else 0.0
            for ci, c, pts in lines:
                x = np.array([r.value for r in pts])
                m = np.array([r.rms.estimate for r in pts])
                col = style.color(ci)
                ax.plot(x, m, color=col, ls=style.linestyle(ci), label=c)
                ok = np.array([r.all_succeeded for r in pts])
                ax.plot(x[ok], m[ok], ls="none", marker=style.marker(ci), color=col)
                ax.plot(x[~ok], m[~ok], ls="none", marker=style.marker(ci), mfc="white", color=col)
                band = [(r.value, r.rms.low, r.rms.high) for r in pts if r.rms.low is not None]
                if band:
                    bx, lo, hi = (np.array(v) for v in zip(*band))
                    if log:  # a t-interval reaching below zero: its band drawn down to the axis' floor
                        lo = np.maximum(lo, floor)
                    ax.fill_between(bx, lo, hi, color=col, alpha=BAND_ALPHA, lw=0)
            for tol in tols:
                ax.axhline(tol, color=style.LIMIT_COLOR, ls="--", lw=0.8, label="tolerance")
            if log:
                ax.set_yscale("log")
                ax.set_ylim(bottom=floor)
            ax.set_xlabel(parameter_title(sw.key))
            ax.set_ylabel(f"{AGILE_METRIC} [m]")
            ax.set_title(wrap_title(f"{sw.label}, {sw.vehicle}", SWEEP_PANEL_IN[0], style.TITLE_PT))
            if ax.get_legend_handles_labels()[0]:
                ax.legend(loc="best")
        for i, j in zip(*np.nonzero(~used)):
            axes[i, j].set_visible(False)
        title = ("tracking error after the settling time: mean over the seeds, 95 % Student-t band; "
                 "filled marker: every seed succeeded")
        fig.suptitle(wrap_title(title, fig.get_figwidth(), style.TITLE_PT), fontsize=style.TITLE_PT)
    path = Path(path)
    _save_fig(fig, path, plt, style.PNG_DPI)
    return path


def plot_captions(spec: CampaignSpec, seed: int | None) -> dict[str, str]:
    """What each of :func:`write_overlay_plots`' figures shows, by file stem (the report's captions)."""
    seeds = f"seed {seed} bold, the other seeds faint" if len(spec.seeds) > 1 else f"seed {spec.seeds[0]}"
    ctrls = ", ".join(spec.labels)
    out = {}
    for s in spec.scenarios:
        label = "{} (vehicle {})".format(*spec.origin(s))
        extra = ", the obstacles" if s.obstacles else ""
        out[f"{s.name}_xy"] = (f"{label}: the xy paths [m] of every controller ({ctrls}; {seeds}), over the reference, "
                               f"the waypoints{extra}; the first controller drawn widest so that no path hides another.")
        per = "one panel per vehicle" if len(s.vehicles) > 1 else "one vehicle"
        out[f"{s.name}_error"] = (f"{label}: distance to the reference ‖p − r‖ [m] against time [s] ({per}), every controller "
                                  f"({ctrls}; {seeds}).")
    out[SWEEP_PLOT] = ("The tracking error after the settling time (tracking_rms_m [m]) against the swept scenario parameter, "
                       f"one line per controller ({ctrls}) with its 95 % Student-t band over the seeds, a panel per scenario "
                       "and vehicle; a filled marker where every seed succeeded, an open one where some failed; dashed: "
                       "the tracking tolerance. On a logarithmic axis a band whose interval reaches below zero is drawn "
                       "down to the axis' floor.")
    return out
