"""Delays a real computer adds (``[timing]``): a fixed control latency shifts the applied
commands by exactly its physics steps, ``"measured"`` applies each tick's recorded compute time,
a sensor latency shows the controller the state of that long ago, and metrics.json says what was
applied. Without ``[timing]`` no flight goes through the delay line (``Log.control_delay_steps``
is None below), so its loop is the one it was."""

import dataclasses
import math

import numpy as np
import pytest

from mjquad.errors import ConfigError
from mjquad.flight.runner import compute_metrics, simulate
from mjquad.scenario import Timing, builtin, scenario_from_dict
from mjquad.simulation.prepare import prepare
from mjquad.simulation.simulation import Simulation
from mjquad.simulation.status import RotorThrusts

#: A short hop of the built-in circle [s]: enough ticks to compare, little to fly.
HOP_S = 2.0


def circle(timing: Timing) -> object:
    return dataclasses.replace(builtin.load_scenario("circle"), duration_s=HOP_S, timing=timing)


def open_loop(timing: Timing):
    """The same seeded rotor-thrust sequence (about hover, ±5 %) given through the step API."""
    sim = Simulation.from_prepared(prepare(circle(timing), "pd"))
    sim.reset()
    rng = np.random.default_rng(7)
    hover = sim.data.ctrl.copy()
    while not sim.done:
        sim.step(RotorThrusts(hover * (1.0 + 0.05 * rng.uniform(-1.0, 1.0, size=hover.shape))))
    return sim, hover


def test_a_fixed_latency_of_one_control_period_shifts_the_applied_commands_by_its_physics_steps():
    s = circle(Timing())
    d = round(s.control_dt_s / s.physics_dt_s)  # one control period: 10 steps of 2 ms
    plain, hover = open_loop(Timing())
    late, _ = open_loop(Timing(control_latency_s=s.control_dt_s))
    a, b = plain.log(), late.log()
    assert d == 10 and (b.control_delay_steps == d).all() and a.control_delay_steps is None
    np.testing.assert_array_equal(b.ctrl[d:], a.ctrl[:-d])  # bit for bit, shifted
    np.testing.assert_array_equal(b.ctrl[:d], np.broadcast_to(hover, (d, len(hover))))  # the start's hover before
    np.testing.assert_array_equal(b.thrust, a.thrust)  # what each tick commanded is the same


@pytest.fixture(scope="module")
def late_pd():
    s = circle(Timing(control_latency_s=0.005))  # 2.5 steps: rounded up to 3
    p = prepare(s, "pd")
    log, sim = simulate(p, progress=False)
    return s, log, sim, compute_metrics(p, log, sim)


def test_in_closed_loop_each_ticks_command_reaches_the_rotors_its_delay_later(late_pd):
    s, log, _, m = late_pd
    S, d = s.substeps, 3
    assert (log.control_delay_steps == d).all()
    for k in range(len(log.t)):
        np.testing.assert_array_equal(log.ctrl[k * S + d - 1], log.thrust[k - 1, 0] if k else log.ctrl[0])
        np.testing.assert_array_equal(log.ctrl[k * S + d], log.thrust[k, 0])
    assert m["timing"] == {**m["timing"], "control_latency": "fixed", "control_delay_steps": d, "bit_reproducible": True}
    assert m["timing"]["control_delay_s"] == pytest.approx(d * s.physics_dt_s)
    assert m["vehicles"]["uav1"]["control_delay_max_s"] == pytest.approx(d * s.physics_dt_s)


