"""Videos rendered off-screen by replaying a log (issue 5 items 5, 7; issue 2 item 9).

Every video here is tiny (≤ 320×240, ≤ 50 frames) and comes from a 1.5 s one-vehicle hop.
Read-back goes through imageio.v3 (mediapy.read_video is broken with ffmpeg 9, FACTS.md A3).
"""

import os
import shutil
import subprocess
import sys
import types

import mjquad  # noqa: F401  (MUJOCO_GL before mujoco)

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest

from mjquad import runner, video
from mjquad.cli import main as cli_main
from mjquad.config import Scenario, VehicleSpec
from mjquad.errors import ExitStatus, RenderUnavailable

pytestmark = pytest.mark.render

DURATION_S = 1.5
FPS = 30.0
SIZE = (160, 120)
N_FRAMES = int(DURATION_S * FPS) + 1  # frames at t = 0, 1/30, ..., 1.5 s


def hop(control_dt_s: float = 0.02) -> Scenario:
    v = VehicleSpec("uav1", (0.0, 0.0, 1.0), ((1.0, 0.5, 1.3),), dwell_s=DURATION_S)
    return Scenario(name="hop", duration_s=DURATION_S, vehicles=(v,), control_dt_s=control_dt_s)


def frames_of(prep, log, size=SIZE, **kw):
    s = prep.scenario
    wps = [np.array([v.start, *v.waypoints]) for v in s.vehicles]
    return list(video.render_frames(prep.world.model, log, wps, [h.qpos_adr for h in prep.world.handles], "hop | uav1: pd", size=size, chase="uav1/chase", **kw))


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """One run written with its video (and GIF) at 160×120, 30 fps."""
    out = tmp_path_factory.mktemp("run")
    res = runner.run(hop(), "pd", out_dir=out, gif=True, progress=False, video_size=SIZE, video_fps=FPS)
    assert res.status is ExitStatus.COMPLETED
    return res


def test_frames_not_blank_and_change_as_the_vehicle_moves(flown):
    prep, log = runner.load_run(flown.out_dir)
    m = video.look_model(prep.world.model, (320, 240))
    d = mujoco.MjData(m)
    text = "t = 0.00 s\nhop"  # the same text on every frame: any difference is the motion
    with video.FrameRenderer(m, (320, 240), "overview", "uav1/chase") as fr:
        video.replay_state(m, d, log.qpos_initial)
        a, a2 = fr.render(d, None, text), fr.render(d, None, text)
        video.replay_state(m, d, log.qpos[-1])
        b = fr.render(d, None, text)
    assert a.shape == (240, 320, 3) and a.dtype == np.uint8
    for f in (a, b):  # not blank: many colours, real contrast
        assert f.std() > 10 and len(np.unique(f.reshape(-1, 3), axis=0)) > 50
    assert np.array_equal(a, a2)  # same state, same pixels
    moved = np.any(a != b, axis=2)
    assert moved.sum() > 200
    # the chase inset (bottom right) follows the vehicle, so its view changes too
    assert moved[-80:, -110:].sum() > 100
    assert np.hypot(*(log.qpos[-1, :2] - log.qpos_initial[:2])) > 0.1  # it did move


def test_video_frames_differ_over_time(flown):
    prep, log = runner.load_run(flown.out_dir)
    fr = frames_of(prep, log, max_frames=N_FRAMES)
    assert len(fr) == N_FRAMES
    assert not np.array_equal(fr[0], fr[-1])
    assert all(f.shape == (SIZE[1], SIZE[0], 3) and f.dtype == np.uint8 for f in fr)


def test_mp4_reads_back_with_expected_count_and_size(flown):
    path = flown.out_dir / "video.mp4"
    frames = iio.imread(path)
    assert frames.shape == (N_FRAMES, SIZE[1], SIZE[0], 3)
    meta = iio.immeta(path)
    assert meta["codec"] == "h264" and meta["fps"] == pytest.approx(FPS)
    assert frames.std() > 10
    assert flown.metrics["video"] == f"video.mp4 ({N_FRAMES} frames, 160x120 at 30 fps)"
    assert not list(flown.out_dir.glob("*.tmp.*"))


