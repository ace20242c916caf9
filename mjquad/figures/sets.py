"""Which figures a run writes: the thesis' numbered figures for its flights (a scenario says which,
:meth:`mjquad.scenario.Scenario.first_thesis_figure`), the formation's set for a formation flight,
and the standard figures of every run (:mod:`mjquad.figures.flight`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from mjquad.figures import style
from mjquad.figures.data import danger_zones, log_plans, reference_samples, thesis_title, waypoints_of
from mjquad.figures.flight import plot_angles, plot_axis, plot_compute_time, plot_error, plot_inputs, plot_rotors, plot_states
from mjquad.figures.formation import formation_figures, reference_names, roles_of
from mjquad.figures.paths import plot_plans, plot_xy

__all__ = [
    "run_figures",
]


def run_figures(
    log,
    scenario,
    references: Sequence,
    *,
    params: Sequence,
    controller_names: Sequence[str],
    controllers: Sequence,
    out: Path,
    formats=style.DEFAULT_FORMATS,
    compute_time_s: np.ndarray | None = None,
    standard: bool = True,
) -> dict[str, str]:
    """Every figure of one run into ``out``; returns figure key → file name (first format).
    ``standard`` False leaves out the standard figures (states, error, inputs, rotors, compute
    time, plans) and writes the thesis' figures only (a campaign's runs, which get its overlays).

    The thesis' figures are keyed ``fig8.N`` and titled by its captions where the scenario says
    which they are (:meth:`~mjquad.scenario.Scenario.first_thesis_figure`: the built-in square 8.1–8.4
    with ``pd``, 8.5–8.8 otherwise; obstacle 8.9–8.12; formation 8.13–8.23); the others, and every
    figure of a flight that is not the thesis', by their file stem.
    """
    out = Path(out)
    s = scenario
    refs = reference_samples(references, log)
    wps = [waypoints_of(r) for r in references]
    ctrl = controller_names[0]
    figs: dict[str, str] = {}
    names = list(log.vehicle_names)
    hull = [p.radius_m for p in params]
    limit = controllers[0].angle_limit_deg if controllers and controllers[0] is not None else None
    first = s.first_thesis_figure(ctrl)
    if s.formation is None:
        num = (lambda j: first + j) if first else (lambda j: None)
        zones = danger_zones(controllers, s.obstacles)
        files = [
            plot_xy(
                log,
                out / "xy_path.png",
                thesis_title(num(0), "xy path"),
                refs=refs,
                waypoints=wps,
                obstacles=s.obstacles,
                gates=s.gates,
                zones=zones,
                hull_radius_m=hull,
                controllers=controller_names,
                formats=formats,
                show_hull=bool(s.obstacles),
            ),
            *(plot_axis(log, a, out / f"{'xy'[a]}_t.png", title=thesis_title(num(1 + a), f"Position {'xy'[a]}"), refs=refs,
                        controllers=controller_names, formats=formats) for a in (0, 1)),
            plot_angles(log, out / "angles.png", thesis_title(num(3), "Angles"), limit_deg=limit, formats=formats),
        ]
        for j, f in enumerate(files):
            figs[f"fig8.{first + j}" if first else f.stem] = f.name
        roles, ref_names = None, None
    else:
        figs.update(formation_figures(log, s, refs, wps=wps, hull_radius_m=hull, limit_deg=limit, out=out, formats=formats,
                                      controllers=controller_names, first_thesis_figure=first))
        roles, ref_names = roles_of(s, names), reference_names(s, names)
    if not standard:
        return figs
    std = [
        plot_states(log, out / "states.png", "Position, altitude and speed", refs=refs, roles=roles, formats=formats),
        plot_error(log, out / "error.png", "Tracking error", refs=refs, roles=roles, ref_names=ref_names, formats=formats),
    ]
    for i, n in enumerate(names):
        p = params[i] if i < len(params) else None
        who = f" of {n}" if len(names) > 1 else ""
        std.append(
            plot_inputs(log, i, p, out=out / f"inputs_{n}.png", title=f"Control inputs{who} ({controller_names[i]})", formats=formats)
        )
        std.append(plot_rotors(log, i, p, out=out / f"rotors_{n}.png", title=f"Actuator controls{who}", formats=formats))
    if compute_time_s is not None and np.size(compute_time_s):
        std.append(
            plot_compute_time(
                log,
                compute_time_s,
                out / "compute_time.png",
                title="Controller compute time per tick",
                controllers=controller_names,
                formats=formats,
            )
        )
    plans = log_plans(log)
    if plans is not None:
        std.append(
            plot_plans(
                log,
                plans,
                out / "plans.png",
                title="MPC plans over the flown path",
                refs=refs,
                obstacles=s.obstacles,
                rollouts=controllers[0].sampled_rollouts() if controllers and hasattr(controllers[0], "sampled_rollouts") else (),
                formats=formats,
            )
        )
    for f in std:
        figs[f.stem] = f.name
    return figs
