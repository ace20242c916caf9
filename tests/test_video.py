"""Videos rendered off-screen by replaying a log.

Every video here is tiny (≤ 320×240, ≤ 50 frames) and comes from a 1.5 s one-vehicle hop.
Read-back goes through imageio.v3 (mediapy.read_video is broken with ffmpeg 9).
"""

import dataclasses
import os
import shutil
import subprocess
import sys
import time
import types

import mjquad  # noqa: F401  (MUJOCO_GL before mujoco)

# isort: split

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest

from mjquad import video
from mjquad.campaign.video import verdict_of
from mjquad.cli import main as cli_main
from mjquad.errors import ExitStatus, MjquadWarning, RenderUnavailable, one_line_warnings
from mjquad.flight import runner
from mjquad.scenario import Obstacle, Scenario, VehicleSpec
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare
from mjquad.video.backend import _unavailable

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
    return list(
        video.render_frames(
            prep.world.model,
            log,
            wps,
            qpos_adr=[h.qpos_adr for h in prep.world.handles],
            label="hop | uav1: pd",
            size=size,
            chase="uav1/chase",
            **kw,
        )
    )


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """One run written with its video (and GIF) at 160×120, 30 fps."""
    out = tmp_path_factory.mktemp("run")
    res = runner.run(hop(), "pd", out_dir=out, gif=True, progress=False, video_size=SIZE, video_fps=FPS, figures="none")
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
    assert flown.metrics["video"] == f"video.mp4 ({N_FRAMES} frames, 160x120 at 30 fps, overview view)"
    assert not list(flown.out_dir.glob("*.tmp.*"))


def test_gif_reads_back(flown):
    """The GIF lasts the flight: round(duration·GIF_FPS) frames of a whole number of centiseconds
    (a video smaller than GIF_WIDTH_PX keeps its size)."""
    path = flown.out_dir / "video.gif"
    frames = iio.imread(path)
    assert frames.shape[1:3] == (SIZE[1], SIZE[0])
    assert frames.std() > 10
    assert _gif_duration_s(path) == pytest.approx(DURATION_S, rel=0.02)


def _gif_duration_s(path) -> float:
    """Sum of the GIF's frame delays [s], each checked to be whole centiseconds."""
    from PIL import Image

    total = 0.0
    with Image.open(path) as im:
        for i in range(im.n_frames):
            im.seek(i)
            d = im.info["duration"]  # ms, read from the file's centiseconds
            assert d % 10 == 0
            total += d / 1000.0
    return total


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
    return prepare(hop(), "pd", render_size=SIZE)


def test_frame_count_follows_fps_and_duration_not_control_rate(tmp_path):
    logs = []
    for cdt in (0.01, 0.04):
        log, _ = runner.simulate(prepare(hop(cdt), "pd"), progress=False)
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
    prep = prepare(hop(0.04), "pd")
    wps = [np.array([v.start, *v.waypoints]) for v in prep.scenario.vehicles]
    fr = video.render_frames(
        prep.world.model, logs[1], wps, qpos_adr=[prep.world.handles[0].qpos_adr], label="hop", size=SIZE, fps=12, chase=None
    )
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
        env=_clean_env(**env),
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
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
        raise _unavailable("egl", "ImportError: pretend EGL is missing")

    monkeypatch.setattr(video, "check_backend", no_gl)
    monkeypatch.setattr(video, "osmesa_available", lambda: True)
    prep, log = runner.load_run(run_dir)
    with pytest.warns(MjquadWarning, match=r"rendering with OSMesa \(software\) in a child process"):
        try:
            desc = runner.write_video(prep, log, run_dir, size=SIZE)
        except RenderUnavailable as e:  # no libOSMesa on this machine
            msg = str(e)
            assert "\n" not in msg and "OSMesa fallback failed too" in msg and "libosmesa6" in msg
            assert not (run_dir / "video.mp4").exists()
        else:  # libOSMesa present: the child rendered it
            assert "OSMesa" in desc and (run_dir / "video.mp4").exists()
    assert "Traceback" not in capsys.readouterr().err


