"""One flight, end to end: scenario → model → loop → log → metrics, plots, video on disk.

A run directory holds:

- ``scenario.toml``: the resolved scenario (with each vehicle's controller and the complete
  values of its parameters), enough to rebuild the identical model and controllers for
  ``mjquad render`` and re-runs;
- ``scene.xml``: the composed MJCF (open it in MuJoCo's viewer);
- ``vehicles/<name>/``, ``trajectories/<name>/``: copies of the users' vehicle files and of the
  trajectories' CSV files, which the resolved scenario points to;
- ``log.npz``: the :class:`~mjquad.simulation.log.Log` (time, states, references, commands, rotor thrusts,
  qpos at every physics step for replay);
- ``metrics.json``: see :mod:`mjquad.flight.metrics` and :func:`run`;
- the plots (``*.png``) and ``video.mp4`` (and ``video.gif`` on request).

Input is validated completely before anything is written; the output directory is probed
before the flight. A flight that stops early (divergence, controller failure, interrupt) still
writes everything it recorded.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import platform
from importlib.metadata import version
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from mjquad import video
from mjquad.errors import ConfigError, ExitStatus, RenderUnavailable, one_line, warn
from mjquad.figures import FIGURE_SETS
from mjquad.figures.sets import run_figures
from mjquad.files import (
    atomic_path,
    atomic_write_text,
    claim_run_dir,
    deferred_interrupts,
    describe_os_error,
    read_metrics,
    remove_leftovers,
    unique_dir,
)
from mjquad.flight.metrics import finite_or_none, formation_metrics, merge_solver_stats, overrun_ticks, percentiles_us, success, vehicle_metrics
from mjquad.model.world import build_scenario_world
from mjquad.scenario import Scenario, scenario_from_dict, to_toml
from mjquad.scenario.files import read_scenario_bytes, with_vehicle_paths
from mjquad.scenario.vehicles import check_vehicle_files, copy_vehicle_files, is_builtin, resolve_path
from mjquad.simulation.log import Log, check_log_shapes
from mjquad.simulation.prepare import Prepared, make_controllers, make_references, prepare, resolve_controllers
from mjquad.simulation.simulator import Simulator

__all__ = [
    "RunResult",
    "default_out_dir",
    "simulate",
    "controller_stats",
    "compute_metrics",
    "write_plots",
    "check_camera",
    "write_video",
    "check_figures",
    "OutputsInterrupted",
    "VEHICLES_DIR",
    "TRAJECTORIES_DIR",
    "PENDING",
    "write_metrics",
    "run",
    "load_run",
    "vehicle_summary",
]



def check_figures(figures: str, where: str = "figures") -> None:
    """A ConfigError unless ``figures`` is one of :data:`mjquad.figures.FIGURE_SETS`."""
    if figures not in FIGURE_SETS:
        raise ConfigError(where, f"expected one of {', '.join(FIGURE_SETS)}, got {figures!r}")


@dataclasses.dataclass
class RunResult:
    """What :func:`run` produced."""

    out_dir: Path
    status: ExitStatus
    metrics: dict[str, Any]
    log: Log


def default_out_dir(s: Scenario, controller_names: Sequence[str]) -> Path:
    """runs/<scenario>-<controller>-<UTC time>[-n], never an existing directory."""
    return unique_dir(Path("runs"), f"{s.name}-{'+'.join(sorted(set(controller_names)))}")


def simulate(prep: Prepared, progress: bool | None = None) -> tuple[Log, Simulator]:
    """Fly a prepared flight with its controllers: :meth:`mjquad.simulation.simulator.Simulator.run`, the step
    API of :class:`mjquad.simulation.simulation.Simulation` stepped to the end (seed ``prep.seed``).
    """
    s = prep.scenario
    sim = Simulator(
        prep.world,
        prep.controllers,
        prep.references,
        starts=[v.start for v in s.vehicles],
        duration_s=s.duration_s,
        control_dt_s=s.control_dt_s,
        rng=np.random.default_rng(prep.seed),
        progress=progress,
        disturbances=s.disturbances,
        seed=prep.seed,
        timing=s.timing,
    )
    return sim.run(), sim


def _jsonable(x: Any) -> Any:
    """numpy arrays and scalars as JSON's lists and numbers (for a controller's stats)."""
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"{type(x).__name__} is not JSON-serialisable")


def controller_stats(c: Any) -> tuple[dict[str, Any], str]:
    """(``c.stats()`` as JSON data, "") or, when it raises or returns what JSON cannot hold,
    ({"stats_error": why}, why): a controller's bug never loses the flight's metrics.
    """
    try:
        st = c.stats()
        if not isinstance(st, dict):
            raise TypeError(f"stats() returned {type(st).__name__}, expected a dict")
        converted = []

        def hook(x: Any) -> Any:
            converted.append(x)
            return _jsonable(x)

        text = json.dumps(st, default=hook)  # raises for what JSON cannot hold
        return (json.loads(text) if converted else st), ""
    except (Exception, SystemExit) as e:
        why = f"stats() raised {type(e).__name__}: {one_line(str(e))}"
        return {"stats_error": why}, why


def compute_metrics(prep: Prepared, log: Log, sim: Simulator) -> dict[str, Any]:
    """The run's metrics (the content of ``metrics.json``) from its flight log and simulator."""
    s = prep.scenario
    out: dict[str, Any] = {
        "scenario": s.name,
        "controller": prep.controller_names[0] if len(set(prep.controller_names)) == 1 else "+".join(prep.controller_names),
        "seed": prep.seed,
        "exit_status": log.exit_status.label,
        "message": log.message,
        "sim_time_s": len(log.qpos) * log.physics_dt_s,
        "wall_time_s": sim.wall_time_s,
        "realtime_factor": (len(log.qpos) * log.physics_dt_s / sim.wall_time_s) if sim.wall_time_s > 0 else None,
        "physics_dt_s": log.physics_dt_s,
        "control_dt_s": log.control_dt_s,
        "vehicles": {},
    }
    all_times = []
    for i, (v, h, p) in enumerate(zip(s.vehicles, prep.world.handles, prep.world.vehicles)):
        vm = vehicle_metrics(v.name, i, log, scenario=s, params=p, qpos_adr=h.qpos_adr)
        vm["controller"] = prep.controller_names[i]
        vm["vehicle"] = {
            "name": v.vehicle,
            "mass_kg": p.mass_kg,
            "layout": p.layout,
            "thrust_to_weight": p.thrust_to_weight,
            "hull_radius_m": p.radius_m,
            "notes": list(prep.world.notes[i]) if prep.world.notes else [],
        }
        times = sim.compute_time_s[:, i] if len(sim.compute_time_s) else np.zeros(0)
        st, failed = controller_stats(prep.controllers[i])
        if failed and log.exit_status is ExitStatus.COMPLETED:  # the flight is kept; the run is the controller's failure
            out["exit_status"] = ExitStatus.CONTROLLER_FAILED.label
            out["message"] = f"after the flight: {v.name}: {failed}"
        # wall time of the controller's compute per control tick (time.perf_counter, monotonic)
        st.update({f"solve_time_{k}": v_ for k, v_ in percentiles_us(times).items()})
        st["solve_time_overrun_ticks"] = overrun_ticks(times, log.control_dt_s)
        vm["solver"] = st
        if log.control_delay_steps is not None:  # the delays applied to this vehicle's commands [s]
            dly = log.control_delay_steps[:, i] * log.physics_dt_s
            vm["control_delay_mean_s"] = float(dly.mean()) if len(dly) else None
            vm["control_delay_max_s"] = float(dly.max()) if len(dly) else None
        all_times.append(times)
        out["vehicles"][v.name] = vm
    out["controllers"] = {v.name: {"name": n, "params": dict(p)}
                          for v, n, p in zip(s.vehicles, prep.controller_names, prep.controller_params)}
    cat = np.concatenate(all_times) if all_times else np.zeros(0)
    # counts over every vehicle (each vehicle's own block stays in vehicles.<name>.solver);
    # timings are pooled over all vehicles' ticks
    solver = merge_solver_stats([{k: x for k, x in vm["solver"].items() if not k.startswith("solve_time")}
                                 for vm in out["vehicles"].values()])
    solver.update({f"solve_time_{k}": v_ for k, v_ in percentiles_us(cat).items()})
    solver["solve_time_overrun_ticks"] = overrun_ticks(cat, log.control_dt_s)
    out["solver"] = solver
    if sim.timing_stats is not None:
        out["timing"] = sim.timing_stats
    if s.formation is not None:
        out["formation"] = formation_metrics(log, s, prep.world)
    out["success"], out["success_reason"] = success(out)
    out["versions"] = {
        "mjquad": version("mjquad"),
        "mujoco": version("mujoco"),
        "dm-control": version("dm-control"),
        "osqp": version("osqp"),
        "numpy": version("numpy"),
        "python": platform.python_version(),
    }
    return finite_or_none(out)


