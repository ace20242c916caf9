"""The plan-view and 3-D figures: the xy path with its reference, waypoints, obstacles and danger
zones; the 3-D path; the MPC plans over the flown path; several runs' paths overlaid.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib.ticker
import numpy as np

from mjquad.figures import style
from mjquad.figures.data import PLANS_SHOWN, _legend, _path_label, collision_points, draw_gates, draw_obstacles, plan_array
from mjquad.figures.style import plt
from mjquad.scenario.geometry import nearest_distance_m

__all__ = [
    "plot_xy",
    "plot_3d",
    "plot_plans",
    "plot_paths_overlay",
]


def _finish_plan_view(fig, ax, title: str, out: Path, formats) -> Path:
    """A plan view's axes (x, y [m], equal scale), title and legend; the figure saved."""
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    _plan_legend(ax)
    return style.save(fig, out, formats)


#: Legend entries above which a plan view's key goes below the axes [-]: a longer key inside them
#: covers part of the field (a forest's trees), whichever corner it takes.
PLAN_LEGEND_INSIDE_MAX = 4
#: Columns of a long key below a figure laid out by matplotlib's constrained layout [-].
PLAN_LEGEND_COLUMNS = 2


def _plan_legend(ax) -> None:
    """A plan view's key: inside the axes where it is short, below them where it is long (in a
    constrained layout, under the whole figure, where the layout makes room for it).
    """
    handles, labels = ax.get_legend_handles_labels()
    if len(handles) <= PLAN_LEGEND_INSIDE_MAX:
        _legend(ax, loc="best")
    elif ax.figure.get_layout_engine() is not None:  # a campaign's figure: constrained
        ax.figure.legend(handles, labels, loc="outside lower center", ncol=PLAN_LEGEND_COLUMNS)
    else:  # many entries: below the axes, off the paths
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=1)


# --------------------------------------------------------------------------- thesis figures


def plot_xy(
    log,
    out: Path,
    title: str,
    *,
    refs: np.ndarray,
    waypoints: Sequence[np.ndarray] = (),
    obstacles=(),
    gates=(),
    zones: Sequence[tuple[float, float, float, str]] = (),
    hull_radius_m: Sequence[float] = (),
    vehicles: Sequence[int] | None = None,
    roles: Sequence[str] | None = None,
    ref_names: Sequence[str] | None = None,
    controllers: Sequence[str] | None = None,
    formats=style.DEFAULT_FORMATS,
    show_hull: bool = False,
) -> Path:
    """Plan view: each vehicle's flown path, its reference (``refs`` (K, V, 3)), waypoints,
    obstacles with danger zones ``zones`` (cx, cy, radius, label), the gates (numbered), the hull
    at the closest approach to an obstacle (``show_hull``), collisions. Equal axes.
    """
    idx = list(range(len(log.vehicle_names)) if vehicles is None else vehicles)
    with style.figure_style():
        fig, ax = style.figure(style.PLAN_HEIGHT_IN)
        draw_obstacles(ax, obstacles, zorder=2)
        draw_gates(ax, gates, zorder=8)
        for j, (cx, cy, r, lab) in enumerate(zones):
            ax.add_patch(
                plt.Circle(
                    (cx, cy),
                    r,
                    fill=False,
                    lw=0.9,
                    ls=style.linestyle(j + 1),
                    color=style.ZONE_COLORS[j % len(style.ZONE_COLORS)],
                    label=lab,
                    zorder=2,
                )
            )
        n = len(idx)
        for j, i in enumerate(idx):
            c = style.color(i)
            p = log.pos[:, i]
            if not len(p):
                continue
            ax.plot(
                p[:, 0],
                p[:, 1],
                color=c,
                ls=style.linestyle(i),
                lw=style.overlay_width(j, n),
                zorder=3,
                label=_path_label(log, i, roles, controllers),
            )
            ax.plot(p[0, 0], p[0, 1], style.marker(i), color=c, ms=4, zorder=5)
            rn = (
                (ref_names[i] if ref_names else "reference")
                if (n == 1 or ref_names)
                else f"{log.vehicle_names[i]} reference"
            )
            ax.plot(
                refs[:, i, 0],
                refs[:, i, 1],
                color=style.REFERENCE_COLOR if n == 1 else c,
                ls=style.REFERENCE_STYLE,
                lw=style.REFERENCE_WIDTH_PT,
                zorder=4,
                label=rn,
            )
            wp = waypoints[i] if i < len(waypoints) else np.zeros((0, 3))
            if len(wp):
                ax.plot(
                    wp[:, 0], wp[:, 1], "x", color="k", ms=5, mew=1.0, zorder=6, label="waypoints" if j == 0 else None
                )
            if show_hull and obstacles and i < len(hull_radius_m):
                kmin = int(np.argmin(nearest_distance_m(obstacles, p)))
                ax.add_patch(
                    plt.Circle(
                        p[kmin, :2],
                        hull_radius_m[i],
                        fill=False,
                        color=c,
                        lw=0.8,
                        zorder=5,
                        label=f"hull (r = {hull_radius_m[i]:.2f} m) at closest approach, t = {log.t[kmin]:.1f} s",
                    )
                )
            cp = collision_points(log, i)
            if len(cp):
                ax.plot(
                    cp[:, 0],
                    cp[:, 1],
                    "X",
                    color="#B2182B",
                    ms=7,
                    mec="k",
                    mew=0.5,
                    zorder=7,
                    label="collision" if j == 0 else None,
                )
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(title)
        _plan_legend(ax)
        return style.save(fig, out, formats)


