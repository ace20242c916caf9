"""Running a campaign: the runs (:func:`run_campaign`), then its tables, plots, videos and
report, each written atomically.

**Failures are results.** A run that diverges or whose controller fails writes its directory
as usual (``metrics.json`` says ``diverged`` / ``controller_failed``). A run that raises writes
``metrics.json`` with ``exit_status`` ``error`` (``config_error`` for bad input) and the
traceback in ``error.txt``; a run whose worker process dies gets ``exit_status`` ``crashed``,
written by the campaign, with how the worker died. Either way the campaign goes on, and the run
counts as a failure in the tables. A run that cannot write its files (any OSError in the run's
writes) is recorded as ``io_error``; it is *not* a result (the resume rule of
:mod:`mjquad.campaign.rundir`).

**Workers that cannot start or a plugin that fails.** A ``--plugin`` that fails to import
stops everything with one line that names it and carries its own message (a ConfigError): in
the campaign's process before anything runs, and in the workers as soon as the first run
reports it; no run is recorded for it, and the runs finished before are kept. Workers that die
before they could run anything raise :class:`~mjquad.campaign.executors.WorkersCouldNotStart`.
"""

from __future__ import annotations

import dataclasses
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from mjquad import control
from mjquad.campaign import report as report_mod
from mjquad.campaign.aggregate import aggregate, collect
from mjquad.campaign.agile import agile_document, agile_table, parameter_sweeps, point_results
from mjquad.campaign.cluttered import cluttered_document, cluttered_table, pools
from mjquad.campaign.document import Paragraph, Strong, to_csv, to_markdown
from mjquad.campaign.executors import (
    WorkerCrashed,
    WorkersCouldNotStart,
    check_executor,
    make_executor,
)
from mjquad.campaign.headline import headline_document
from mjquad.campaign.physics import physics_paragraph
from mjquad.campaign.plots import SWEEP_PLOT, write_overlay_plots, write_sweep_plot
from mjquad.campaign.rundir import (
    campaign_data,
    clear_partial,
    default_campaign_dir,
    is_finished,
    is_io_error,
    scan_runs,
    sweep,
    write_campaign_dir,
    write_failure_record,
    write_shipped,
)
from mjquad.campaign.spec import CampaignSpec, Job
from mjquad.campaign.tables import results_document, results_table, runs_table
from mjquad.campaign.timing_tables import timing_document, timing_table
from mjquad.campaign.video import DEFAULT_TILE_SIZE, DEFAULT_VIDEO_FPS, make_videos
from mjquad.campaign.worker import (
    JobResult,
    PluginFailed,
    check_not_bootstrapping,
    execute,
)
from mjquad.control.plugins import load_plugins
from mjquad.errors import ConfigError, ExitStatus, describe, warn
from mjquad.files import DirectoryLock, atomic_write_text, prepare_out_dir

__all__ = [
    "CampaignResult",
    "write_results",
    "run_campaign",
    "summary_text",
]


@dataclasses.dataclass
class CampaignResult:
    """What :func:`run_campaign` did."""

    out_dir: Path
    total: int
    skipped: int  # finished before this call (resumed)
    executed: int
    failed: list[tuple[str, str, int, str, str]]  # (scenario, controller, seed, status, message) of the runs that did not succeed
    runs_wall_s: float  # wall time of the runs stage of this call
    workers: int
    executor: str
    outputs: dict[str, str] = dataclasses.field(default_factory=dict)

    @property
    def runs_per_minute(self) -> float | None:
        return 60.0 * self.executed / self.runs_wall_s if self.executed and self.runs_wall_s > 0 else None