def write_plots(prep: Prepared, log: Log, out: Path, *, formats: Sequence[str] = ("png",),
                compute_time_s: np.ndarray | None = None, figures: str = "all") -> dict[str, str]:
    """Every figure of the flight (:func:`mjquad.figures.sets.run_figures`: the thesis' figures and the
    standard ones) in each of ``formats`` (png, pdf, svg); returns figure key → file name (first
    format). ``compute_time_s``: the controllers' compute time per tick (K, V) [s], the
    Simulator's ``compute_time_s`` (not part of the Log); without it no compute-time figure.
    ``figures``: ``all``, ``thesis`` for the thesis' figures only, or ``none`` (nothing drawn,
    ``{}``; :data:`mjquad.figures.FIGURE_SETS`).
    """
    if figures not in FIGURE_SETS:
        raise ValueError(f"figures: expected one of {FIGURE_SETS}, got {figures!r}")
    if figures == "none":
        return {}

    refs = make_references(prep.scenario)
    return run_figures(log, prep.scenario, refs, params=prep.world.vehicles, controller_names=prep.controller_names, controllers=prep.controllers,
                             out=out, formats=formats, compute_time_s=compute_time_s, standard=figures == "all")


def check_camera(model, camera: str) -> None:
    """:func:`mjquad.video.check_camera`, before anything is flown or written (the video module,
    and its renderer, are imported only when asked for).
    """
    video.check_camera(model, camera)


