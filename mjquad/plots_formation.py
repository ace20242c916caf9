"""The formation flight's figures (seed Figs 8.13–8.23, SPEC §8.4)."""

from __future__ import annotations

from pathlib import Path

from mjquad import plots
from mjquad.config import Scenario

#: Instants [s] at which the triangle is drawn: the middle of each waypoint's dwell, and the end.
SNAPSHOT_FRACTIONS = (0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0)


def formation_plots(log, s: Scenario, out: Path, label: str) -> dict[str, str]:
    """Write the formation figures; returns seed figure number → file name."""
    fm = s.formation
    names = list(log.vehicle_names)
    li = names.index(fm.leader)
    figs: dict[str, str] = {}
    n = 13

    def put(path: Path) -> None:
        nonlocal n
        figs[f"fig8.{n}"] = path.name
        n += 1

    put(plots.plot_axis(log, 0, out / f"{fm.leader}_x_t.png", f"leader x(t) ({label})", [li]))
    put(plots.plot_axis(log, 1, out / f"{fm.leader}_y_t.png", f"leader y(t) ({label})", [li]))
    put(plots.plot_3d(log, out / f"{fm.leader}_3d.png", f"leader 3-D path ({label})", [li]))
    for f in fm.followers:
        fi = names.index(f)
        put(plots.plot_axis(log, 0, out / f"{f}_x_t.png", f"{f} x(t) vs virtual point ({label})", [fi]))
        put(plots.plot_axis(log, 1, out / f"{f}_y_t.png", f"{f} y(t) vs virtual point ({label})", [fi]))
        put(plots.plot_3d(log, out / f"{f}_3d.png", f"{f} 3-D path ({label})", [fi]))
    put(plots.plot_angles(log, out / "angles.png", f"angles, all vehicles ({label})"))
    T = float(log.t[-1]) if len(log.t) else 0.0
    put(plots.plot_formation_snapshots(log, out / "formation_plane.png", f"formation in the plane ({label})", [f * T for f in SNAPSHOT_FRACTIONS]))
    figs["xy_paths"] = plots.plot_xy(log, s, out / "xy_path.png", f"xy paths ({label})").name  # not a seed figure
    return figs
