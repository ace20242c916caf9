"""Reference trajectories: the curves' own derivatives, minimum-snap continuity, the scenario
format (bad input, the run's scenario.toml), and circles flown with feed-forward."""

import dataclasses
import math
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

from mjquad import control
from mjquad.cli import main
from mjquad.errors import ConfigError
from mjquad.flight import runner
from mjquad.flight.metrics import TRACKING_SETTLING_S, success
from mjquad.reference.base import WaypointSchedule, sample
from mjquad.reference.trajectories import Circle, CsvTrajectory, Lemniscate, MinimumSnap, read_csv_trajectory, reference_for
from mjquad.scenario import TrajectorySpec, VehicleSpec, load_scenario_file, scenario_from_dict, to_toml
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare

ROOT = Path(__file__).resolve().parent.parent

KNOTS = [[0.0, 0.0, 1.0], [2.0, 0.0, 1.0], [2.0, 1.5, 1.6], [-1.0, 1.0, 1.2], [0.0, 0.0, 1.0]]
SEG_T = [3.0, 2.0, 4.0, 3.5]


def kinds():
    """One of each trajectory kind, with start-up ramps and a yaw column, and its time span [s]."""
    rng = np.random.default_rng(3)
    t = np.concatenate([[0.5], 0.5 + np.cumsum(rng.uniform(0.6, 1.5, 8))])
    pos = np.column_stack([rng.uniform(-2, 2, 9), rng.uniform(-2, 2, 9), rng.uniform(0.8, 1.6, 9)])
    return {
        "circle": (Circle((0.5, -0.3), 1.2, 1.1, 1.0, "cw", phase_deg=40.0, ramp_s=1.5), 12.0),
        "lemniscate": (Lemniscate((0.0, 0.0), 1.5, 9.0, 1.2, ramp_s=2.0), 14.0),
        "min-snap": (MinimumSnap(KNOTS, SEG_T), sum(SEG_T) + 1.0),
        "csv": (CsvTrajectory(t, pos, rng.uniform(-3, 3, 9)), t[-1] + 1.0),
    }


# ----------------------------------------------------------------------------- the curves


@pytest.mark.parametrize("kind", ["circle", "lemniscate", "min-snap", "csv"])
def test_velocity_and_acceleration_are_the_derivatives_of_the_position(kind):
    """Central differences of the kind's own position and velocity, with step h, against its
    velocity and acceleration, everywhere from before the start to after the end.

    Tolerances from the step: with J the largest |jerk|, the central difference of r is the
    mean of ṙ over [t − h, t + h], within h²·J/6 of ṙ(t) (Taylor with a bounded third
    derivative); that of ṙ is the mean of r̈, within h·J/2 of r̈(t) (r̈ is J-Lipschitz, which
    holds across a jump of the jerk, as at the end of a start-up ramp). J is estimated from r̈
    itself on a grid ten times finer than h (a lower bound, hence the factor 2). Rounding adds
    about 1e-16·|r|/h. A wrong factor or sign in a derivative is an error of order one.
    """
    ref, span = kinds()[kind]
    h = 1e-3
    t = np.arange(-0.5, span, 0.01)
    p_lo, v_lo, _ = ref.sample(t - h)
    p_hi, v_hi, _ = ref.sample(t + h)
    _, v, a = ref.sample(t)
    tf = np.arange(-0.5, span, h / 10)
    af = ref.sample(tf)[2]
    J = 2.0 * np.abs(np.diff(af, axis=0)).max() / (h / 10)
    rounding = 1e-15 * max(1.0, np.abs(p_lo).max()) / h
    assert np.abs((p_hi - p_lo) / (2 * h) - v).max() <= h * h * J / 6 + rounding
    assert np.abs((v_hi - v_lo) / (2 * h) - a).max() <= h * J / 2 + rounding
    # the scalar accessors and the previews are the same evaluation
    np.testing.assert_allclose(ref.position(3.3), ref.sample([3.3])[0][0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.acceleration(3.3), ref.sample([3.3])[2][0], rtol=0, atol=1e-12)
    pp, _, pa = ref.preview_states(1.0, 0.02, 50)
    np.testing.assert_allclose(ref.preview(1.0, 0.02, 50), pp, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.preview_acceleration(1.0, 0.02, 50), pa, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sample(ref, t)[1], v, rtol=0, atol=1e-12)


def test_the_curves_keep_their_geometry():
    c = Circle((0.5, -0.3), 1.2, 1.1, 1.0, "ccw", ramp_s=1.5)
    p, v, a = c.sample(np.linspace(2.0, 20.0, 500))  # after the ramp: at speed
    np.testing.assert_allclose(np.hypot(p[:, 0] - 0.5, p[:, 1] + 0.3), 1.2, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.1, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), 1.1**2 / 1.2, atol=1e-12)  # v²/R
    d = p[:, :2] - (0.5, -0.3)
    assert (d[:, 0] * v[:, 1] - d[:, 1] * v[:, 0] > 0).all()  # counter-clockwise from above
    assert np.linalg.norm(c.velocity(0.0)) == 0.0 and np.allclose(c.position(-1.0), (1.7, -0.3, 1.0))
    lem = Lemniscate((1.0, 2.0), 1.5, 9.0, 1.2)
    p = lem.sample(np.linspace(0, 9, 7201))[0]  # holds the extremes, t = T/8 and T/4
    assert p[:, 0].max() - p[:, 0].min() == pytest.approx(3.0, abs=1e-6)
    assert p[:, 1].max() - p[:, 1].min() == pytest.approx(1.5, abs=1e-6)
    np.testing.assert_allclose(lem.position(4.5), (1.0, 2.0, 1.2), atol=1e-12)  # crosses its centre
    np.testing.assert_allclose(lem.position(9.0), (1.0, 2.0, 1.2), atol=1e-12)  # periodic


