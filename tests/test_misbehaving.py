"""A misbehaving controller never costs the flight: whatever a user's plugin does in ``compute``,
``inner``, ``reset`` or ``stats`` (short of crashing the interpreter), ``mjquad run`` keeps the log,
the metrics and the plots of what was flown, ends with exit 4 and one line naming the controller,
the time and what it did; inside ``mjquad compare`` that run is a failure with its reason and the
campaign goes on. The controllers are in tests/misbehaving_plugin.py (each flies like ``pd`` until
1 s, then does its one bad thing)."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import hop_toml

from mjquad.cli import main
from mjquad.simulation.log import Log

PLUGIN = str(Path(__file__).with_name("misbehaving_plugin.py"))

#: controller → (the time [s] in its one line, what the line says it did)
CASES = {
    "bad-stats-raises": ("after the flight", "stats() raised RuntimeError: stats exploded"),
    "bad-stats-json": ("after the flight", "stats() raised TypeError: object is not JSON-serialisable"),
    "bad-returns-str": ("t = 1.000 s", "compute returned 'full throttle' (str); expected a Command"),
    "bad-sys-exit": ("t = 1.000 s", "compute raised SystemExit: 9"),
    "bad-reset": ("t = 0.000 s", "reset raised ValueError: no gains for this vehicle"),
    "bad-nan-at-start": ("t = 0.000 s", "non-finite command (nan, 0.0, 0.0, 0.0)"),
    "bad-none-at-start": ("t = 0.000 s", "compute returned None but the controller has no inner loop"),
    "bad-inner-raises": ("t = 1.0", "inner raised ZeroDivisionError: no attitude today"),
}
#: In a campaign's worker (which ignores SIGINT) a KeyboardInterrupt is the controller's own.
WORKER_CASES = {"bad-keyboard-interrupt": ("t = 1.000 s", "compute raised KeyboardInterrupt (not a Ctrl-C")}


#: The cases that also draw the plots: a log of the start alone (reset failed) and one cut mid-flight.
PLOTTED = ("bad-reset", "bad-returns-str")


@pytest.fixture(scope="module")
def hop(tmp_path_factory):
    p = tmp_path_factory.mktemp("hop") / "hop.toml"
    p.write_text(hop_toml(duration_s=2.0))
    return p


@pytest.mark.parametrize("ctrl", sorted(CASES))
def test_mjquad_run_keeps_the_flight_and_says_what_the_controller_did(ctrl, hop, tmp_path, capsys):
    out = tmp_path / "run"
    # the plots (about a second each run) where the log is at its shortest and mid-flight; none elsewhere
    plots = ctrl in PLOTTED
    code = main(["run", str(hop), "--plugin", PLUGIN, "--controller", ctrl, "--out", str(out), "--no-video",
                 *(() if plots else ("--figures", "none"))])
    cap = capsys.readouterr()
    assert code == 4, cap.err
    when, what = CASES[ctrl]
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in cap.err + cap.out, cap.err
    assert err[0].startswith(f"mjquad: run stopped: controller_failed: {when}") and f"uav1: {what}" in err[0], err[0]
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_status"] == "controller_failed" and what in m["message"]
    log = Log.load(out / "log.npz")
    flown_s = len(log.qpos) * log.physics_dt_s
    if when == "after the flight":
        assert flown_s == pytest.approx(2.0) and "stats_error" in m["vehicles"]["uav1"]["solver"]
    elif when == "t = 0.000 s":
        assert flown_s == 0.0 and len(log.t) == 1  # the state of t = 0, which shows where it stood
    else:  # what was flown until the failure is kept, ticks and physics steps
        assert 0.99 <= flown_s <= 1.03 and np.isfinite(log.pos).all()
    assert (out / "xy_path.png").exists() == plots  # the plots of what was flown


def test_mjquad_compare_records_each_misbehaving_run_and_goes_on(hop, tmp_path, capsys):
    out = tmp_path / "c"
    ctrls = ["pd", "bad-sys-exit", "bad-returns-str", "bad-stats-raises", "bad-reset", "bad-keyboard-interrupt"]
    code = main(["compare", str(hop), "--plugin", PLUGIN, "--controllers", ",".join(ctrls), "--seeds", "0",
                 "--workers", "2", "--out", str(out), "--no-video", "--no-report", "--quiet"])
    assert code == 0, capsys.readouterr().err
    with open(out / "runs.csv", newline="") as f:
        runs = {r["controller"]: r for r in csv.DictReader(f)}
    assert runs["pd"]["exit_status"] == "completed"
    for c in ctrls[1:]:
        why = {**CASES, **WORKER_CASES}[c][1]
        assert runs[c]["exit_status"] == "controller_failed" and why[:20] in runs[c]["message"], runs[c]
    assert not list(out.rglob("*.tmp*"))  # nothing half-written anywhere


def test_a_users_repeated_ctrl_c_on_compare_is_one_line_and_exit_130(hop, tmp_path):
    """Four Ctrl-C 20 ms apart while the campaign flies, to the whole process group as a terminal
    sends them (the workers and multiprocessing's resource tracker get them too): the first stops
    it, the others are dropped, so the line saying what is kept is printed, no process prints a
    traceback, and the exit status is 130."""
    import os
    import signal
    import subprocess
    import sys
    import time

    plugin = Path(__file__).with_name("compare_plugin.py")
    out = tmp_path / "c"
    p = subprocess.Popen([sys.executable, "-m", "mjquad.cli", "compare", str(hop), "--plugin", str(plugin), "--controllers",
                          "slow-pd", "--seeds", "0-9", "--workers", "2", "--out", str(out), "--no-video", "--no-report",
                          "--figures", "none", "--quiet"], stderr=subprocess.PIPE, text=True, start_new_session=True,
                         env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)})
    deadline = time.monotonic() + 60
    while not list((out / "runs").rglob("scene.xml")) and time.monotonic() < deadline:  # the workers fly
        time.sleep(0.05)
    for _ in range(4):
        os.killpg(p.pid, signal.SIGINT)
        time.sleep(0.02)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("mjquad: campaign interrupted: "), err


def test_the_summary_says_n_a_for_what_a_run_could_not_measure_and_never_0x_real_time():
    from mjquad.flight.runner import vehicle_summary

    m = {"scenario": "hop", "controller": "pd", "exit_status": "controller_failed", "message": "t = 0.000 s: uav1: …",
         "sim_time_s": 0.0, "realtime_factor": 0.4,
         "vehicles": {"uav1": {"reference_kind": "waypoints", "waypoints_reached": 0, "waypoints_total": 1, "rmse_m": None,
                               "max_tilt_deg": None, "collisions": 0}}}
    text = vehicle_summary(m)
    assert "at 0.4x real time" in text and "rmse n/a m, max tilt n/a deg" in text, text
    assert "real time" not in vehicle_summary({**m, "realtime_factor": None})
