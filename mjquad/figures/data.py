"""What the figures draw, taken from a log and its references: the reference and waypoint
samples, saturation and collisions at the ticks, the plans, the danger zones, the thesis' captions,
and the figures' shared size, resolution and colours.
"""

from __future__ import annotations

from typing import Any, Sequence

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
    "GATE_ARROW_M",
    "draw_gates",
    "thesis_title",
    "reference_samples",
    "waypoints_of",
    "saturation_at_ticks",
    "shade",
    "collision_points",
    "log_plans",
    "ANGLE_NAMES",
    "axis_bounds",
    "INPUT_LABELS",
    "plan_array",
    "danger_zones",
]


#: Kept for code that sized its own figures after these (the campaign's overlays).
FIGSIZE_IN = (style.COLUMN_WIDTH_IN, style.PLAN_HEIGHT_IN)


DPI = style.PNG_DPI


COLORS = style.PALETTE


#: The length [m] of the arrow a plan view draws along each gate's direction.
GATE_ARROW_M = 0.5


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
    """The obstacles on a plan view, to scale: a cylinder's disc, a box's footprint (a rectangle
    turned by its yaw); the first of each shape labelled (the cylinders with their radius [m], or
    the range of their radii, when ``with_radius``).
    """
    kw = {} if zorder is None else {"zorder": zorder}
    radii = sorted({o.radius for o in obstacles if o.shape == "cylinder"})
    cylinders = "obstacle"  # the cylinders' key: one radius, the obstacle's; several (a forest), their range
    if with_radius and radii:
        cylinders = f"obstacle (R = {radii[0]:.2f} m)" if len(radii) == 1 else f"obstacles (R = {radii[0]:.2f}–{radii[-1]:.2f} m)"
    seen: set[str] = set()
    for o in obstacles:
        first = o.shape not in seen
        seen.add(o.shape)
        if o.shape == "box":
            ax.add_patch(plt.Polygon(o.corners_xy(), closed=True, color=style.OBSTACLE_COLOR, alpha=0.9, lw=0,
                                     label="box" if first else None, **kw))
            continue
        ax.add_patch(plt.Circle(o.center, o.radius, color=style.OBSTACLE_COLOR, alpha=0.9, lw=0,
                                label=cylinders if first else None, **kw))


def draw_gates(ax, gates, *, zorder: float | None = None) -> None:
    """The gates on a plan view: each opening's width as a line across it with an arrow along the
    direction it is flown through, numbered in order with its height range [m].
    """
    kw = {} if zorder is None else {"zorder": zorder}
    for k, g in enumerate(gates):
        a, b = g.point(0.0, -g.width / 2.0), g.point(0.0, g.width / 2.0)
        ax.plot([a[0], b[0]], [a[1], b[1]], color=style.GATE_COLOR, lw=1.2, label="gate opening" if k == 0 else None, **kw)
        n = g.normal * GATE_ARROW_M
        ax.annotate("", xy=(g.center[0] + n[0], g.center[1] + n[1]), xytext=(g.center[0], g.center[1]),
                    arrowprops={"arrowstyle": "->", "color": style.GATE_COLOR, "lw": 0.8}, **kw)
        lo, hi = g.center[2] - g.height / 2.0, g.center[2] + g.height / 2.0
        low = a if a[1] < b[1] else b  # the number below the gate's lower end (a legend sits above, at best)
        ax.annotate(f"{k + 1}: z {lo:.1f}–{hi:.1f} m", xy=(low[0], low[1]), xytext=(0, -4), textcoords="offset points",
                    ha="center", va="top", fontsize=style.FONT_PT, color=style.GATE_COLOR, **kw)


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


#: The log's command rows (u, τψ, τθ, τφ) taken from an allocation's rows (u, τφ, τθ, τψ)
#: (mjquad.model.vehicle.THESIS_ROWS; the figures import nothing of the model).
_LOG_ROWS = [0, 3, 2, 1]

ANGLE_NAMES = ("φ (roll)", "θ (pitch)", "ψ (yaw)")


def axis_bounds(params) -> list[tuple[float, float]]:
    """Per wrench axis in the log's order (u, τψ, τθ, τφ): the range the actuators reach on that
    axis alone, from the allocation and each actuator's ``ctrlrange`` (a box: the sum of each
    column's extreme).
    """
    A = np.asarray(params.allocation, dtype=float)[_LOG_ROWS]
    lo, hi = np.asarray(params.ctrl_range, dtype=float).T
    return [(float(np.minimum(a * lo, a * hi).sum()), float(np.maximum(a * lo, a * hi).sum())) for a in A]


INPUT_LABELS = ("u [N]", "τψ [N m]", "τθ [N m]", "τφ [N m]")


def plan_array(plans, V: int) -> np.ndarray:
    """Plans as (K, V, H, 3) [m] (one vehicle's (K, H, 3) is accepted)."""
    p = np.asarray(plans, dtype=float)
    if p.ndim == 3 and V == 1:
        p = p[:, None]
    if p.ndim != 4 or p.shape[-1] < 2:
        raise ValueError(f"expected plans of shape (K, V, H, 3), got {p.shape}")
    return p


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
