"""Inputs with limits: the scenario (TOML), vehicle (MJCF, with what it includes and uses) and
trajectory (CSV) files must be regular files within their named limits, checked before they are
opened; a vehicle whose files a run could not copy leaves no empty ``--out``; ``mjquad render``
on a plain file or on a log of another model is one line; ``render`` removes what a killed
process left in the run directory.

Every refusal is reproduced at the command line: exit 2, one line naming the field, no traceback,
nothing written (``--out`` does not exist). A FIFO would block a reader that opened it, and
``/dev/zero`` or a sparse file of a terabyte would fill the memory of one that read it: each test
of those runs under an alarm, so a regression fails instead of hanging.
"""

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import hop_toml

import mjquad.reference.trajectories as trajectories
from mjquad.cli import main
from mjquad.errors import ConfigError
from mjquad.scenario.files import load_scenario_file
from mjquad.scenario.limits import (
    MAX_MJCF_FILE_BYTES,
    MAX_SCENARIO_FILE_BYTES,
    MAX_TRAJECTORY_FILE_BYTES,
    MAX_TRAJECTORY_ROWS,
    MAX_VEHICLE_FILES_BYTES,
)
from mjquad.scenario.vehicles import BUILTIN

HOP = hop_toml(duration_s=0.5, dwell_s=0.5)
QUAD = BUILTIN["ardrone"].path.read_text()
#: A file this large would take minutes and all the memory to read: refusing it at once proves
#: that its size was checked before it was read. Sparse, so it takes no disk.
HUGE = 1 << 40


@pytest.fixture(autouse=True)
def _alarm():
    """A test that blocks (a FIFO opened) or reads for long (``/dev/zero``) fails after 20 s."""
    def hung(signum, frame):
        raise TimeoutError("blocked or read an input file instead of refusing it")

    old = signal.signal(signal.SIGALRM, hung)
    signal.alarm(20)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


def sparse(path: Path, size: int) -> Path:
    with open(path, "wb") as f:
        f.truncate(size)
    return path


def fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def refused(capsys, args, out: Path) -> str:
    """``mjquad ARGS --out OUT``: exit 2, one line, no traceback, ``out`` never created."""
    code = main([*map(str, args), "--out", str(out), "--no-video", "--figures", "none", "--quiet"])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert not out.exists(), "the refused run left its --out folder"
    return lines[0]


# --------------------------------------------------------------------------- scenario files


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "directory"])
def test_a_scenario_path_that_is_not_a_regular_file_is_one_line(tmp_path, capsys, kind):
    path = {"fifo": lambda: fifo(tmp_path / "s.toml"), "dev-zero": lambda: Path("/dev/zero"),
            "directory": lambda: (tmp_path / "d.toml").mkdir() or tmp_path / "d.toml"}[kind]()
    line = refused(capsys, ["run", path], tmp_path / "out")
    what = {"fifo": "is a named pipe (FIFO), not a regular file", "dev-zero": "is a character device, not a regular file",
            "directory": "is a directory, not a regular file"}[kind]
    assert line == f"mjquad: error: {path}: {str(path)!r} {what}; expected a TOML scenario file"


def test_a_scenario_file_over_the_limit_is_refused_before_it_is_read(tmp_path, capsys):
    huge = sparse(tmp_path / "huge.toml", HUGE)
    line = refused(capsys, ["run", huge], tmp_path / "out")
    assert "holds 1 TiB, more than MAX_SCENARIO_FILE_BYTES = 1 MiB" in line, line


def test_the_scenario_size_limit_on_both_sides(tmp_path):
    text = HOP.encode()
    at = tmp_path / "at.toml"
    at.write_bytes(text + b"#" * (MAX_SCENARIO_FILE_BYTES - len(text)))  # a comment fills it up to the limit
    assert at.stat().st_size == MAX_SCENARIO_FILE_BYTES
    assert load_scenario_file(at).duration_s == 0.5
    over = tmp_path / "over.toml"
    over.write_bytes(at.read_bytes() + b"#")
    with pytest.raises(ConfigError, match="more than MAX_SCENARIO_FILE_BYTES"):
        load_scenario_file(over)


# --------------------------------------------------------------------------- vehicle files


