"""The envelope comes from the vehicle, and no controller flips over when asked for more than its limits.

- What a trajectory asks (thrust, tilt, body rate, angular acceleration, mjquad.dynamics.envelope)
  equals the closed form of a circle flown at constant speed.
- A trajectory is refused (one line, exit 2, nothing written) when the vehicle cannot fly it, and
  accepted when it can; a controller whose own limits are exceeded flies it with a warning.
- On the 3 m/s circle of radius 2 m (24.6° of tilt) every built-in controller on ``ardrone`` and
  ``heavy-x`` stays within its own tilt bound, keeps altitude and completes; metrics.json says
  ``success = false`` with the RMS error against the tolerance.
"""

import dataclasses
import math
import warnings

import numpy as np
import pytest

from mjquad.cli import main
from mjquad.dynamics.envelope import (
    ANGULAR_FRACTION,
    DIFFERENCE_STEP_S,
    THRUST_FRACTION,
    EnvelopeError,
    angular_authority,
    trajectory_demand,
)
from mjquad.errors import MjquadWarning
from mjquad.flight.metrics import tilt_rad
from mjquad.flight.runner import compute_metrics, simulate
from mjquad.reference.trajectories import Circle
from mjquad.scenario.schema import Scenario, TrajectorySpec, VehicleSpec
from mjquad.simulation.prepare import prepare

G = 9.81
#: The issue's test case: a circle of radius 2 m at 3 m/s (4.5 m/s², 24.6° of tilt).
RADIUS_M, SPEED_MPS = 2.0, 3.0
#: Start-up ramp [s] and flight [s]: the 5 s settling time, then two laps of 4.2 s.
RAMP_S, DURATION_S = 2.0, 14.0


def circle(vehicle: str, speed: float = SPEED_MPS, radius: float = RADIUS_M, *, duration: float = DURATION_S) -> Scenario:
    tr = TrajectorySpec(kind="circle", center_m=(0.0, 0.0), radius_m=radius, speed_mps=speed, altitude_m=1.0, ramp_s=RAMP_S)
    return Scenario(name="agile", duration_s=duration,
                    vehicles=(VehicleSpec("uav1", (radius, 0.0, 1.0), trajectory=tr, vehicle=vehicle),))


def test_the_demand_of_a_steady_circle_is_its_closed_form():
    """At constant speed v on radius R the thrust direction precesses about the vertical at
    ω = v/R with the tilt atan(a/g), a = v²/R: its body rate is ω·sin(tilt) and its angular
    acceleration ω²·sin(tilt)·cos(tilt) (z̈ = −ω² z_h, so α⊥ = |z̈ + |ż|² z| = ω² s c). The central
    differences at h = DIFFERENCE_STEP_S are exact to (ωh)²/6 relative (ω = 2.5 rad/s: 0.3 %)."""
    R, v = 2.0, 5.0
    w, a = v / R, v * v / R
    ref = Circle((0.0, 0.0), R, v, 1.0)
    d = trajectory_demand(ref, np.linspace(1.0, 5.0, 9), G)
    tilt = math.atan(a / G)
    rel = 2.0 * (w * DIFFERENCE_STEP_S) ** 2 / 6.0
    np.testing.assert_allclose(d.specific_thrust_mps2, math.hypot(a, G), rtol=1e-12)
    np.testing.assert_allclose(d.tilt_rad, tilt, rtol=1e-12)
    np.testing.assert_allclose(d.rate_radps, w * math.sin(tilt), rtol=rel)
    np.testing.assert_allclose(d.angular_acc_radps2, w * w * math.sin(tilt) * math.cos(tilt), rtol=rel)


def test_a_fast_circle_is_flown_by_the_vehicle_that_can_and_refused_by_the_one_that_cannot():
    """R = 2 m at 5 m/s needs 1.62 g: 41 % of heavy-x's thrust (T/W 4), 83 % of ardrone's (T/W 1.94),
    above THRUST_FRACTION: one line naming the field, the vehicle and the time."""
    need_g = math.hypot(12.5, G) / G
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MjquadWarning)  # the controllers' own limits: tested below
        p = prepare(circle("heavy-x", 5.0), "mpc")
    assert need_g / p.world.vehicles[0].thrust_to_weight < THRUST_FRACTION
    with pytest.raises(EnvelopeError) as e:
        prepare(circle("ardrone", 5.0), "mpc")
    text = str(e.value)
    assert text.startswith("vehicles[0].trajectory.speed_mps: the circle needs") and "ardrone" in text, text
    assert "t = 2.00 s" in text and "\n" not in text  # at full speed, the end of the ramp


