"""`mjquad compare` under faults: corrupt run directories, a full disk, a ``kill -9`` of the
campaign, failing plugins, a script without ``if __name__ == "__main__":``, an interrupted video
phase, interrupted writes of the outputs, and the per-vehicle solver counters of a formation.

Each test reproduces the fault for real and checks the one-line message, the exit status, what
is on disk afterwards, and that a resume completes the work.
"""

import csv
import dataclasses
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import hop_toml, logs_equal, short_scenario

from mjquad.campaign import (
    CampaignSpec,
    Job,
    is_finished,
    run_campaign,
    run_dir,
    run_state,
)
from mjquad.campaign.physics import check_identical_physics
from mjquad.campaign.rundir import failure_record
from mjquad.campaign.worker import execute
from mjquad.cli import main
from mjquad.errors import ExitStatus, MjquadWarning, RunState
from mjquad.files import TMP_MARK
from mjquad.scenario import Formation
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.log import Log

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = str(Path(__file__).resolve().with_name("compare_plugin.py"))
HOP_TOML = hop_toml("hop2", duration_s=1.0)
OUTPUTS = ("table.csv", "table.md", "runs.csv", "timing.csv", "timing.md", "plots/hop2_xy.png", "plots/hop2_error.png")


def write_toml(d: Path) -> Path:
    p = Path(d) / "hop2.toml"
    p.write_text(textwrap.dedent(HOP_TOML))
    return p


def compare_args(toml, out, controllers="pd", seeds="0", workers="1", *extra):
    return ["compare", str(toml), "--controllers", controllers, "--seeds", seeds, "--workers", workers,
            "--out", str(out), "--no-report", "--quiet", "--figures", "none", *extra]


def cli(args, cwd, env=None, timeout=120):
    """`python -m mjquad.cli ARGS` in a subprocess; (exit status, stderr)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL="egl", **(env or {}))
    r = subprocess.run([sys.executable, "-m", "mjquad.cli", *args], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=timeout)
    return r.returncode, r.stderr


def lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.strip()]


def metrics_files(out: Path) -> list[Path]:
    return sorted(Path(out).glob("runs/*/*/*/metrics.json"))


def leftovers(out: Path) -> list[Path]:
    """Temporary files and hidden frame folders anywhere in a campaign directory."""
    return [p for p in Path(out).rglob(".*") if TMP_MARK in p.name or p.parent.name == "video"]


def status_of(d: Path) -> str:
    return json.loads((Path(d) / "metrics.json").read_text())["exit_status"]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished campaign: pd and mpc on a 1 s hop, seeds 0-2 (copied by the tests that change it)."""
    base = tmp_path_factory.mktemp("faults")
    toml = write_toml(base)
    out = base / "camp"
    assert main(compare_args(toml, out, "pd,mpc", "0-2", "2", "--no-video")) == 0
    spec = CampaignSpec((scenarios.load_scenario(str(toml)),), ("pd", "mpc"), (0, 1, 2), figures="none")
    return toml, out, spec


def copy_of(finished, tmp_path) -> Path:
    _, out, _ = finished
    dst = tmp_path / "camp"
    shutil.copytree(out, dst)
    return dst


# --------------------------------------------------------------------------- 1. corrupt run directories