def vehicle(tmp_path: Path, *, include: str | None = None, mesh: str | None = None) -> Path:
    """The built-in quadrotor as a user's file in ``tmp_path/v/``, including ``include`` or
    declaring a mesh from ``mesh`` (the file names, relative to the vehicle's file)."""
    d = tmp_path / "v"
    d.mkdir(exist_ok=True)
    text = QUAD
    if include is not None:
        text = text.replace('<mujoco model="quadrotor">', f'<mujoco model="quadrotor">\n  <include file="{include}"/>')
    if mesh is not None:
        text = text.replace("  <asset>", f'  <asset>\n    <mesh name="extra" file="{mesh}"/>')
    p = d / "quad.xml"
    p.write_text(text)
    return p


def test_a_users_vehicle_file_still_flies(tmp_path, capsys):
    """The control: the same file without a bad part is accepted (so each refusal below is the part's)."""
    empty = tmp_path / "v" / "empty.xml"
    empty.parent.mkdir()
    empty.write_text("<mujoco/>\n")
    assert main(["run", str(_scenario(tmp_path)), "--vehicle", str(vehicle(tmp_path, include="empty.xml")),
                 "--out", str(tmp_path / "out"), "--no-video", "--figures", "none", "--quiet"]) == 0
    assert (tmp_path / "out" / "vehicles" / "uav1" / "empty.xml").exists()


@pytest.mark.parametrize("where", ["the file", "an include", "a mesh"])
@pytest.mark.parametrize("kind", ["fifo", "dev-zero"])
def test_a_vehicle_file_that_is_not_a_regular_file_is_one_line(tmp_path, capsys, where, kind):
    target = fifo(tmp_path / "v.xml") if kind == "fifo" else Path("/dev/zero")
    if where == "the file":
        spec = target
        if kind == "dev-zero":  # an MJCF file is named .xml
            spec = tmp_path / "zero.xml"
            spec.symlink_to(target)
    else:
        (tmp_path / "v").mkdir()
        name = "part.xml" if where == "an include" else "part.stl"
        (tmp_path / "v" / name).symlink_to(target)  # inside the vehicle's folder, a FIFO or a device behind it
        spec = vehicle(tmp_path, **({"include": name} if where == "an include" else {"mesh": name}))
    line = refused(capsys, ["run", _scenario(tmp_path), "--vehicle", spec], tmp_path / "out")
    assert ("named pipe (FIFO)" if kind == "fifo" else "character device") in line, line
    assert line.startswith("mjquad: error: --vehicle: " if where == "the file" else "mjquad: error: vehicles[0].vehicle: "), line


@pytest.mark.parametrize("where,limit", [("the file", "MAX_MJCF_FILE_BYTES"), ("an include", "MAX_MJCF_FILE_BYTES"),
                                         ("a mesh", "MAX_VEHICLE_FILES_BYTES")])
def test_a_vehicle_file_over_its_limit_is_refused_before_it_is_read(tmp_path, capsys, where, limit):
    if where == "the file":
        spec = sparse(tmp_path / "huge.xml", HUGE)
    else:
        (tmp_path / "v").mkdir()
        name = "huge.xml" if where == "an include" else "huge.stl"
        sparse(tmp_path / "v" / name, HUGE)
        spec = vehicle(tmp_path, **({"include": name} if where == "an include" else {"mesh": name}))
    line = refused(capsys, ["run", _scenario(tmp_path), "--vehicle", spec], tmp_path / "out")
    assert f"more than {limit} = " in line, line


def test_the_vehicle_limits_on_both_sides(tmp_path):
    from mjquad.scenario.vehicles import check_vehicle_files

    p = vehicle(tmp_path, include="inc.xml", mesh="m.stl")
    inc = tmp_path / "v" / "inc.xml"
    inc.write_bytes(b"<mujoco/>" + b" " * (MAX_MJCF_FILE_BYTES - 9))  # an include exactly at its limit
    sparse(tmp_path / "v" / "m.stl", MAX_VEHICLE_FILES_BYTES - MAX_MJCF_FILE_BYTES - p.stat().st_size)  # the total at its limit
    assert len(check_vehicle_files(p)) == 3
    sparse(tmp_path / "v" / "m.stl", MAX_VEHICLE_FILES_BYTES - MAX_MJCF_FILE_BYTES - p.stat().st_size + 1)
    with pytest.raises(ConfigError, match="the files it uses hold more than MAX_VEHICLE_FILES_BYTES = 32 MiB"):
        check_vehicle_files(p)
    inc.write_bytes(inc.read_bytes() + b" ")
    with pytest.raises(ConfigError, match="more than MAX_MJCF_FILE_BYTES = 1 MiB"):
        check_vehicle_files(p)


