"""Video rendering speed at 640×480: frames per second of the default look end to end, and where the time goes.

The log replayed is the three-vehicle ``formation`` scenario flown with ``pd`` (the controller
does not change the rendering cost; three vehicles in two views are the heaviest scene).
Frames are those of the real video (30 fps), the first N of them. "End to end" is
:func:`mjquad.video.render_frames` streamed through :func:`mjquad.video.write_video` into an
mp4 (ffmpeg runs in parallel in its own process and shares the CPU). Per-stage costs are wall
milliseconds per frame in this process (llvmpipe rasterises lazily, so most drawing time shows
up in the read-back) and the ffmpeg process's CPU time. The first version of the renderer
(two ``mujoco.Renderer``, ``mj_forward``, PIL text, 4× MSAA, x264 default preset) is rebuilt
here as a baseline so that before and after come from the same machine and moment.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

import mjquad  # noqa: F401  (MUJOCO_GL=egl before mujoco is imported)

# isort: split
import mujoco
import numpy as np

from mjquad import video
from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare

SIZE = (640, 480)
FPS = 30.0
N_FRAMES = 300  # 10 s of video per end-to-end repeat
N_SMALL = 90  # the variants
N_FULL = 30  # the full look (a few frames per second on llvmpipe)
REPEATS = 3
TARGET_FPS = 30.0


def _setup():
    prep = prepare(scenarios.load_scenario("formation"), "pd")
    log, _ = runner.simulate(prep, progress=False)
    s = prep.scenario
    wps = [np.array([v.start, *v.waypoints]) if v.waypoints else np.zeros((0, 3)) for v in s.vehicles]
    label = f"{s.name} | " + ", ".join(f"{v.name}: pd" for v in s.vehicles)
    args = (prep.world.model, log, wps, [h.qpos_adr for h in prep.world.handles], label)
    # what `mjquad run` passes: hulls (framing, blob shadows), obstacles (chase view), the key
    look = {
        "hull_radius_m": [p.radius_m for p in prep.world.vehicles],
        "obstacles": s.obstacles,
        "key": [f"{v.name}: pd" for v in s.vehicles],
    }
    return prep, log, args, look


LOOK: dict = {}


def _frames(args, n, **kw):
    return video.render_frames(*args, size=SIZE, fps=FPS, max_frames=n, **{"chase": "uav1/chase", **LOOK, **kw})


def _edited(args, n, edit, measure=None) -> float:
    """Rate of the default look with ``edit(model)`` applied after look_model: frames only, or
    ``measure(args, n)`` (e.g. end to end)."""
    real = video.look_model

    def look(model, size=video.DEFAULT_SIZE, full_look=False):
        m = real(model, size, full_look)
        edit(m)
        return m

    video.look_model = look
    try:
        return (measure or _render_only)(args, n)
    finally:
        video.look_model = real


def _shadows_and_msaa(m) -> None:
    _shadows(m)
    m.vis.quality.offsamples = 2


def _shadows(m) -> None:
    m.vis.quality.shadowsize = SHADOW_PX
    m.light_castshadow[:] = 1


SHADOW_PX = 1024


def _end_to_end(args, n, tmp: Path, **kw) -> tuple[float, dict]:
    t: dict = {}
    t0 = time.perf_counter()
    count = video.write_video(_frames(args, n, timings=t, **kw), tmp / "b.mp4", fps=FPS, timings=t)
    t["wall"] = time.perf_counter() - t0
    return count / t["wall"], t


def _render_only(args, n, **kw) -> float:
    t0 = time.perf_counter()
    count = sum(1 for _ in _frames(args, n, **kw))
    return count / (time.perf_counter() - t0)


def _variant(args, n, edit=None, chase: str | None = "uav1/chase") -> float:
    """Frames-only rate of the previous default look (the arena's fixed overview camera and the
    vehicle's fixed chase camera, an 8 s trail, no key): the same loop as
    :func:`mjquad.video.render_frames` had."""
    model, log, wps, adr, label = args
    m = video.look_model(model, SIZE)
    if edit is not None:
        edit(m)
    d = mujoco.MjData(m)
    ov = video.Overlay(log, wps, adr)
    ov.stride = max(1, int(round(0.1 / log.physics_dt_s)))
    idx = video.frame_indices(log, FPS)[:n]
    per_tick = int(round(log.control_dt_s / log.physics_dt_s))
    t0 = time.perf_counter()
    with video.FrameRenderer(m, SIZE, "overview", chase) as fr:
        for i in idx:
            video.replay_state(m, d, log.qpos_initial if i < 0 else log.qpos[i])
            k = max(i, 0) // per_tick
            fr.render(
                d,
                lambda scn: ov.draw(scn, i, k),  # noqa: B023 (called by render, within this iteration)
                f"t = {(i + 1) * log.physics_dt_s:5.2f} s\n" + label.replace(" | ", "\n"),
            )
    return len(idx) / (time.perf_counter() - t0)


def _first_version(args, n, tmp: Path) -> float:
    """The renderer before this speed work, end to end (see the module docstring)."""
    import mediapy
    from PIL import Image, ImageDraw

    model, log, wps, adr, label = args
    m = model.__copy__()
    m.vis.quality.offsamples = 4
    d = mujoco.MjData(m)
    ov = video.Overlay(log, wps, adr)
    idx = video.frame_indices(log, FPS)[:n]
    w, h = SIZE
    iw, ih = (int(w / 3) // 2) * 2, (int(h / 3) // 2) * 2
    video.ensure_ffmpeg()
    t0 = time.perf_counter()
    with (
        mujoco.Renderer(m, h, w) as main,
        mujoco.Renderer(m, ih, iw) as inset,
        mediapy.VideoWriter(tmp / "old.mp4", shape=(h, w), fps=FPS) as wr,
    ):
        for n_ in idx:
            d.qpos[:] = log.qpos[max(n_, 0)]
            mujoco.mj_forward(m, d)
            main.update_scene(d, camera="overview")
            ov.draw(main.scene, n_, 0)
            frame = main.render().copy()
            inset.update_scene(d, camera="uav1/chase")
            ov.draw(inset.scene, n_, 0)
            frame[h - ih - 6 : h - 6, w - iw - 6 : w - 6] = inset.render()
            img = Image.fromarray(frame)
            dr = ImageDraw.Draw(img)
            for j, line in enumerate([f"t = {n_ * 0.002:5.2f} s", label]):
                dr.rectangle((4, 4 + 16 * j, 10 + 7 * len(line), 18 + 16 * j), fill=(0, 0, 0))
                dr.text((8, 6 + 16 * j), line, fill=(255, 255, 255))
            wr.add_image(np.asarray(img))
    return len(idx) / (time.perf_counter() - t0)


def run() -> str:
    load0 = os.getloadavg()[0]
    prep, log, args, look = _setup()
    LOOK.update(look)
    n_video = len(video.frame_indices(log, FPS))
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        video.check_backend()
        e2e = [_end_to_end(args, N_FRAMES, tmp) for _ in range(REPEATS)]
        fps_default = statistics.median(f for f, _ in e2e)
        stages = sorted(e2e, key=lambda x: x[0])[len(e2e) // 2][1]
        fps_render = _render_only(args, N_FRAMES)
        fps_full, _ = _end_to_end(args, N_FULL, tmp, full_look=True)
        fps_same = _edited(args, N_SMALL, lambda m: None)
        fps_msaa2 = _edited(args, N_SMALL, lambda m: setattr(m.vis.quality, "offsamples", 2))
        fps_msaa = _edited(args, N_SMALL, lambda m: setattr(m.vis.quality, "offsamples", 4))
        fps_shadow = _edited(args, N_SMALL, _shadows)
        fps_e2e_same, _ = _end_to_end(args, N_SMALL, tmp)
        fps_e2e_both = _edited(args, N_SMALL, _shadows_and_msaa, lambda a, n: _end_to_end(a, n, tmp)[0])
        fps_fine = _edited(
            args, N_SMALL, lambda m: (setattr(m.vis.quality, "numslices", 28), setattr(m.vis.quality, "numstacks", 16))
        )
        fps_noinset = _render_only(args, N_SMALL, chase=None)
        fps_fixed = _variant(args, N_SMALL)
        fps_old = _first_version(args, N_SMALL, tmp)
    load1 = os.getloadavg()[0]
    n = stages["frames"]
    ms = {k: 1000.0 * v / n for k, v in stages.items() if k not in ("frames",)}
    accounted = sum(ms[k] for k in (*video.STAGES, "encode"))
    rows = [
        ("**default look, end to end** (render + H.264 mp4)", fps_default, f"{N_FRAMES} frames, median of {REPEATS}"),
        ("default look, frames only (no encoding)", fps_render, f"{N_FRAMES} frames"),
        ("full look (`--full-look`: 4× MSAA, shadows, reflection), end to end", fps_full, f"{N_FULL} frames"),
        ("default look, frames only (reference for the variants below)", fps_same, f"{N_SMALL} frames"),
        ("default look but 2× MSAA (anti-aliasing), frames only", fps_msaa2, f"{N_SMALL} frames"),
        ("default look but 4× MSAA, frames only", fps_msaa, f"{N_SMALL} frames"),
        (
            f"default look but shadow maps ({SHADOW_PX}², the sun casts shadows), frames only",
            fps_shadow,
            f"{N_SMALL} frames",
        ),
        ("default look, end to end (reference for the next row)", fps_e2e_same, f"{N_SMALL} frames"),
        (f"default look with shadow maps ({SHADOW_PX}²) and 2× MSAA, end to end", fps_e2e_both, f"{N_SMALL} frames"),
        ("default look but MuJoCo's 28×16 tessellation, frames only", fps_fine, f"{N_SMALL} frames"),
        ("default look without the chase inset, frames only", fps_noinset, f"{N_SMALL} frames"),
        (
            "the arena's fixed cameras, no key or blob shadows (the previous look, whole-flight trails), frames only",
            fps_fixed,
            f"{N_SMALL} frames",
        ),
        (
            "first version (2 Renderers, mj_forward, PIL text, 4× MSAA, x264 medium), end to end",
            fps_old,
            f"{N_SMALL} frames",
        ),
    ]
    stage_names = {
        "replay": "replay: qpos, mj_kinematics + mj_comPos + mj_camlight",
        "scene": "mjv_updateScene ×2 (overview, chase)",
        "overlay": "overlay geoms ×2 (trails, path, waypoints, virtual points)",
        "render_main": "mjr_render overview (vertex work, command submission)",
        "render_inset": "mjr_render chase inset into a sub-viewport",
        "text": "mjr_overlay text",
        "readback": "mjr_readPixels (waits for llvmpipe to rasterise both views)",
        "flip": "vertical flip / copy",
        "encode": "handing frames to ffmpeg (pipe writes, final flush)",
    }
    lines = [
        "## Video rendering (640×480, 30 fps, Mesa llvmpipe EGL)",
        "",
        f"Log: `formation` (3 vehicles) flown with `pd`; the default look as `mjquad run` makes it: automatic "
        "overview framing, obstacle-aware chase inset, whole-flight trails, reference path, active waypoint, "
        f"virtual points, blob shadows, key, text. Load average {load0:.2f} before, {load1:.2f} after "
        "(the machine may be shared: frames per second are wall-clock; compare rows of one run).",
        "",
        f"The default look (no shadow maps, no anti-aliasing) runs at **{fps_default:.1f} frames/s end to end**. Shadow "
        f"maps cost {fps_same / fps_shadow:.1f}× and 2× MSAA {fps_same / fps_msaa2:.1f}× the default look's frame time "
        f"here (frames only), both together {fps_e2e_same / fps_e2e_both:.1f}× end to end "
        f"({fps_e2e_both:.1f} instead of {fps_e2e_same:.1f} frames/s), so they stay off by default (`--full-look` turns "
        "them on); the blob shadows under the vehicles give the depth cue at no measurable cost.",
        "",
        "| configuration | frames/s | measured on |",
        "|---|---:|---|",
        *[f"| {name} | {fps:.1f} | {what} |" for name, fps, what in rows],
        "",
        f"Target: at least {TARGET_FPS:.0f} frames/s by default: "
        f"{'met' if fps_default >= TARGET_FPS else '**not met**'}. "
        f"At the measured default rate the 50 s formation video ({n_video} frames) takes "
        f"about {n_video / fps_default:.0f} s; the first version needed about {n_video / fps_old:.0f} s.",
        "",
        "Per-stage cost of the default look, end to end (ms per frame, wall time in this process):",
        "",
        "| stage | ms/frame |",
        "|---|---:|",
        *[f"| {stage_names[k]} | {ms[k]:.2f} |" for k in (*video.STAGES, "encode")],
        f"| rest (generator, Python loop) | {max(0.0, ms['wall'] - accounted):.2f} |",
        f"| **total** | **{ms['wall']:.2f}** |",
        "",
        f"ffmpeg (libx264 `-preset {video.X264_PRESET} -crf {video.X264_CRF}`) used "
        f"{ms['encode_cpu']:.2f} ms of CPU per frame in its own process, in parallel.",
        "",
        "Regenerate: `.venv/bin/python bench/run_all.py bench_render` (or `make bench`).",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(run())