def _record(job: Job, res: Any) -> tuple[ExitStatus, str]:
    """Write what the campaign must write for a job's outcome; returns (status, message)."""
    if isinstance(res, JobResult):
        if res.files is not None:
            try:
                write_shipped(job, res.files)
            except OSError as e:  # the run stays unfinished and is redone next time
                msg = describe(e)
                warn(f"cannot write {job.run_dir}: {msg}")
                return ExitStatus.IO_ERROR, msg
        return res.exit_status, res.message
    status = ExitStatus.CRASHED if isinstance(res, WorkerCrashed) else ExitStatus.IO_ERROR if is_io_error(res) else ExitStatus.ERROR
    msg = describe(res)
    out = Path(job.run_dir)
    try:
        clear_partial(out)
        write_failure_record(out, job, status, message=msg, traceback_text="".join(traceback.format_exception(type(res), res, res.__traceback__)))
    except OSError as e:  # the run stays unfinished and is redone next time
        warn(f"cannot record {job.label}: {describe(e)}")
        status = ExitStatus.IO_ERROR
    return status, msg


def _bar(total: int, initial: int, progress: bool | None):
    if not (sys.stderr.isatty() if progress is None else progress):
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=total, initial=initial, unit="run", desc="campaign", file=sys.stderr)


def _check_controllers(spec: CampaignSpec) -> None:

    for c in spec.controllers:
        control.resolve(c.spec, where="--controllers")  # the name, and a variant's keys and bounds


def _call_paragraph(result: CampaignResult, ex: Any) -> Paragraph:
    if not result.executed:
        return (f"Nothing to run: all {result.total} runs were finished before.",)
    how = ex.describe() if hasattr(ex, "describe") else f"{result.workers} worker(s), {result.executor} executor"
    kept = f"; {result.skipped} finished runs kept from before." if result.skipped else "."
    return (f"{result.executed} runs in {result.runs_wall_s:.1f} s with {how}: ", Strong(f"{result.runs_per_minute:.1f} runs/min"), kept)


def write_results(root: Path, spec: CampaignSpec, result: CampaignResult, *, ex: Any, report: bool, phase: list[str],
                  video: bool, video_seed: int, video_size, video_fps: float, workers: int | None) -> None:
    """The outputs of a campaign from its run directories: table.csv, table.md, runs.csv,
    timing.csv, timing.md, plots, videos, report.html (``phase[0]`` says which is being made).
    """
    phase[0] = "tables"
    rows = collect(root, spec)
    result.failed[:] = [(r.scenario, r.controller, r.seed, r.status, r.message) for r in rows if not r.success]
    agg = aggregate(rows, spec)
    results = results_document(spec, agg, rows, physics=physics_paragraph(root, spec))
    for name, text in (("table.csv", to_csv(results_table(agg))), ("table.md", to_markdown(results)),
                       ("runs.csv", to_csv(runs_table(rows)))):
        atomic_write_text(root / name, text)
        result.outputs[name] = str(root / name)
    sweeps = parameter_sweeps(spec)
    agile = agile_document(sweeps, rows, agg, outside=spec.outside_envelope) if sweeps else None
    if agile is not None:
        for name, text in (("agile.csv", to_csv(agile_table(sweeps, rows, agg))), ("agile.md", to_markdown(agile))):
            atomic_write_text(root / name, text)
            result.outputs[name] = str(root / name)
    pooled = pools(spec)
    if pooled:
        for name, text in (("cluttered.csv", to_csv(cluttered_table(pooled, rows, agg))),
                           ("cluttered.md", to_markdown(cluttered_document(pooled, rows, agg)))):
            atomic_write_text(root / name, text)
            result.outputs[name] = str(root / name)
    tt = timing_table(rows, agg)
    timing = timing_document(tt, _call_paragraph(result, ex))
    for name, text in (("timing.csv", to_csv(tt)), ("timing.md", to_markdown(timing))):
        atomic_write_text(root / name, text)
        result.outputs[name] = str(root / name)
    phase[0] = "plots"
    result.outputs.update(write_overlay_plots(root, spec, video_seed))
    if sweeps:
        p = write_sweep_plot(root / "plots" / f"{SWEEP_PLOT}.png", sweeps, [point_results(sw, rows, agg) for sw in sweeps],
                             controllers=spec.labels)
        result.outputs[f"plot {SWEEP_PLOT}"] = str(p)
    if video:
        phase[0] = "videos"
        result.outputs.update(make_videos(root, spec, video_seed, tile_size=video_size, fps=video_fps, workers=workers))
    if report:
        phase[0] = "report"
        result.outputs["report"] = str(report_mod.write_report(root, spec, headline_document(spec, agg, rows), results=results, timing=timing,
                                                               video_seed=video_seed, agile=agile))


