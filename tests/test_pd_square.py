"""The thesis' square flown with the saturated PD (thesis §3, §8.1), in MuJoCo."""

import math

import numpy as np
import pytest
from conftest import logs_equal

from mjquad.control.pd import PDGains
from mjquad.errors import ExitStatus
from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare


def fly(**ctrl_kw):
    s = scenarios.load_scenario("square")
    prep = prepare(s, "pd")
    if ctrl_kw:
        from mjquad import control

        prep.controllers = [control.make("pd", **ctrl_kw)]
    log, sim = runner.simulate(prep, progress=False)
    return prep, log, sim


def attitude_overshoot(g: PDGains) -> float:
    """Step overshoot of the attitude loop θ̈ = −k_d θ̇ − k_p (θ − θ_d): exp(−πζ/√(1−ζ²))."""
    zeta = g.kd_att / (2.0 * math.sqrt(g.kp_att))
    return math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2)) if zeta < 1 else 0.0


@pytest.fixture(scope="module")
def square_pd():
    return fly()


@pytest.mark.slow
def test_pd_square_reaches_every_waypoint_without_collision(square_pd):
    prep, log, sim = square_pd
    assert log.exit_status is ExitStatus.COMPLETED
    m = runner.compute_metrics(prep, log, sim)["vehicles"]["uav1"]
    assert m["waypoints_reached"] == m["waypoints_total"] == 5
    assert m["collisions"] == 0 and not log.contacts
    assert m["final_error_m"] < prep.scenario.reach_tolerance_m
    # altitude is held: the thrust law compensates the tilt (u = (m g + u_z)/(cos φ cos θ))
    assert np.max(np.abs(log.pos[:, 0, 2] - 1.0)) < 0.05


@pytest.mark.slow
def test_pd_tilt_bounded_by_the_saturation_bounds(square_pd):
    """Per axis, the steady tilt is at most (b_dx + b_px)/k_pθ; the attitude loop may overshoot
    a tilt command by its second-order step overshoot, and no more."""
    prep, log, _ = square_pd
    g = prep.controllers[0].gains
    bound = g.max_tilt_rad * (1.0 + attitude_overshoot(g))
    assert np.max(np.abs(log.euler[:, 0, 0])) <= bound
    assert np.max(np.abs(log.euler[:, 0, 1])) <= bound
    # and the position terms do saturate on this flight (the bound is what limits the tilt)
    assert np.max(np.abs(log.euler[:, 0, :2])) > 0.3 * g.max_tilt_rad


@pytest.mark.slow
def test_pd_attitude_at_physics_rate_flies_the_same_square(square_pd):
    """The held 50 Hz law and the physics-rate attitude loop agree within the reach tolerance."""
    prep, log, _ = square_pd
    _, log2, _ = fly(attitude_at_physics_rate=True)
    assert log2.exit_status is ExitStatus.COMPLETED
    dev = np.max(np.linalg.norm(log.pos[:, 0] - log2.pos[:, 0], axis=1))
    assert dev < prep.scenario.reach_tolerance_m


@pytest.mark.slow
def test_pd_square_is_deterministic(square_pd):
    _, log, _ = square_pd
    _, log2, _ = fly()
    assert logs_equal(log, log2)