def test_measured_latency_applies_each_ticks_recorded_compute_time():
    s = circle(Timing(control_latency_s="measured"))
    p = prepare(s, "pd")
    log, sim = simulate(p, progress=False)
    dt, S = s.physics_dt_s, s.substeps
    c = sim.compute_time_s[:, 0]
    steps = log.control_delay_steps[:, 0]
    np.testing.assert_array_equal(steps, [max(1, math.ceil(x / dt - 1e-9)) if x > 0 else 0 for x in c])
    for k in range(len(log.t) - 1):
        if steps[k] < S and steps[k + 1] + S > steps[k]:  # tick k's command is the newest until tick k+1's arrives
            np.testing.assert_array_equal(log.ctrl[k * S + steps[k]], log.thrust[k, 0])
    m = compute_metrics(p, log, sim)
    assert m["timing"]["control_latency"] == "measured" and m["timing"]["bit_reproducible"] is False
    assert "not bit-reproducible" in m["timing"]["note"]
    assert m["timing"]["control_delay_s"]["max"] == pytest.approx(steps.max() * dt)


def test_a_sensor_latency_shows_the_controller_the_state_of_that_long_ago():
    s = circle(Timing(sensor_latency_s=0.02))  # one control period
    sim = Simulation.from_prepared(prepare(s, "pd"))
    sim.reset()
    assert sim.measured_state(0).pos.tolist() == sim.state(0).pos.tolist()  # before t = 0: the start's hover
    seen, true = [], []
    while not sim.done:
        true.append(sim.state(0).pos.copy())
        sim.step()
        if not sim.done:
            seen.append(sim.measured_state(0).pos.copy())
    np.testing.assert_array_equal(np.array(seen), np.array(true[: len(seen)]))  # tick k sees tick k−1


@pytest.mark.parametrize("table, field, msg", [
    ({"control_latency_s": -0.01}, "timing.control_latency_s", "expected a latency from 0 to 1 s or \"measured\""),
    ({"control_latency_s": "sometimes"}, "timing.control_latency_s", "expected a latency in seconds or \"measured\""),
    ({"sensor_latency_s": "measured"}, "timing.sensor_latency_s", "expected a latency from 0 to 1 s, got 'measured'"),
    ({"latency_s": 0.01}, "timing.latency_s", "unknown key"),
])
def test_bad_timing_is_one_line_naming_the_field(table, field, msg):
    d = builtin.load_scenario("circle").to_dict()
    with pytest.raises(ConfigError) as e:
        scenario_from_dict({**d, "timing": table})
    text = str(e.value)
    assert text.startswith(field + ": ") and msg in text and "\n" not in text, text


def test_timing_round_trips_through_the_scenario_file():
    d = builtin.load_scenario("circle").to_dict()
    s = scenario_from_dict({**d, "timing": {"control_latency_s": "measured", "sensor_latency_s": 0.004}})
    assert s.timing == Timing(control_latency_s="measured", sensor_latency_s=0.004)
    assert scenario_from_dict(s.to_dict()).timing == s.timing
    assert "timing" not in builtin.load_scenario("circle").to_dict()  # none: no table


def test_the_campaign_tables_record_the_delays_applied(tmp_path, capsys):
    """``mjquad compare`` on a scenario with ``[timing]``: table.csv gives each run's applied
    control delay (the fixed 6 ms, three physics steps of 2 ms) and the sensor latency is in the
    run's metrics.json."""
    import csv
    import json

    from conftest import hop_toml

    from mjquad.cli import main

    scen = tmp_path / "late.toml"
    scen.write_text(hop_toml("late") + "[timing]\ncontrol_latency_s = 0.006\nsensor_latency_s = 0.004\n")
    out = tmp_path / "c"
    code = main(["compare", str(scen), "--controllers", "pd", "--seeds", "0", "--out", str(out),
                 "--no-video", "--no-report", "--quiet"])
    assert code == 0, capsys.readouterr().err
    with open(out / "table.csv", newline="") as f:
        rows = {r["metric"]: r for r in csv.DictReader(f)}
    assert float(rows["control_delay_mean_s"]["mean"]) == pytest.approx(0.006)
    (m,) = [json.loads(p.read_text()) for p in out.glob("runs/*/pd/*/metrics.json")]
    assert m["timing"]["sensor_delay_s"] == pytest.approx(0.004) and m["timing"]["control_delay_steps"] == 3