def write_video(prep: Prepared, log: Log, out: Path, *, gif: bool = False, size=(640, 480), fps: float = 30.0,
                full_look: bool = False, camera: str | None = None) -> str:
    """Render the video of a saved run into ``out``; returns a description for metrics.json.

    When this process cannot render (MUJOCO_GL is read once, at ``import mujoco``) and
    libOSMesa can be found, the run directory is re-rendered by ``mjquad render`` in a child
    process with ``MUJOCO_GL=osmesa``, and the user is told. Otherwise, or when that fails too,
    RenderUnavailable carries one line saying what to install.
    """
    try:
        video.check_backend()
    except RenderUnavailable as e:
        return _render_with_osmesa(out, e, gif, size, fps, full_look, camera)
    s = prep.scenario
    wps = [np.array([v.start, *v.waypoints]) if v.waypoints else np.zeros((0, 3)) for v in s.vehicles]
    view = camera or video.DEFAULT_CAMERA
    frames = video.render_frames(
        prep.world.model,
        log,
        wps,
        qpos_adr=[h.qpos_adr for h in prep.world.handles],
        label=s.name,
        size=size,
        fps=fps,
        camera=view,
        chase=f"{s.vehicles[0].name}/chase" if view != "chase" else None,
        full_look=full_look,
        hull_radius_m=[p.radius_m for p in prep.world.vehicles],
        obstacles=s.obstacles,
        key=[f"{v.name}: {c}" for v, c in zip(s.vehicles, prep.controller_names)],
    )
    n = video.write_video(frames, out / "video.mp4", fps=fps, gif_path=(out / "video.gif") if gif else None,
                          duration_s=len(log.qpos) * log.physics_dt_s)
    return f"video.mp4 ({n} frames, {size[0]}x{size[1]} at {fps:g} fps, {view} view)"


def _render_with_osmesa(out: Path, err: RenderUnavailable, gif: bool, size, fps: float, full_look: bool,
                        camera: str | None = None) -> str:
    """This process cannot render: re-render ``out`` with OSMesa in a child process (saying so),
    or raise RenderUnavailable with one line saying what to install.
    """
    backend = getattr(err, "backend", os.environ.get("MUJOCO_GL", ""))
    cause = getattr(err, "cause", str(err))
    if backend == "osmesa":  # this is the fallback (or the user's choice): nothing left to try
        raise err
    if not video.osmesa_available():
        raise RenderUnavailable(video.unavailable_message(backend, cause, "cannot start: libOSMesa is not installed")) from None
    warn(f"MUJOCO_GL={backend or '(unset)'} cannot render here ({cause}); rendering with OSMesa (software) in a child process")
    extra = (["--video-size", f"{size[0]}x{size[1]}", "--fps", f"{fps:g}"] + (["--gif"] if gif else [])
             + (["--full-look"] if full_look else []) + (["--camera", camera] if camera else []))
    r = video.render_in_subprocess(out, "osmesa", extra)
    if r.returncode != 0:
        last = next((ln.strip() for ln in reversed(r.stderr.splitlines()) if ln.strip()), f"exit status {r.returncode}")
        raise RenderUnavailable(video.unavailable_message(backend, cause, f"failed too ({last[:200]})")) from None
    warn("rendered the video with OSMesa")
    return f"video.mp4 ({size[0]}x{size[1]} at {fps:g} fps, rendered with OSMesa)"