def test_minimum_snap_passes_the_knots_continuous_up_to_the_sixth_derivative():
    """At each interior knot the derivatives of order 0…6 from both sides agree (the optimality
    condition of minimum snap, so pos, vel, acc, jerk in particular), to rounding: each
    side is a degree-7 polynomial evaluated 1e-9 s from the knot, a change of at most
    1e-9 s · (the next derivative), which the tolerance allows with the derivative's scale."""
    m = MinimumSnap(KNOTS, SEG_T)
    tk = m.knot_times_s
    np.testing.assert_allclose(m.sample(tk)[0], KNOTS, atol=1e-12)
    eps = 1e-9
    for order in range(7):
        left, right = m.derivative(tk[1:-1] - eps, order), m.derivative(tk[1:-1] + eps, order)
        scale = np.abs(m.derivative(np.linspace(0, tk[-1], 2001), order + 1)).max()
        assert np.abs(left - right).max() <= 2 * eps * scale + 1e-9 * (1 + np.abs(left).max()), order
    for order in (1, 2, 3):  # at rest at both ends
        np.testing.assert_allclose(m.derivative([0.0, tk[-1]], order), 0.0, atol=1e-9)
    # held before the start and after the end (the end polynomial at τ = 1: the knot to rounding,
    # as the knots above, which depends on the BLAS kernel of the machine)
    np.testing.assert_allclose(m.position(-1.0), KNOTS[0], atol=1e-12)
    np.testing.assert_allclose(m.position(tk[-1] + 5.0), KNOTS[-1], atol=1e-12)
    assert np.abs(m.velocity(tk[-1] + 5.0)).max() == 0.0


