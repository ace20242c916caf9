"""The command line: bad input is one line on stderr, exit 2, nothing written; a run's files."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import hop_toml

from mjquad.cli import main

GOOD = hop_toml("my-square", duration_s=1.0, dwell_s=1.0)


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def run_cli(args, capsys):
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    return code, err


BAD = [
    ("malformed", 'duration_s = \n[[vehicles]]', "malformed TOML"),
    ("unknown_key", GOOD + "colour = 'red'\n", "vehicles[0].colour: unknown key"),
    ("unknown_top", GOOD.replace("duration_s", "durations_s = 3.0\nduration_s"), "durations_s: unknown key"),
    ("wrong_type", GOOD.replace("duration_s = 1.0", 'duration_s = "long"'), "duration_s: expected a number"),
    ("wrong_length", GOOD.replace("start = [0.0, 0.0, 1.0]", "start = [0.0, 1.0]"), "vehicles[0].start: expected a list of 3 numbers"),
    ("negative_dwell", GOOD.replace("dwell_s = 1.0", "dwell_s = -1.0"), "vehicles[0].dwell_s: expected a positive number"),
    ("missing_start", GOOD.replace("start = [0.0, 0.0, 1.0]\n", ""), "vehicles[0].start: missing required key"),
    ("below_floor", GOOD.replace("[[0.5, 0.0, 1.0]]", "[[0.5, 0.0, -0.2]]"), "vehicles[0].waypoints[0]: expected z > 0.04 m"),
    ("start_in_obstacle", GOOD + "[[obstacles]]\ncenter = [0.1, 0.0]\nradius = 0.2\n", "vehicles[0].start: the vehicle"),
    ("waypoint_in_obstacle", GOOD + "[[obstacles]]\ncenter = [0.6, 0.0]\nradius = 0.2\n", "vehicles[0].waypoints[0]: the vehicle"),
    ("bad_radius", GOOD + "[[obstacles]]\ncenter = [3.0, 0.0]\nradius = 0.0\n", "obstacles[0].radius: expected a positive number"),
    # a radius wider than the arena is a typo, named in a short line (not 300 digits)
    ("huge_radius", GOOD + "[[obstacles]]\ncenter = [3.0, 0.0]\nradius = 1e300\n", "obstacles[0].radius: expected at most 9 m (the arena's half-width), got 1e+300 m"),
    ("too_close", GOOD + "[[vehicles]]\nname = 'uav2'\nstart = [0.3, 0.0, 1.0]\nwaypoints = [[1.0, 1.0, 1.0]]\n", "vehicles[1].start: 'uav2' starts 0.300 m from 'uav1'"),
    ("dup_name", GOOD + "[[vehicles]]\nname = 'uav1'\nstart = [2.0, 0.0, 1.0]\nwaypoints = [[1.0, 1.0, 1.0]]\n", "vehicles[1].name: duplicate"),
    ("not_multiple", GOOD.replace("duration_s = 1.0", "duration_s = 1.0\ncontrol_dt_s = 0.015\nphysics_dt_s = 0.002"), "control_dt_s: expected a whole multiple"),
    ("unknown_ctrl_in_file", GOOD + "controller = 'lqr9'\n", "vehicles[0].controller: unknown controller 'lqr9'; expected one of"),
    ("outside_arena", GOOD.replace("[[0.5, 0.0, 1.0]]", "[[50.0, 0.0, 1.0]]"), "vehicles[0].waypoints[0]: expected |x|, |y| <="),
]


@pytest.mark.parametrize("name, text, msg", BAD, ids=[b[0] for b in BAD])
def test_bad_scenario_file(tmp_path, capsys, name, text, msg):
    p = write(tmp_path, text)
    out = tmp_path / "out"
    code, err = run_cli(["run", p, "--out", out, "--no-video"], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mjquad: error: "), err
    assert msg in lines[0]
    assert "Traceback" not in err
    assert not out.exists()  # nothing written


def test_unknown_controller_lists_valid_names(tmp_path, capsys):
    code, err = run_cli(["run", "square", "--controller", "nope", "--out", tmp_path / "o", "--no-video"], capsys)
    assert code == 2 and "--controller: unknown controller 'nope'; expected one of" in err and "'pd'" in err
    assert not (tmp_path / "o").exists()


def test_unknown_camera_is_refused_before_the_flight(tmp_path, capsys):
    """``--camera`` names a view or a camera of the compiled scene, which is known before the
    flight: a bad one is bad input like any other (one line, exit 2, no run directory), not an
    error after the log, the metrics and the figures are written."""
    out = tmp_path / "o"
    code, err = run_cli(["run", write(tmp_path, GOOD), "--camera", "nope", "--out", out, "--quiet"], capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith("mjquad: error: --camera: no camera named 'nope' in the model; expected one of ")
    names = err.split("expected one of ")[1]
    assert "'overview'" in names and "'uav1/chase'" in names and names.count("'overview'") == 1, err
    assert not out.exists()


def test_unknown_scenario(tmp_path, capsys):
    code, err = run_cli(["run", "spiral", "--out", tmp_path / "o"], capsys)
    assert code == 2 and "scenario: unknown scenario 'spiral'; expected one of" in err and "square" in err


def test_missing_scenario_file(tmp_path, capsys):
    code, err = run_cli(["run", tmp_path / "none.toml"], capsys)
    assert code == 2 and "cannot read scenario file" in err and len(err.strip().splitlines()) == 1


def test_unwritable_output_directory(tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("x")  # as root, permissions do not stop writes; a file as parent does
    p = write(tmp_path, GOOD)
    code, err = run_cli(["run", p, "--out", blocker / "run", "--no-video"], capsys)
    assert code == 2 and "--out: cannot write to output directory" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("args, msg", [(["--seed", "-3"], "--seed"), (["--video-size", "641x480"], "--video-size"), (["--fps", "0"], "--fps"),
                                       # a huge frame is a typo named as such, not blamed on a missing OpenGL
                                       (["--video-size", "100000x100000"], "--video-size: expected a width and height of at most 4096 px")])
def test_bad_command_line_values(tmp_path, capsys, args, msg):
    code, err = run_cli(["run", "square", "--out", tmp_path / "o", *args], capsys)
    assert code == 2 and msg in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "square" in out and "obstacle" in out and "formation" in out and "pd" in out


def test_run_writes_its_files(tmp_path, capsys):
    p = write(tmp_path, GOOD)
    out = tmp_path / "run"
    code, _ = run_cli(["run", p, "--out", out, "--no-video", "--quiet"], capsys)
    assert code == 0
    for f in ("scenario.toml", "scene.xml", "log.npz", "metrics.json", "xy_path.png", "x_t.png", "y_t.png", "angles.png"):
        assert (out / f).stat().st_size > 0, f
    m = json.loads((out / "metrics.json").read_text())
    for k in ("scenario", "controller", "seed", "exit_status", "sim_time_s", "realtime_factor", "vehicles", "solver"):
        assert k in m
    v = m["vehicles"]["uav1"]
    for k in ("rmse_m", "max_error_m", "final_error_m", "waypoints_reached", "waypoints_total", "max_tilt_deg", "min_clearance_m", "collisions", "saturation_fraction"):
        assert k in v
    assert m["scenario"] == "my-square" and m["exit_status"] == "completed" and m["sim_time_s"] == pytest.approx(1.0)
    with np.load(out / "log.npz") as z:
        for k in ("t", "pos", "vel", "euler", "ref", "command", "thrust", "qpos"):
            assert k in z.files
    # the resolved scenario round-trips and names the controller
    from mjquad.scenario import load_scenario_file

    s = load_scenario_file(out / "scenario.toml")
    assert s.vehicles[0].controller == "pd" and s.duration_s == 1.0


def test_console_script_exit_status_and_no_traceback(tmp_path):
    """The installed `mjquad` entry point, in a child process: exit 2 and one line."""
    exe = os.path.join(os.path.dirname(sys.executable), "mjquad")
    r = subprocess.run([exe, "run", "nosuch"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


@pytest.mark.parametrize("gl", ["bogus", "osmesa"])
def test_unusable_mujoco_gl_is_one_line(tmp_path, gl):
    """MUJOCO_GL is read when mujoco is imported: a bad value or a missing library would make
    `import mujoco` itself fail; the CLI says so in one line (libOSMesa is not installed here)."""
    exe = os.path.join(os.path.dirname(sys.executable), "mjquad")
    env = dict(os.environ, MUJOCO_GL=gl)
    env.pop("PYOPENGL_PLATFORM", None)
    r = subprocess.run([exe, "run", "square", "--no-video", "--out", str(tmp_path / "o")], capture_output=True, text=True, env=env)
    if gl == "osmesa" and r.returncode == 0:  # a machine with libOSMesa renders with it: fine
        return
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert f"MUJOCO_GL='{gl}'" in r.stderr and not (tmp_path / "o").exists()
