"""The side-by-side video of a campaign: per scenario, every controller's run of one seed,
tiled in one frame.

Videos are rendered after the runs, in a fresh ``spawn`` worker pool on this machine, one task
per scenario; the campaign's own process never creates an OpenGL context. The raw frames go to
a hidden folder next to the video, removed on every exit path (the campaign removes it after
stopping the workers on an interrupt or an error); the video is encoded inside it and renamed
into place when complete.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from mjquad.campaign.aggregate import scheduled_waypoints
from mjquad.campaign.executors import (
    LocalExecutor,
    WorkersCouldNotStart,
    default_workers,
)
from mjquad.campaign.rundir import sweep
from mjquad.campaign.spec import CampaignSpec, run_dir
from mjquad.control.plugins import load_plugins
from mjquad.errors import ConfigError, ExitStatus, one_line, warn
from mjquad.files import fsync_replace, read_metrics
from mjquad.flight.metrics import success

__all__ = [
    "DEFAULT_TILE_SIZE",
    "DEFAULT_VIDEO_FPS",
    "MAX_TILE_COLUMNS",
    "VideoTask",
    "tile_grid",
    "render_tiled",
    "make_videos",
    "video_captions",
    "verdict_of",
]

#: Default tile size of the side-by-side video (width, height) [px] and its rate [frames/s].
DEFAULT_TILE_SIZE = (320, 240)
DEFAULT_VIDEO_FPS = 30.0
#: At most this many tiles side by side in one row of the video.
MAX_TILE_COLUMNS = 3


@dataclasses.dataclass(frozen=True)
class VideoTask:
    """The side-by-side video of one scenario (picklable; sent to a render worker)."""

    scenario: str
    runs: tuple[tuple[str, str], ...]  # (controller label, run directory)
    path: str
    tile_size: tuple[int, int]
    fps: float
    plugins: tuple[str, ...] = ()


def tile_grid(n: int) -> tuple[int, int]:
    """(columns, rows) of the video's grid for n tiles."""
    cols = max(1, min(n, MAX_TILE_COLUMNS))
    return cols, max(1, math.ceil(n / cols))