def test_gif_reads_back(flown):
    path = flown.out_dir / "video.gif"
    every = int(np.ceil(FPS / video.GIF_MAX_FPS))
    frames = iio.imread(path)
    assert frames.shape[0] == int(np.ceil(N_FRAMES / every))
    assert frames.shape[1:3] == (SIZE[1] // 2, SIZE[0] // 2)
    assert frames.std() > 10


def test_render_of_saved_run_reproduces_the_run(flown, capsys):
    """`mjquad render` on a saved run gives the frames the run gave.

    Raw frames: the scenario object the run flew vs the run directory reloaded (scenario.toml
    → model, log.npz → log) render bit-identically (same compiled model, the log saved
    losslessly, deterministic rendering). Decoded frames: the mp4 written during the run and the
    one `mjquad render` writes are identical too, since x264 is deterministic for identical
    input and settings (so no tolerance: a difference would mean different raw frames)."""
    prep, log = runner.load_run(flown.out_dir)
    during = frames_of(flown_prep(flown), flown.log, max_frames=N_FRAMES)
    again = frames_of(prep, log, max_frames=N_FRAMES)
    assert len(during) == len(again) == N_FRAMES
    assert all(np.array_equal(x, y) for x, y in zip(during, again))

    first = iio.imread(flown.out_dir / "video.mp4")
    rerun = flown.out_dir.parent / (flown.out_dir.name + "-rerender")
    shutil.copytree(flown.out_dir, rerun)
    (rerun / "video.mp4").unlink()
    assert cli_main(["render", str(rerun), "--video-size", "160x120", "--fps", "30"]) == 0
    assert "wrote" in capsys.readouterr().out
    second = iio.imread(rerun / "video.mp4")
    assert second.shape == first.shape and np.array_equal(first, second)


def flown_prep(flown):
    """The Prepared of the flight itself (the model it flew on), not a reloaded one."""
    return runner.prepare(hop(), "pd", render_size=SIZE)


def test_frame_count_follows_fps_and_duration_not_control_rate(tmp_path):
    logs = []
    for cdt in (0.01, 0.04):
        log, _ = runner.simulate(runner.prepare(hop(cdt), "pd"), progress=False)
        logs.append(log)
    for fps in (10.0, 24.0, 30.0):
        counts = [len(video.frame_indices(lg, fps)) for lg in logs]
        assert counts == [int(np.floor(DURATION_S * fps + 1e-9)) + 1] * 2
        for lg in logs:  # frame i shows the state at t = i/fps (to half a physics step)
            idx = video.frame_indices(lg, fps)
            t = np.where(idx < 0, 0.0, (idx + 1) * lg.physics_dt_s)
            assert np.allclose(t, np.arange(len(idx)) / fps, atol=lg.physics_dt_s / 2 + 1e-12)
    # a synthetic log: 10 s at 1 kHz physics, 7 Hz control -> 10 s · 12 fps + 1
    fake = types.SimpleNamespace(qpos=np.zeros((10000, 7)), physics_dt_s=0.001)
    assert len(video.frame_indices(fake, 12)) == 121
    # and the file agrees: 12 fps over 1.5 s
    prep = runner.prepare(hop(0.04), "pd")
    wps = [np.array([v.start, *v.waypoints]) for v in prep.scenario.vehicles]
    fr = video.render_frames(prep.world.model, logs[1], wps, [prep.world.handles[0].qpos_adr], "hop", size=SIZE, fps=12, chase=None)
    n = video.write_video(fr, tmp_path / "v.mp4", fps=12)
    assert n == 19 == iio.imread(tmp_path / "v.mp4").shape[0]
    assert iio.immeta(tmp_path / "v.mp4")["fps"] == pytest.approx(12)


def _clean_env(**kw):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")}
    env.update(kw)
    return env


@pytest.mark.parametrize(
    "env",
    [
        {"MUJOCO_GL": "glfw"},  # no X display: GLFW cannot start
        {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "osmesa"},  # EGL unusable in this process
    ],
    ids=["glfw-no-display", "egl-unusable"],
)
def test_missing_backend_is_one_line_not_a_traceback(flown, tmp_path, env):
    run_dir = tmp_path / "r"
    shutil.copytree(flown.out_dir, run_dir)
    p = subprocess.run(
        [sys.executable, "-m", "mjquad.cli", "render", str(run_dir), "--video-size", "160x120"],
        env=_clean_env(**env), capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )
    assert "Traceback" not in p.stderr
    if video.osmesa_available():  # the fallback renders; it says so
        assert p.returncode == 0 and "OSMesa" in p.stderr
        return
    # mjquad.model.world imports dm_control with MUJOCO_GL=disable, so dm_control starts no
    # backend of its own; the only line is mjquad's
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert p.returncode == ExitStatus.IO_ERROR.code
    assert lines[0].startswith("mjquad: error: no off-screen OpenGL: MUJOCO_GL=")
    assert "apt-get install" in lines[0] and "libosmesa6" in lines[0] and "--no-video" in lines[0]


def test_osmesa_fallback_runs_in_a_child_and_fails_in_one_line(flown, tmp_path, monkeypatch, capsys):
    """This process 'cannot render'; the child process gets MUJOCO_GL=osmesa (here without
    libOSMesa, so `import mujoco` dies in the child: its traceback never reaches the user)."""
    run_dir = tmp_path / "r"
    shutil.copytree(flown.out_dir, run_dir)
    (run_dir / "video.mp4").unlink()

    def no_gl():
        raise video._unavailable("egl", "ImportError: pretend EGL is missing")

    monkeypatch.setattr(video, "check_backend", no_gl)
    monkeypatch.setattr(video, "osmesa_available", lambda: True)
    prep, log = runner.load_run(run_dir)
    try:
        desc = runner.write_video(prep, log, run_dir, size=SIZE)
    except RenderUnavailable as e:  # no libOSMesa on this machine
        msg = str(e)
        assert "\n" not in msg and "OSMesa fallback failed too" in msg and "libosmesa6" in msg
        assert not (run_dir / "video.mp4").exists()
    else:  # libOSMesa present: the child rendered it
        assert "OSMesa" in desc and (run_dir / "video.mp4").exists()
    err = capsys.readouterr().err
    assert "rendering with OSMesa (software) in a child process" in err and "Traceback" not in err


def test_run_without_any_backend_still_completes_with_one_warning_line(tmp_path, monkeypatch, capsys):
    def no_gl():
        raise video._unavailable("egl", "ImportError: pretend EGL is missing")

    monkeypatch.setattr(video, "check_backend", no_gl)
    monkeypatch.setattr(video, "osmesa_available", lambda: False)
    res = runner.run(hop(), "pd", out_dir=tmp_path / "o", progress=False, video_size=SIZE)
    assert res.status is ExitStatus.COMPLETED
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mjquad: warning: video unavailable: no off-screen OpenGL")
    assert "libOSMesa is not installed" in err[0]
    assert res.metrics["video"].startswith("unavailable: ")
    assert not (tmp_path / "o" / "video.mp4").exists()


def test_bad_size_and_unknown_camera_are_clear_errors(flown):
    prep, log = runner.load_run(flown.out_dir)
    with pytest.raises(ValueError, match="even"):
        frames_of(prep, log, size=(161, 120))
    with pytest.raises(ValueError, match="no camera named 'nope'"):
        list(video.render_frames(prep.world.model, log, [np.zeros((0, 3))], [0], "x", size=SIZE, camera="nope"))


def test_full_look_renders(flown):
    prep, log = runner.load_run(flown.out_dir)
    a = frames_of(prep, log, max_frames=2)
    b = frames_of(prep, log, max_frames=2, full_look=True)
    assert len(b) == 2 and b[1].std() > 10 and not np.array_equal(a[1], b[1])
