"""Overlay plots of a campaign: per scenario, every controller's xy path on one figure and the
distance to the reference over time (one panel per vehicle); the chosen seed bold, the others
faint.
"""

from __future__ import annotations

from pathlib import Path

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
    "write_overlay_plots",
    "plot_captions",
]

#: Line styles of the vehicles of a scenario, in order.
VEHICLE_STYLES = ("-", "--", ":", "-.")
#: Line widths [pt] of the chosen seed's paths and of the other seeds', the same for the
#: error curves, and the other seeds' opacity.
MAIN_LW, FAINT_LW = 1.5, 0.6
MAIN_ERROR_LW, FAINT_ERROR_LW = 1.3, 0.5
FAINT_ALPHA = 0.35


def _save_fig(fig, path: Path, plt, dpi: int) -> None:
    """Save a figure atomically (temporary name, then rename) and close it."""
    try:
        fig.tight_layout()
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

    from mjquad.figures.data import COLORS, DPI, FIGSIZE_IN  # local: matplotlib only when the plots are drawn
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
        p = plot_paths_overlay(root / "plots" / f"{s.name}_xy.png", f"{s.name}: xy paths (seed {seed}{faint})",
                                     paths, refs=refs, waypoints=[np.array(v.waypoints) for v in s.vehicles],
                                     obstacles=s.obstacles)
        out[f"plot {s.name} xy"] = str(p)
        V = len(names)
        fig, axes = plt.subplots(V, 1, figsize=(FIGSIZE_IN[0], max(FIGSIZE_IN[1], 2.2 * V)), sharex=True, squeeze=False)
        for vi in range(V):
            ax = axes[vi, 0]
            for ci, c in enumerate(spec.labels):
                col = COLORS[ci % len(COLORS)]
                for sd, a in logs.get(c, []):
                    if vi >= a["pos"].shape[1]:
                        continue
                    main = sd == seed
                    e = np.linalg.norm(a["pos"][:, vi] - a["ref"][:, vi], axis=1)
                    ax.plot(a["t"], e, color=col, lw=MAIN_ERROR_LW if main else FAINT_ERROR_LW, alpha=1.0 if main else FAINT_ALPHA,
                            label=c if main else None)
            ax.set_ylabel(f"{names[vi]} error [m]" if V > 1 else "error [m]")
            ax.grid(alpha=0.3)
            if vi == 0:
                ax.set_title(f"{s.name}: distance to the reference (seed {seed}{faint})")
                if ax.get_legend_handles_labels()[0]:
                    ax.legend(fontsize=7, loc="best")
        axes[-1, 0].set_xlabel("t [s]")
        p = root / "plots" / f"{s.name}_error.png"
        _save_fig(fig, p, plt, DPI)
        out[f"plot {s.name} error"] = str(p)
    return out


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
    return out