@pytest.mark.parametrize("seg", [0, 1, 3])
def test_minimum_snap_is_stationary_against_any_admissible_change(seg):
    """Minimality: adding e·b to one segment, with b(τ) = τ⁴(1 − τ)⁴ (zero at both knots with
    its first three derivatives, so the curve keeps its knots, its end conditions and C³),
    changes ∫‖snap‖² by e²·∫(b⁗)² only: the first-order term 2e·∫ snap·b⁗ vanishes. A curve
    that is not the minimiser (e.g. minimum jerk, or one missing the C⁴…C⁶ conditions) has a
    first-order term of the size of ‖snap‖·‖b⁗‖. Checked to 1e-6 of that size (the trapezoid
    error of 20 001 points on these polynomials is far below)."""
    m = MinimumSnap(KNOTS, SEG_T)
    t0, T = m.knot_times_s[seg], SEG_T[seg]
    t = np.linspace(t0, t0 + T, 20001)
    b4 = np.polynomial.Polynomial([0, 0, 0, 0, 1, -4, 6, -4, 1]).deriv(4)((t - t0) / T) / T**4  # d⁴b/dt⁴
    snap = m.derivative(t, 4)
    w = np.full(len(t), (t[1] - t[0]))
    w[[0, -1]] *= 0.5  # trapezoid
    for axis in range(3):
        cross = float((w * snap[:, axis] * b4).sum())
        size = math.sqrt(float((w * snap[:, axis] ** 2).sum()) * float((w * b4**2).sum()))
        assert abs(cross) <= 1e-6 * size + 1e-12, (axis, cross, size)


def test_the_csv_file_reads_with_a_header_and_comments(tmp_path):
    p = tmp_path / "track.csv"
    p.write_text("# a square, slowly\nt,x,y,z,yaw\n0,0,0,1,0\n2,1,0,1,0.5\n4,1,1,1,1.0\n6,0,1,1.2,1.5\n")
    r = read_csv_trajectory(p, "vehicles[0].trajectory.file")
    np.testing.assert_allclose(r.sample([0, 2, 4, 6])[0], [[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1.2]], atol=1e-12)
    assert r.yaw(2.0) == pytest.approx(0.5) and r.yaw(100.0) == pytest.approx(1.5)
    np.testing.assert_allclose(r.sample([0.0, 6.0])[1], 0.0, atol=1e-12)  # at rest at both ends
    np.testing.assert_allclose(r.sample([0.0, 6.0])[2], 0.0, atol=1e-12)


@pytest.mark.parametrize("text, msg", [
    ("0,0,0,1\n", "expected at least 2 samples"),
    ("0,0,0,1\n1,0,0\n", "expected 4 or 5 columns"),
    ("0,0,0,1\n1,1,0,1\n1,2,0,1\n", "strictly increasing times"),
    ("0,0,0,1\n1,x,0,1\n", "line 2: expected numbers"),
    ("-1,0,0,1\n1,0,0,1\n", "times >= 0"),
    ("0,0,0,1\n1,nan,0,1\n", "finite numbers"),
])
def test_bad_csv_files_are_config_errors(tmp_path, text, msg):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ConfigError, match=re.escape(msg)) as e:
        read_csv_trajectory(p, "vehicles[0].trajectory.file")
    assert str(e.value).startswith("vehicles[0].trajectory.file: ")


def test_waypoint_schedules_give_no_feed_forward():
    """The thesis' steps say they are piecewise constant: the controllers add nothing for them
    (the thesis flights stay bit-identical)."""
    w = WaypointSchedule([[1, 0, 1], [2, 0, 1]], 5.0)
    assert not w.feed_forward and w.kind == "waypoints"
    p, v, a = sample(w, [0.0, 4.9, 5.0, 99.0])
    np.testing.assert_array_equal(p, [[1, 0, 1], [1, 0, 1], [2, 0, 1], [2, 0, 1]])
    assert not v.any() and not a.any()
    assert all(k.feed_forward for k, _ in kinds().values())


def test_a_waypoint_preview_is_the_waypoint_active_at_each_preview_time():
    """r(t + i·dt), i = 1…n, is the waypoint active at each of those times, exactly, at every
    control tick t = k·dt: while one waypoint covers the whole preview (a cached block, which
    a caller cannot alter), when a switch falls inside it or at its end, and past the last
    waypoint (held).
    """
    w = WaypointSchedule([[1, 0, 1], [2, 0, 1], [3, 1, 2]], 1.0)
    dt, n = 0.02, 30
    for k in range(160):
        t = k * dt
        expect = np.array([w.position(t + i * dt) for i in range(1, n + 1)])
        np.testing.assert_array_equal(w.preview(t, dt, n), expect, err_msg=f"t = {t}")
    assert not w.preview(0.0, dt, n).flags.writeable