def plot_3d(
    log,
    out: Path,
    title: str,
    *,
    refs: np.ndarray,
    vehicles: Sequence[int] | None = None,
    roles: Sequence[str] | None = None,
    ref_name: str = "reference",
    formats=style.DEFAULT_FORMATS,
) -> Path:
    """3-D paths with their references, axes to true scale from the floor (z = 0) up: a flight
    at constant altitude is a level curve at its height, not a line stretched over the box.
    """
    idx = list(range(len(log.vehicle_names)) if vehicles is None else vehicles)
    with style.figure_style():
        fig = plt.figure(figsize=(style.COLUMN_WIDTH_IN, style.PLAN_HEIGHT_IN))
        ax = fig.add_subplot(projection="3d")
        pts = [np.zeros((1, 3))]
        for j, i in enumerate(idx):
            c = style.color(i)
            p = log.pos[:, i]
            ax.plot(
                p[:, 0],
                p[:, 1],
                p[:, 2],
                color=c,
                ls=style.linestyle(i),
                lw=style.overlay_width(j, len(idx)),
                label=_path_label(log, i, roles, None) if roles or len(idx) > 1 else "flown",
            )
            ax.plot(
                refs[:, i, 0],
                refs[:, i, 1],
                refs[:, i, 2],
                color=style.REFERENCE_COLOR,
                ls=style.REFERENCE_STYLE,
                lw=style.REFERENCE_WIDTH_PT,
                label=ref_name if j == 0 else None,
            )
            if len(p):
                ax.plot(p[:, 0], p[:, 1], 0 * p[:, 2], color=c, lw=0.5, alpha=0.35)  # shadow on the floor
                pts += [p, refs[:, i]]
        allp = np.concatenate(pts)
        lo, hi = np.nanmin(allp, axis=0), np.nanmax(allp, axis=0)
        pad = 0.3
        lo[:2] -= pad
        hi[:2] += pad
        lo[2], hi[2] = 0.0, max(hi[2] + pad, 1.0)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(np.maximum(hi - lo, 1e-3)))
        ax.set_xlabel("x [m]", labelpad=-2)
        ax.set_ylabel("y [m]", labelpad=-2)
        ax.set_zlabel("z [m]", labelpad=-4)
        ax.zaxis.set_major_locator(matplotlib.ticker.MaxNLocator(3))
        ax.tick_params(pad=0)
        ax.set_title(title)
        _legend(ax, loc="upper left")
        return style.save(fig, out, formats)