def render_tiled(task: VideoTask) -> str:
    """Render each controller's run of a cell and tile them in one frame. Runs in a worker.

    Each run is replayed with :func:`mjquad.video.render_frames` in turn (one OpenGL context
    at a time) into a raw frame file in a hidden folder next to the video
    (``.<scenario>_seed<N>-<random>``); the tiles are then composed frame by frame (a run that
    stopped early holds its last frame) and encoded with :func:`mjquad.video.write_video` in
    that folder; the video is renamed into place when complete and the folder removed (by
    :func:`make_videos` too, when this worker is stopped). Returns a one-line description.
    """
    from mjquad import video  # local: mujoco's renderer only when videos are made
    from mjquad.flight import runner  # local: the flight stack only in the video workers

    load_plugins(task.plugins)
    video.check_backend()
    w, h = task.tile_size
    path = Path(task.path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmpdir = Path(tempfile.mkdtemp(prefix=f".{path.stem}-", dir=path.parent))
    try:
        tiles: list[tuple[Path, int]] = []
        for c, rd in task.runs:
            raw = tmpdir / f"{len(tiles)}.raw"
            count = 0
            m = read_metrics(Path(rd)) or {}
            label = str(m.get("exit_status", "missing"))
            status = ExitStatus.from_label(label)
            if status is not None and status.flew and (Path(rd) / "log.npz").exists():
                prep, log = runner.load_run(Path(rd))
                s = prep.scenario
                # the run's verdict (success, collision, diverged, ...), by the campaign's success rule
                verdict = verdict_of(m, {v.name: scheduled_waypoints(v, s) for v in s.vehicles})
                wps = [np.array([v.start, *v.waypoints]) if v.waypoints else np.zeros((0, 3)) for v in s.vehicles]
                frames = video.render_frames(prep.world.model, log, wps, qpos_adr=[hd.qpos_adr for hd in prep.world.handles],
                                             label=[c], size=(w, h), fps=task.fps, chase=f"{s.vehicles[0].name}/chase")
                with open(raw, "wb") as f:
                    for fr in frames:
                        fr = video.draw_verdict(np.ascontiguousarray(fr, dtype=np.uint8), verdict)
                        f.write(fr.tobytes())
                        count += 1
            tiles.append((raw, count))
        n_frames = max([n for _, n in tiles] + [1])
        maps = [np.memmap(p, dtype=np.uint8, mode="r", shape=(n, h, w, 3)) if n else None for p, n in tiles]
        cols, rows = tile_grid(len(tiles))

        def frames():
            canvas = np.zeros((rows * h, cols * w, 3), np.uint8)
            for i in range(n_frames):
                for j, mm in enumerate(maps):
                    r, cc = divmod(j, cols)
                    if mm is not None:
                        canvas[r * h:(r + 1) * h, cc * w:(cc + 1) * w] = mm[min(i, len(mm) - 1)]
                yield canvas.copy()

        encoded = tmpdir / path.name  # encoded inside the frame folder, renamed into place when complete
        try:
            n = video.write_video(frames(), encoded, fps=task.fps)
            maps.clear()  # release the memory maps of the raw frames
            fsync_replace(encoded, path)
        except OSError as e:
            raise OSError(e.errno, e.strerror or str(e), str(path)) from None
        return f"{path.name}: {len(tiles)} controllers tiled {cols}x{rows}, {n} frames, {cols * w}x{rows * h} at {task.fps:g} fps"
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def make_videos(root: Path, spec: CampaignSpec, seed: int, *, tile_size=DEFAULT_TILE_SIZE, fps: float = DEFAULT_VIDEO_FPS,
                workers: int | None = None) -> dict[str, str]:
    """One side-by-side video per scenario (seed ``seed``), rendered in spawned workers on this
    machine (at most ``workers``, default one per core): this process never creates an OpenGL
    context. A video that cannot be made is reported, not raised. The hidden frame folders in
    ``video/`` (this call's, and what a killed earlier process left) are removed before and
    after rendering, whatever ends it.
    """
    root = Path(root).resolve()
    vdir = root / "video"
    sweep(vdir, frame_dirs=True)
    tasks = [
        VideoTask(s.name, tuple((c, str(run_dir(root, s.name, c, seed=seed))) for c in spec.labels),
                  str(vdir / f"{s.name}_seed{seed}.mp4"), tuple(tile_size), float(fps), spec.plugins)
        for s in spec.scenarios
    ]
    out: dict[str, str] = {}
    ex = LocalExecutor(min(workers or default_workers(), len(tasks)), plugins=spec.plugins)
    ok = False
    try:
        for task, res in ex.imap(render_tiled, tasks):
            if isinstance(res, BaseException):
                line = one_line(str(res)) or type(res).__name__
                warn(f"no video for {task.scenario}: {line}")
                out[f"video {task.scenario}"] = f"unavailable: {line}"
            else:
                out[f"video {task.scenario}"] = str(task.path)
        ok = True
    except (WorkersCouldNotStart, ConfigError) as e:  # no render worker could start
        line = one_line(str(e))
        warn(f"no videos: {line}")
        for task in tasks:
            out.setdefault(f"video {task.scenario}", f"unavailable: {line}")
        ok = True
    finally:
        ex.close(cancel=not ok)
        sweep(vdir, frame_dirs=True)
    return out


def video_captions(spec: CampaignSpec, seed: int) -> dict[str, str]:
    """What each of :func:`make_videos`' videos shows, by file stem (the report's captions)."""
    cols = ", ".join(spec.labels)
    return {f"{s.name}_seed{seed}": "{} (vehicle {}): ".format(*spec.origin(s)) + (
        f"every controller's run of seed {seed} side by side ({cols}), one tile each, at the same time; each tile's band "
        "gives the run's verdict (success green, collision red, diverged amber, controller failed purple, else grey)")
        for s in spec.scenarios}


def verdict_of(metrics: dict, scheduled: dict | None = None) -> str:
    """A run's verdict from its ``metrics.json``: ``collision`` (any vehicle touched something),
    the exit status when the flight did not complete (``diverged``, ``controller_failed``, ...),
    else ``success`` or ``missed`` by the one success rule of :func:`mjquad.flight.metrics.success`
    (``scheduled``: the waypoints a campaign's cut schedule left, per vehicle).
    """
    vs = (metrics.get("vehicles") or {}).values()
    if any(v.get("collisions") for v in vs):
        return "collision"
    status = metrics.get("exit_status", "missing")
    if status != "completed":
        return status
    return "success" if success(metrics, scheduled)[0] else "missed"