def test_corrupt_run_directories_are_named_cleared_and_run_again(finished, tmp_path, capsys):
    toml, _, spec = finished
    root = copy_of(finished, tmp_path)
    rd = lambda c, s: run_dir(root, "hop2", c, seed=s)  # noqa: E731
    original = tmp_path / "original.npz"
    shutil.copy(rd("pd", 0) / "log.npz", original)
    data = original.read_bytes()
    (rd("pd", 0) / "log.npz").write_bytes(data[: len(data) // 2])  # truncated
    (rd("mpc", 0) / "log.npz").write_bytes(b"")  # empty
    (rd("pd", 1) / "log.npz").unlink()  # missing
    (rd("mpc", 1) / "metrics.json").write_text('{"exit_status": "compl')  # does not parse
    # a failure record written by the campaign itself (no log): a finished result
    shutil.rmtree(rd("pd", 2))
    rd("pd", 2).mkdir()
    job = Job(spec.scenarios[0], "pd", 2, str(rd("pd", 2)))
    (rd("pd", 2) / "metrics.json").write_text(json.dumps(failure_record(job, ExitStatus.CRASHED, "WorkerCrashed: test")))
    (rd("pd", 2) / "error.txt").write_text("a traceback")
    kept = {p: (p.stat().st_mtime_ns, p.read_bytes()) for c, s in (("pd", 2), ("mpc", 2)) for p in rd(c, s).iterdir()}
    bad = {("pd", 0): "log.npz is unreadable", ("mpc", 0): "log.npz is unreadable (an empty file)",
           ("pd", 1): "log.npz is missing", ("mpc", 1): "metrics.json does not parse"}

    # the identical-physics check names each bad directory and never raises
    with pytest.warns(MjquadWarning) as caught:  # each as a warning (the command line prints them as lines)
        line = check_identical_physics(root, spec)
    said = [str(w.message) for w in caught if issubclass(w.category, MjquadWarning)]
    assert line.startswith("Identical physics: **NOT verified**")
    for (c, s), why in bad.items():
        assert f"`runs/hop2/{c}/seed{s}`: {why}" in line
        assert any(w.startswith(f"{rd(c, s)}: {why}") for w in said), said

    code = main(compare_args(toml, root, "pd,mpc", "0-2", "2", "--no-video"))
    err = capsys.readouterr().err
    assert code == 0, err
    assert "Traceback" not in err
    warn = [ln for ln in lines(err) if ln.startswith("mjquad: warning: ")]
    assert len(warn) == 4, err
    for (c, s), why in bad.items():
        assert any(ln.startswith(f"mjquad: warning: {rd(c, s)}: {why}") and ln.endswith("; running it again") for ln in warn), err
    for c, s in bad:
        assert is_finished(rd(c, s)) and status_of(rd(c, s)) == "completed"
    # the runs flown again reproduce the lost flight exactly (identical physics, deterministic)
    assert logs_equal(Log.load(rd("pd", 0) / "log.npz"), Log.load(original))
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in kept} == kept  # kept as they were
    assert "Identical physics: verified for 3 cell(s)" in (root / "table.md").read_text()
    assert "hop2,ardrone,pd,2,crashed,0,WorkerCrashed: test," in (root / "runs.csv").read_text()


# --------------------------------------------------------------------------- 2. a full disk


@pytest.mark.parametrize("where", ["log.npz", "every file"])
def test_a_full_disk_is_recorded_as_io_error_and_is_not_finished(tmp_path, monkeypatch, where):
    real_replace = os.replace
    out = tmp_path / "run"

    def replace(src, dst, *a, **k):  # the rename that puts a written file in place
        if Path(dst).parent == out and (where == "every file" or Path(dst).name == where):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_replace(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", replace)
    res = execute(Job(short_scenario(1.0), "pd", 0, str(out)))
    monkeypatch.undo()
    assert res.exit_status is ExitStatus.IO_ERROR and "No space left on device" in res.message
    assert not is_finished(out) and run_state(out)[0] in (RunState.IO_ERROR, RunState.MISSING)
    if where == "log.npz":  # the message names the file; the record fitted and says io_error
        assert "log.npz" in res.message and status_of(out) == "io_error"
    assert not leftovers(out) and not (out / "log.npz").exists()


def test_io_error_runs_exit_5_and_a_resume_runs_them_again(tmp_path, capsys, monkeypatch):
    toml = write_toml(tmp_path)
    plugin = tmp_path / "full_disk.py"
    plugin.write_text(textwrap.dedent("""
        import errno, multiprocessing, os
        from pathlib import Path

        if multiprocessing.parent_process() is not None and os.environ.get("MJQUAD_TEST_FULL_DISK"):
            _replace = os.replace

            def replace(src, dst, *a, **k):
                if Path(dst).name == "log.npz":
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                return _replace(src, dst, *a, **k)

            os.replace = replace
    """))
    out = tmp_path / "camp"
    args = compare_args(toml, out, "pd", "0,1", "1", "--no-video", "--plugin", str(plugin))
    monkeypatch.setenv("MJQUAD_TEST_FULL_DISK", "1")  # the workers' disk is full
    code = main(args)
    err = capsys.readouterr().err
    assert code == 5, err
    assert "Traceback" not in err
    assert [ln for ln in lines(err) if ln.startswith("mjquad: run ")] == [
        ln for ln in lines(err) if ln.startswith("mjquad: run ") and ": io_error (" in ln and "No space left on device" in ln]
    last = lines(err)[-1]
    assert last.startswith("mjquad: error: 2 run(s) could not write their files") and "resume" in last, err
    assert "log.npz" in last
    for s in (0, 1):
        d = run_dir(out, "hop2", "pd", seed=s)
        assert not is_finished(d) and not (d / "log.npz").exists()
    assert (out / "runs.csv").read_text().count(",io_error,0,") == 2
    monkeypatch.delenv("MJQUAD_TEST_FULL_DISK")  # space freed
    code = main(args)
    err = capsys.readouterr().err
    assert code == 0, err
    assert "running 2 run(s) again" in err
    for s in (0, 1):
        d = run_dir(out, "hop2", "pd", seed=s)
        assert is_finished(d) and status_of(d) == "completed"
        assert Log.load(d / "log.npz").qpos_initial is not None
    assert "io_error" not in (out / "runs.csv").read_text()


# --------------------------------------------------------------------------- 3. kill -9 of the campaign


def _descendants(pid: int) -> set[int]:
    kids: dict[int, list[int]] = {}
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(p.name))
    out, todo = set(), [pid]
    while todo:
        for k in kids.get(todo.pop(), []):
            out.add(k)
            todo.append(k)
    return out


def _alive(pid: int) -> bool:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def test_kill_9_of_the_campaign_leaves_no_worker_behind_and_a_resume_finishes(tmp_path):
    toml = write_toml(tmp_path)
    out = tmp_path / "camp"
    args = compare_args(toml, out, "slow-pd", "0-3", "2", "--no-video", "--plugin", PLUGIN, "--duration", "2")
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL="egl")
    p = subprocess.Popen([sys.executable, "-m", "mjquad.cli", *args], cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    kids: set[int] = set()
    try:
        deadline = time.monotonic() + 60
        while True:  # two workers and the resource tracker, and the workers flying
            kids = _descendants(p.pid)
            if len(kids) >= 3 and any(out.glob("runs/*/*/*/scene.xml")):
                break
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "the workers did not start in time"
            time.sleep(0.05)
        p.kill()
        p.wait(10)
        t_kill = time.monotonic()
        while any(_alive(k) for k in kids) and time.monotonic() - t_kill < 10:
            time.sleep(0.1)
        assert not [k for k in kids if _alive(k)], "processes of the killed campaign still run"
    finally:
        if p.poll() is None:
            p.kill()
        p.wait()
        for k in kids:  # whatever the test found still running
            if _alive(k):
                os.kill(k, signal.SIGKILL)
    code, err = cli(args, tmp_path)
    assert code == 0 and "Traceback" not in err, err
    assert len(metrics_files(out)) == 4 and all(is_finished(m.parent) for m in metrics_files(out))
    assert not leftovers(out)


# --------------------------------------------------------------------------- 4. plugin failures


def test_a_plugin_that_exits_when_imported_is_one_line_and_exit_2(tmp_path, capsys):
    toml = write_toml(tmp_path)
    plugin = tmp_path / "exits.py"
    plugin.write_text("import sys\nsys.exit(3)\n")
    out = tmp_path / "camp"
    code = main(compare_args(toml, out, "pd", "0", "1", "--no-video", "--plugin", str(plugin)))
    err = capsys.readouterr().err
    assert code == 2, err
    assert lines(err) == [f"mjquad: error: --plugin: importing {str(plugin)!r} failed: it called sys.exit(3)"]
    assert not out.exists()


WORKER_FAILURES = {
    "raises": ('raise RuntimeError("no licence server in the workers")', "RuntimeError: no licence server in the workers"),
    "sys.exit": ("sys.exit(3)", "it called sys.exit(3)"),
    "os._exit": ("os._exit(7)", "exit status 7"),
}


@pytest.mark.parametrize("kind", list(WORKER_FAILURES))
def test_a_plugin_that_fails_only_in_the_workers_stops_the_campaign_with_its_message(tmp_path, capsys, kind):
    code_line, message = WORKER_FAILURES[kind]
    toml = write_toml(tmp_path)
    plugin = tmp_path / "workers_only.py"
    plugin.write_text(f"import multiprocessing, os, sys\nif multiprocessing.parent_process() is not None:\n    {code_line}\n")
    out = tmp_path / "camp"
    args = compare_args(toml, out, "pd", "0,1", "1", "--no-video", "--plugin", str(plugin))
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(lines(err)) == 1, err
    assert err.startswith("mjquad: error: --plugin: ") and str(plugin) in err and message in err, err
    assert "crashed" not in err and "segfault" not in err and "Traceback" not in err
    assert not metrics_files(out)  # no run was recorded
    plugin.write_text("# fixed\n")
    assert main(args) == 0  # the resume runs them all
    assert [status_of(m.parent) for m in metrics_files(out)] == ["completed", "completed"]


# --------------------------------------------------------------------------- 5. a script without the main guard


SCRIPT = """
import os
os.environ.setdefault("MUJOCO_GL", "egl")
from mjquad import load_scenario
from mjquad.campaign import CampaignSpec, run_campaign

def go():
    res = run_campaign(CampaignSpec((load_scenario("hop2.toml"),), ("pd",), (0, 1), figures="none"), "camp", workers=2,
                       video=False, report=False, progress=False)
    print("executed", res.executed, "failed", [f[3] for f in res.failed])
"""


def test_a_script_without_the_main_guard_gets_one_line_and_no_run_results(tmp_path):
    write_toml(tmp_path)
    script = tmp_path / "campaign_script.py"
    script.write_text(textwrap.dedent(SCRIPT) + "\ngo()\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL="egl")
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert len(lines(r.stderr)) == 1, r.stderr
    assert "worker processes could not start" in r.stderr and 'if __name__ == "__main__":' in r.stderr
    assert "Traceback" not in r.stderr and "crashed" not in r.stderr and "segfault" not in r.stderr
    assert not metrics_files(tmp_path / "camp")
    script.write_text(textwrap.dedent(SCRIPT) + '\nif __name__ == "__main__":\n    go()\n')
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "executed 2 " in r.stdout, r.stdout
    assert len(metrics_files(tmp_path / "camp")) == 2 and all(status_of(m.parent) == "completed" for m in metrics_files(tmp_path / "camp"))


# --------------------------------------------------------------------------- 6. interrupted video phase, atomic outputs


STALL_PLUGIN = """
import multiprocessing, os, time

if multiprocessing.parent_process() is not None and os.environ.get("MJQUAD_TEST_STALL_VIDEO"):
    from mjquad import video

    def stalled(frames, path, **kw):  # the frames are rendered, the encoder hangs
        time.sleep(300)

    video.write_video = stalled
"""


@pytest.mark.render
def test_interrupted_video_phase_leaves_no_frame_folder_and_a_resume_makes_the_video(tmp_path):
    toml = write_toml(tmp_path)
    plugin = tmp_path / "stall.py"
    plugin.write_text(textwrap.dedent(STALL_PLUGIN))
    out = tmp_path / "camp"
    args = compare_args(toml, out, "pd", "0", "1", "--plugin", str(plugin), "--video-size", "64x48", "--fps", "10")
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL="egl", MJQUAD_TEST_STALL_VIDEO="1")
    p = subprocess.Popen([sys.executable, "-m", "mjquad.cli", *args], cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while not [f for f in out.glob("video/.hop2_seed0-*/*.raw") if f.stat().st_size > 0]:
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "no frames were rendered in time"
            time.sleep(0.05)
        time.sleep(0.3)
        os.killpg(p.pid, signal.SIGINT)  # Ctrl-C
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 130, err
    assert len(lines(err)) == 1 and "interrupted while making the videos" in err and "Traceback" not in err, err
    assert not leftovers(out) and not list(out.glob("video/*.mp4"))
    # what a killed process leaves (a frame folder, a temporary video) is removed by the resume
    (out / "video" / ".hop2_seed0-stale123").mkdir()
    (out / "video" / ".hop2_seed0-stale123" / "0.raw").write_bytes(b"\0" * 1000)
    (out / "video" / f".hop2_seed0{TMP_MARK}99999.mp4").write_bytes(b"half a video")
    code, err = cli(args, tmp_path)
    assert code == 0 and "Traceback" not in err, err
    assert not leftovers(out)
    import imageio_ffmpeg

    from mjquad import video

    video.ensure_ffmpeg()
    reader = imageio_ffmpeg.read_frames(str(out / "video" / "hop2_seed0.mp4"))
    meta = next(reader)
    assert tuple(meta["size"]) == (64, 48) and sum(1 for _ in reader) == 11  # 1 s at 10 fps, complete


def test_every_output_is_renamed_into_place_and_an_interrupt_leaves_no_half_file(finished, tmp_path, monkeypatch, capsys):
    _, _, spec = finished
    root = copy_of(finished, tmp_path)
    names = ("campaign.json", *OUTPUTS, "report.html")
    run_campaign(spec, root, video=False, report=True, progress=False)  # nothing to run: the outputs again
    before = {n: (root / n).read_bytes() for n in names}
    inodes = {n: (root / n).stat().st_ino for n in names}
    real_replace = os.replace
    renamed: list[Path] = []

    def recording(src, dst, *a, **k):
        renamed.append(Path(dst))
        return real_replace(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", recording)
    run_campaign(spec, root, video=False, report=True, progress=False)
    monkeypatch.undo()
    outputs = {root / n for n in names}
    assert outputs <= set(renamed)  # every output went through a rename ...
    assert all((root / n).stat().st_ino != inodes[n] for n in names)  # ... so none was written in place
    n_writes = len(renamed)
    for k in range(1, n_writes + 1):  # Ctrl-C at every one of those writes
        calls = []

        def interrupted(src, dst, *a, **kw):
            calls.append(dst)  # noqa: B023 (installed and called within this iteration)
            if len(calls) == k:  # noqa: B023 (installed and called within this iteration)
                raise KeyboardInterrupt
            return real_replace(src, dst, *a, **kw)

        monkeypatch.setattr(os, "replace", interrupted)
        with pytest.raises(KeyboardInterrupt):
            run_campaign(spec, root, video=False, report=True, progress=False)
        monkeypatch.undo()
        err = capsys.readouterr().err
        assert len(lines(err)) == 1 and "mjquad: campaign interrupted" in err and "run the same command again" in err, err
        assert not leftovers(root)
        assert {n: (root / n).read_bytes() for n in names} == before  # each file whole: the old one or the new one


# --------------------------------------------------------------------------- 7. per-vehicle solver counters


def displaced_formation():
    """The formation for 1 s, the followers started away from their virtual points, so that
    their MPCs meet constraints (QP solves of their own)."""
    s = scenarios.load_scenario("formation")
    v = list(s.vehicles)
    # 3.4 m from their slots: the unconstrained move would tilt them beyond the 10° limit
    v[1] = dataclasses.replace(v[1], start=(v[1].start[0] - 3.0, v[1].start[1] + 1.5, 1.0))
    v[2] = dataclasses.replace(v[2], start=(v[2].start[0] - 3.0, v[2].start[1] - 1.5, 1.0))
    assert isinstance(s.formation, Formation)
    return dataclasses.replace(s, name="formation1s", duration_s=1.0, vehicles=tuple(v))


def test_formation_tables_report_each_vehicles_solver_counters(tmp_path):
    spec = CampaignSpec((displaced_formation(),), ("mpc",), (0,), figures="none")
    for d in ("a", "b"):
        res = run_campaign(spec, tmp_path / d, workers=1, video=False, report=False, progress=False)
        m = json.loads((run_dir(tmp_path / d, "formation1s", "mpc", seed=0) / "metrics.json").read_text())
        assert res.executed == 1 and m["exit_status"] == "completed"  # (its one scheduled waypoint: a success or not)
    assert all((tmp_path / "a" / n).read_bytes() == (tmp_path / "b" / n).read_bytes() for n in ("table.csv", "table.md", "runs.csv"))
    with open(tmp_path / "a" / "table.csv", newline="") as f:
        mean = {r["metric"]: float(r["mean"]) for r in csv.DictReader(f) if r["mean"]}
    assert not [m for m in mean if "time" in m and m != "sim_time_s"]  # no wall clock in table.*
    vehicles = ("uav1", "uav2", "uav3")
    m = json.loads((run_dir(tmp_path / "a", "formation1s", "mpc", seed=0) / "metrics.json").read_text())
    for v in vehicles:
        own = m["vehicles"][v]["solver"]
        assert mean[f"{v}.solver.qp_solves"] == own["qp_solves"] and mean[f"{v}.solver.solves"] == own["solves"]
        # every QP solve of a vehicle has one status
        statuses = {k: x for k, x in mean.items() if k.startswith(f"{v}.solver.qp_status_counts.")}
        assert sum(statuses.values()) == mean[f"{v}.solver.qp_solves"]
    for counter in ("qp_solves", "solves", "control_ticks"):  # the run's counters add up over the vehicles
        assert mean[f"solver.{counter}"] == sum(mean[f"{v}.solver.{counter}"] for v in vehicles)
    followers = [v for v in ("uav2", "uav3") if mean[f"{v}.solver.qp_solves"] > 0]
    assert followers  # the displaced followers solved QPs: their statuses are in the table
    md = (tmp_path / "a" / "table.md").read_text()
    assert all(f"| {f}.solver.qp_status_counts." in md for f in followers)
    assert np.isfinite(list(mean.values())).all()
