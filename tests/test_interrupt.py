"""Runs stopped from outside keep what they recorded, and their metrics are strict JSON."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

LONG = """
duration_s = 400.0
[[vehicles]]
name = "uav1"
start = [0.0, 0.0, 1.0]
waypoints = [[1.0, 0.0, 1.0], [1.0, 1.0, 1.0]]
dwell_s = 5.0
"""


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_the_run_and_keeps_the_log(tmp_path, sig):
    scen = tmp_path / "long.toml"
    scen.write_text(LONG)
    out = tmp_path / "run"
    exe = os.path.join(os.path.dirname(sys.executable), "mjquad")
    p = subprocess.Popen([exe, "run", str(scen), "--out", str(out), "--no-video", "--quiet"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / "scene.xml").exists():  # written just before the flight starts
        assert time.monotonic() < deadline and p.poll() is None
        time.sleep(0.05)
    time.sleep(0.5)
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    m = json.loads((out / "metrics.json").read_text())  # strict JSON (no NaN)
    assert m["exit_status"] == "interrupted"
    assert 0 < m["sim_time_s"] < 400.0
    with np.load(out / "log.npz") as z:
        assert str(z["exit_status"]) == "interrupted"
        n = len(z["qpos"])
        assert n == round(m["sim_time_s"] / 0.002) and np.isfinite(z["qpos"]).all()
    assert (out / "xy_path.png").exists()


def test_metrics_json_has_no_nan(tmp_path):
    """Non-finite metrics become null (json with allow_nan=False would refuse NaN)."""
    from mjquad.flight.metrics import finite_or_none

    d = finite_or_none({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": 2.0}})
    assert d == {"a": None, "b": [1.0, None], "c": {"d": 2.0}}
    json.dumps(d, allow_nan=False)