def test_a_vehicle_that_uses_a_file_outside_its_folder_leaves_no_out(tmp_path, capsys):
    """It composes and compiles (MuJoCo finds ``../``), but the run directory could not copy it:
    refused before the run directory is claimed, so no empty ``--out`` is left behind."""
    (tmp_path / "common.xml").write_text("<mujoco/>\n")
    spec = vehicle(tmp_path, include="../common.xml")
    line = refused(capsys, ["run", _scenario(tmp_path), "--vehicle", spec], tmp_path / "out")
    assert line == (f"mjquad: error: vehicles[0].vehicle: {spec}: uses '../common.xml' outside its own directory; "
                    "keep the files it uses beside it")


# --------------------------------------------------------------------------- trajectory files


def _scenario(tmp_path: Path, csv: str | None = None) -> Path:
    p = tmp_path / "hop.toml"
    text = HOP
    if csv is not None:
        text = text.replace("waypoints = [[0.5, 0.0, 1.0]]\n", "") .replace("dwell_s = 0.5\n", "")
        text += f'trajectory = {{ kind = "csv", file = "{csv}" }}\n'
    p.write_text(text)
    return p


def _csv(n: int) -> str:
    return "t,x,y,z\n" + "".join(f"{i * 0.1:.3f},0.0,0.0,1.0\n" for i in range(n))  # a hover: inside any envelope


def test_hop_toml_with_a_csv_trajectory_flies(tmp_path, capsys):
    """The control of the CSV cases below: the scenario flies with a good file."""
    (tmp_path / "ok.csv").write_text(_csv(6))
    assert main(["run", str(_scenario(tmp_path, "ok.csv")), "--out", str(tmp_path / "out"),
                 "--no-video", "--figures", "none", "--quiet"]) == 0


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "directory"])
def test_a_trajectory_path_that_is_not_a_regular_file_is_one_line(tmp_path, capsys, kind):
    path = {"fifo": lambda: fifo(tmp_path / "t.csv"), "dev-zero": lambda: Path("/dev/zero"),
            "directory": lambda: (tmp_path / "t.csv").mkdir() or tmp_path / "t.csv"}[kind]()
    line = refused(capsys, ["run", _scenario(tmp_path, str(path))], tmp_path / "out")
    what = {"fifo": "a named pipe (FIFO)", "dev-zero": "a character device", "directory": "a directory"}[kind]
    assert line == (f"mjquad: error: vehicles[0].trajectory.file: {str(path)!r} is {what}, not a regular file; "
                    "expected a CSV trajectory file")


def test_a_trajectory_file_over_the_limit_is_refused_before_it_is_read(tmp_path, capsys):
    sparse(tmp_path / "huge.csv", HUGE)
    line = refused(capsys, ["run", _scenario(tmp_path, "huge.csv")], tmp_path / "out")
    assert "more than MAX_TRAJECTORY_FILE_BYTES = 512 MiB" in line, line


def test_the_trajectory_limits_hold_an_hour_at_1_khz_in_numpys_default_format(tmp_path):
    """The argument of the limits: 3.6 M samples fit in the rows, and as ``np.savetxt`` writes
    them by default (``%.18e``, the longest numbers: negative, three-digit exponents aside) in the bytes."""
    assert MAX_TRAJECTORY_ROWS >= 3600 * 1000
    row = tmp_path / "row.csv"
    np.savetxt(row, [[3599.999, -1.5, -2.5, 1.5, -3.14159]], delimiter=",")
    assert 3600 * 1000 * row.stat().st_size <= MAX_TRAJECTORY_FILE_BYTES