class OutputsInterrupted(KeyboardInterrupt):
    """An interrupt after the flight, while its plots or video were made; the log and the
    flight's metrics are on disk in ``out_dir``.
    """

    def __init__(self, out_dir: Path, phase: str):
        super().__init__(f"interrupted while writing the {phase}")
        self.out_dir, self.phase = out_dir, phase


#: Folder of a run directory that holds copies of the users' vehicle files.
VEHICLES_DIR = "vehicles"


def _ship_vehicle(v, out: Path) -> str:
    """A user's vehicle file copied into the run directory (with what it includes); returns the
    path the resolved scenario records (relative to the run directory). Built-ins keep their name.
    """
    if is_builtin(v.vehicle):
        return v.vehicle
    dest = copy_vehicle_files(resolve_path(v.vehicle), out / VEHICLES_DIR / v.name)
    return str(dest.relative_to(out))


#: Folder of a run directory that holds copies of the trajectories' CSV files.
TRAJECTORIES_DIR = "trajectories"


def _ship_trajectory(v, out: Path):
    """A vehicle's trajectory with its CSV file copied into the run directory
    (``trajectories/<vehicle>/<file name>``) and the path recorded relative to it; other kinds
    (and vehicles without a trajectory) are returned as they are.
    """
    import shutil


    tr = v.trajectory
    if tr is None or tr.kind != "csv":
        return tr
    src = Path(tr.file)
    dest = out / TRAJECTORIES_DIR / v.name / src.name
    dest.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(dest) as tmp:
        shutil.copyfile(src, tmp)
    return dataclasses.replace(tr, file=dest.relative_to(out).as_posix())


#: ``metrics["figures"]`` / ``metrics["video"]`` while they are being made (metrics.json is
#: written before them, so a later interrupt or failure cannot lose the flight's numbers).
PENDING = "pending"


def write_metrics(out: Path, metrics: dict[str, Any]) -> None:
    """metrics.json, atomically (strict JSON: non-finite numbers are already ``null``)."""
    atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=2, allow_nan=False) + "\n")


