"""Nothing lost, nothing broken: interrupts after the flight, full disks, corrupt logs, broken
plugins, per-vehicle solver counters, the test suite's own MUJOCO_GL, a non-editable install.

Signals are real (SIGINT/SIGTERM to a child ``mjquad run``); a ``--plugin`` holds the child in
the phase under test (it wraps the plotting or the frame generator and waits there), so the
signal lands in that phase every time. Full disks are an ``OSError(ENOSPC)`` injected at the
write boundary (NumPy's writer, ffmpeg's pipe), as a full file system raises it.
"""

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import hop_toml

from mjquad import control
from mjquad.cli import main
from mjquad.errors import MjquadWarning
from mjquad.files import TMP_MARK, atomic_write_text, deferred_interrupts

ROOT = Path(__file__).resolve().parent.parent
EXE = os.path.join(os.path.dirname(sys.executable), "mjquad")

HOP = hop_toml()

#: A plugin that holds the run in one phase: it touches ``<marker>`` when the phase starts, then
#: waits (interruptibly) long enough for the test's signal.
HOLD = """
import os, time
from pathlib import Path
import mjquad.flight.runner as runner
import mjquad.video as video

PHASE, MARK = os.environ["HOLD_PHASE"], Path(os.environ["HOLD_MARK"])

def _hold():
    MARK.write_text("here")
    time.sleep(60)

if PHASE == "figures":
    _plots = runner.write_plots
    def write_plots(*a, **k):
        _plots(*a, **k)   # every figure written, then held before the next phase
        _hold()
    runner.write_plots = write_plots
else:
    _frames = video.render_frames
    def render_frames(*a, **k):
        for i, fr in enumerate(_frames(*a, **k)):
            if i == 5:
                _hold()
            yield fr
    video.render_frames = render_frames
"""


def _files(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir())


def _no_leftovers(d: Path) -> None:
    left = [n for n in _files(d) if TMP_MARK in n or n.startswith(".")]
    assert not left, left


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


# --------------------------------------------------------------------------- interrupts after the flight


@pytest.mark.slow
@pytest.mark.render
@pytest.mark.parametrize("phase,sig,figures", [("figures", signal.SIGINT, "all"), ("video", signal.SIGTERM, "all"),
                                               ("video", signal.SIGINT, "none")])