def plot_plans(
    log,
    plans,
    out: Path,
    *,
    title: str,
    refs: np.ndarray,
    n_shown: int = PLANS_SHOWN,
    obstacles=(),
    rollouts=(),
    formats=style.DEFAULT_FORMATS,
) -> Path:
    """The flown xy path with ``n_shown`` of the MPC's predicted paths (evenly spaced ticks with
    a finite plan), each from the position where it was made; later plans darker. ``rollouts``:
    a sampling planner's snapshots (t [s], best (H, 3), sampled (n, H, 3)) [m] of the first vehicle,
    ``n_shown`` of them drawn at the same ticks' spacing: the sampled rollouts thin and grey, the
    best one dashed.
    """
    P = plan_array(plans, len(log.vehicle_names))
    with style.figure_style():
        fig, ax = style.figure(style.PLAN_HEIGHT_IN)
        draw_obstacles(ax, obstacles, with_radius=False)
        cmap = plt.get_cmap("viridis")
        for i in range(P.shape[1]):
            ax.plot(
                log.pos[:, i, 0],
                log.pos[:, i, 1],
                color=style.color(i),
                ls=style.linestyle(i),
                lw=style.PATH_WIDTH_PT,
                label=f"{log.vehicle_names[i]} flown" if P.shape[1] > 1 else "flown",
                zorder=3,
            )
            ax.plot(
                refs[:, i, 0],
                refs[:, i, 1],
                color=style.REFERENCE_COLOR,
                ls=style.REFERENCE_STYLE,
                lw=style.REFERENCE_WIDTH_PT,
                label="reference" if i == 0 else None,
                zorder=4,
            )
            ok = np.flatnonzero(np.isfinite(P[:, i, :, :2]).all(axis=(1, 2)))
            ok = ok[ok < len(log.t)]
            if not len(ok):
                continue
            pick = ok[np.unique(np.linspace(0, len(ok) - 1, min(n_shown, len(ok))).round().astype(int))]
            for j, k in enumerate(pick):
                col = cmap(0.15 + 0.7 * j / max(1, len(pick) - 1))
                pts = np.vstack([log.pos[k, i, :2], P[k, i, :, :2]])
                ax.plot(
                    pts[:, 0],
                    pts[:, 1],
                    color=col,
                    lw=1.0,
                    marker=".",
                    ms=2.0,
                    zorder=5,
                    label=f"plan at t = {log.t[k]:.1f} s" if i == 0 and j in (0, len(pick) - 1) else None,
                )
        if len(rollouts):
            pick = np.unique(np.linspace(0, len(rollouts) - 1, min(n_shown, len(rollouts))).round().astype(int))
            for j, idx in enumerate(pick):
                _, best, sampled = rollouts[idx]
                for m, r in enumerate(np.asarray(sampled)):
                    ax.plot(r[:, 0], r[:, 1], color=style.REFERENCE_COLOR, lw=0.4, alpha=0.5, zorder=2,
                            label="sampled rollouts" if j == 0 and m == 0 else None)
                best = np.asarray(best)
                ax.plot(best[:, 0], best[:, 1], color="crimson", lw=0.9, ls="--", zorder=6,
                        label="best rollout" if j == 0 else None)
        return _finish_plan_view(fig, ax, title, out, formats)


# --------------------------------------------------------------------------- campaign overlays


def plot_paths_overlay(
    out: Path,
    title: str,
    paths: Sequence[tuple[str, np.ndarray, bool]],
    *,
    refs: Sequence[np.ndarray] = (),
    waypoints: Sequence[np.ndarray] = (),
    obstacles=(),
    gates=(),
    formats=style.DEFAULT_FORMATS,
) -> Path:
    """Several controllers' xy paths on one plan view (a campaign's overlay), over the obstacles
    and the gates (numbered, :func:`~mjquad.figures.data.draw_gates`).

    ``paths``: (controller, positions (K, V, 3), main) in the order to draw; the controllers get
    distinct colours and line styles, the first drawn widest so none hides another; paths with
    ``main`` False (other seeds) are thin and faint. ``refs``: per vehicle, its sampled reference
    (K, 3).
    """
    ctrls = list(dict.fromkeys(c for c, _, _ in paths))
    with style.figure_style():
        fig, ax = style.figure(style.PLAN_HEIGHT_IN, layout="constrained")  # every label inside the figure (a campaign figure)
        draw_obstacles(ax, obstacles)
        draw_gates(ax, gates, zorder=12)
        for c, pos, main in sorted(paths, key=lambda x: not x[2]):  # faint seeds first, under
            ci = ctrls.index(c)
            for v in range(pos.shape[1]):
                ax.plot(
                    pos[:, v, 0],
                    pos[:, v, 1],
                    color=style.color(ci),
                    ls=style.linestyle(ci),
                    lw=style.overlay_width(ci, len(ctrls)) if main else 0.5,
                    alpha=1.0 if main else 0.3,
                    label=c if (main and v == 0) else None,
                    zorder=3 + ci if main else 2,
                )
        for v, r in enumerate(refs):
            ax.plot(
                r[:, 0],
                r[:, 1],
                color=style.REFERENCE_COLOR,
                ls=style.REFERENCE_STYLE,
                lw=style.REFERENCE_WIDTH_PT,
                label="reference" if v == 0 else None,
                zorder=10,
            )
        for v, w in enumerate(waypoints):
            if len(w):
                ax.plot(w[:, 0], w[:, 1], "x", color="k", ms=5, zorder=11, label="waypoints" if v == 0 else None)
        return _finish_plan_view(fig, ax, title, out, formats)