def run(
    s: Scenario,
    controller: str | None = None,
    out_dir: Path | None = None,
    *,
    seed: int = 0,
    video: bool = True,
    gif: bool = False,
    progress: bool | None = None,
    video_size=(640, 480),
    video_fps: float = 30.0,
    full_look: bool = False,
    params: Sequence[str] = (),
    figure_formats: Sequence[str] = ("png",),
    camera: str | None = None,
    figures: str = "all",
    overwrite: bool = False,
) -> RunResult:
    """Fly a scenario and write its run directory (see the module docstring).

    One directory holds one run (:func:`mjquad.files.claim_run_dir`): ``out_dir`` new or empty,
    or holding another run only with ``overwrite`` (its files are removed first); never a folder
    of other files; locked while this run writes into it, so a second process refuses at once.

    Order of the writes, each atomic (temporary name, then rename): ``scenario.toml`` and
    ``scene.xml``; the flight; ``log.npz`` and ``metrics.json`` (SIGINT/SIGTERM held meanwhile,
    :class:`~mjquad.files.deferred_interrupts`); the plots; the video. ``metrics.json`` is
    rewritten after the plots and after the video to say what they produced. So:

    - an interrupt during the flight keeps the partial log, its metrics and the plots, and skips
      the video (``mjquad render RUN_DIR`` makes it later); ``result.status`` is ``interrupted``;
    - an interrupt after the flight (plots, video) keeps the log and the flight's metrics, which
      then say ``"figures"``/``"video"``: ``"interrupted"``, and raises KeyboardInterrupt;
    - a failed write after the flight (a full disk) keeps what was written, records
      ``"output_error"`` in metrics.json when it still can, and raises the OSError, which names
      the file;
    - temporary files of this process are removed on every exit path.

    ``figures`` (keyword-only): ``all`` (the thesis' and the standard figures), ``thesis`` (the
    thesis' only) or ``none`` (no figure, nothing else changes: ``metrics["figures"]`` is ``{}``);
    each figure costs about half a second to draw, so a campaign's runs and the tests that do
    not look at figures fly without them.

    ``controller`` (a name or spec) and ``params`` (``--param`` items) as in
    :func:`resolve_controllers`; the complete values flown go into ``scenario.toml`` and
    ``metrics.json`` (``controllers``).
    """
    check_figures(figures)  # bad input: refused before anything is flown or written
    prep = prepare(s, controller, seed, render_size=video_size, params=params)
    if camera is not None:  # bad input: refused before anything is flown or written
        check_camera(prep.world.model, camera)
    for i, v in enumerate(s.vehicles):  # what the run directory will copy: refused before it is claimed
        if not is_builtin(v.vehicle):
            check_vehicle_files(resolve_path(v.vehicle, f"vehicles[{i}].vehicle"), f"vehicles[{i}].vehicle", beside=True)
    out = Path(out_dir or default_out_dir(s, prep.controller_names))
    lock = claim_run_dir(out, overwrite=overwrite)
    try:
        resolved = dataclasses.replace(
            s, vehicles=tuple(dataclasses.replace(v, controller=c, controller_params=tuple(p.items()),
                                                  vehicle=_ship_vehicle(v, out), trajectory=_ship_trajectory(v, out))
                              for v, c, p in zip(s.vehicles, prep.controller_names, prep.controller_params))
        )
        notes = [f"{v.name} ({v.vehicle}): {n}" for v, ns in zip(s.vehicles, prep.world.notes) for n in ns]
        atomic_write_text(out / "scenario.toml", to_toml(resolved.to_dict(), [f"resolved scenario of this run (seed {seed})", *notes]))
        atomic_write_text(out / "scene.xml", prep.world.to_xml())
        log, sim = simulate(prep, progress)
        with deferred_interrupts():
            metrics = compute_metrics(prep, log, sim)
            metrics["figures"] = PENDING
            metrics["video"] = PENDING if video else "skipped (--no-video)"
            try:
                log.save(out / "log.npz")
            except OSError as e:  # keep the numbers if the (small) metrics file still fits
                metrics["output_error"] = describe_os_error(e)
                metrics["figures"] = metrics["video"] = "not made"
                with contextlib.suppress(OSError):
                    write_metrics(out, metrics)
                raise
            write_metrics(out, metrics)
        _write_outputs(prep, log, out, metrics, video and log.exit_status is not ExitStatus.INTERRUPTED,
                       figure_kw={"formats": tuple(figure_formats), "compute_time_s": sim.compute_time_s, "figures": figures},
                       gif=gif, size=video_size, fps=video_fps, full_look=full_look, camera=camera)
    finally:
        remove_leftovers(out)
        lock.release()
    # a controller that failed after the flight (its stats) makes the run its failure (exit 4)
    return RunResult(out, ExitStatus.from_label(metrics["exit_status"]) or log.exit_status, metrics, log)


def _write_outputs(prep: Prepared, log: Log, out: Path, metrics: dict[str, Any], video: bool, figure_kw=None, **video_kw) -> None:
    """Plots, then the video, recording each in metrics.json as it is done (see :func:`run`)."""
    phase = "figures"
    try:
        metrics["figures"] = write_plots(prep, log, out, **(figure_kw or {}))
        write_metrics(out, metrics)
        phase = "video"
        if log.exit_status is ExitStatus.INTERRUPTED and metrics["video"] == PENDING:
            metrics["video"] = f"skipped (the flight was interrupted; `mjquad render {out}` renders it)"
        elif video:
            try:
                metrics["video"] = write_video(prep, log, out, **video_kw)
            except RenderUnavailable as e:
                metrics["video"] = _render_fallback(out, str(e), video_kw.get("gif", False))
        write_metrics(out, metrics)
    except KeyboardInterrupt:
        _record_stop(out, metrics, phase, "interrupted")
        raise OutputsInterrupted(out, phase) from None
    except OSError as e:
        metrics["output_error"] = describe_os_error(e)
        _record_stop(out, metrics, phase, f"failed: {metrics['output_error']}")
        raise


def _record_stop(out: Path, metrics: dict[str, Any], phase: str, what: str) -> None:
    """Mark the outputs not made (the phase that stopped and any still pending) in metrics.json."""
    for key in ("figures", "video"):
        if metrics.get(key) == PENDING or key == phase:
            metrics[key] = what if key == phase else "not made"
    with contextlib.suppress(OSError), deferred_interrupts():
        write_metrics(out, metrics)


