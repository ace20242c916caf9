"""The formation flight's figures (the thesis' Figs 8.13–8.23), named as the thesis names the vehicles:
the leader follows the reference, follower 0 and follower 1 (the first and second follower of
the scenario) their virtual points.

The followers' figures draw the virtual point they tracked (recorded at every tick) and mark,
as hollow diamonds with their values, where it settled at the end of each of the leader's
waypoint dwells (for the thesis' flight x′ = 0.87, 1.87, 0.87, −0.13, −1.13). The plan view
(Fig. 8.23) draws the formation at several instants: the triangle coloured by time (colour bar),
each vehicle's hull to scale in its own colour, and the followers' virtual points.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from mjquad.figures import flight as plots
from mjquad.figures import style
from mjquad.figures.data import draw_obstacles, thesis_title
from mjquad.figures.paths import plot_3d, plot_xy
from mjquad.figures.style import plt
from mjquad.scenario import Scenario

__all__ = [
    "SNAPSHOT_FRACTIONS",
    "roles_of",
    "reference_names",
    "SETTLE_SEARCH_FROM",
    "settle_marks",
    "formation_figures",
    "plot_formation_plane",
]

#: Instants at which the triangle is drawn, as fractions of the flight's duration.
SNAPSHOT_FRACTIONS = (0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0)


def roles_of(s: Scenario, names: Sequence[str]) -> list[str]:
    """The thesis' name of each vehicle: "leader", "follower 0", "follower 1", ..."""
    fm = s.formation
    return [
        "leader" if n == fm.leader else f"follower {fm.followers.index(n)}" if n in fm.followers else n for n in names
    ]


def reference_names(s: Scenario, names: Sequence[str]) -> list[str]:
    """What each vehicle's reference is called in the figures: "virtual point" (a follower) or "reference"."""
    fm = s.formation
    return ["virtual point" if n in fm.followers else "reference" for n in names]


#: Part of each dwell searched for the settled virtual point: from this fraction of the dwell to
#: its end (an MPC leader leaves before the switch, since it previews the next waypoint).
SETTLE_SEARCH_FROM = 0.4


def settle_marks(log, refs: np.ndarray, i: int, *, axis: int, dwell_s: float, n_dwells: int) -> list[tuple[float, float]]:
    """(t, value) of vehicle i's reference where it is stillest (smallest change per tick in the
    plane) in the later part of each of the leader's dwells: the settled virtual point.
    """
    out = []
    if len(log.t) < 2:
        return out
    step = np.r_[np.inf, np.linalg.norm(np.diff(refs[:, i, :2], axis=0), axis=1)]
    for j in range(n_dwells):
        sel = np.flatnonzero((log.t >= (j + SETTLE_SEARCH_FROM) * dwell_s) & (log.t < (j + 1) * dwell_s))
        if len(sel):
            k = int(sel[len(sel) - 1 - int(np.argmin(step[sel][::-1]))])  # the latest of equally still ticks
            out.append((float(log.t[k]), float(refs[k, i, axis])))
    return out