def test_run_without_any_backend_still_completes_with_one_warning_line(tmp_path, monkeypatch, capsys):
    def no_gl():
        raise _unavailable("egl", "ImportError: pretend EGL is missing")

    monkeypatch.setattr(video, "check_backend", no_gl)
    monkeypatch.setattr(video, "osmesa_available", lambda: False)
    with pytest.warns(MjquadWarning) as caught:  # a Python caller gets the warning itself
        res = runner.run(hop(), "pd", out_dir=tmp_path / "o", progress=False, video_size=SIZE, figures="none")
    assert res.status is ExitStatus.COMPLETED
    (w,) = [str(c.message) for c in caught if issubclass(c.category, MjquadWarning)]
    assert w.startswith("video unavailable: no off-screen OpenGL") and "libOSMesa is not installed" in w
    assert capsys.readouterr().err == ""  # and nothing printed: printing it is the command line's choice
    with one_line_warnings():  # the command line's: one line
        runner.run(hop(), "pd", out_dir=tmp_path / "o2", progress=False, video_size=SIZE, figures="none")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mjquad: warning: video unavailable: no off-screen OpenGL")
    assert res.metrics["video"].startswith("unavailable: ")
    assert not (tmp_path / "o" / "video.mp4").exists()


def test_bad_size_and_unknown_camera_are_clear_errors(flown):
    prep, log = runner.load_run(flown.out_dir)
    with pytest.raises(ValueError, match="even"):
        frames_of(prep, log, size=(161, 120))
    with pytest.raises(ValueError, match="no camera named 'nope'"):
        list(video.render_frames(prep.world.model, log, [np.zeros((0, 3))], qpos_adr=[0], label="x", size=SIZE, camera="nope"))


def test_full_look_renders(flown):
    prep, log = runner.load_run(flown.out_dir)
    a = frames_of(prep, log, max_frames=2)
    b = frames_of(prep, log, max_frames=2, full_look=True)
    assert len(b) == 2 and b[1].std() > 10 and not np.array_equal(a[1], b[1])


# --------------------------------------------------------------------------- views, key, verdict, GIF