def _render_fallback(out: Path, reason: str, gif: bool) -> str:
    """No video could be made (write_video already tried OSMesa): say why in one line; the run
    itself goes on.
    """
    warn(f"video unavailable: {reason}")
    return f"unavailable: {reason}"


def load_run(run_dir: Path) -> tuple[Prepared, Log]:
    """Rebuild a saved run's model and load its log (for ``mjquad render`` and ``mjquad view``).

    Every problem is a one-line ConfigError: ``run_dir`` not a directory or missing its files;
    ``scenario.toml`` not a regular file within :data:`~mjquad.scenario.limits.MAX_SCENARIO_FILE_BYTES`
    or unreadable; ``log.npz`` unreadable or not the log of this run's model
    (:func:`~mjquad.simulation.log.check_log_shapes`, naming the file).
    """
    import tomllib

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        what = "does not exist" if not run_dir.exists() else "is a file, not a directory"
        raise ConfigError("RUN_DIR", f"{str(run_dir)!r} {what}; expected a run directory (written by mjquad run)")
    toml = run_dir / "scenario.toml"
    try:
        data = tomllib.loads(read_scenario_bytes(toml, str(toml)).decode("utf-8"))
        log = Log.load(run_dir / "log.npz")
    except FileNotFoundError as e:
        raise ConfigError("RUN_DIR", f"{str(run_dir)!r} is not a run directory (missing {Path(e.filename).name})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(str(toml), f"unreadable scenario ({e})") from None
    except OSError as e:
        raise ConfigError(str(Path(e.filename or toml)), f"cannot read it: {e.strerror or e}") from None
    s = with_vehicle_paths(scenario_from_dict(data), run_dir)  # user vehicles, CSV files: copies in the run directory
    ctrl_names, values = resolve_controllers(s)  # the complete values the run recorded
    world = build_scenario_world(s)
    check_log_shapes(log, world, [v.name for v in s.vehicles], where=str(run_dir / "log.npz"))
    seed = int((read_metrics(run_dir) or {}).get("seed", 0))
    ctrls = make_controllers(ctrl_names, values)
    prep = Prepared(s, world, ctrl_names, ctrls, make_references(s, ctrls), seed, values)
    return prep, log


def _num(x: Any, fmt: str) -> str:
    """``x`` formatted, or ``n/a`` when the run has no such number (it stopped at its start)."""
    return "n/a" if x is None else format(x, fmt)


def vehicle_summary(metrics: dict[str, Any]) -> str:
    """A few lines for the terminal (a number the run could not measure reads ``n/a``)."""
    lines = [f"{metrics['scenario']} with {metrics['controller']}: {metrics['exit_status']}"
             + (f" ({metrics['message']})" if metrics.get("message") else "")
             + f", {metrics['sim_time_s']:.1f} s simulated"
             + (f" at {metrics['realtime_factor']:.3g}x real time" if metrics.get("realtime_factor") else "")]
    followers = (metrics.get("formation") or {}).get("followers", {})
    for name, v in metrics["vehicles"].items():
        if name in followers:
            f = followers[name]
            lines.append(
                f"  {name}: follows {f['target']}, error to its virtual point rms {_num(f['rms_error_m'], '.3f')} m, "
                f"max {_num(f['max_error_m'], '.3f')} m, max tilt {_num(v['max_tilt_deg'], '.1f')} deg, collisions {v['collisions']}"
            )
            continue
        if v.get("reference_kind") not in (None, "waypoints", "formation"):
            tr = v.get("tracking_rms_m")
            lines.append(
                f"  {name}: {v['reference_kind']}, tracking error after {v['settling_time_s']:g} s "
                + (f"rms {tr:.3f} m, max {_num(v['tracking_max_m'], '.3f')} m" if tr is not None
                   else "(none: the run ended before)")
                + f", max tilt {_num(v['max_tilt_deg'], '.1f')} deg, collisions {v['collisions']}"
            )
            continue
        lines.append(
            f"  {name}: waypoints {v['waypoints_reached']}/{v['waypoints_total']}, rmse {_num(v['rmse_m'], '.3f')} m, "
            f"max tilt {_num(v['max_tilt_deg'], '.1f')} deg, collisions {v['collisions']}"
            + (f", min clearance {v['min_clearance_m']:.3f} m" if v.get("min_clearance_m") is not None else "")
        )
    if metrics.get("formation"):
        lines.append(f"  formation: min separation {_num(metrics['formation']['min_separation_m'], '.3f')} m")
    return "\n".join(lines)