# ----------------------------------------------------------------------------- the scenario format

BASE = """
name = "t"
duration_s = 2.0
[[vehicles]]
name = "uav1"
start = [1.0, 0.0, 1.0]
"""
CIRCLE = 'trajectory = { kind = "circle", center_m = [0.0, 0.0], radius_m = 1.0, speed_mps = 1.0, altitude_m = 1.0 }\n'


def load(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(textwrap.dedent(text))
    return load_scenario_file(p)


@pytest.mark.parametrize("line, field, msg", [
    (CIRCLE.replace("radius_m = 1.0", "radius_m = -1"), "vehicles[0].trajectory.radius_m",
     "expected a positive number of metres, got -1"),
    (CIRCLE.replace("speed_mps = 1.0", "speed_mps = 0"), "vehicles[0].trajectory.speed_mps",
     "expected a positive number of m/s"),
    (CIRCLE.replace("circle", "spiral"), "vehicles[0].trajectory.kind", "expected one of"),
    (CIRCLE.replace(", radius_m = 1.0", ""), "vehicles[0].trajectory.radius_m", "missing required key"),
    (CIRCLE.replace("altitude_m", "period_s = 3.0, altitude_m"), "vehicles[0].trajectory.period_s", "unknown key"),
    (CIRCLE.replace(" }", ', direction = "up" }'), "vehicles[0].trajectory.direction", 'expected "ccw" or "cw"'),
    (CIRCLE.replace("center_m = [0.0, 0.0]", "center_m = [0.0]"), "vehicles[0].trajectory.center_m",
     "expected a list of 2 numbers"),
    (CIRCLE.replace("center_m = [0.0, 0.0]", "center_m = [8.5, 0.0]"), "vehicles[0].trajectory", "inside the arena"),
    (CIRCLE.replace("altitude_m = 1.0", "altitude_m = 7.0"), "vehicles[0].trajectory.altitude_m",
     "expected at most 6.0 m"),
    (CIRCLE + "dwell_s = 3.0\n", "vehicles[0].dwell_s", "not used with a trajectory"),
    (CIRCLE + "waypoints = [[1.0, 1.0, 1.0]]\n", "vehicles[0].waypoints", "takes no waypoints"),
    ('trajectory = { kind = "lemniscate", center_m = [0.0, 0.0], size_m = 1.0, period_s = -4.0, altitude_m = 1.0 }\n',
     "vehicles[0].trajectory.period_s", "expected a positive number of seconds"),
    ('trajectory = { kind = "min-snap", speed_mps = 1.0 }\n', "vehicles[0].waypoints", "expected at least one"),
    ('waypoints = [[2.0, 0.0, 1.0]]\ntrajectory = { kind = "min-snap" }\n', "vehicles[0].trajectory",
     "either speed_mps"),
    ('waypoints = [[2.0, 0.0, 1.0]]\ntrajectory = { kind = "min-snap", segment_times_s = [1.0, 2.0] }\n',
     "vehicles[0].trajectory.segment_times_s", "expected 1 durations"),
    ('waypoints = [[2.0, 0.0, 1.0]]\ntrajectory = { kind = "min-snap", segment_times_s = [0.0] }\n',
     "vehicles[0].trajectory.segment_times_s[0]", "expected a positive number of seconds"),
    ('waypoints = [[1.0, 0.0, 1.0]]\ntrajectory = { kind = "min-snap", speed_mps = 1.0 }\n',
     "vehicles[0].waypoints[0]", "length 0"),
    ('trajectory = "circle"\n', "vehicles[0].trajectory", "expected an inline table"),
    ('trajectory = { kind = "csv" }\n', "vehicles[0].trajectory.file", "missing required key"),
])
def test_bad_trajectory_parameters_name_the_field(tmp_path, line, field, msg):
    with pytest.raises(ConfigError) as e:
        load(tmp_path, BASE + line)
    text = str(e.value)
    assert text.startswith(field + ": ") and msg in text and "\n" not in text, text


def test_trajectory_paths_are_checked_at_every_control_tick():
    """A minimum-snap curve overshoots its knots; a circle may cross an obstacle: both are
    found in the reference the controllers will be asked to track (prepare, before anything is
    written), naming the time."""
    tr = TrajectorySpec(kind="circle", center_m=(0.0, 0.0), radius_m=1.0, speed_mps=0.5, altitude_m=1.0)
    s = scenarios.load_scenario("circle")
    from mjquad.scenario import Obstacle

    bad = dataclasses.replace(s, vehicles=(VehicleSpec("uav1", (1.0, 0.0, 1.0), trajectory=tr),),
                              obstacles=(Obstacle((-1.0, 0.0), 0.2),), duration_s=8.0)
    inside = r"^vehicles\[0\]\.trajectory: the vehicle .* inside obstacles\[0\].*t = 5\.\d+ s"
    with pytest.raises(ConfigError, match=inside):
        prepare(bad, "pd")
    # knots at 1 m, 0.1 m, 1 m, but a fast first segment: the polynomial dips below the floor
    dip = TrajectorySpec(kind="min-snap", segment_times_s=(1.0, 3.0))
    low = dataclasses.replace(s, vehicles=(VehicleSpec("uav1", (0.0, 0.0, 1.0), ((1.0, 0.0, 0.1), (2.0, 0.0, 1.0)),
                                                       trajectory=dip),))
    with pytest.raises(ConfigError, match=r"^vehicles\[0\]\.trajectory: expected z > .*the hull above the floor"):
        prepare(low, "pd")


def test_cli_exits_2_for_a_bad_trajectory_and_writes_nothing(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text(textwrap.dedent(BASE + CIRCLE.replace("radius_m = 1.0", "radius_m = -1")))
    out = tmp_path / "out"
    code = main(["run", str(p), "--no-video", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and not out.exists()
    assert err == "mjquad: error: vehicles[0].trajectory.radius_m: expected a positive number of metres, got -1.0"
    (tmp_path / "gone.toml").write_text(textwrap.dedent(BASE + 'trajectory = { kind = "csv", file = "nope.csv" }\n'))
    assert main(["run", str(tmp_path / "gone.toml"), "--no-video", "--out", str(out)]) == 2 and not out.exists()
    assert "vehicles[0].trajectory.file: cannot read the trajectory file" in capsys.readouterr().err


def test_scenario_toml_round_trips_every_kind(tmp_path):
    """A run's scenario.toml rebuilds the same references (and `mjquad render` uses it): the
    CSV file is copied into the run directory and the copy is what the rebuilt scenario reads."""
    (tmp_path / "track.csv").write_text("t,x,y,z\n0,-2,2,1\n1.5,-2.5,2,1\n3,-2.5,2.5,1.2\n")
    circle = CIRCLE.replace(" }", ', direction = "cw", ramp_s = 1.0 }')
    text = BASE.replace("duration_s = 2.0", "duration_s = 0.5") + circle + """
    [[vehicles]]
    name = "uav2"
    start = [3.0, 3.0, 1.0]
    waypoints = [[4.0, 3.0, 1.0], [4.0, 4.0, 1.5]]
    trajectory = { kind = "min-snap", segment_times_s = [2.0, 3.0] }
    [[vehicles]]
    name = "uav3"
    start = [-2.0, 2.0, 1.0]
    trajectory = { kind = "csv", file = "track.csv" }
    [[vehicles]]
    name = "uav4"
    start = [-3.0, -3.0, 1.0]
    trajectory = { kind = "lemniscate", center_m = [-3.0, -3.0], size_m = 1.0, period_s = 12.0, altitude_m = 1.0 }
    """
    s = load(tmp_path, text)
    assert scenario_from_dict(__import__("tomllib").loads(to_toml(s.to_dict()))) == s  # the format alone
    # the thesis' figures only: the standard ones (two per vehicle, about half a second each)
    # are not what this test is about
    res = runner.run(s, "pd", tmp_path / "run", video=False, progress=False, figures="thesis")
    copy = tmp_path / "run" / "trajectories" / "uav3" / "track.csv"
    assert copy.read_bytes() == (tmp_path / "track.csv").read_bytes()
    assert 'file = "trajectories/uav3/track.csv"' in (tmp_path / "run" / "scenario.toml").read_text()
    prep, log = runner.load_run(tmp_path / "run")
    t = np.linspace(-1.0, 8.0, 301)
    for v, v2, r_new in zip(s.vehicles, prep.scenario.vehicles, prep.references):
        assert v2.trajectory.kind == v.trajectory.kind
        np.testing.assert_array_equal(r_new.sample(t)[0], reference_for(v).sample(t)[0])
    # the log's references are the trajectories sampled at its times
    for i, r in enumerate(prep.references):
        np.testing.assert_allclose(sample(r, log.t)[0], log.ref[:, i], rtol=0, atol=1e-12)
    kinds_run = {vm["reference_kind"] for vm in res.metrics["vehicles"].values()}
    assert kinds_run == {"circle", "min-snap", "csv", "lemniscate"}


def test_success_is_judged_per_reference_kind():
    ok_wp = {"reference_kind": "waypoints", "waypoints_reached": 5, "waypoints_total": 5, "collisions": 0}
    # judged on the RMS after the settling time: a gust's excursion above the tolerance is no failure
    ok_tr = {"reference_kind": "circle", "tracking_rms_m": 0.05, "tracking_max_m": 0.3, "tracking_tolerance_m": 0.15,
             "settling_time_s": 5.0, "collisions": 0}
    assert success({"exit_status": "completed", "vehicles": {"a": ok_wp, "b": ok_tr}}) == (True, "")
    assert success({"exit_status": "diverged", "vehicles": {"a": ok_wp}}) == (False, "exit status diverged")
    far = dict(ok_tr, tracking_rms_m=0.2)
    assert success({"exit_status": "completed", "vehicles": {"b": far}}) == (
        False, "b: circle tracking error 0.200 m rms > 0.15 m after 5.0 s")
    short = dict(ok_tr, tracking_rms_m=None, tracking_max_m=None)
    assert not success({"exit_status": "completed", "vehicles": {"b": short}})[0]
    old = {"waypoints_reached": 3, "waypoints_total": 5, "collisions": 0}  # a metrics.json from before trajectories
    assert success({"exit_status": "completed", "vehicles": {"a": old}}) == (False, "a: waypoints 3/5")
    hit = dict(ok_wp, collisions=2, collision_partners=["obstacle0"])
    assert success({"exit_status": "completed", "vehicles": {"a": hit}}) == (False, "a: 2 collision(s) with obstacle0")


def test_the_readme_example_is_the_shipped_file():
    """The README's Trajectories section shows tests/assets/figure8.toml, which its command flies."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## Trajectories"):]
    block = section[section.index("```toml\n") + 8: section.index("```", section.index("```toml\n") + 8)]
    assert block == (ROOT / "tests" / "assets" / "figure8.toml").read_text(encoding="utf-8")
    assert "mjquad run tests/assets/figure8.toml" in section


# ----------------------------------------------------------------------------- flights

#: Length of the test circles [s]: the 2 s start-up ramp, the settling time, then more than
#: half a lap (2π s per lap) to measure on.
FLIGHT_S = 12.0


def fly_circle(name: str, **options):
    s = dataclasses.replace(scenarios.load_scenario("circle"), duration_s=FLIGHT_S)
    prep = prepare(s, name)
    prep.controllers[0] = control.make(name, **options)
    log, sim = runner.simulate(prep, progress=False)
    m = runner.compute_metrics(prep, log, sim)
    assert m["exit_status"] == "completed"
    return m["vehicles"]["uav1"], m


@pytest.mark.slow
def test_mpc_tracks_the_circle_with_feed_forward():
    """1 m/s on a 1 m radius: r̈ = 1 m/s² rotating at ω = v/R = 1 rad/s.

    With the position preview alone the MPC holds its input constant beyond the 0.1 s control
    horizon, so it cannot plan a curve and lags it (measured about 0.3 m). With the feed-forward
    the model is told the curve's input; what it leaves out is the zero-order hold (half a
    period of lag on the rotating tilt, an acceleration error of (ωT/2)·v²/R = 0.01 m/s²), the
    small-angle thrust map (g·(tan θ − θ) ≈ g·θ³/3 = 3.5e-3 m/s² at θ = 5.8°) and the attitude
    loop's residual θ̈_ff/ω_a² (2.5e-3 m/s²): below 0.02 m/s² together, which a position loop of
    ω_p ≥ 1 rad/s holds within 0.02 m. Bound: 0.05 m, and a fifth of the preview-only error.
    """
    ff, m = fly_circle("mpc")
    assert ff["reference_kind"] == "circle" and ff["settling_time_s"] == TRACKING_SETTLING_S
    assert ff["tracking_max_m"] <= 0.05
    assert m["success"] is True and m["success_reason"] == ""
    plain, _ = fly_circle("mpc", feed_forward=False)
    assert ff["tracking_max_m"] <= plain["tracking_max_m"] / 5
    assert ff["max_tilt_deg"] <= 10.0 + 1.0  # the range limit on the command (10°) plus the attitude loop's overshoot


@pytest.mark.slow
def test_pd_tracks_the_circle_with_feed_forward():
    """The saturated PD without feed-forward has to create the centripetal tilt from a
    position error, e = r̈·k_pθ/(g·k_px) ≈ 1.0 m (plus the lag of ẋ_r = 0): about 1.3 m. With
    the acceleration and tilt-rate feed-forward the residual is the attitude loop's θ̈_ff/k_pθ
    = 0.102/64 rad (0.016 m/s²) and the zero-order hold of the whole law at 50 Hz (0.01 m/s²),
    held by the position terms with e = Δa·k_pθ/(g·k_px) ≈ Δa·1.0 s²: about 0.03 m. Bound:
    0.075 m, well inside the 0.15 m tolerance (success), and a tenth of the error without."""
    ff, m = fly_circle("pd")
    assert ff["tracking_max_m"] <= 0.075 and m["success"] is True
    plain, m2 = fly_circle("pd", feed_forward=False)
    assert ff["tracking_max_m"] <= plain["tracking_max_m"] / 10
    assert m2["success"] is False and "circle tracking error" in m2["success_reason"]


def test_a_trajectory_may_lead_a_formation():
    """The followers' virtual points follow the measured leader on its circle as on its
    waypoints; the followers have no goal of their own, so the run succeeds on the leader's."""
    from mjquad.scenario import Formation, Scenario

    tr = TrajectorySpec(kind="circle", center_m=(0.0, 0.0), radius_m=2.0, speed_mps=0.6, altitude_m=1.0, ramp_s=2.0)
    back = 2.0 - 1.3 * math.sqrt(3) / 2
    s = Scenario("lead-circle", 3.0, (VehicleSpec("uav1", (2.0, 0.0, 1.0), trajectory=tr),
                                      VehicleSpec("uav2", (back, 0.65, 1.0)), VehicleSpec("uav3", (back, -0.65, 1.0))),
                 formation=Formation("uav1", ("uav2", "uav3")))
    prep = prepare(s, "pd")
    log, sim = runner.simulate(prep, progress=False)
    m = runner.compute_metrics(prep, log, sim)
    assert m["exit_status"] == "completed"
    assert {k: v["reference_kind"] for k, v in m["vehicles"].items()} == {"uav1": "circle", "uav2": "formation",
                                                                           "uav3": "formation"}
    assert m["vehicles"]["uav2"]["collisions"] == 0 and m["formation"]["min_separation_m"] > 2 * 0.26
    with pytest.raises(ConfigError, match=r"^vehicles\.uav2\.trajectory: a formation follower gets no trajectory"):
        dataclasses.replace(s, vehicles=(s.vehicles[0], dataclasses.replace(s.vehicles[1], trajectory=tr), s.vehicles[2]))
