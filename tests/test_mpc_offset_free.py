"""Offset-free MPC (`mpc-of`): a disturbance observer in the linear MPC."""

import dataclasses

import numpy as np
import pytest

from mjquad import control
from mjquad.control.mpc_params import MPCParams
from mjquad.control.mpc_variants import OFFSET_FREE_GAIN
from mjquad.errors import ConfigError, ExitStatus
from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.disturbances import Disturbances
from mjquad.simulation.prepare import prepare

WIND = (1.0, 0.5, 0.0)  # m/s
DRAG = 0.15  # N s/m


def fly(ctrl: str, disturbances: Disturbances, duration_s: float = 50.0):
    s = dataclasses.replace(scenarios.load_scenario("square"), duration_s=duration_s, disturbances=disturbances)
    prep = prepare(s, ctrl)
    log, sim = runner.simulate(prep, progress=False)
    return prep, log, runner.compute_metrics(prep, log, sim)


@pytest.fixture(scope="module")
def windy():
    d = Disturbances(wind_mps=WIND, drag_coefficient_nspm=DRAG)
    return {c: fly(c, d) for c in ("mpc", "mpc-of")}


@pytest.mark.slow
def test_observer_estimates_the_drag_of_the_wind(windy):
    prep, log, m = windy["mpc-of"]
    assert log.exit_status is ExitStatus.COMPLETED
    # at the end the vehicle hovers at the last waypoint: the drag is k·w/m exactly (v = 0);
    # the estimate's own error decays as (1 − λ)^k, so what is left is the hover's residual motion
    mass = prep.world.vehicles[0].mass_kg
    expected = DRAG * np.array(WIND) / mass
    d_hat = np.array(m["solver"]["disturbance_estimate_mps2"])
    v_end = np.linalg.norm(log.vel[-1, 0])
    np.testing.assert_allclose(d_hat, expected, atol=0.02 * np.linalg.norm(expected) + DRAG * v_end / mass)


@pytest.mark.slow
def test_offset_free_in_wind_where_the_plain_mpc_is_not(windy):
    tol = scenarios.load_scenario("square").reach_tolerance_m
    plain = windy["mpc"][2]["vehicles"]["uav1"]
    of = windy["mpc-of"][2]["vehicles"]["uav1"]
    # the thesis' MPC has no disturbance model: it settles off the waypoint, downwind
    assert plain["final_error_m"] > tol and plain["waypoints_reached"] < 5
    # with the observer every waypoint is reached and the final error is within the tolerance
    assert of["waypoints_reached"] == 5 and of["final_error_m"] < tol and of["collisions"] == 0
    log = windy["mpc"][1]
    downwind = log.pos[-1, 0, :2] - np.array([-2.0, -2.0])
    assert downwind @ np.array(WIND[:2]) > 0  # the plain MPC's offset is downwind


@pytest.mark.slow
def test_mass_mismatch_altitude_offset_removed():
    d = Disturbances(mass_scale=1.15)
    _, log_plain, _ = fly("mpc", d, duration_s=10.0)
    _, log_of, _ = fly("mpc-of", d, duration_s=10.0)
    # heavier plant, nominal model: hover thrust m_nom g leaves z'' = g (1/1.15 − 1) unexplained
    assert abs(log_plain.pos[-1, 0, 2] - 1.0) > 0.05
    assert abs(log_of.pos[-1, 0, 2] - 1.0) < 0.01


@pytest.mark.slow
def test_without_disturbances_it_flies_like_mpc():
    _, a, _ = fly("mpc", Disturbances(), duration_s=20.0)
    prep, b, m = fly("mpc-of", Disturbances(), duration_s=20.0)
    # An exact plant: the estimate only sees the observer's own model error, the trapezoid rule
    # for the thrust acceleration over a period, T²/12·|ä| per tick, with |ä| ≤ g·ω_a²·θ_max for
    # the inner attitude loop (ω_a² = k_p) at the tilt limit.
    p = prep.controllers[0].params
    T = prep.scenario.control_dt_s
    bound = T**2 / 12 * 9.81 * p.attitude.kp_att * p.angle_limit_rad
    assert np.max(np.abs(m["solver"]["disturbance_estimate_mps2"])) < bound
    # and the flights agree to within a fraction of the reach tolerance
    assert np.max(np.linalg.norm(a.pos[:, 0] - b.pos[:, 0], axis=1)) < 0.1 * prep.scenario.reach_tolerance_m


def test_gain_validated_and_default():
    assert control.make("mpc-of").params.disturbance_gain == OFFSET_FREE_GAIN
    assert control.make("mpc").params.disturbance_gain == 0.0
    for bad in (-0.1, 1.0, float("nan"), True):
        with pytest.raises(ConfigError, match="mpc.disturbance_gain"):
            MPCParams(disturbance_gain=bad)
