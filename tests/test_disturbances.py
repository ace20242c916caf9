"""Disturbances: wind with drag, sensor noise, plant/model mismatch, rotor lag (all seeded)."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from conftest import short_scenario

from mjquad import control
from mjquad.control.base import Command, Controller
from mjquad.errors import ConfigError, ExitStatus
from mjquad.model.world import build_scenario_world
from mjquad.scenario import scenario_from_dict
from mjquad.scenario.disturbances import Disturbances, realise
from mjquad.simulation.prepare import make_references
from mjquad.simulation.simulator import Simulator


class HoverThrust(Controller):
    """Uncontrolled: the nominal hover thrust, no torque."""

    def reset(self, ctx):
        self.ctx = ctx
        self.seen = []

    def compute(self, t, state, ref):
        self.seen.append(np.concatenate([state.pos, state.vel, state.euler, state.euler_rates]))
        return Command(self.ctx.params.hover_thrust_n, 0.0, 0.0, 0.0)


def fly(s, ctrl, seed=0):
    w = build_scenario_world(s)
    sim = Simulator(w, [ctrl], make_references(s), starts=[v.start for v in s.vehicles], duration_s=s.duration_s, control_dt_s=s.control_dt_s,
                    progress=False, disturbances=s.disturbances, seed=seed)
    return w, sim.run()


def test_wind_pushes_an_uncontrolled_vehicle_at_the_drag_law_rate():
    wind, k = 2.0, 0.15
    s = short_scenario(3.0, disturbances=Disturbances(wind_mps=(wind, 0.0, 0.0), drag_coefficient_nspm=k))
    w, log = fly(s, HoverThrust())
    m = w.vehicles[0].mass_kg
    t = log.t_phys
    x_pred = wind * (t - (m / k) * (1.0 - np.exp(-k * t / m)))
    x = log.qpos[:, 0]
    # explicit Euler at dt = 2 ms: the discrete drag response differs from the continuous one by
    # O(k dt / m) = 7e-4 relative; allow 1 % of the drift.
    np.testing.assert_allclose(x[-1], x_pred[-1], rtol=1e-2)
    assert np.max(np.abs(x - x_pred)) < 1e-2 * x_pred[-1]
    # no lateral or vertical effect, no rotation: the force acts at the centre of mass
    assert np.max(np.abs(log.qpos[:, 1])) < 1e-12 and np.max(np.abs(log.qpos[:, 2] - 1.0)) < 1e-9
    np.testing.assert_array_equal(log.wind_mps, np.tile([wind, 0, 0], (len(log.t), 1)))


@pytest.mark.parametrize("vehicle", ["ardrone", "micro-x", "heavy-x"])
def test_without_a_given_drag_coefficient_every_vehicle_drifts_with_the_same_time_constant(vehicle):
    """k = m / 2.8 s unless the scenario gives it: the drift v(t) = w (1 − exp(−t/τ_d)) is then the
    same on a 27 g and a 1.3 kg vehicle (a fixed 0.15 N s/m would push the 27 g one 16× harder)."""
    wind = 2.0
    s = short_scenario(2.0, disturbances=Disturbances(wind_mps=(wind, 0.0, 0.0)))
    s = dataclasses.replace(s, vehicles=tuple(dataclasses.replace(v, vehicle=vehicle) for v in s.vehicles))
    w, log = fly(s, HoverThrust())
    from mjquad.scenario.disturbances import DEFAULT_DRAG_TIME_CONSTANT_S as tau

    assert s.disturbances.drag_nspm(w.vehicles[0].mass_kg) == pytest.approx(w.vehicles[0].mass_kg / tau, rel=1e-12)
    t = log.t_phys
    x_pred = wind * (t - tau * (1.0 - np.exp(-t / tau)))
    # as above: explicit Euler's O(dt/τ_d) = 7e-4 relative error, 1 % allowed
    x = log.qpos[:, 0] - log.qpos[0, 0]
    assert np.max(np.abs(x - x_pred)) < 1e-2 * x_pred[-1]


def test_an_explicit_drag_coefficient_is_used_as_given():
    d = Disturbances(wind_mps=(1.0, 0.0, 0.0), drag_coefficient_nspm=0.05)
    assert d.drag_nspm(0.027) == d.drag_nspm(1.3) == 0.05
    assert Disturbances().drag_nspm(0.42) == 0.15  # the AR.Drone's identified value, exactly


def test_mass_mismatch_changes_the_plant_not_the_model():
    scale = 1.2
    s = short_scenario(1.0, disturbances=Disturbances(mass_scale=scale))
    ctrl = HoverThrust()
    w, log = fly(s, ctrl)
    assert ctrl.ctx.params.mass_kg == pytest.approx(0.42)  # the controller's model: nominal
    assert w.model.body_mass[w.handles[0].core_body_id] == pytest.approx(0.42 * scale)  # the plant
    # the nominal hover thrust no longer balances the weight: z'' = g (1/scale - 1)
    a = 9.81 * (1.0 / scale - 1.0)
    t = log.t_phys[-1]
    assert log.qpos[-1, 2] - 1.0 == pytest.approx(0.5 * a * t * t, rel=1e-2)


def test_sensor_noise_reaches_the_controller_but_not_the_log():
    d = Disturbances(noise_pos_m=0.05, noise_vel_mps=0.1, noise_angle_rad=0.01, noise_rate_radps=0.05)
    s = short_scenario(1.0, disturbances=d)
    ctrl = HoverThrust()
    w, log = fly(s, ctrl, seed=4)
    true = np.concatenate([log.pos[:, 0], log.vel[:, 0], log.euler[:, 0], log.euler_rates[:, 0]], axis=1)
    seen = np.array(ctrl.seen)
    np.testing.assert_allclose(seen - true, log.sensor_noise[:, 0], atol=1e-12)  # exactly the drawn noise
    assert np.std(seen[:, 0] - true[:, 0]) == pytest.approx(0.05, rel=0.3)
    # the logged state is the true one: equal to MuJoCo's qpos at each tick
    S = 10
    np.testing.assert_array_equal(log.pos[1:, 0], log.qpos[S - 1 : -1 : S, 0:3])


def test_same_seed_same_realisation_for_every_controller():
    d = Disturbances(wind_mps=(1.0, 0.5, 0.0), gust_std_mps=0.8, noise_pos_m=0.02)
    s = short_scenario(2.0, disturbances=d)
    _, a = fly(s, HoverThrust(), seed=7)
    _, b = fly(s, control.make("pd"), seed=7)
    assert a.wind_mps.tobytes() == b.wind_mps.tobytes()
    assert a.sensor_noise.tobytes() == b.sensor_noise.tobytes()
    np.testing.assert_array_equal(a.qpos_initial, b.qpos_initial)
    _, c = fly(s, HoverThrust(), seed=8)
    assert not np.array_equal(a.wind_mps, c.wind_mps)


def test_gusts_have_the_requested_statistics():
    d = Disturbances(gust_std_mps=0.5, gust_time_constant_s=1.0)
    r = realise(d, 0, 200_000, n_vehicles=1, control_dt_s=0.02)
    g = r.wind_mps
    assert np.std(g, axis=0) == pytest.approx([0.5] * 3, rel=0.05)
    # lag-one autocorrelation of the OU process sampled at dt: exp(-dt / T_g)
    ac = np.corrcoef(g[:-1, 0], g[1:, 0])[0, 1]
    assert ac == pytest.approx(math.exp(-0.02), abs=0.002)


def test_rotor_lag_is_a_first_order_filter():
    tau = 0.05
    s = short_scenario(0.2, disturbances=Disturbances(rotor_time_constant_s=tau))
    w = build_scenario_world(s)
    m, dd = w.model, mujoco.MjData(w.model)
    from mjquad.dynamics.hover import hover_state

    hover_state(w, dd, [(0, 0, 1)])
    f0 = w.vehicles[0].hover_thrust_n / 4
    assert dd.actuator_force[0] == pytest.approx(f0)  # starts in hover
    dd.ctrl[:4] = 2.0
    for _ in range(25):  # 0.05 s = one time constant
        mujoco.mj_step(m, dd)
    # f(t) = f_cmd + (f0 - f_cmd) e^{-t/tau}; Euler on the filter at dt/tau = 0.04: 2 % tolerance
    expect = 2.0 + (f0 - 2.0) * math.exp(-1.0)
    assert dd.actuator_force[0] == pytest.approx(expect, rel=0.02)


def test_lagged_rotors_still_fly_the_pd_hop():
    s = short_scenario(4.0, disturbances=Disturbances(rotor_time_constant_s=0.02))
    _, log = fly(s, control.make("pd"))
    assert log.exit_status is ExitStatus.COMPLETED
    assert np.linalg.norm(log.pos[-1, 0] - [0.5, 0, 1]) < 0.15


@pytest.mark.parametrize(
    "table, msg",
    [
        ({"wind": [1, 0, 0]}, "disturbances.wind: unknown key"),
        ({"wind_mps": [1, 0]}, "disturbances.wind_mps: expected a list of 3 numbers"),
        ({"mass_scale": 0.0}, "disturbances.mass_scale: expected a positive number"),
        ({"noise_pos_m": -1.0}, "disturbances.noise_pos_m: expected a non-negative number"),
        ({"wind_mps": [1, 0, 0], "drag_coefficient_nspm": 0.0}, "wind needs a positive drag coefficient"),
    ],
)
def test_bad_disturbance_tables(table, msg):
    d = {"duration_s": 1.0, "vehicles": [{"name": "a", "start": [0, 0, 1], "waypoints": [[0, 0, 1]]}], "disturbances": table}
    with pytest.raises(ConfigError, match=msg):
        scenario_from_dict(d)


def test_disturbances_round_trip_through_the_resolved_scenario():
    import tomllib

    from mjquad.scenario import to_toml

    d = Disturbances(wind_mps=(1.0, 0.0, 0.0), noise_angle_rad=0.01, mass_scale=1.1)
    s = short_scenario(1.0, disturbances=d)
    back = scenario_from_dict(tomllib.loads(to_toml(s.to_dict())))
    assert back.disturbances == d and dataclasses.replace(back, name=s.name) == s
