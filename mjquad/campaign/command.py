"""``mjquad compare`` from plain options (:class:`CompareOptions`; the command line that fills
them is :mod:`mjquad.cli`).
"""

from __future__ import annotations

import dataclasses
import sys
import warnings
from pathlib import Path

from mjquad import control
from mjquad.campaign.runner import run_campaign, summary_text
from mjquad.campaign.spec import (
    CampaignSpec,
    ControllerEntry,
    parse_list,
    parse_seeds,
    run_dir,
    scenario_variants,
    split_sweeps,
    vehicle_variants,
)
from mjquad.campaign.video import DEFAULT_TILE_SIZE, DEFAULT_VIDEO_FPS
from mjquad.control.plugins import load_plugins, normalise_plugins
from mjquad.dynamics.envelope import EnvelopeError
from mjquad.errors import ConfigError, ExitStatus, MjquadWarning, warn
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.disturbances import apply_disturbance_overrides
from mjquad.simulation.prepare import prepare

__all__ = [
    "CompareOptions",
    "build_spec",
    "drop_outside_envelope",
    "compare",
]


@dataclasses.dataclass(frozen=True)
class CompareOptions:
    """What ``mjquad compare`` was asked (the README's option table).

    Attributes:
        scenarios: built-in names or .toml files (empty: every built-in scenario).
        controllers: comma-separated controller names or specs such as ``mpc[horizon_s=1]``
            (None: every registered controller).
        sweep: ``CONTROLLER.KEY=V1,V2,...`` grids; each value a variant of that controller, a row
            of the tables (several sweeps of one controller: every combination). ``KEY=V1,...``
            (no dot) or ``SCENARIO.KEY=V1,...``: a scenario parameter, one variant of every
            (or that) built-in scenario with the key per value (``speed_mps=1,2,3``).
        vehicles: comma-separated vehicles to fly every scenario with (None: the scenarios' own).
        seeds: seed list text (``0-2``, ``0,1,5``).
        out: campaign directory (None: ``campaigns/compare-<UTC time>``).
        workers: parallel runs (None: one per core; with Ray, the cluster's CPUs).
        executor: ``local`` or ``ray``.
        address: Ray cluster address (None with Ray: a local instance of its own).
        plugins: modules or .py files imported first, in every process.
        disturb: ``KEY=VALUE`` overrides of every scenario's [disturbances].
        duration_s: every scenario's duration [s] (None: their own).
        video: make the side-by-side videos.
        video_seed: the seed of the videos and the bold plot lines (None: the first).
        video_size: one tile (width, height) [px].
        video_fps: video frame rate [1/s].
        report: write report.html.
        quiet: no progress bar, no summary.
        figures: each run's own figures: ``thesis`` (the thesis', default), ``all`` or ``none``.
        baseline: the controller (label) the paired differences are taken from (None: the first).
        rebuild: rebuild a missing or damaged campaign.json of ``out`` from these options; the
            runs there that are this campaign's are kept, the others run again.
    """

    scenarios: tuple[str, ...] = ()
    controllers: str | None = None
    sweep: tuple[str, ...] = ()
    vehicles: str | None = None
    seeds: str = "0-2"
    out: Path | None = None
    workers: int | None = None
    executor: str = "local"
    address: str | None = None
    plugins: tuple[str, ...] = ()
    disturb: tuple[str, ...] = ()
    duration_s: float | None = None
    video: bool = True
    video_seed: int | None = None
    video_size: tuple[int, int] = DEFAULT_TILE_SIZE
    video_fps: float = DEFAULT_VIDEO_FPS
    report: bool = True
    quiet: bool = False
    figures: str = "thesis"
    baseline: str | None = None
    rebuild: bool = False