def run_campaign(
    spec: CampaignSpec,
    out_dir: Path | None = None,
    executor: str | Any = "local",
    *,
    workers: int | None = None,
    address: str | None = None,
    video: bool = True,
    video_seed: int | None = None,
    video_size: tuple[int, int] = DEFAULT_TILE_SIZE,
    video_fps: float = DEFAULT_VIDEO_FPS,
    report: bool = True,
    progress: bool | None = None,
    rebuild: bool = False,
) -> CampaignResult:
    """Run (or resume) a campaign and write its results (see :mod:`mjquad.campaign`).

    Args:
        spec: what to fly.
        out_dir: the campaign directory (default ``campaigns/compare-<UTC time>``); one that
            holds a campaign is resumed.
        executor: ``"local"``, ``"ray"`` or an executor object (``imap``, ``close``, ``ship``).
        workers: local worker processes (default one per core); with Ray, at most this many
            runs in flight (and a local Ray instance's CPUs).
        address: a Ray cluster (with ``executor="ray"``); None starts a local instance.
        video: write the side-by-side videos.
        video_seed: the seed the videos show (default the campaign's first).
        video_size: one video tile's (width, height) [px].
        video_fps: the videos' frame rate [1/s].
        report: write report.html.
        progress: a progress bar on stderr (default: when stderr is a terminal).
        rebuild: a campaign directory whose campaign.json is missing or damaged is rebuilt from
            ``spec`` (:func:`~mjquad.campaign.rundir.campaign_data`); its runs that are ``spec``'s are kept.

    Raises ConfigError for bad input before anything runs, and for a ``--plugin`` that fails in
    the workers (the campaign stops; finished runs are kept); ``WorkersCouldNotStart`` when no
    worker could start; KeyboardInterrupt after stopping the workers (finished runs are kept),
    having said so in one line. Called while a spawned worker imports the main script (the call
    is not guarded by ``if __name__ == "__main__":``), it ends that worker at once; the
    campaign's own process then prints one line saying so and exits with status 2
    (``SystemExit``).
    """
    check_not_bootstrapping()
    load_plugins(spec.plugins)
    _check_controllers(spec)
    if video_seed is None:
        video_seed = spec.seeds[0]
    elif video_seed not in spec.seeds:
        raise ConfigError("--video-seed", f"expected one of the campaign's seeds {list(spec.seeds)}, got {video_seed}")
    if isinstance(executor, str):
        check_executor(executor, address)
    root = Path(out_dir) if out_dir is not None else default_campaign_dir()
    data = campaign_data(root, spec, video_seed, rebuild=rebuild)
    ex = make_executor(executor, workers, address, plugins=spec.plugins) if isinstance(executor, str) else executor
    try:
        prepare_out_dir(root)
        lock = DirectoryLock(root)  # one campaign process per directory; the kernel frees it if this one dies
    except BaseException:
        ex.close(cancel=True)
        raise
    try:
        return _run_locked(spec, root, data, ex, workers=workers, video=video, video_seed=video_seed, video_size=video_size,
                           video_fps=video_fps, report=report, progress=progress)
    finally:
        lock.release()