def test_an_angular_acceleration_beyond_the_authority_is_refused():
    """R = 0.1 m at 1 m/s: ω = 10 rad/s, 45.5° of tilt, 36 % of heavy-x's thrust (accepted), but
    α⊥ = ω² sin cos = 50 rad/s², above ANGULAR_FRACTION of its 67.6 rad/s² about roll/pitch."""
    s = circle("heavy-x", 1.0, 0.1)
    with pytest.raises(EnvelopeError, match=r"^vehicles\[0\]\.trajectory\.speed_mps: the circle needs an angular acceleration"):
        prepare(s, "pd")
    p = prepare(circle("heavy-x", 0.5), "pd")  # sanity: the same vehicle, a gentle circle
    a = angular_authority(p.world.vehicles[0])
    assert 100 * math.sin(math.atan(10 / G)) * math.cos(math.atan(10 / G)) > ANGULAR_FRACTION * min(a["roll"], a["pitch"])


def test_the_command_line_refuses_with_one_line_and_exit_2_and_writes_nothing(tmp_path, capsys):
    scen = tmp_path / "fast.toml"
    scen.write_text(
        'name = "fast"\nduration_s = 8.0\n[[vehicles]]\nname = "uav1"\nstart = [2.0, 0.0, 1.0]\n'
        'trajectory = { kind = "circle", center_m = [0.0, 0.0], radius_m = 2.0, speed_mps = 5.0, altitude_m = 1.0, ramp_s = 2.0 }\n')
    out = tmp_path / "run"
    assert main(["run", str(scen), "--out", str(out), "--no-video"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "vehicles[0].trajectory.speed_mps" in err[0] and "Traceback" not in err[0], err
    assert not out.exists()


def test_a_reference_beyond_a_controllers_limits_flies_with_a_warning_naming_it():
    with pytest.warns(MjquadWarning, match=r"uav1 \(pd\): the reference needs 24\.\d deg of tilt, beyond its tilt "
                                           r"bound \(16\.1 deg\) from t = \d\.\d\d s on"):
        p = prepare(circle("ardrone"), "pd")
    assert any("its tilt bound" in n for n in p.world.notes[0])  # recorded for metrics.json


#: Every built-in controller on the issue's test case.
CONTROLLERS = ("pd", "mpc", "mpc-att", "mpc-of", "obstacle-mpc", "se3", "nmpc")
#: Margin [-] on a controller's own tilt bound: its inner attitude loop (ω_a ≈ 8 rad/s, ζ ≈ 0.7)
#: tracks a tilt command that turns with the circle (v/R = 1.5 rad/s); a second-order loop's
#: error on a command at w is about (w/ω_a)²·(1 + 4ζ²) ≈ 0.1 of it, so 20 % bounds it with room
#: for the mixer's saturation at the ends of the ramp.
TILT_MARGIN = 0.2
#: Band [m] about the reference altitude: a vehicle that keeps altitude while it saturates
#: horizontally (thrust priority in the mixer, u = m g / cos tilt) stays well inside 0.25 m.
ALTITUDE_BAND_M = 0.25


@pytest.fixture(scope="module")
def flights():
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MjquadWarning)
        for vehicle in ("ardrone", "heavy-x"):
            for c in CONTROLLERS:
                p = prepare(circle(vehicle), c)
                log, sim = simulate(p, progress=False)
                out[vehicle, c] = (p, log, compute_metrics(p, log, sim))
    return out


@pytest.mark.parametrize("vehicle", ["ardrone", "heavy-x"])
@pytest.mark.parametrize("ctrl", CONTROLLERS)
def test_no_controller_flips_over_on_the_3_mps_circle(flights, vehicle, ctrl):
    p, log, m = flights[vehicle, ctrl]
    assert log.exit_status.label == "completed", log.message
    limit = p.controllers[0].tilt_limit_deg
    tilt = np.degrees(tilt_rad(log.qpos[:, 3:7])).max()
    assert tilt <= limit * (1 + TILT_MARGIN), (tilt, limit)
    assert np.abs(log.pos[:, 0, 2] - 1.0).max() <= ALTITUDE_BAND_M
    vm = m["vehicles"]["uav1"]
    beyond = [n for n in p.world.notes[0] if "the controller will saturate and lag" in n]
    if beyond:  # beyond its own limits it saturates and lags: not followed, and metrics.json says so
        assert m["success"] is False and vm["tracking_rms_m"] > vm["tracking_tolerance_m"]
        assert f"circle tracking error {vm['tracking_rms_m']:.3f} m rms > " in m["success_reason"]
    else:  # within them (se3: 24.6° against its 49.9° or more) the circle is followed
        assert m["success"] is True, m["success_reason"]


def test_pd_keeps_the_thesis_law_where_its_tilt_command_is_within_bound():
    """The bound on pd's tilt command only acts where the attitude loop could not hold the tilt:
    on the 2 m/s circle (12.3°) nothing is clipped, the circle is followed."""
    p = prepare(dataclasses.replace(circle("ardrone", 2.0), duration_s=10.0), "pd")
    log, sim = simulate(p, progress=False)
    vm = compute_metrics(p, log, sim)["vehicles"]["uav1"]
    assert vm["tracking_rms_m"] < 0.15 and vm["max_tilt_deg"] < p.controllers[0].tilt_limit_deg