def build_spec(o: CompareOptions) -> CampaignSpec:
    """The campaign the options ask for (every name checked; nothing written)."""
    plugins = normalise_plugins(list(o.plugins))
    load_plugins(plugins)
    vehicles = parse_list(o.vehicles, "--vehicles", "vehicles") if o.vehicles is not None else None
    scen, labels = [], []
    texts = list(o.scenarios or scenarios.names())
    scenario_sweeps, controller_sweeps = split_sweeps(list(o.sweep), texts)
    for n in texts:
        for s, label in scenario_variants(n, scenario_sweeps):
            s = apply_disturbance_overrides(s, list(o.disturb))
            if o.duration_s is not None:
                s = dataclasses.replace(s, duration_s=o.duration_s)
            for variant, vlabel in vehicle_variants(s, vehicles, label):
                scen.append(variant)
                labels.append(vlabel)
    names = control.split_specs(o.controllers, "--controllers") if o.controllers is not None else list(control.names())
    for c in names:
        control.resolve(c, where="--controllers")  # each name (and a spec's keys), before the sweeps
    # variants: a spec flies each one, its label names it in the tables and the run directories
    ctrls = tuple(ControllerEntry(v.label, v.spec) for v in control.expand_sweep(names, controller_sweeps))
    for c in ctrls:
        control.resolve(c.spec, where="--controllers")  # names, keys and bounds, before anything is written
    return CampaignSpec(tuple(scen), ctrls, parse_seeds(o.seeds), tuple(plugins), tuple(labels), figures=o.figures,
                        baseline=o.baseline or "")


def drop_outside_envelope(spec: CampaignSpec) -> CampaignSpec:
    """Prepare every scenario of ``spec`` (what needs the compiled vehicles: the geometry, the
    vehicle itself, the envelope), before anything is written. A parameterised scenario (a sweep's
    point) beyond its vehicle's envelope (:class:`~mjquad.dynamics.envelope.EnvelopeError`) is not
    flown: one warning line each, and the spec without it records why
    (``outside_envelope``); any other error, or every scenario outside, is the error (exit 2).
    """
    keep, labels, dropped, first = [], [], [], None
    for s, label in zip(spec.scenarios, spec.scenario_labels):
        try:
            with warnings.catch_warnings():  # the controllers' own limits: each run records them in its notes
                warnings.simplefilter("ignore", MjquadWarning)
                prepare(s, spec.controllers[0].spec)
        except EnvelopeError as e:
            if not s.parameters:
                raise
            first = first or e
            dropped.append((s.name, str(e)))
            warn(f"{s.name}: not flown, beyond its vehicle's envelope: {e}")
            continue
        keep.append(s)
        labels.append(label)
    if not dropped:
        return spec
    if not keep:
        raise first
    return dataclasses.replace(spec, scenarios=tuple(keep), scenario_labels=tuple(labels), outside_envelope=tuple(dropped))


def compare(o: CompareOptions) -> int:
    """``mjquad compare``. Returns the exit status: 0 when the campaign is finished (failed runs
    are results), 5 when some runs could not write their files (``io_error``: not finished, a
    resume runs them), 130 after an interrupt. Bad input and a failing ``--plugin`` raise
    ConfigError (exit 2).
    """
    if o.address is not None and o.executor != "ray":
        raise ConfigError("--address", "only with --executor ray")
    spec = drop_outside_envelope(build_spec(o))
    try:
        res = run_campaign(spec, out_dir=o.out, executor=o.executor, workers=o.workers, address=o.address, video=o.video,
                           video_seed=o.video_seed, video_size=o.video_size, video_fps=o.video_fps, report=o.report,
                           progress=False if o.quiet else None, rebuild=o.rebuild)
    except KeyboardInterrupt:  # run_campaign said what is kept, in one line
        return ExitStatus.INTERRUPTED.code
    if not o.quiet:
        print(summary_text(res, spec))
    io = [f for f in res.failed if f[3] == ExitStatus.IO_ERROR.label]
    if io:
        sc, c, seed, _, msg = io[0]
        print(f"mjquad: error: {len(io)} run(s) could not write their files and are not finished "
              f"({run_dir(res.out_dir, sc, c, seed=seed)}: {msg}); free some space and run the same command again to resume",
              file=sys.stderr)
        return ExitStatus.IO_ERROR.code
    return 0