def formation_figures(
    log,
    s: Scenario,
    refs: np.ndarray,
    *,
    wps: Sequence[np.ndarray],
    hull_radius_m: Sequence[float],
    limit_deg: float | None,
    out: Path,
    formats=style.DEFAULT_FORMATS,
    controllers: Sequence[str] | None = None,
    first_thesis_figure: int | None = None,
) -> dict[str, str]:
    """Write the formation figures; returns figure key → file name: ``fig8.N`` from N =
    ``first_thesis_figure`` on (13 for the thesis' triangle) when the flight is the thesis', else
    the file stem.
    """
    fm = s.formation
    names = list(log.vehicle_names)
    roles = roles_of(s, names)
    rnames = reference_names(s, names)
    li = names.index(fm.leader)
    lead = s.vehicle(fm.leader)
    figs: dict[str, str] = {}
    n = first_thesis_figure

    def put(path: Path) -> None:
        nonlocal n
        if n is None:
            figs[path.stem] = path.name
            return
        figs[f"fig8.{n}"] = path.name
        n += 1

    for who, i in [(fm.leader, li)] + [(f, names.index(f)) for f in fm.followers]:
        marks = [
            settle_marks(log, refs, i, axis=a, dwell_s=lead.dwell_s, n_dwells=len(lead.waypoints)) if who != fm.leader else () for a in (0, 1)
        ]
        for a in (0, 1):
            put(
                plots.plot_axis(
                    log,
                    a,
                    out / f"{who}_{'xy'[a]}_t.png",
                    title=thesis_title(n, f"Position {'xy'[a]} of {who}"),
                    refs=refs,
                    vehicles=[i],
                    roles=roles,
                    ref_name=rnames[i],
                    marks=marks[a],
                    controllers=controllers,
                    formats=formats,
                )
            )
        put(
            plot_3d(
                log,
                out / f"{who}_3d.png",
                thesis_title(n, f"3-D position of {who}"),
                refs=refs,
                vehicles=[i],
                roles=roles,
                ref_name=rnames[i],
                formats=formats,
            )
        )
    put(
        plots.plot_angles(
            log, out / "angles.png", thesis_title(n, "Angles"), limit_deg=limit_deg, roles=roles, formats=formats
        )
    )
    T = float(log.t[-1]) if len(log.t) else 0.0
    put(
        plot_formation_plane(
            log,
            refs,
            out / "formation_plane.png",
            title=thesis_title(n, "Formation"),
            instants_s=[f * T for f in SNAPSHOT_FRACTIONS],
            roles=roles,
            hull_radius_m=hull_radius_m,
            followers=[names.index(f) for f in fm.followers],
            obstacles=s.obstacles,
            formats=formats,
        )
    )
    # not a thesis figure: every path with its reference or virtual point
    figs["xy_paths"] = plot_xy(
        log,
        out / "xy_path.png",
        "Paths in the plane",
        refs=refs,
        waypoints=wps,
        obstacles=s.obstacles,
        hull_radius_m=hull_radius_m,
        roles=roles,
        ref_names=rnames,
        controllers=controllers,
        formats=formats,
    ).name
    return figs


def plot_formation_plane(
    log,
    refs: np.ndarray,
    out: Path,
    *,
    title: str,
    instants_s: Sequence[float],
    roles: Sequence[str],
    hull_radius_m: Sequence[float],
    followers: Sequence[int],
    obstacles=(),
    formats=style.DEFAULT_FORMATS,
) -> Path:
    """The vehicles' paths and the formation at ``instants_s``: the triangle's edges coloured by
    time (colour bar, so no time labels overprint), each vehicle's hull to scale in its own
    colour, the followers' virtual points as hollow diamonds.
    """
    V = len(log.vehicle_names)
    with style.figure_style():
        fig, ax = style.figure(style.PLAN_HEIGHT_IN + 0.3)
        draw_obstacles(ax, obstacles, with_radius=False)
        for i in range(V):
            ax.plot(
                log.pos[:, i, 0],
                log.pos[:, i, 1],
                color=style.color(i),
                ls=style.linestyle(i),
                lw=0.8,
                alpha=0.8,
                label=f"{roles[i]} ({log.vehicle_names[i]})",
            )
        cmap = plt.get_cmap("viridis")
        T = max(instants_s) if len(instants_s) else 1.0
        for t in instants_s:
            k = int(np.clip(np.searchsorted(log.t, t), 0, len(log.t) - 1))
            col = cmap(log.t[k] / T if T > 0 else 0.0)
            pts = log.pos[k, :, :2]
            poly = np.vstack([pts, pts[:1]])
            ax.plot(poly[:, 0], poly[:, 1], "-", color=col, lw=1.0, zorder=4)
            for i in range(V):
                r = hull_radius_m[i] if i < len(hull_radius_m) else 0.1
                ax.add_patch(plt.Circle(pts[i], r, fill=False, color=style.color(i), lw=0.7, zorder=5))
                ax.plot(*pts[i], style.marker(i), color=style.color(i), ms=2.5, zorder=6)
            for i in followers:
                ax.plot(*refs[k, i, :2], "D", mfc="none", mec="k", ms=4, mew=0.8, zorder=7)
        ax.plot([], [], "D", mfc="none", mec="k", ms=4, mew=0.8, label="virtual points")
        ax.plot([], [], "o", mfc="none", mec="0.3", ms=7, label=f"hull (r = {max(hull_radius_m):.2f} m)")
        sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, T))
        cb = fig.colorbar(sm, ax=ax, fraction=0.05, pad=0.02)
        cb.set_label("formation drawn at t [s]")
        ticks = [float(log.t[int(np.clip(np.searchsorted(log.t, t), 0, len(log.t) - 1))]) for t in instants_s]
        cb.set_ticks(ticks, labels=[f"{t:.0f}" for t in ticks])
        cb.ax.tick_params(labelsize=style.FONT_PT)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(title)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
        return style.save(fig, out, formats)
