"""Figures from a Log (matplotlib, Agg backend; no simulator import). Their look is
:mod:`mjquad.figures.style`'s; every figure is one column wide and written in each requested format.

**The thesis' figures** of each flight (numbered as the thesis numbers them, the number and the
thesis' caption in the title): the xy path with its reference, x(t) and y(t) with the reference,
and the angles. With obstacles the xy path also shows each cylinder, the vehicle's collision hull
to scale at its closest approach, the controller's danger zones (d_D, d_M) labelled with their
radii, and any collision. The formation's figures are in :mod:`mjquad.figures.formation`.

**Standard figures of every run** (:func:`mjquad.figures.sets.run_figures`): ``states`` (position, velocity and
altitude panels), ``error`` (distance to the reference over time), ``inputs_<vehicle>`` (u, τψ,
τθ, τφ with the actuators' bounds; intervals where the mixer saturated shaded), ``rotors_<vehicle>``
(each actuator's control with its ``ctrlrange``; saturation shaded), ``compute_time`` (the
controller's compute time per control tick against the control period) and, when the log holds
the MPC's plans, ``plans`` (a few predicted paths over the flown one).

**The reference** drawn is sampled from the :class:`~mjquad.reference.base.Reference` objects over the
log's times (:func:`reference_samples`), so a moving trajectory appears as it was flown; a
reference that depends on other vehicles' measured states (a formation virtual point) is taken
from the log, where the loop recorded it.

Units: positions [m], times [s], angles [deg] on the axes, forces [N], torques [N m].
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import matplotlib.ticker
import numpy as np

from mjquad.figures import style
from mjquad.figures.style import plt

__all__ = [
    "FIGSIZE_IN",
    "DPI",
    "COLORS",
    "PLANS_SHOWN",
    "PLAN_FIELDS",
    "THESIS_TITLES",
    "draw_obstacles",
    "thesis_title",
    "reference_samples",
    "waypoints_of",
    "saturation_at_ticks",
    "shade",
    "collision_points",
    "log_plans",
    "plot_xy",
    "plot_axis",
    "ANGLE_NAMES",
    "plot_angles",
    "plot_3d",
    "plot_states",
    "plot_error",
    "axis_bounds",
    "INPUT_LABELS",
    "plot_inputs",
    "plot_rotors",
    "plot_compute_time",
    "plan_array",
    "plot_plans",
    "plot_paths_overlay",
    "danger_zones",
]

#: Kept for code that sized its own figures after these (the campaign's overlays).
FIGSIZE_IN = (style.COLUMN_WIDTH_IN, style.PLAN_HEIGHT_IN)
DPI = style.PNG_DPI
COLORS = style.PALETTE

#: How many MPC plans the ``plans`` figure overlays on the flown path.
PLANS_SHOWN = 8
#: Names of the Log field that may hold the MPC's predicted positions per tick, tried in order.
PLAN_FIELDS = ("plan", "plans", "planned_positions")

#: The thesis' captions, by figure number (used as plain titles, after the number).
THESIS_TITLES = {
    1: "Square trajectory",
    2: "Position x of the vehicle",
    3: "Position y of the vehicle",
    4: "Angles of the vehicle",
    5: "MPC trajectory",
    6: "Position x of the vehicle",
    7: "Position y of the vehicle",
    8: "Angles of the vehicle",
    9: "Virtual obstacle avoidance",
    10: "Position x of the vehicle",
    11: "Position y of the vehicle",
    12: "Angles of the vehicle",
    13: "Position x of the leader",
    14: "Position y of the leader",
    15: "3-D position of the leader",
    16: "Position x of follower 0",
    17: "Position y of follower 0",
    18: "3-D position of follower 0",
    19: "Position x of follower 1",
    20: "Position y of follower 1",
    21: "3-D position of follower 1",
    22: "Angles of the three UAVs",
    23: "Flight formation",
}


def draw_obstacles(ax, obstacles, with_radius: bool = True, *, zorder: float | None = None) -> None:
    """The obstacles' cylinders on a plan view, to scale, the first labelled (with its radius
    [m] when ``with_radius``).
    """
    for k, o in enumerate(obstacles):
        label = (f"obstacle (R = {o.radius:.2f} m)" if with_radius else "obstacle") if k == 0 else None
        kw = {} if zorder is None else {"zorder": zorder}
        ax.add_patch(plt.Circle(o.center, o.radius, color=style.OBSTACLE_COLOR, alpha=0.9, lw=0, label=label, **kw))


def thesis_title(number: int | None, fallback: str) -> str:
    """``Fig. 8.n: <the thesis' caption>``, or ``fallback`` for a figure the thesis does not have."""
    return f"Fig. 8.{number}: {THESIS_TITLES[number]}" if number in THESIS_TITLES else fallback