def test_interrupt_after_the_flight_keeps_log_and_metrics(tmp_path, phase, sig, figures):
    """An interrupt while the figures or the video are made; the figures of a video-phase
    interrupt are on disk (SIGTERM: every figure drawn first; SIGINT: a run without figures)."""
    scen = _write(tmp_path, "hop.toml", HOP)
    plugin = _write(tmp_path, "hold.py", HOLD)
    out, mark = tmp_path / "run", tmp_path / "mark"
    env = dict(os.environ, HOLD_PHASE=phase, HOLD_MARK=str(mark))
    p = subprocess.Popen([EXE, "run", str(scen), "--out", str(out), "--quiet", "--plugin", str(plugin), "--video-size", "160x120",
                          "--figures", figures], stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 120
    while not mark.exists():
        assert p.poll() is None and time.monotonic() < deadline, p.stderr.read() if p.poll() is not None else "timeout"
        time.sleep(0.05)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "Traceback" not in err and f"while writing the {phase}" in err and str(out) in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed"  # the flight itself finished
    assert m[phase] == "interrupted"
    if phase == "figures":
        assert m["video"] == "not made" and not (out / "video.mp4").exists()
    else:
        assert set(m["figures"].values()) <= set(_files(out)) and (figures == "none") == (m["figures"] == {})
        assert not (out / "video.mp4").exists()
    with np.load(out / "log.npz") as z:  # the whole flight: 2 s at 500 Hz
        assert len(z["qpos"]) == round(2.0 / 0.002) and str(z["exit_status"]) == "completed"
    _no_leftovers(out)


@pytest.mark.slow
def test_interrupt_during_the_flight_skips_the_video(tmp_path):
    scen = _write(tmp_path, "long.toml", hop_toml(duration_s=300.0, dwell_s=300.0))
    out = tmp_path / "run"
    p = subprocess.Popen([EXE, "run", str(scen), "--out", str(out), "--quiet"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / "scene.xml").exists():
        assert p.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "interrupted" and m["video"].startswith("skipped") and "mjquad render" in m["video"]
    assert not (out / "video.mp4").exists() and isinstance(m["figures"], dict)
    _no_leftovers(out)


def test_deferred_interrupts_hold_a_signal_until_the_write_is_done(tmp_path):
    """A Ctrl-C during the critical write is delivered after it: the file is whole."""
    target = tmp_path / "metrics.json"
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler has run by now; nothing was raised inside
            atomic_write_text(target, "{}\n")
    assert target.read_text() == "{}\n"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# --------------------------------------------------------------------------- full disk


def _enospc(*a, **k):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_full_disk_while_saving_the_log(tmp_path, monkeypatch, capsys):
    """The log does not fit: no half log.npz, the message names it, exit 5, the metrics kept."""
    real = np.savez

    def half_then_full(f, **arrays):  # write part of the archive, then the disk is full
        real(f, **{k: arrays[k] for k in list(arrays)[:3]})
        _enospc()

    monkeypatch.setattr(np, "savez", half_then_full)
    out = tmp_path / "run"
    code = main(["run", str(_write(tmp_path, "hop.toml", HOP)), "--out", str(out), "--no-video", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 5 and len(err) == 1 and err[0] == f"mjquad: error: {out / 'log.npz'}: No space left on device"
    assert not (out / "log.npz").exists()
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed" and m["output_error"].endswith("log.npz: No space left on device")
    _no_leftovers(out)


def test_full_disk_while_plotting(tmp_path, monkeypatch, capsys):
    import matplotlib.figure

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", _enospc)
    out = tmp_path / "run"
    code = main(["run", str(_write(tmp_path, "hop.toml", HOP)), "--out", str(out), "--no-video", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 5 and len(err) == 1 and "No space left on device" in err[0] and ".png" in err[0]
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed" and m["figures"].startswith("failed:") and m["video"] == "skipped (--no-video)"
    assert (out / "log.npz").exists()
    _no_leftovers(out)


@pytest.mark.render
def test_full_disk_while_writing_the_video(tmp_path, monkeypatch, capsys):
    """ffmpeg reports a full disk on its stderr; mediapy raises RuntimeError. One line naming
    video.mp4, exit 5, log, metrics and plots kept, no video.tmp left behind."""
    import mediapy

    def full(self, image):
        raise RuntimeError("Error writing video: [out#0/mp4] Error muxing a packet\nav_interleaved_write_frame(): No space left on device")

    monkeypatch.setattr(mediapy.VideoWriter, "add_image", full)
    out = tmp_path / "run"
    code = main(["run", str(_write(tmp_path, "hop.toml", HOP)), "--out", str(out), "--quiet", "--video-size", "160x120"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 5 and err == [f"mjquad: error: {out / 'video.mp4'}: No space left on device"]
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "completed" and m["video"].startswith("failed:") and isinstance(m["figures"], dict)
    assert not (out / "video.mp4").exists() and (out / "log.npz").exists()
    _no_leftovers(out)


# --------------------------------------------------------------------------- corrupt logs


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("finished")
    out = d / "run"
    assert main(["run", str(_write(d, "hop.toml", HOP)), "--out", str(out), "--no-video", "--quiet", "--figures", "none"]) == 0
    return out


@pytest.mark.parametrize("damage", ["truncated", "empty", "garbage"])
def test_render_on_a_corrupt_log_is_one_line(finished_run, tmp_path, damage, capsys):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    data = (run / "log.npz").read_bytes()
    (run / "log.npz").write_bytes({"truncated": data[: len(data) // 2], "empty": b"", "garbage": b"not a zip" * 10}[damage])
    before = _files(run)
    code = main(["render", str(run)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"mjquad: error: {run / 'log.npz'}: unreadable log")
    assert _files(run) == before  # nothing written


def test_render_on_a_directory_that_is_not_a_run(tmp_path, capsys):
    assert main(["render", str(tmp_path)]) == 2
    assert "is not a run directory (missing scenario.toml)" in capsys.readouterr().err


# --------------------------------------------------------------------------- plugins


def _dist(site: Path, dist: str, entry: str, module: str, code: str) -> None:
    (site / module).mkdir(parents=True)
    (site / module / "__init__.py").write_text(textwrap.dedent(code))
    di = site / f"{dist}-0.1.dist-info"
    di.mkdir()
    (di / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (di / "entry_points.txt").write_text(f"[mjquad.controllers]\n{entry}\n")


CLASH = """
from mjquad.control.base import Controller
class Fake(Controller):
    def reset(self, ctx): pass
    def compute(self, t, state, ref): return None
"""


@pytest.fixture
def site_with_bad_plugins(tmp_path):
    site = tmp_path / "site"
    _dist(site, "clashing-ctrl", "pd = clashing:Fake", "clashing", CLASH)
    _dist(site, "broken-ctrl", "broken = brokenmod:Nope", "brokenmod", "import does_not_exist_anywhere\n")
    _dist(site, "exiting-ctrl", "exiting = exitmod:Nope", "exitmod", "import sys\nsys.exit(3)\n")
    return site


def test_broken_and_clashing_entry_points_are_skipped_with_a_warning(site_with_bad_plugins):
    env = dict(os.environ, PYTHONPATH=str(site_with_bad_plugins))
    r = subprocess.run([EXE, "list"], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    warn = [ln for ln in r.stderr.splitlines() if ln.startswith("mjquad: warning:")]
    assert len(warn) == 3 and "Traceback" not in r.stderr
    assert any("clashing-ctrl" in w and "'pd' is already registered (by mjquad.control.pd)" in w for w in warn)
    assert any("broken-ctrl" in w and "ModuleNotFoundError" in w for w in warn)
    assert any("exiting-ctrl" in w and "sys.exit(3)" in w for w in warn)
    ctrls = next(ln for ln in r.stdout.splitlines() if ln.startswith("controllers:"))
    assert "pd" in ctrls and "broken" not in ctrls and "exiting" not in ctrls


def test_a_broken_entry_point_asked_for_by_name_is_exit_2(site_with_bad_plugins, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(site_with_bad_plugins))
    out = tmp_path / "o"
    r = subprocess.run([EXE, "run", "square", "--controller", "broken", "--out", str(out), "--no-video"],
                       capture_output=True, text=True, env=env, timeout=120)
    err = [ln for ln in r.stderr.splitlines() if not ln.startswith("mjquad: warning:")]
    assert r.returncode == 2 and len(err) == 1, r.stderr
    assert "'broken' is not available" in err[0] and "broken-ctrl" in err[0] and "does_not_exist_anywhere" in err[0]
    assert not out.exists()


def test_the_clashing_entry_point_does_not_replace_the_builtin(site_with_bad_plugins, monkeypatch, capsys):
    monkeypatch.syspath_prepend(str(site_with_bad_plugins))
    saved = dict(control._REGISTRY)
    monkeypatch.setattr(control, "_loaded", False)
    monkeypatch.setattr(control, "_BROKEN", {})
    try:
        with pytest.warns(MjquadWarning):
            assert control.get("pd").__module__ == "mjquad.control.pd"
    finally:
        control._REGISTRY.clear()
        control._REGISTRY.update(saved)
        for m in ("clashing", "brokenmod", "exitmod"):
            sys.modules.pop(m, None)


OWN_CTRL = """
from mjquad import control
from mjquad.control.pd import SaturatedPD

@control.register("my-pd")
class MyPD(SaturatedPD):
    pass
"""


def test_plugin_option_on_run_and_render(tmp_path, capsys):
    plugin = _write(tmp_path, "mine.py", OWN_CTRL)
    out = tmp_path / "run"
    scen = _write(tmp_path, "hop.toml", HOP)
    assert main(["run", str(scen), "--controller", "my-pd", "--plugin", str(plugin), "--out", str(out), "--no-video", "--quiet",
                 "--figures", "none"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["controller"] == "my-pd" and m["vehicles"]["uav1"]["waypoints_reached"] == 1
    # render rebuilds the run's controllers: the plugin must be given again
    control._REGISTRY.pop("my-pd", None)
    for name in [n for n in sys.modules if n.startswith("mjquad_plugin_mine_")]:
        del sys.modules[name]
    capsys.readouterr()
    assert main(["render", str(out)]) == 2
    assert "unknown controller 'my-pd'" in capsys.readouterr().err


@pytest.mark.parametrize("body,expect", [("import sys\nsys.exit(3)\n", "it called sys.exit(3)"),
                                         ("raise RuntimeError('licence server down')\n", "RuntimeError: licence server down"),
                                         # a message that opens with a blank line: its first line with text is shown
                                         ("raise RuntimeError('\\n  licence server down\\nretry')\n", "RuntimeError: licence server down")])
def test_a_failing_plugin_on_run_is_one_line_exit_2(tmp_path, capsys, body, expect):
    plugin = _write(tmp_path, "bad.py", body)
    out = tmp_path / "o"
    code = main(["run", "square", "--plugin", str(plugin), "--out", str(out), "--no-video"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("mjquad: error: --plugin: importing") and expect in err[0]
    assert not out.exists()


# --------------------------------------------------------------------------- solver counters


def test_run_level_solver_counts_add_up_over_vehicles():
    """Every counter of the run-level block is the sum of the vehicles' (nested tables too);
    maxima take the maximum, settings are kept, event lists concatenated."""
    from mjquad.flight.metrics import merge_solver_stats

    a = {"solves": 10, "qp_status_counts": {"solved": 3}, "input_sources": {"qp": 3, "unconstrained": 7},
         "qp_iterations_max": 4, "horizons": {"hp": 100}, "fallback_events": [1], "path": "qr"}
    b = {"solves": 10, "qp_status_counts": {"solved": 1, "max_iter_reached": 2}, "input_sources": {"qp": 3, "unconstrained": 7},
         "qp_iterations_max": 9, "horizons": {"hp": 100}, "fallback_events": [2, 3], "path": "qr"}
    m = merge_solver_stats([a, b])
    assert m == {"solves": 20, "qp_status_counts": {"solved": 4, "max_iter_reached": 2}, "input_sources": {"qp": 6, "unconstrained": 14},
                 "qp_iterations_max": 9, "horizons": {"hp": 100}, "fallback_events": [1, 2, 3], "path": "qr"}


@pytest.mark.slow
def test_formation_run_reports_every_vehicles_solver(tmp_path):
    """The demo's formation with mpc on all three: the run-level counters cover all vehicles,
    so the input sources add up to every vehicle's ticks."""
    from mjquad.flight import runner
    from mjquad.scenario import builtin as scenarios

    s = scenarios.load_scenario("formation")
    import dataclasses

    s = dataclasses.replace(s, duration_s=2.0)
    res = runner.run(s, controller="mpc", out_dir=tmp_path / "f", video=False, progress=False, figures="none")
    m = res.metrics
    ticks = [v["solver"]["control_ticks"] for v in m["vehicles"].values()]
    assert len(ticks) == 3 and m["solver"]["control_ticks"] == sum(ticks)
    assert sum(m["solver"]["input_sources"].values()) == sum(ticks)
    assert m["solver"]["solves"] == sum(v["solver"]["solves"] for v in m["vehicles"].values())


# --------------------------------------------------------------------------- the suite's own MUJOCO_GL


@pytest.mark.render
def test_a_users_mujoco_gl_cannot_abort_the_suite(tmp_path):
    """`MUJOCO_GL=glfw make test` on a machine without a display used to abort in video.py."""
    env = dict(os.environ, MUJOCO_GL="glfw")
    env.pop("DISPLAY", None)
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(ROOT / "tests" / "test_video.py"),
                        "-k", "test_frames_not_blank_and_change_as_the_vehicle_moves", "--rootdir", str(ROOT)],
                       capture_output=True, text=True, env=env, timeout=300, cwd=ROOT)
    assert r.returncode == 0 and " passed" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]


# --------------------------------------------------------------------------- a non-editable install


@pytest.mark.slow
def test_wheel_installed_non_editable_flies_from_another_directory(tmp_path):
    """Build the wheel, install it (not editable) into a fresh venv and fly from elsewhere.

    The fresh venv sees this venv's dependencies through a .pth line (so the test needs no
    network and no second copy of MuJoCo), but not this checkout: .pth lines are plain path
    entries, so the editable install's own finder there is not run, and the child's working
    directory is outside the repository. The test asserts that mjquad was imported from the
    new venv's site-packages.
    """
    import shutil
    import sysconfig

    src = tmp_path / "src"
    tracked = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                             capture_output=True, check=True).stdout.split(b"\0")
    for rel in filter(None, (t.decode() for t in tracked)):
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, src / rel)
    wheels = tmp_path / "wheels"
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(wheels), str(src)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    (wheel,) = wheels.glob("mjquad-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--quiet", "--no-deps", str(wheel)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    for f in ("quadrotor.xml", "arena.xml", "micro_x.xml", "heavy_x.xml"):
        assert (site / "mjquad" / "assets" / f).is_file(), f
    assert (site / "mjquad" / "campaign" / "templates" / "report.html.j2").is_file()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    _write(elsewhere, "hop.toml", HOP)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    r = subprocess.run([str(py), "-c", "import mjquad; print(mjquad.__file__)"], capture_output=True, text=True, cwd=elsewhere, env=env)
    assert r.returncode == 0 and r.stdout.strip().startswith(str(site)), r.stdout + r.stderr
    # r1 draws the figures from the installed package; the others fly without (r2: the whole
    # square and its video, at 10 frames/s: the renderer from the installed package)
    for cmd in (["run", "hop.toml", "--controller", "mpc", "--no-video", "--quiet", "--out", "r1"],
                ["run", "square", "--controller", "pd", "--quiet", "--out", "r2", "--video-size", "160x120", "--fps", "10",
                 "--figures", "none"],
                ["run", "hop.toml", "--vehicle", "micro-x", "--no-video", "--quiet", "--out", "r3", "--figures", "none"],
                ["run", "hop.toml", "--vehicle", "heavy-x", "--no-video", "--quiet", "--out", "r4", "--figures", "none"],
                # a short campaign, its report from the template the package declares as data
                ["compare", "hop.toml", "--controllers", "pd", "--seeds", "0", "--no-video", "--quiet", "--out", "c1",
                 "--figures", "none", "--workers", "1"]):
        r = subprocess.run([str(venv / "bin" / "mjquad"), *cmd], capture_output=True, text=True, cwd=elsewhere, env=env, timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
    m1 = json.loads((elsewhere / "r1" / "metrics.json").read_text())
    assert m1["exit_status"] == "completed" and m1["vehicles"]["uav1"]["waypoints_reached"] == 1
    assert m1["figures"] and all((elsewhere / "r1" / f).stat().st_size > 0 for f in m1["figures"].values())
    m2 = json.loads((elsewhere / "r2" / "metrics.json").read_text())
    assert m2["vehicles"]["uav1"]["waypoints_reached"] == m2["vehicles"]["uav1"]["waypoints_total"]
    assert (elsewhere / "r2" / "video.mp4").stat().st_size > 0
    assert "<html" in (elsewhere / "c1" / "report.html").read_text()
    for run, veh in (("r3", "micro-x"), ("r4", "heavy-x")):  # the built-in vehicles ship as package data
        m = json.loads((elsewhere / run / "metrics.json").read_text())
        assert m["vehicles"]["uav1"]["vehicle"]["name"] == veh and m["vehicles"]["uav1"]["waypoints_reached"] == 1
