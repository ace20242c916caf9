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


This module draws the time series; :mod:`mjquad.figures.paths` the plan views and
:mod:`mjquad.figures.data` what both take from the log.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from mjquad.figures import style
from mjquad.figures.data import ANGLE_NAMES, INPUT_LABELS, _legend, _path_label, axis_bounds, saturation_at_ticks, shade

__all__ = [
    "plot_axis",
    "plot_angles",
    "plot_states",
    "plot_error",
    "plot_inputs",
    "plot_rotors",
    "plot_compute_time",
]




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