# --------------------------------------------------------------------------- data helpers


def reference_samples(references: Sequence, log) -> np.ndarray:
    """r(t) of each vehicle at the log's control times, (K, V, 3) [m]: sampled from the
    Reference objects; references placed from measured states (``follows_states``) from ``log.ref``.
    """
    out = np.array(log.ref, dtype=float, copy=True)
    for i, r in enumerate(references):
        if r is None or r.follows_states or not len(log.t):
            continue
        out[:, i] = np.array([r.position(float(t)) for t in log.t])
    return out


def waypoints_of(reference) -> np.ndarray:
    """The waypoints of a waypoint schedule (M, 3) [m]; empty for other references."""
    w = getattr(reference, "waypoints", None)
    return np.asarray(w, dtype=float).reshape(-1, 3) if w is not None else np.zeros((0, 3))


def saturation_at_ticks(log, i: int) -> np.ndarray:
    """Whether the mixer saturated during each control period, (K,) bool."""
    K = len(log.t)
    if not len(log.saturated) or not K:
        return np.zeros(K, bool)
    S = max(1, int(round(log.control_dt_s / log.physics_dt_s)))
    sat = np.asarray(log.saturated[:, i], bool)
    n = min(len(sat) // S, K)
    out = np.zeros(K, bool)
    out[:n] = sat[: n * S].reshape(n, S).any(axis=1)
    if n < K and len(sat) > n * S:
        out[n] = sat[n * S :].any()
    return out


def shade(ax, t: np.ndarray, mask: np.ndarray, *, label: str | None = None) -> None:
    """Shade the intervals where ``mask`` holds (one collection, full axis height)."""
    if not len(t) or not np.any(mask):
        return
    ax.fill_between(
        t,
        0,
        1,
        where=mask,
        step="post",
        transform=ax.get_xaxis_transform(),
        color=style.SATURATION_COLOR,
        alpha=style.SATURATION_ALPHA,
        lw=0,
        label=label,
        zorder=0,
    )


def collision_points(log, i: int) -> np.ndarray:
    """Positions (n, 3) [m] of vehicle i at its contact events."""
    ts = [t for t, v, _ in log.contacts if v == i]
    if not ts or not len(log.t):
        return np.zeros((0, 3))
    return np.stack([np.array([np.interp(t, log.t, log.pos[:, i, a]) for a in range(3)]) for t in ts])


def log_plans(log) -> Any:
    """The log's MPC plans (predicted positions per tick), or None when the log has none."""
    for name in PLAN_FIELDS:
        p = getattr(log, name, None)
        if p is not None and not callable(p) and np.size(p):
            return np.asarray(p, dtype=float)
    return None


def _legend(ax, **kw) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


def _path_label(log, i: int, roles: Sequence[str] | None, ctrl: Sequence[str] | None) -> str:
    name = log.vehicle_names[i]
    role = roles[i] if roles else None
    c = f", {ctrl[i]}" if ctrl and (len(set(ctrl)) > 1 or len(log.vehicle_names) == 1) else ""
    if role:
        return f"{role} ({name}{c})"
    return f"{name}{c}" if len(log.vehicle_names) > 1 else f"flown ({ctrl[i]})" if ctrl else "flown"


# --------------------------------------------------------------------------- thesis figures


def plot_xy(
    log,
    out: Path,
    title: str,
    *,
    refs: np.ndarray,
    waypoints: Sequence[np.ndarray] = (),
    obstacles=(),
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
    obstacles with danger zones ``zones`` (cx, cy, radius, label), the hull at the closest
    approach to an obstacle (``show_hull``), collisions. Equal axes.
    """
    idx = list(range(len(log.vehicle_names)) if vehicles is None else vehicles)
    with style.figure_style():
        fig, ax = style.figure(style.PLAN_HEIGHT_IN)
        draw_obstacles(ax, obstacles, zorder=2)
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
                d = np.min(
                    [np.hypot(p[:, 0] - o.center[0], p[:, 1] - o.center[1]) - o.radius for o in obstacles], axis=0
                )
                kmin = int(np.argmin(d))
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
        if len(ax.get_legend_handles_labels()[0]) > 4:  # many entries: below the axes, off the paths
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=1)
        else:
            _legend(ax, loc="best")
        return style.save(fig, out, formats)


def plot_axis(
    log,
    axis: int,
    out: Path,
    *,
    title: str,
    refs: np.ndarray,
    vehicles: Sequence[int] | None = None,
    roles: Sequence[str] | None = None,
    ref_name: str = "reference",
    marks: Sequence[tuple[float, float]] = (),
    controllers: Sequence[str] | None = None,
    formats=style.DEFAULT_FORMATS,
) -> Path:
    """One position coordinate (0 = x, 1 = y, 2 = z) over time with the reference; ``marks``
    (t, value) are drawn as hollow markers with their values (settled virtual points).
    """
    lab = "xyz"[axis]
    idx = list(range(len(log.vehicle_names)) if vehicles is None else vehicles)
    with style.figure_style():
        fig, ax = style.figure()
        for j, i in enumerate(idx):
            c = style.color(i)
            ax.plot(
                log.t,
                log.pos[:, i, axis],
                color=c,
                ls=style.linestyle(i),
                lw=style.overlay_width(j, len(idx)),
                label=_path_label(log, i, roles, controllers),
            )
            ax.plot(
                log.t,
                refs[:, i, axis],
                color=style.REFERENCE_COLOR,
                ls=style.REFERENCE_STYLE,
                lw=style.REFERENCE_WIDTH_PT,
                label=ref_name if j == 0 else None,
                zorder=4,
            )
        if marks:
            m = np.asarray(marks)
            ax.plot(m[:, 0], m[:, 1], "D", mfc="white", mec="k", ms=5, mew=0.9, zorder=6, label=f"{ref_name}, settled")
            for t, v in marks:
                ax.annotate(
                    f"{v:.2f}", (t, v), xytext=(-3, 4), textcoords="offset points", ha="right", fontsize=style.FONT_PT
                )
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{lab} [m]")
        ax.set_title(title)
        _legend(ax, loc="best")
        return style.save(fig, out, formats)


ANGLE_NAMES = ("φ (roll)", "θ (pitch)", "ψ (yaw)")


def plot_angles(
    log,
    out: Path,
    title: str,
    *,
    limit_deg: float | None = None,
    vehicles: Sequence[int] | None = None,
    roles: Sequence[str] | None = None,
    formats=style.DEFAULT_FORMATS,
) -> Path:
    """Roll φ, pitch θ and yaw ψ [deg] over time, one panel per vehicle (same y range), each
    angle its own colour and style. ``limit_deg``: the controller's bound on the **commanded**
    roll and pitch (the flown angles may exceed it in transients), drawn and labelled as such.
    """
    idx = list(range(len(log.vehicle_names)) if vehicles is None else vehicles)
    nv = len(idx)
    with style.figure_style():
        h = style.SERIES_HEIGHT_IN if nv == 1 else 0.45 + style.PANEL_HEIGHT_IN * nv
        fig, axes = style.figure(h, nv, 1, sharex=True, sharey=True, squeeze=False)
        for r, i in enumerate(idx):
            ax = axes[r, 0]
            for a in range(3):
                ax.plot(
                    log.t,
                    np.degrees(log.euler[:, i, a]),
                    color=style.color(a + 2 if a else 0),
                    ls=style.linestyle(a),
                    lw=style.overlay_width(a, 3),
                    label=ANGLE_NAMES[a] if r == 0 else None,
                )
            if limit_deg is not None:
                for s in (1, -1):
                    ax.axhline(
                        s * limit_deg,
                        color=style.LIMIT_COLOR,
                        lw=0.8,
                        ls=(0, (6, 2)),
                        label=f"bound on commanded φ, θ (±{limit_deg:.0f}°)" if (s == 1 and r == 0) else None,
                    )
            if nv > 1:
                who = roles[i] if roles else log.vehicle_names[i]
                ax.set_ylabel(f"{who}\n[deg]")
            else:
                ax.set_ylabel("angle [deg]")
        axes[-1, 0].set_xlabel("t [s]")
        axes[0, 0].set_title(title)
        h_, l_ = axes[0, 0].get_legend_handles_labels()
        axes[-1, 0].legend(
            h_,
            l_,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.32 if nv == 1 else -0.5),
            ncol=3 if limit_deg is None else 2,
        )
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


# --------------------------------------------------------------------------- standard figures


def plot_states(
    log, out: Path, title: str, *, refs: np.ndarray, roles: Sequence[str] | None = None, formats=style.DEFAULT_FORMATS
) -> Path:
    """Panels: x, y (with references), altitude z (with reference), speed components."""
    V = len(log.vehicle_names)
    with style.figure_style():
        fig, axes = style.figure(0.45 + 4 * style.PANEL_HEIGHT_IN, 4, 1, sharex=True, squeeze=False)
        for i in range(V):
            c, ls, lw = style.color(i), style.linestyle(i), style.overlay_width(i, V)
            lab = _path_label(log, i, roles, None) if V > 1 else "flown"
            for r, a in enumerate((0, 1, 2)):
                axes[r, 0].plot(log.t, log.pos[:, i, a], color=c, ls=ls, lw=lw, label=lab if r == 0 else None)
                axes[r, 0].plot(
                    log.t,
                    refs[:, i, a],
                    color=style.REFERENCE_COLOR,
                    ls=style.REFERENCE_STYLE,
                    lw=style.REFERENCE_WIDTH_PT,
                    label="reference" if (r == 0 and i == 0) else None,
                )
            axes[3, 0].plot(log.t, np.linalg.norm(log.vel[:, i], axis=1), color=c, ls=ls, lw=lw)
        for r, yl in enumerate(("x [m]", "y [m]", "altitude z [m]", "speed [m/s]")):
            axes[r, 0].set_ylabel(yl)
        axes[-1, 0].set_xlabel("t [s]")
        axes[0, 0].set_title(title)
        axes[0, 0].legend(loc="best", ncol=2)
        return style.save(fig, out, formats)


def plot_error(
    log,
    out: Path,
    title: str,
    *,
    refs: np.ndarray,
    roles: Sequence[str] | None = None,
    ref_names: Sequence[str] | None = None,
    formats=style.DEFAULT_FORMATS,
) -> Path:
    """Distance to the reference ‖p − r‖ over time [m], per vehicle."""
    V = len(log.vehicle_names)
    with style.figure_style():
        fig, ax = style.figure()
        for i in range(V):
            e = np.linalg.norm(log.pos[:, i] - refs[:, i], axis=1)
            who = _path_label(log, i, roles, None) if V > 1 else "flown"
            what = f" to its {ref_names[i]}" if ref_names and V > 1 else ""
            ax.plot(
                log.t,
                e,
                color=style.color(i),
                ls=style.linestyle(i),
                lw=style.overlay_width(i, V),
                label=f"{who}{what}",
            )
        ax.set_xlabel("t [s]")
        ax.set_ylabel("‖p − r‖ [m]")
        ax.set_ylim(bottom=0)
        ax.set_title(title)
        _legend(ax, loc="best")
        return style.save(fig, out, formats)


def axis_bounds(params) -> list[tuple[float, float]]:
    """Per wrench axis (u, τψ, τθ, τφ): the range the actuators reach on that axis alone, from
    the allocation and each actuator's ``ctrlrange`` (a box: the sum of each column's extreme).
    """
    A = np.asarray(params.allocation, dtype=float)
    lo, hi = np.asarray(params.ctrl_range, dtype=float).T
    return [(float(np.minimum(a * lo, a * hi).sum()), float(np.maximum(a * lo, a * hi).sum())) for a in A]


INPUT_LABELS = ("u [N]", "τψ [N m]", "τθ [N m]", "τφ [N m]")


def plot_inputs(log, i: int, params, *, out: Path, title: str, formats=style.DEFAULT_FORMATS) -> Path:
    """Vehicle i's applied wrench (u, τψ, τθ, τφ) with each axis's actuator bound (dashed) and
    the control periods in which the mixer saturated shaded.
    """
    sat = saturation_at_ticks(log, i)
    bounds = axis_bounds(params) if params is not None and params.allocation is not None else None
    with style.figure_style():
        fig, axes = style.figure(0.45 + 4 * style.PANEL_HEIGHT_IN, 4, 1, sharex=True, squeeze=False)
        for r in range(4):
            ax = axes[r, 0]
            shade(ax, log.t, sat, label="mixer saturated" if r == 0 else None)
            ax.plot(log.t, log.command[:, i, r], color=style.color(r), ls=style.linestyle(r), lw=1.0, label=None)
            if bounds is not None:
                for b in bounds[r]:
                    ax.axhline(
                        b,
                        color=style.LIMIT_COLOR,
                        lw=0.8,
                        ls=(0, (6, 2)),
                        label="actuator bound" if (r == 0 and b == bounds[r][1]) else None,
                    )
            if r == 0 and params is not None:
                ax.axhline(params.hover_thrust_n, color=style.LIMIT_COLOR, lw=0.6, ls=(0, (1, 1.5)), label="hover m g")
            ax.set_ylabel(INPUT_LABELS[r])
        axes[-1, 0].set_xlabel("t [s]")
        axes[0, 0].set_title(title)
        _legend(axes[0, 0], loc="best", ncol=3)
        return style.save(fig, out, formats)


def plot_rotors(log, i: int, params, *, out: Path, title: str, formats=style.DEFAULT_FORMATS) -> Path:
    """Vehicle i's actuator controls (rotor thrusts [N]) with their ``ctrlrange`` and the
    saturated control periods shaded.
    """
    m = len(params.ctrl_range) if params is not None and params.ctrl_range else log.thrust.shape[2]
    sat = saturation_at_ticks(log, i)
    with style.figure_style():
        fig, ax = style.figure()
        shade(ax, log.t, sat, label="mixer saturated")
        for j in range(m):
            ax.plot(
                log.t,
                log.thrust[:, i, j],
                color=style.color(j),
                ls=style.linestyle(j),
                lw=style.overlay_width(j, m),
                label=f"f{j + 1}",
            )
        if params is not None and params.ctrl_range:
            lims = sorted({float(x) for r in params.ctrl_range for x in r})
            for k, b in enumerate(lims):
                ax.axhline(b, color=style.LIMIT_COLOR, lw=0.8, ls=(0, (6, 2)), label="ctrlrange" if k == 0 else None)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("actuator control [N]")
        ax.set_title(title)
        _legend(ax, loc="best", ncol=min(m + 2, 4))
        return style.save(fig, out, formats)


def plot_compute_time(
    log,
    compute_time_s: np.ndarray,
    out: Path,
    *,
    title: str,
    controllers: Sequence[str] | None = None,
    formats=style.DEFAULT_FORMATS,
) -> Path:
    """Wall time of each controller's compute per control tick [ms] (log scale) against the
    control period: a tick above the line would not have run in real time.
    """
    ct = np.asarray(compute_time_s, dtype=float)
    K = min(len(ct), len(log.t))
    with style.figure_style():
        fig, ax = style.figure()
        V = ct.shape[1] if ct.ndim == 2 else 0
        for i in range(V):
            who = log.vehicle_names[i] + (f" ({controllers[i]})" if controllers else "")
            ms = np.maximum(ct[:K, i] * 1e3, 1e-4)
            ax.plot(
                log.t[:K],
                ms,
                color=style.color(i),
                ls="none",
                marker=style.marker(i),
                ms=1.2,
                alpha=0.6,
                label=f"{who}: median {np.median(ms):.2f} ms, max {ms.max():.2f} ms",
            )
        ax.axhline(
            log.control_dt_s * 1e3,
            color="#B2182B",
            lw=1.0,
            ls=(0, (6, 2)),
            label=f"control period ({log.control_dt_s * 1e3:g} ms)",
        )
        ax.set_yscale("log")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("compute time per tick [ms]")
        ax.set_title(title)
        _legend(ax, loc="best", markerscale=4)
        return style.save(fig, out, formats)


def plan_array(plans, V: int) -> np.ndarray:
    """Plans as (K, V, H, 3) [m] (one vehicle's (K, H, 3) is accepted)."""
    p = np.asarray(plans, dtype=float)
    if p.ndim == 3 and V == 1:
        p = p[:, None]
    if p.ndim != 4 or p.shape[-1] < 2:
        raise ValueError(f"expected plans of shape (K, V, H, 3), got {p.shape}")
    return p


def plot_plans(
    log,
    plans,
    out: Path,
    *,
    title: str,
    refs: np.ndarray,
    n_shown: int = PLANS_SHOWN,
    obstacles=(),
    formats=style.DEFAULT_FORMATS,
) -> Path:
    """The flown xy path with ``n_shown`` of the MPC's predicted paths (evenly spaced ticks with
    a finite plan), each from the position where it was made; later plans darker.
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
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(title)
        _legend(ax, loc="best")
        return style.save(fig, out, formats)


# --------------------------------------------------------------------------- campaign overlays


def plot_paths_overlay(
    out: Path,
    title: str,
    paths: Sequence[tuple[str, np.ndarray, bool]],
    *,
    refs: Sequence[np.ndarray] = (),
    waypoints: Sequence[np.ndarray] = (),
    obstacles=(),
    formats=style.DEFAULT_FORMATS,
) -> Path:
    """Several controllers' xy paths on one plan view (a campaign's overlay).

    ``paths``: (controller, positions (K, V, 3), main) in the order to draw; the controllers get
    distinct colours and line styles, the first drawn widest so none hides another; paths with
    ``main`` False (other seeds) are thin and faint. ``refs``: per vehicle, its sampled reference
    (K, 3).
    """
    ctrls = list(dict.fromkeys(c for c, _, _ in paths))
    with style.figure_style():
        fig, ax = style.figure(style.PLAN_HEIGHT_IN)
        draw_obstacles(ax, obstacles)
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
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(title)
        _legend(ax, loc="best")
        return style.save(fig, out, formats)


# --------------------------------------------------------------------------- one run


def danger_zones(controllers: Sequence, obstacles) -> list[tuple[float, float, float, str]]:
    """(cx, cy, radius, label) of the first controller's danger-zone circles about each obstacle:
    the vehicle centre's distance to the obstacle axis when the hull is at d_D or d_M. Circles of
    the same radius are drawn once, labelled with both names.
    """
    out: list[tuple[float, float, float, str]] = []
    for c in [c for c in controllers if c is not None][:1]:
        for k, o in enumerate(obstacles):
            found: dict[float, list[str]] = {}
            for z in c.danger_zones(o):
                found.setdefault(round(z.centre_radius_m, 6), []).append(f"{z.symbol} = {z.edge_m:.2f} m")
            for r, names in found.items():
                out.append(
                    (o.center[0], o.center[1], r, (f"{' = '.join(names)}: centre within {r:.2f} m" if k == 0 else None))
                )
    return out