def _run_locked(spec: CampaignSpec, root: Path, data: dict, ex, *, workers, video, video_seed, video_size,
                video_fps, report, progress) -> "CampaignResult":
    """:func:`run_campaign` in its locked directory, with its executor ``ex``."""
    bar = None
    held = None  # the SIGINT handler _hold_sigint replaced, while an interrupt is being handled
    ok = False
    jobs = spec.jobs(root, ship=ex.ship)
    t0 = time.perf_counter()

    def say(line: str) -> None:  # the campaign's own status lines (interrupted, stopped): stderr, as they happen
        print(line, file=sys.stderr)

    def finished() -> int:
        return sum(1 for j in jobs if is_finished(Path(j.run_dir)))

    try:
        write_campaign_dir(root, data)
        for d in (root, root / "plots", root / "video"):
            sweep(d, frame_dirs=d.name == "video")
        todo = scan_runs(root, jobs, say)
        skipped = len(jobs) - len(todo)
        bar = _bar(len(jobs), skipped, progress)
        t0 = time.perf_counter()
        nfail = 0
        for job, res in ex.imap(execute, todo):
            if isinstance(res, PluginFailed):
                raise ConfigError(res.field, f"{res.message} (in a worker process); the campaign stopped: "
                                             f"{finished()} of {len(jobs)} runs are finished and kept in {root}/")
            status, msg = _record(job, res)
            if status is not ExitStatus.COMPLETED:
                nfail += 1
                line = f"mjquad: run {job.label}: {status.label}" + (f" ({msg})" if msg else "")
                if bar is not None:
                    bar.write(line, file=sys.stderr)
                else:
                    say(line)
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"{nfail} failed" if nfail else "")
        ok = True
    except KeyboardInterrupt:
        held = _hold_sigint()  # the user asked to stop: a second Ctrl-C must not cut the cleanup short
        say(f"mjquad: campaign interrupted: {finished()} of {len(jobs)} runs finished and kept in {root}/; "
             "run the same command again to resume")
        raise
    except WorkersCouldNotStart as e:
        if not e.unguarded:
            raise
        say(f"mjquad: error: {e}")
        raise SystemExit(ExitStatus.CONFIG_ERROR.code) from None
    finally:
        if bar is not None:
            bar.close()
        ex.close(cancel=not ok)
        _release_sigint(held)
    result = CampaignResult(root, len(jobs), skipped, len(todo), [], time.perf_counter() - t0,
                            getattr(ex, "workers", 1), getattr(ex, "name", "custom"))
    phase = ["tables"]
    try:
        write_results(root, spec, result, ex=ex, report=report, phase=phase, video=video, video_seed=video_seed, video_size=video_size,
                      video_fps=video_fps, workers=workers)
    except KeyboardInterrupt:
        held = _hold_sigint()
        try:
            say(f"mjquad: campaign interrupted while making the {phase[0]}: {finished()} of {len(jobs)} runs finished and kept "
                f"in {root}/; run the same command again to finish")
        finally:
            _release_sigint(held)
        raise
    return result


def _hold_sigint():
    """Ignore SIGINT from now on (in the main thread; elsewhere nothing): returns the handler to
    restore with :func:`_release_sigint`, or None.
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGINT, signal.SIG_IGN)


def _release_sigint(held) -> None:
    """Restore the SIGINT handler :func:`_hold_sigint` replaced (None: nothing to do)."""
    import signal

    if held is not None:
        signal.signal(signal.SIGINT, held)


def summary_text(res: CampaignResult, spec: CampaignSpec) -> str:
    """What ``mjquad compare`` prints at the end: the counts and the success per cell."""
    lines = [f"campaign {res.out_dir}/: {res.total} runs ({res.executed} run now, {res.skipped} kept from before), "
             f"{len(res.failed)} did not succeed"]
    failed = {(a, b, c) for a, b, c, _, _ in res.failed}
    for s in spec.scenarios:
        label, vehicle = spec.origin(s)
        cells = [f"{c} {sum((s.name, c, sd) not in failed for sd in spec.seeds)}/{len(spec.seeds)}" for c in spec.labels]
        lines.append(f"  {label} ({vehicle}): success " + ", ".join(cells))
    rep = res.outputs.get("report")
    lines.append(f"tables: {res.out_dir}/table.md, table.csv, timing.md" + (f"; report: {rep}" if rep else ""))
    return "\n".join(lines)

