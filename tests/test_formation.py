"""Leader–follower formation (thesis §7, §8.4)."""

import dataclasses
import math

import numpy as np
import pytest

from mjquad.errors import ExitStatus
from mjquad.flight import runner
from mjquad.reference.formation import VirtualPointReference
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.formation import virtual_point
from mjquad.simulation.prepare import prepare

LD = 1.3


@pytest.mark.parametrize(
    "x1, y1, x2, y2, x3, y3",
    [
        # the thesis' own numbers (thesis §8.4), yaw 0, l_d = 1.3 m
        (2, 0, 0.87, 0.65, 0.87, -0.65),
        (3, -2, 1.87, -1.35, 1.87, -2.65),
        (2, 2, 0.87, 2.65, 0.87, 1.35),
        (1, 0, -0.13, 0.65, -0.13, -0.65),
        (0, 0, -1.13, 0.65, -1.13, -0.65),
    ],
)
def test_virtual_points_match_the_thesis(x1, y1, x2, y2, x3, y3):
    assert virtual_point(x1, y1, 0.0, LD, +1) == pytest.approx((x2, y2), abs=0.01)
    assert virtual_point(x1, y1, 0.0, LD, -1) == pytest.approx((x3, y3), abs=0.01)


def test_virtual_points_rotate_with_the_leader_yaw():
    back = LD * math.sqrt(3) / 2
    # yaw 90 deg: the leader faces +y, so "behind" is -y and its left is -x
    assert virtual_point(0, 0, math.pi / 2, LD, +1) == pytest.approx((-0.65, -back), abs=1e-12)
    assert virtual_point(0, 0, math.pi / 2, LD, -1) == pytest.approx((0.65, -back), abs=1e-12)
    # yaw 180 deg: behind is +x
    assert virtual_point(0, 0, math.pi, LD, +1) == pytest.approx((back, -0.65), abs=1e-12)
    assert virtual_point(0, 0, math.pi, LD, -1) == pytest.approx((back, 0.65), abs=1e-12)
    # always an equilateral triangle of side l_d
    for yaw in np.linspace(-3, 3, 13):
        a = np.array(virtual_point(1.0, -2.0, yaw, LD, +1))
        b = np.array(virtual_point(1.0, -2.0, yaw, LD, -1))
        leader = np.array([1.0, -2.0])
        assert np.linalg.norm(a - b) == pytest.approx(LD)
        assert np.linalg.norm(a - leader) == pytest.approx(LD)
        assert np.linalg.norm(b - leader) == pytest.approx(LD)


def test_virtual_point_velocity_is_its_time_derivative():
    """The feed-forward v' = v1 + ψ̇ ẑ × offset equals the derivative of the point along a motion."""
    vel1 = np.array([0.4, -0.3, 0.0])
    yaw0, yaw_rate = 0.3, 0.5
    h = 1e-6
    p0 = np.array(virtual_point(*(np.array([1.0, 2.0]) - h * vel1[:2]), yaw0 - h * yaw_rate, LD, +1))
    p1 = np.array(virtual_point(*(np.array([1.0, 2.0]) + h * vel1[:2]), yaw0 + h * yaw_rate, LD, +1))

    class S:  # a measured state with the fields the reference reads
        pos = np.array([1.0, 2.0, 1.0])
        vel = vel1
        euler = np.array([0.0, 0.0, yaw0])
        euler_rates = np.array([0.0, 0.0, yaw_rate])

    ref = VirtualPointReference("lead", LD, +1, (0, 0, 1))
    ref.update(0.0, {"lead": S})
    np.testing.assert_allclose(ref.velocity(0.0)[:2], (p1 - p0) / (2 * h), atol=1e-7)
    # the preview extrapolates along that velocity
    prev = ref.preview(0.0, 0.1, 3)
    np.testing.assert_allclose(prev[2], ref.position(0.0) + 0.3 * ref.velocity(0.0))


@pytest.fixture(scope="module", params=["pd", "mpc"])
def formation_pd(request):
    s = scenarios.load_scenario("formation")
    prep = prepare(s, request.param)
    log, sim = runner.simulate(prep, progress=False)
    return prep, log, runner.compute_metrics(prep, log, sim)


@pytest.mark.slow
def test_formation_flight_keeps_the_triangle_without_contact(formation_pd):
    prep, log, m = formation_pd
    assert log.exit_status is ExitStatus.COMPLETED
    assert m["vehicles"]["uav1"]["waypoints_reached"] == 5
    assert not log.contacts  # no vehicle touches anything
    r = prep.world.vehicles[0].radius_m
    f = m["formation"]
    # Error bound from the geometry: with every follower within e of its point, two vehicles
    # are at least l_d - 2e apart (centres); their hulls stay clear while l_d - 2e > 2r,
    # i.e. e < (l_d - 2r)/2 = 0.39 m. A follower that tracks its point must do better.
    bound = (LD - 2 * r) / 2
    for name, fm in f["followers"].items():
        if prep.controller_names[0] != "pd":
            assert fm["max_error_m"] < bound, name
            assert fm["rms_error_m"] < bound / 2, name
        else:  # within the bound on average (RMS), though not at every instant (below)
            assert fm["rms_error_m"] < bound, name
    # The PD followers have no preview: on the thesis' longest leg, (3, -2) to (2, 2) (4.1 m),
    # they lag their points by up to about 0.45 m, beyond that direction-free bound. Each point
    # is the leader's position plus a fixed offset (the leader's yaw stays at 0), so both
    # followers see the same reference motion from the same relative start and lag by the same
    # vector (to 1 cm): the triangle shifts instead of closing, and what must hold is the
    # separation itself.
    i2, i3 = (log.vehicle_names.index(n) for n in prep.scenario.formation.followers)
    lag2, lag3 = log.pos[:, i2] - log.ref[:, i2], log.pos[:, i3] - log.ref[:, i3]
    assert np.max(np.linalg.norm(lag2 - lag3, axis=1)) < 0.01
    assert f["min_separation_m"] > 2 * r