def _still_log(prep, rows):
    """A log whose vehicles stand at the given positions, one physics step per row: (n, V, 3)."""
    m = prep.world.model
    adr = [h.qpos_adr for h in prep.world.handles]
    q = np.tile(m.qpos0, (len(rows), 1))
    for j, row in enumerate(rows):
        for a, p in zip(adr, row):
            q[j, a : a + 3] = p
            q[j, a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
    ref = np.asarray(rows, float)
    return types.SimpleNamespace(
        qpos=q,
        qpos_initial=q[0],
        ref=ref,
        t=np.arange(len(rows)) * 0.02,
        physics_dt_s=0.02,
        control_dt_s=0.02,
        vehicle_names=tuple(v.name for v in prep.scenario.vehicles),
    )


def _vehicle_widths(m, data, cam, handles, size):
    """On-screen width [px] of each vehicle: the columns its geoms cover in MuJoCo's
    segmentation rendering of camera ``cam``."""
    with mujoco.Renderer(m, size[1], size[0]) as r:
        r.enable_segmentation_rendering()
        r.update_scene(data, camera=cam)
        seg = r.render()
    out = []
    for h in handles:
        mask = (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM) & np.isin(seg[..., 0], h.geom_ids)
        xs = np.nonzero(mask.any(axis=0))[0]
        out.append(int(xs.max() - xs.min() + 1) if len(xs) else 0)
    return out


@pytest.mark.parametrize("name", ["square", "formation"])
@pytest.mark.parametrize("view", ["overview", "top"])
def test_vehicles_cover_the_minimum_on_screen_size(name, view):
    """With the automatic framing, every vehicle anywhere on the flight's extent is at least
    min_vehicle_px wide (5 % of the frame width, 32 px at 640×480), measured in a rendered
    frame (segmentation). The shipped vehicle's visible parts span its hull diameter (arm
    0.18 m + rotor 0.08 m = hull radius 0.26 m), so the measured width is the projected hull
    diameter up to pixel rounding: 2 px of tolerance."""
    from mjquad.scenario.formation import virtual_point

    s = scenarios.load_scenario(name)
    prep = prepare(s, "pd")
    size = (640, 480)
    m = video.look_model(prep.world.model, size)
    if s.formation is None:
        rows = [[w] for w in (s.vehicles[0].start, *s.vehicles[0].waypoints)]
    else:
        lead = s.vehicles[0]
        ld = s.formation.spacing_m
        rows = [
            [w, (*virtual_point(w[0], w[1], 0.0, ld, 1), w[2]), (*virtual_point(w[0], w[1], 0.0, ld, -1), w[2])]
            for w in (lead.start, *lead.waypoints)
        ]
    log = _still_log(prep, rows)
    hull = [p.radius_m for p in prep.world.vehicles]
    wps = [np.array([v.start, *v.waypoints]) if v.waypoints else np.zeros((0, 3)) for v in s.vehicles]
    elev = video.OVERVIEW_ELEVATION_DEG if view == "overview" else video.TOP_ELEVATION_DEG
    av = video.AutoView(m, log, [h.qpos_adr for h in prep.world.handles], wps, hull, size, elev)
    d = mujoco.MjData(m)
    least = video.min_vehicle_px(size)
    assert least == 32
    for q in log.qpos:
        video.replay_state(m, d, q)
        widths = _vehicle_widths(m, d, av.update(q), prep.world.handles, size)
        assert min(widths) >= least - 2, (q[:3], widths)
        assert max(widths) < size[0] / 3  # and framed, not zoomed onto one vehicle


def test_overview_frames_the_whole_flight_when_it_can():
    """The square fits at the minimum size: the camera stands still and sees every waypoint."""
    s = scenarios.load_scenario("square")
    prep = prepare(s, "pd")
    log = _still_log(prep, [[w] for w in (s.vehicles[0].start, *s.vehicles[0].waypoints)])
    m = video.look_model(prep.world.model)
    av = video.AutoView(
        m, log, [prep.world.handles[0].qpos_adr], [np.zeros((0, 3))], [0.26], (640, 480), video.OVERVIEW_ELEVATION_DEG
    )
    assert not av.follow
    corners = np.array(s.vehicles[0].waypoints)
    assert av.distance >= video.fit_distance(corners, av.lookat, av.azimuth, elevation_deg=av.elevation, fovy_deg=av.fovy, aspect=4 / 3) - 1e-9


def test_chase_view_never_looks_through_the_obstacle():
    """The thesis' obstacle flight passes the cylinder and then hovers at the goal (2, 0), 2.2 m
    beyond it: a chase camera at the vehicle's fixed offset (2.2 m behind, 1 m up) would sit in
    the cylinder's top there. The chase view turns about the vehicle so that no frame has the
    obstacle in, or within 0.1 m of, its line of sight, and turns smoothly where it can."""
    s = scenarios.load_scenario("obstacle")
    prep = prepare(s, "pd")
    m = video.look_model(prep.world.model)
    fps = 30.0
    xs = np.linspace(-3.0, 2.0, 240)  # around the cylinder on its left, then 5 s at the goal
    path = np.stack([xs, 0.55 * np.sin(np.pi * (xs + 3.0) / 5.0), 1.0 + 0 * xs], axis=1)
    path = np.vstack([path, np.tile(path[-1], (150, 1))])
    xs = path[:, 0]
    q = np.tile(m.qpos0, (len(xs), 1))
    q[:, 0:3] = path
    cv = video.ChaseView(m, 0, "uav1/chase", s.obstacles, fps)
    fixed = [video.sight_blocked(cv.position(p, cv.default_az), p, s.obstacles) for p in path]
    assert sum(fixed) > 20  # the test can fail: the default view is blocked
    az, jumps = [], 0
    for row, p in zip(q, path):
        cam = cv.update(row)
        assert not video.sight_blocked(cv.position(p, cam.azimuth), p, s.obstacles)
        assert np.allclose(cam.lookat, p)
        if az and abs(cam.azimuth - az[-1]) > cv.max_turn + 1e-9:
            jumps += 1
        az.append(cam.azimuth)
    assert jumps <= 2 and max(az) > min(az)


@pytest.mark.parametrize("view", ["overview", "top", "chase", "uav1/chase"])
def test_camera_choices_render(flown, view):
    prep, log = runner.load_run(flown.out_dir)
    a = frames_of(prep, log, max_frames=2, camera=view)
    assert len(a) == 2 and a[1].std() > 10


def test_unknown_camera_is_one_line_and_exit_2(flown, capsys):
    assert cli_main(["render", str(flown.out_dir), "--camera", "nope", "--video-size", "160x120"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--camera" in err[0] and "'nope'" in err[0] and "overview" in err[0]


def test_trail_covers_the_whole_flight(flown):
    """The trail starts at the first recorded position, whatever the frame."""
    prep, log = runner.load_run(flown.out_dir)
    ov = video.Overlay(log, [np.zeros((0, 3))], [prep.world.handles[0].qpos_adr])
    scn = mujoco.MjvScene(prep.world.model, video.MAX_SCENE_GEOMS)
    n = len(log.qpos) - 1
    ov.draw(scn, n, len(log.t) - 1)
    lines = [scn.geoms[i] for i in range(scn.ngeom) if scn.geoms[i].type == mujoco.mjtGeom.mjGEOM_LINE]
    assert len(lines) >= n // ov.stride
    starts = np.array([g.pos for g in lines])
    assert (
        np.min(np.linalg.norm(starts - log.qpos[0, :3], axis=1)) < 1e-6
        or np.min(np.linalg.norm(starts - log.qpos_initial[:3], axis=1)) < 0.05
    )


def test_collided_runs_tile_shows_the_collision_verdict(tmp_path):
    """A hop into a cylinder collides; its campaign tile's band is the collision colour."""
    v = VehicleSpec("uav1", (0.0, 0.0, 1.0), ((1.5, 0.0, 1.0),), dwell_s=DURATION_S)
    s = Scenario(name="crash", duration_s=DURATION_S, vehicles=(v,), obstacles=(Obstacle((0.8, 0.0), 0.15, 2.0),))
    res = runner.run(s, "pd", out_dir=tmp_path / "c", video=False, progress=False, figures="none")
    verdict = verdict_of(res.metrics)
    assert res.metrics["vehicles"]["uav1"]["collisions"] > 0 and verdict == "collision"
    prep, log = runner.load_run(tmp_path / "c")
    tile = frames_of(prep, log, size=(320, 240), max_frames=1)[0]
    video.draw_verdict(tile, verdict)
    rows, cols = video.verdict_region(tile.shape)
    assert (tile[rows, cols] == video.VERDICT_RGB["collision"]).all()
    ok = video.draw_verdict(tile.copy(), "success")
    assert (ok[rows, cols] == video.VERDICT_RGB["success"]).all()
    assert tile[rows.stop :].std() > 10  # the rest of the tile is still the rendering


def test_readme_size_gif_plays_at_the_flights_speed(tmp_path):
    """A 640×480 video's GIF: GIF_WIDTH_PX wide, frame delays of whole centiseconds adding up to
    the flight's duration within 2 % (one 1/20 s frame of a 1.5 s flight is 3 %: the frame count
    is round(duration·GIF_FPS), so the sum is exact up to that rounding, here 0)."""
    assert (100 / video.GIF_FPS).is_integer()
    res = runner.run(hop(), "pd", out_dir=tmp_path / "g", gif=True, progress=False, video_size=(640, 480), figures="none")
    path = res.out_dir / "video.gif"
    frames = iio.imread(path)
    assert frames.shape[2] == video.GIF_WIDTH_PX >= 480
    assert _gif_duration_s(path) == pytest.approx(DURATION_S, rel=0.02)


# --------------------------------------------------------------------------- mjquad view


def test_view_without_a_display_is_one_line_and_exit_2(flown):
    env = _clean_env(MUJOCO_GL="egl")
    p = subprocess.run(
        [sys.executable, "-m", "mjquad.cli", "view", str(flown.out_dir)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "no display" in lines[0] and "xvfb-run" in lines[0] and "mjquad render" in lines[0]


#: How long Xvfb may take to open its display [s] (it answers in well under a second).
XVFB_START_S = 30.0


@pytest.fixture
def xvfb_display():
    """A virtual X display of Debian's ``xvfb`` (the first free one: ``-displayfd``), its name."""
    import select

    exe = shutil.which("Xvfb")
    if exe is None:
        pytest.skip("no Xvfb binary (Debian: apt-get install xvfb; .ci/run installs it): the viewer needs an X display")
    r, w = os.pipe()
    proc = subprocess.Popen([exe, "-displayfd", str(w), "-screen", "0", "1024x768x24", "-nolisten", "tcp"], pass_fds=(w,),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    try:
        ready, _, _ = select.select([r], [], [], XVFB_START_S)
        number = os.read(r, 64).decode().strip() if ready else ""
        assert number.isdigit(), f"Xvfb did not open a display within {XVFB_START_S} s"
        yield f":{number}"
    finally:
        os.close(r)
        proc.terminate()
        proc.wait(timeout=30)


@pytest.mark.slow
def test_view_replays_a_run_to_its_last_frame_under_xvfb(flown, xvfb_display):
    """`mjquad view RUN_DIR --once` in MuJoCo's viewer on a virtual display: it plays the 1.5 s
    replay at real time, shows the last physics step, closes the window and exits 0; MUJOCO_GL=egl
    (the video backend) in the environment is replaced by the viewer's GLFW."""
    env = _clean_env(MUJOCO_GL="egl", DISPLAY=xvfb_display)
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "mjquad.cli", "view", str(flown.out_dir), "--once"], env=env,
                       capture_output=True, text=True, timeout=300)
    wall_s = time.perf_counter() - t0
    assert p.returncode == 0, p.stderr
    n = len(runner.load_run(flown.out_dir)[1].qpos)
    assert f"played to t = {DURATION_S:.3f} s, physics step {n} of {n}" in p.stderr.splitlines()[-1]
    assert wall_s >= DURATION_S  # played at real time, not jumped to the end


def test_replay_steps_set_the_logged_state(flown):
    """The viewer's replay: real-time advance, pause at the end, scrubbing by key; each step puts
    the logged qpos (and the poses drawn from it) into the data the viewer shows."""
    prep, log = runner.load_run(flown.out_dir)
    m = prep.world.model
    d = mujoco.MjData(m)
    rp = video.Replay(log)
    rp.apply(m, d)
    np.testing.assert_array_equal(d.qpos, log.qpos_initial)
    rp.advance(0.5)  # 0.5 s of wall time at real time: 250 physics steps of 2 ms
    assert rp.index == round(0.5 / log.physics_dt_s) - 1 and rp.t == pytest.approx(0.5)
    rp.apply(m, d)
    np.testing.assert_array_equal(d.qpos, log.qpos[rp.index])
    body = prep.world.handles[0].frame_body_id
    np.testing.assert_allclose(d.xpos[body], log.qpos[rp.index, 0:3], atol=1e-12)  # kinematics ran
    rp.key(video.KEY_SPACE)  # pause
    i = rp.index
    rp.advance(1.0)
    assert rp.index == i
    rp.key(video.KEY_PERIOD)
    assert rp.index == i + 1
    step = round(video.SCRUB_S / log.physics_dt_s)
    rp.key(video.KEY_LEFT)  # 1 s back from 0.5 s: clamped at the initial state
    assert rp.index == -1
    rp.key(video.KEY_RIGHT)
    assert rp.index == -1 + step
    rp.key(video.KEY_END)
    assert rp.index == len(log.qpos) - 1
    rp.key(video.KEY_SPACE)  # at the end: plays again from the start
    assert rp.playing and rp.index == -1
    rp.advance(10.0)  # past the end: holds the last state, paused
    assert rp.index == len(log.qpos) - 1 and not rp.playing


@pytest.mark.render
def test_a_campaign_tile_of_a_collided_run_shows_its_verdict(tmp_path):
    """The campaign's own video: the crash hop's tile carries the collision band, the clean hop's
    the success band (colours through H.264: each channel within 40 of the band's RGB, far from
    the other verdicts' colours)."""
    from mjquad.campaign import CampaignSpec, run_campaign

    v = VehicleSpec("uav1", (0.0, 0.0, 1.0), ((1.5, 0.0, 1.0),), dwell_s=DURATION_S)
    crash = Scenario(name="crash", duration_s=DURATION_S, vehicles=(v,), obstacles=(Obstacle((0.8, 0.0), 0.15, 2.0),))
    clean = Scenario(name="clean", duration_s=DURATION_S, vehicles=(dataclasses.replace(v, waypoints=((0.3, 0.0, 1.0),)),))
    root = tmp_path / "c"
    run_campaign(CampaignSpec((crash, clean), ("pd",), (0,), figures="none"), root, workers=1, video=True, video_size=(160, 120),
                 video_fps=10.0, report=False, progress=False)
    for name, verdict in (("crash", "collision"), ("clean", "success")):
        first = iio.imread(root / "video" / f"{name}_seed0.mp4", index=0)
        rows, cols = video.verdict_region(first.shape)
        band = first[rows, cols].reshape(-1, 3).mean(axis=0)
        assert np.all(np.abs(band - np.array(video.VERDICT_RGB[verdict])) < 40), (name, band)
