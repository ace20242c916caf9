"""`mjquad compare`: campaigns on identical physics, deterministic tables, failures recorded,
resume after an interrupt, the Ray executor, the side-by-side video and the report page.

Test-only controllers live in tests/compare_plugin.py and reach the spawned workers through
the campaign's ``plugins`` (``--plugin FILE.py``), loaded by path in every process.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import hop_toml, short_scenario

from mjquad import control
from mjquad.campaign import (
    CampaignSpec,
    is_finished,
    parse_seeds,
    run_campaign,
    run_dir,
)
from mjquad.cli import main
from mjquad.errors import ConfigError
from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.disturbances import Disturbances
from mjquad.simulation.log import Log

PLUGIN = str(Path(__file__).resolve().with_name("compare_plugin.py"))
ROOT = Path(__file__).resolve().parents[1]
#: Wind with gusts and sensor noise on: the realisation depends on the seed.
WINDY = dict(wind_mps=(1.0, 0.0, 0.0), gust_std_mps=0.3, noise_pos_m=0.01, noise_vel_mps=0.02)
TABLES = ("table.csv", "table.md", "runs.csv")


def hop(duration_s=1.0, **dist):
    return short_scenario(duration_s, disturbances=Disturbances(**dist))


@pytest.fixture(scope="module", autouse=True)
def _registry_restored():
    """The plugin registers test controllers in this process: undo that after the module."""
    control.names()  # load the built-ins first
    saved = dict(control._REGISTRY)
    yield
    control._REGISTRY.clear()
    control._REGISTRY.update(saved)
    for name in [m for m in sys.modules if m.startswith("mjquad_plugin_compare_plugin")]:
        del sys.modules[name]


@pytest.fixture(scope="module")
def campaign_a(tmp_path_factory):
    """pd and an uncontrolled hover-thrust vehicle, two seeds, wind + gusts + noise, 2 workers."""
    base = tmp_path_factory.mktemp("campaign")
    spec = CampaignSpec((hop(2.0, **WINDY),), ("pd", "hover-thrust"), (0, 1), (PLUGIN,))
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(base)
        res = run_campaign(spec, base / "a", workers=2, video=False, report=False, progress=False)
    return spec, base / "a", res


def files(d, names=TABLES):
    return {n: (Path(d) / n).read_bytes() for n in names}


def model_bytes(m):
    buf = np.zeros(mujoco.mj_sizeModel(m), dtype=np.uint8)
    mujoco.mj_saveModel(m, None, buf)
    return buf.tobytes()


def test_identical_physics_in_a_cell(campaign_a):
    spec, root, res = campaign_a
    assert res.executed == 4 and all(f[3] == "completed" for f in res.failed)
    winds = []
    for seed in spec.seeds:
        dirs = [run_dir(root, "hop", c, seed=seed) for c in spec.labels]
        a, b = (Log.load(d / "log.npz") for d in dirs)
        assert a.wind_mps is not None and a.sensor_noise is not None
        assert a.wind_mps.tobytes() == b.wind_mps.tobytes()  # the same disturbance realisation
        assert a.sensor_noise.tobytes() == b.sensor_noise.tobytes()
        assert a.qpos_initial.tobytes() == b.qpos_initial.tobytes()  # the same initial state
        assert a.ref.tobytes() == b.ref.tobytes()  # the same reference schedule
        assert not np.array_equal(a.pos, b.pos)  # ... flown by two different controllers
        xml = [(d / "scene.xml").read_bytes() for d in dirs]
        assert xml[0] == xml[1]
        models = [runner.load_run(d)[0].world.model for d in dirs]  # the same compiled model
        assert model_bytes(models[0]) == model_bytes(models[1])
        winds.append(a.wind_mps)
    assert not np.array_equal(winds[0], winds[1])  # the realisation is drawn from the seed
    assert "Identical physics: verified for 2 cell(s)" in (root / "table.md").read_text()


def test_same_campaign_twice_gives_identical_tables(campaign_a, tmp_path):
    spec, root, _ = campaign_a
    res = run_campaign(spec, tmp_path / "b", workers=1, video=False, report=False, progress=False)
    assert res.executed == 4
    assert files(root) == files(tmp_path / "b")
    t = (root / "table.csv").read_text().splitlines()
    assert t[0] == ("scenario,vehicle,controller,metric,unit,n,mean,std,min,max,ci_low,ci_high,ci_method,baseline,paired_n,"
                    "paired_mean,paired_ci_low,paired_ci_high,paired_excludes_zero")
    # 2 of 2 seeds: the Wilson interval [n/(n + z²), 1] = [2/(2 + 1.96²), 1] = [0.3424, 1]
    assert 'hop,ardrone,pd,success_rate,1,2,1,,,,0.3423802275,1,"95 % CI, Wilson score",,,,,,' in t and any(r.startswith("hop,ardrone,hover-thrust,rmse_m,m,2,") for r in t)
    assert "solve_time" not in (root / "table.csv").read_text()  # wall clock lives in timing.*
    assert "solve_time_median_us" in (root / "timing.csv").read_text()


def test_finished_campaign_resumes_without_running_anything(campaign_a):
    spec, root, _ = campaign_a
    metrics = sorted(root.glob("runs/*/*/*/metrics.json"))
    before = {p: p.stat().st_mtime_ns for p in metrics}
    tables = files(root)
    res = run_campaign(spec, root, workers=2, video=False, report=False, progress=False)
    assert (res.executed, res.skipped) == (0, 4)
    assert {p: p.stat().st_mtime_ns for p in metrics} == before
    assert files(root) == tables


def test_resume_refuses_a_campaign_with_other_settings(campaign_a, tmp_path):
    spec, root, _ = campaign_a
    other = CampaignSpec((hop(2.0, wind_mps=(2.0, 0.0, 0.0)),), spec.controllers, spec.seeds, spec.plugins)
    before = (root / "campaign.json").read_bytes()
    with pytest.raises(ConfigError, match="other settings"):
        run_campaign(other, root, video=False, report=False, progress=False)
    assert (root / "campaign.json").read_bytes() == before
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="not a campaign directory"):
        run_campaign(spec, tmp_path / "x", video=False, report=False, progress=False)


@pytest.mark.slow
def test_ray_executor_starts_its_own_instance_or_joins_one_and_gives_the_same_table(campaign_a, tmp_path):
    """Both ways the Ray executor finds Ray, on one Ray start-up (the suite's only one).

    Its own instance: RAY_ADDRESS names a cluster where nothing answers; without an address the
    campaign must not try to join it (Ray's own default) but start a local instance, really
    started here, run on it, say its limit of runs at once, and shut the instance down (the
    call is recorded and held back, so that the same instance serves the second half).

    A caller's instance (``ray.init()`` before ``run_campaign``): the campaign joins it and
    leaves it running, and its tables are the local pool's, its shipped run directories
    complete (the plots and log came back with metrics.json)."""
    import ray  # in the dev extra: the tests need it, as CI does

    mp = pytest.MonkeyPatch()
    mp.setenv("RAY_ADDRESS", "127.0.0.1:1")
    inits, shutdowns = [], []
    real_init = ray.init

    def init(*a, **k):
        inits.append(k.get("address", a[0] if a else None))
        return real_init(*a, **k)

    mp.setattr(ray, "init", init)
    mp.setattr(ray, "shutdown", lambda *a, **k: shutdowns.append(1))
    assert not ray.is_initialized()
    try:
        own = CampaignSpec((short_scenario(2.0),), ("pd",), (0,), figures="none")  # the 2 s hop the PD completes
        res = run_campaign(own, tmp_path / "own", executor="ray", workers=2, video=False, report=False, progress=False)
        assert res.executor == "ray" and res.executed == 1 and not res.failed
        assert inits == ["local"] and shutdowns == [1]  # started its own (not RAY_ADDRESS's), then shut it down
        assert "at most 2 run(s) at once" in (tmp_path / "own" / "timing.md").read_text()
        assert (run_dir(tmp_path / "own", "hop", "pd", seed=0) / "log.npz").is_file()
        # the instance is up (its shutdown held back): now it is the caller's, and the campaign joins it
        assert ray.is_initialized()
        spec, root, _ = campaign_a
        res = run_campaign(spec, tmp_path / "ray", executor="ray", video=False, report=False, progress=False)
        assert inits == ["local"] and shutdowns == [1] and ray.is_initialized()  # joined, left running
    finally:
        mp.undo()
        ray.shutdown()
    assert res.executor == "ray" and res.executed == 4
    assert files(root) == files(tmp_path / "ray")
    # the shipped run directories are complete (the plots and log came back with metrics.json)
    d = run_dir(tmp_path / "ray", "hop", "pd", seed=0)
    assert {"metrics.json", "log.npz", "scene.xml", "scenario.toml", "xy_path.png"} <= {p.name for p in d.iterdir()}


def test_failed_diverged_and_crashed_runs_are_recorded_and_the_campaign_goes_on(tmp_path):
    spec = CampaignSpec((hop(2.0),), ("pd", "fly-away", "nan-thrust", "crash"), (0,), (PLUGIN,), figures="none")
    res = run_campaign(spec, tmp_path / "c", workers=2, video=False, report=False, progress=False)
    root = tmp_path / "c"
    status = {c: json.loads((run_dir(root, "hop", c, seed=0) / "metrics.json").read_text())["exit_status"] for c in spec.labels}
    assert status == {"pd": "completed", "fly-away": "diverged", "nan-thrust": "controller_failed", "crash": "crashed"}
    assert sorted(f[1] for f in res.failed) == ["crash", "fly-away", "nan-thrust"]
    assert (run_dir(root, "hop", "crash", seed=0) / "error.txt").exists()
    table = (root / "table.csv").read_text().splitlines()
    assert any(r.startswith("hop,ardrone,pd,success_rate,1,1,1,,,") for r in table)
    for c in ("fly-away", "nan-thrust", "crash"):
        assert any(r.startswith(f"hop,ardrone,{c},success_rate,1,1,0,,,") for r in table), table
    md = (root / "table.md").read_text()
    assert "| `hop` | `ardrone` | `fly-away` | 0 | diverged | t = " in md and "left the arena" in md
    assert "| `hop` | `ardrone` | `crash` | 0 | crashed | WorkerCrashed: the worker process died" in md
    # a failed run is finished: resuming does not redo it
    again = run_campaign(spec, root, video=False, report=False, progress=False)
    assert again.executed == 0


HOP_TOML = hop_toml("hop2", duration_s=2.0, dwell_s=2.0)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_resume_after_interrupt_redoes_nothing_finished(tmp_path, sig):
    toml = tmp_path / "hop2.toml"
    toml.write_text(textwrap.dedent(HOP_TOML))
    out = tmp_path / "camp"
    cmd = [sys.executable, "-m", "mjquad.cli", "compare", str(toml), "--controllers", "slow-pd", "--seeds", "0-3",
           "--workers", "1", "--plugin", PLUGIN, "--out", str(out), "--no-video", "--no-report", "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    # SIGINT goes to the whole process group, as a terminal's Ctrl-C does; SIGTERM to the
    # campaign's process only, as `kill PID` from a scheduler does
    p = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while not [f for f in out.glob("runs/*/*/*/metrics.json") if is_finished(f.parent)]:
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "no run finished in time"
            time.sleep(0.05)
        if sig == signal.SIGINT:
            os.killpg(p.pid, sig)
        else:
            p.send_signal(sig)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 130, err
    assert "campaign interrupted" in err and "resume" in err and "Traceback" not in err, err
    # finished: metrics.json with its plots done (a run stopped while plotting is run again)
    finished = sorted(f for f in out.glob("runs/*/*/*/metrics.json") if is_finished(f.parent))
    assert 1 <= len(finished) < 4
    before = {f: (f.stat().st_mtime_ns, f.read_bytes()) for f in finished}
    # the figures the campaign was run with (the command's default): a resume keeps to them
    spec = CampaignSpec((scenarios.load_scenario(str(toml)),), ("slow-pd",), (0, 1, 2, 3), (PLUGIN,), figures="thesis")
    res = run_campaign(spec, out, workers=2, video=False, report=False, progress=False)
    assert res.skipped == len(finished) and res.executed == 4 - len(finished)
    assert {f: (f.stat().st_mtime_ns, f.read_bytes()) for f in finished} == before
    assert len(list(out.glob("runs/*/*/*/metrics.json"))) == 4 and not res.failed  # slow-pd reaches the waypoint


@pytest.mark.render
def test_tiled_video_and_self_contained_report(tmp_path, monkeypatch):
    from mjquad import video

    def no_renderer_here(*a, **k):
        raise AssertionError("the campaign process must not create a renderer (render in a spawned worker)")

    monkeypatch.setattr(video.FrameRenderer, "__init__", no_renderer_here)
    monkeypatch.setattr(mujoco, "GLContext", no_renderer_here, raising=False)
    spec = CampaignSpec((hop(1.0, **WINDY),), ("pd", "hover-thrust"), (0,), (PLUGIN,), figures="none")
    root = tmp_path / "v"
    res = run_campaign(spec, root, workers=2, video=True, video_size=(96, 72), video_fps=10.0, report=True, progress=False)
    mp4 = root / "video" / "hop_seed0.mp4"
    assert res.outputs["video hop"] == str(mp4), res.outputs
    import imageio_ffmpeg

    video.ensure_ffmpeg()
    reader = imageio_ffmpeg.read_frames(str(mp4))
    meta = next(reader)
    n = sum(1 for _ in reader)
    assert tuple(meta["size"]) == (2 * 96, 72) and n == 11  # two tiles side by side; 1 s at 10 fps
    assert (root / "plots" / "hop_xy.png").exists() and (root / "plots" / "hop_error.png").exists()
    page = (root / "report.html").read_text()
    assert page.count("data:video/mp4;base64,") == 1 and page.count("data:image/png;base64,") == 2
    assert "http://" not in page and "https://" not in page and "<script" not in page
    assert 'src="data:' in page and page.count('src="') == page.count('src="data:')
    assert "<table>" in page and "success rate" in page


def test_parse_seeds():
    assert parse_seeds("0,1,2") == (0, 1, 2)
    assert parse_seeds("0-3") == (0, 1, 2, 3)
    assert parse_seeds("0-1, 7") == (0, 1, 7)
    assert parse_seeds("5") == (5,)
    for bad in ("", "a", "1,,2", "-1", "3-1", "1,1", "0-2,2", "1.5"):
        with pytest.raises(ConfigError, match="--seeds"):
            parse_seeds(bad)


BAD_CLI = [
    (["nope"], "scenario: unknown scenario 'nope'"),
    (["square", "--controllers", "pd,lqr9"], "--controllers: unknown controller 'lqr9'; expected one of"),
    (["square", "--controllers", ","], "--controllers: expected a comma-separated list"),
    (["square", "--seeds", "1,x"], "--seeds: expected non-negative integers"),
    (["square", "--seeds", "2-1"], "--seeds: expected a range"),
    (["square", "--workers", "0"], "expected a positive integer"),
    (["square", "--executor", "dask"], "invalid choice: 'dask'"),
    (["square", "--address", "auto"], "--address: only with --executor ray"),
    (["square", "--plugin", "/nonexistent/p.py"], "--plugin: no such file"),
    (["square", "--video-seed", "9"], "--video-seed: expected one of the campaign's seeds"),
    (["square", "--duration", "-1"], "expected a positive number of seconds"),
    (["square", "--disturb", "mass_scale=-1"], "disturbances.mass_scale"),
]


@pytest.mark.parametrize("args, msg", BAD_CLI, ids=[b[1].split(":")[0] + str(i) for i, b in enumerate(BAD_CLI)])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, msg):
    out = tmp_path / "camp"
    code = main(["compare", *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("mjquad: error: ") and err.count("\n") == 1 and msg in err, err
    assert not out.exists()


def test_ray_executor_without_ray_names_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails
    code = main(["compare", "square", "--executor", "ray", "--out", str(tmp_path / "camp")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "ray is not installed; install the extra: pip install 'mjquad[cluster]'" in err
    assert not (tmp_path / "camp").exists()


def test_unreachable_ray_address_is_one_line_not_a_hang(tmp_path, capsys):
    code = main(["compare", "square", "--executor", "ray", "--address", "127.0.0.1:1", "--out", str(tmp_path / "camp")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--address: no Ray cluster answers at '127.0.0.1:1'" in err
    assert not (tmp_path / "camp").exists()