@pytest.mark.slow
def test_follower_reference_is_computed_from_the_measured_leader(formation_pd):
    """At every tick, each follower's reference is the virtual point of the leader's recorded state."""
    prep, log, _ = formation_pd
    for k in range(0, len(log.t), 97):
        x, y = log.pos[k, 0, :2]
        yaw = log.euler[k, 0, 2]
        assert log.ref[k, 1, :2] == pytest.approx(virtual_point(x, y, yaw, LD, +1), abs=1e-12)
        assert log.ref[k, 2, :2] == pytest.approx(virtual_point(x, y, yaw, LD, -1), abs=1e-12)
        assert log.ref[k, 1, 2] == pytest.approx(log.pos[k, 0, 2], abs=1e-12)


def test_target_vehicle_is_a_scenario_field():
    """A chain: uav3 places its virtual point from uav2's measured state, not the leader's."""
    from mjquad.scenario import scenario_from_dict

    d = {
        "duration_s": 1.0,
        "vehicles": [
            {"name": "uav1", "start": [2.0, 0.0, 1.0], "waypoints": [[2.0, 0.5, 1.0]], "dwell_s": 1.0},
            {"name": "uav2", "start": [0.874, 0.65, 1.0]},
            {"name": "uav3", "start": [-0.252, 1.3, 1.0]},
        ],
        "formation": {"leader": "uav1", "followers": ["uav2", "uav3"], "spacing_m": 1.3, "targets": {"uav3": "uav2"}},
    }
    s = scenario_from_dict(d)
    assert s.formation.target_of("uav3") == "uav2" and s.formation.target_of("uav2") == "uav1"
    prep = prepare(s, "pd")
    log, _ = runner.simulate(prep, progress=False)
    for k in (0, 10, 49):
        x, y = log.pos[k, 1, :2]
        assert log.ref[k, 2, :2] == pytest.approx(virtual_point(x, y, log.euler[k, 1, 2], LD, -1), abs=1e-12)


def test_formation_with_unknown_target_rejected():
    from mjquad.errors import ConfigError
    from mjquad.scenario import scenario_from_dict

    d = {
        "duration_s": 1.0,
        "vehicles": [{"name": "a", "start": [0, 0, 1], "waypoints": [[0, 0, 1]]}, {"name": "b", "start": [-1.2, 0.6, 1]}],
        "formation": {"leader": "a", "followers": ["b"], "targets": {"b": "zz"}},
    }
    with pytest.raises(ConfigError, match="formation.targets.b"):
        scenario_from_dict(d)


@pytest.mark.slow
def test_mpc_follower_previews_the_leaders_plan():
    """With an MPC leader, the follower's preview is the leader's predicted path plus the offset."""
    s = scenarios.load_scenario("formation")
    prep = prepare(dataclasses.replace(s, duration_s=3.0), "mpc")
    log, _ = runner.simulate(prep, progress=False)
    leader, ref2 = prep.controllers[0], prep.references[1]
    t0, dt, pts = leader.planned_positions()
    assert t0 == pytest.approx(log.t[-1])
    prev = ref2.preview(t0, dt, 20)
    offset = np.array([*virtual_point(0.0, 0.0, log.euler[-1, 0, 2], LD, +1), 0.0])
    np.testing.assert_allclose(prev, pts[:20] + offset, atol=1e-12)
    # the plan starts where the leader is going: its first point is one control period ahead
    assert np.linalg.norm(pts[0] - log.pos[-1, 0]) < 0.1


def test_formation_scenario_is_the_thesis():
    """The leader starts at (2, 0) and visits (2, 0), (3, -2), (2, 2), (1, 0), (0, 0) at 1 m; the
    followers start on their slots for the leader's start, and the virtual points of the leader's
    waypoints (yaw 0) are the thesis' x' = 0.87, 1.87, 0.87, -0.13, -1.13."""
    s = scenarios.load_scenario("formation")
    lead = s.vehicle(s.formation.leader)
    assert lead.start == (2.0, 0.0, 1.0)
    assert lead.waypoints == ((2.0, 0.0, 1.0), (3.0, -2.0, 1.0), (2.0, 2.0, 1.0), (1.0, 0.0, 1.0), (0.0, 0.0, 1.0))
    assert s.duration_s == pytest.approx(len(lead.waypoints) * lead.dwell_s) == pytest.approx(50.0)
    for slot, name in ((+1, "uav2"), (-1, "uav3")):
        f = s.vehicle(name)
        assert f.start[:2] == pytest.approx(virtual_point(*lead.start[:2], 0.0, s.formation.spacing_m, slot), abs=1e-12)
        assert f.start[2] == lead.start[2] and not f.waypoints
        xs = [virtual_point(w[0], w[1], 0.0, s.formation.spacing_m, slot)[0] for w in lead.waypoints]
        assert xs == pytest.approx([0.87, 1.87, 0.87, -0.13, -1.13], abs=0.006)