def test_the_row_limit_on_both_sides(tmp_path, monkeypatch):
    """Counted as the file is read (the bound on the memory and the spline's work)."""
    monkeypatch.setattr(trajectories, "MAX_TRAJECTORY_ROWS", 10)
    at, over = tmp_path / "at.csv", tmp_path / "over.csv"
    at.write_text(_csv(10))
    over.write_text(_csv(11))
    assert len(trajectories.read_csv_trajectory(at, "f").t_s) == 10
    with pytest.raises(ConfigError, match=r"over.csv line 12: more than MAX_TRAJECTORY_ROWS = 10 samples"):
        trajectories.read_csv_trajectory(over, "f")


def test_the_trajectory_byte_limit_on_both_sides(tmp_path, monkeypatch):
    text = _csv(5)
    monkeypatch.setattr(trajectories, "MAX_TRAJECTORY_FILE_BYTES", len(text))
    (tmp_path / "at.csv").write_text(text)
    (tmp_path / "over.csv").write_text(text + "#")
    assert len(trajectories.read_csv_trajectory(tmp_path / "at.csv", "f").t_s) == 5
    with pytest.raises(ConfigError, match="more than MAX_TRAJECTORY_FILE_BYTES"):
        trajectories.read_csv_trajectory(tmp_path / "over.csv", "f")


# --------------------------------------------------------------------------- mjquad render


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("finished")
    (d / "hop.toml").write_text(HOP)
    out = d / "run"
    assert main(["run", str(d / "hop.toml"), "--out", str(out), "--no-video", "--quiet", "--figures", "none"]) == 0
    return out


def _files(d: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in d.iterdir()}


def test_render_on_a_plain_file_is_one_line(tmp_path, capsys):
    plain = tmp_path / "notes.txt"
    plain.write_text("not a run")
    assert main(["render", str(plain)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"mjquad: error: RUN_DIR: {str(plain)!r} is a file, not a directory; expected a run directory "
                   "(written by mjquad run)"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]  # nothing written


def _reshaped(z, damage: str) -> dict:
    arrays = {k: z[k] for k in z.files}
    q = arrays["qpos"]
    if damage == "columns":
        arrays["qpos"] = q[:, :-1]  # one coordinate short of the model's nq
    elif damage == "rows":
        arrays["qpos"] = q[:-3]  # three physics steps fewer than t_phys
    elif damage == "vehicles":
        arrays["pos"] = np.concatenate([arrays["pos"], arrays["pos"]], axis=1)  # a second vehicle's states
    return arrays


@pytest.mark.parametrize("damage,expect", [
    ("columns", "qpos has shape (250, 6), expected (250, 7) (one row per physics step (t_phys), nq = 7 columns"),
    ("rows", "qpos has shape (247, 7), expected (250, 7)"),
    ("vehicles", "pos has shape (25, 2, 3), expected (25, 1, 3)"),
])
def test_render_on_a_log_of_another_shape_is_one_line_naming_it(finished_run, tmp_path, capsys, damage, expect):
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    with np.load(run / "log.npz") as z:
        arrays = _reshaped(z, damage)
    np.savez(run / "log.npz", **arrays)
    before = _files(run)
    assert main(["render", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"mjquad: error: {run / 'log.npz'}: {expect}"), err
    assert _files(run) == before  # nothing written


@pytest.mark.render
def test_render_removes_what_a_killed_process_left_and_keeps_a_running_ones(finished_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    killed = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    killed.send_signal(signal.SIGKILL)
    killed.wait()
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        dead = [run / f".video.tmp.{killed.pid}.mp4", run / f".metrics.tmp.{killed.pid}.json"]
        for p in dead:
            p.write_bytes(b"half a file")
        dead_dir = run / f".uav1.tmp.{killed.pid}.x7q"
        (dead_dir / "sub").mkdir(parents=True)
        live = run / f".log.tmp.{alive.pid}.npz"  # a process that still writes there
        live.write_bytes(b"being written")
        assert main(["render", str(run), "--video-size", "64x48", "--fps", "10"]) == 0, capsys.readouterr().err
        assert not any(p.exists() for p in dead) and not dead_dir.exists()
        assert live.exists() and (run / "video.mp4").stat().st_size > 0
    finally:
        alive.kill()
        alive.wait()
