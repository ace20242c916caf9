"""The step API (mjquad.simulation.simulation.Simulation): the same flights as runner.simulate, user commands
that move the vehicle as the physics says, crashes, seeded resets, and the MPC's plan in the log."""

import dataclasses
import math

import numpy as np
import pytest
from conftest import logs_equal, short_scenario

from mjquad.control.base import Command
from mjquad.errors import ExitStatus
from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.disturbances import Disturbances
from mjquad.simulation.log import Log
from mjquad.simulation.prepare import prepare
from mjquad.simulation.simulation import Simulation
from mjquad.simulation.status import RotorThrusts, Status


def _short_square(duration_s: float) -> object:
    """The thesis' square cut to its first leg and the switch to the second waypoint."""
    return dataclasses.replace(scenarios.load_scenario("square"), duration_s=duration_s)


def _fields_equal(a: Log, b: Log) -> None:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            assert x is not None and y is not None, f.name
            assert x.shape == y.shape and x.dtype == y.dtype, f.name
            assert np.array_equal(x, y, equal_nan=True), f.name
        else:
            assert x == y, f.name


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["pd", "mpc"])
def test_user_loop_gives_the_log_of_runner_simulate(controller):
    s = _short_square(12.0)  # first waypoint for 10 s, then the switch: every code path of a tick
    expected, _ = runner.simulate(prepare(s, controller, 0), progress=False)
    sim = Simulation.from_prepared(prepare(s, controller, 0))
    sim.reset()
    steps = 0
    while not sim.done:
        status = sim.step()
        steps += 1
        assert status in (Status.RUNNING, Status.COMPLETED)
    assert steps == sim.n_ticks == 600 and sim.status is Status.COMPLETED
    _fields_equal(sim.log(), expected)
    assert (expected.plan is None) == (controller == "pd")


def test_user_commands_equal_the_controllers_own():
    """Driving the vehicle with the Commands the PD returns, computed in the user's loop from
    the measured state, is the controller's own flight (the PD holds its law over the period)."""
    from mjquad import control

    s = short_scenario(1.0, disturbances=Disturbances(noise_pos_m=0.01, noise_angle_rad=0.002))
    expected, _ = runner.simulate(prepare(s, "pd", 5), progress=False)
    sim = Simulation.from_prepared(prepare(s, "pd", 5))
    sim.reset()
    mine = control.make("pd")
    mine.reset(_ctx(sim))
    while not sim.done:
        cmd = mine.compute(sim.t, sim.measured_state(0), sim.references[0])
        sim.step([cmd])
    _fields_equal(sim.log(), expected)


def _ctx(sim):
    from mjquad.control.base import ControllerContext

    p = sim.world.vehicles[0]
    return ControllerContext(p, sim.control_dt_s, sim.physics_dt_s, sim.world.obstacles, sim.rng)


def _bare(duration_s: float = 2.0) -> Simulation:
    """One ardrone hovering at (0, 0, 1) m, commanded by the test."""
    s = short_scenario(duration_s)
    sim = Simulation.from_prepared(prepare(s, "pd", 0))
    return sim.reset()


def test_hover_thrust_keeps_the_altitude():
    sim = _bare(2.0)
    p = sim.world.vehicles[0]
    while not sim.done:
        sim.step(Command(p.hover_thrust_n, 0.0, 0.0, 0.0))
    z = sim.log().pos[:, 0, 2]
    # u = m g exactly balances gravity (the hover model agrees with MuJoCo's linearisation to
    # 1e-6, the check at prepare): an acceleration error of at most 1e-6 g gives
    # 1/2 (1e-6 g) t^2 = 2e-5 m over 2 s
    assert np.abs(z - 1.0).max() < 2e-5
    assert np.abs(sim.log().euler).max() < 1e-9  # and the attitude stays level


def test_thrust_surplus_climbs_as_newton_says():
    sim = _bare(1.0)
    p = sim.world.vehicles[0]
    while not sim.done:
        sim.step([Command(1.05 * p.hover_thrust_n, 0.0, 0.0, 0.0)])
    # a = 0.05 g for T = 1 s: dz = a T^2 / 2 = 0.245 m; the semi-implicit Euler step adds
    # a dt T / 2 = 5e-4 m (dt = 2 ms)
    dz = sim.state(0).pos[2] - 1.0
    assert dz == pytest.approx(0.5 * 0.05 * p.gravity_mps2, abs=1e-3)


def test_constant_roll_command_tilts_and_moves_the_right_way():
    sim = _bare(0.5)
    p = sim.world.vehicles[0]
    acc = 1.0  # rad/s^2 about body x
    while not sim.done:
        sim.step([Command(p.hover_thrust_n, acc, 0.0, 0.0)])
    st = sim.state(0)
    # phi = acc t^2 / 2 = 0.125 rad at 0.5 s (omega x I omega = 0 for a rate about a principal
    # axis); the discretisation of the hold adds acc dt t / 2 = 5e-4 rad
    assert st.euler[0] == pytest.approx(0.5 * acc * 0.5**2, abs=1e-3)
    assert abs(st.euler[1]) < 1e-9 and abs(st.euler[2]) < 1e-9
    # a positive roll tilts the thrust towards -y (y'' = -g phi): the vehicle moves to -y
    assert st.vel[1] < 0 and st.pos[1] < 0


def test_zero_thrust_from_one_metre_collides_and_the_flight_goes_on():
    sim = _bare(1.0)
    seen = []
    while not sim.done:
        seen.append(sim.step([Command(0.0, 0.0, 0.0, 0.0)]))
    # free fall from 1 m to the hull's half-height: t = sqrt(2 (1 - 0.04) / g) = 0.44 s
    t_hit = math.sqrt(2 * 0.96 / 9.81)
    first = seen.index(Status.COLLIDED)
    assert (first + 1) * sim.control_dt_s == pytest.approx(t_hit, abs=0.03)
    assert all(s is Status.COLLIDED for s in seen[first:-1]) and seen[-1] is Status.COMPLETED
    assert sim.log().contacts[0][1:] == (0, "floor") and sim.log().exit_status is ExitStatus.COMPLETED


def test_full_thrust_leaves_the_arena():
    sim = _bare(3.0)
    hi = sim.world.model.actuator_ctrlrange[list(sim.world.handles[0].ctrl_adr), 1]
    while not sim.done:
        sim.step([RotorThrusts(hi + 1.0)])  # above the range: clipped to it, saturated
    # net a = (T/W - 1) g = 0.94 g reaches z_max = 10 m after sqrt(2 * 9 / (0.94 g)) = 1.4 s
    assert sim.status is Status.LEFT_ARENA
    log = sim.log()
    assert log.exit_status is ExitStatus.DIVERGED and "left the arena" in log.message
    assert log.t[-1] == pytest.approx(math.sqrt(2 * 9.0 / (0.94 * 9.81)), abs=0.1)
    # every acted tick at the clipped maximum (the last row is the tick that saw the vehicle out)
    assert log.saturated.all() and np.array_equal(log.thrust[:-1, 0], np.tile(hi, (len(log.t) - 1, 1)))
    with pytest.raises(RuntimeError, match="the flight is over"):
        sim.step()


def test_nan_state_is_diverged():
    sim = _bare(1.0)

    def inject(d, n):
        if n == 55:
            d.qvel[2] = math.nan

    sim.after_step = inject
    while not sim.done:
        sim.step()
    # MuJoCo notices the NaN in its next step (a warning; autoreset is MuJoCo's default)
    assert sim.status is Status.DIVERGED and "MuJoCo warning" in sim.message
    assert sim.log().t[-1] == pytest.approx(0.12)  # step 55 ends at 0.112 s: the tick at 0.12 s sees it


def test_bad_commands_are_refused_before_anything_moves():
    sim = _bare(1.0)
    with pytest.raises(ValueError, match="4 finite numbers"):
        sim.step([Command(math.nan, 0.0, 0.0, 0.0)])
    with pytest.raises(ValueError, match="one entry per vehicle"):
        sim.step([None, None])
    with pytest.raises(ValueError, match="actuator controls"):
        sim.step([RotorThrusts([1.0, 1.0])])
    assert sim.k == 0 and sim.n == 0
    bare = Simulation(sim.world, [None], sim.references, starts=sim.starts, duration_s=1.0, control_dt_s=0.02).reset()
    with pytest.raises(ValueError, match="uav1 has no controller"):
        bare.step()
    bare.step([Command(sim.world.vehicles[0].hover_thrust_n, 0.0, 0.0, 0.0)])
    assert bare.k == 1


def test_seeded_resets_are_bit_reproducible():
    s = short_scenario(1.0, disturbances=Disturbances(wind_mps=(1.0, 0.0, 0.0), gust_std_mps=0.5, noise_pos_m=0.01,
                                                      noise_vel_mps=0.02))
    sim = Simulation.from_prepared(prepare(s, "pd", 0))

    def fly(seed):
        sim.reset(seed=seed)
        while not sim.done:
            sim.step()
        return sim.log()

    a, b, a2 = fly(3), fly(4), fly(3)
    assert logs_equal(a, a2) and not logs_equal(a, b)
    other = Simulation.from_prepared(prepare(s, "pd", 3)).reset()
    while not other.done:
        other.step()
    assert logs_equal(a, other.log())
    expected, _ = runner.simulate(prepare(s, "pd", 3), progress=False)
    assert logs_equal(a, expected)


def test_mpc_plan_is_logged_as_the_controller_returned_it(tmp_path):
    s = _short_square(1.0)
    sim = Simulation.from_prepared(prepare(s, "mpc", 0)).reset()
    c = sim.controllers[0]
    hp = c.plan_steps(c.ctx)
    returned = []
    while not sim.done:
        sim.step()
        returned.append(c.plan().copy())
        # the plan's first point is the model's one-step prediction from this tick's solve:
        # x(k+1) = A x(k) + B (u(k-1) + du(k)) in the yaw-aligned frame of the measured yaw psi,
        # rotated back to the world frame (to rounding: 1e-12 m)
        _, x, u_prev, du, psi = c._plan_inputs
        A, B = c.core.model.A, c.core.model.B
        one = A @ x + B @ (u_prev + du[0])
        cs, sn = math.cos(psi), math.sin(psi)
        world = np.array([cs * one[0] - sn * one[1], sn * one[0] + cs * one[1], one[2]])
        np.testing.assert_allclose(returned[-1][0], world, rtol=0, atol=1e-12)
    log = sim.log()
    assert log.plan.shape == (50, 1, hp, 3) and hp == 100
    assert np.array_equal(log.plan[:, 0], np.array(returned))
    # the plan starts where the vehicle is: its first point is within one period's travel of
    # the next recorded position (|v| <= 3 m/s on the square, T = 0.02 s)
    assert np.abs(log.plan[:-1, 0, 0] - log.pos[1:, 0]).max() < 3.0 * 0.02
    log.save(tmp_path / "log.npz")
    back = Log.load(tmp_path / "log.npz")
    assert logs_equal(log, back)


def test_plan_is_nan_padded_and_absent_without_plans(tmp_path):
    s = _short_square(0.2)
    sim = Simulation.from_prepared(prepare(s, "mpc", 0)).reset()
    p = sim.world.vehicles[0]
    sim.step()  # the MPC's tick: a plan
    sim.step([Command(p.hover_thrust_n, 0.0, 0.0, 0.0)])  # a user command: no plan at this tick
    log = sim.log()
    assert np.isfinite(log.plan[0]).all() and np.isnan(log.plan[1]).all()
    pd_log, _ = runner.simulate(prepare(s, "pd", 0), progress=False)
    assert pd_log.plan is None
    pd_log.save(tmp_path / "pd.npz")
    assert Log.load(tmp_path / "pd.npz").plan is None


def test_plans_count_against_the_log_size_limit():
    """One vehicle at the default rates logs about 58 kB/s, and an MPC's 2 s plan 100 x 3 x 8 B
    x 50 Hz = 120 kB/s more: 2 h fits in 1 GiB without plans, not with them."""
    from mjquad.errors import ConfigError

    s = _short_square(7200.0)
    prepare(s, "pd", 0)  # no plan: fits
    with pytest.raises(ConfigError, match=r"duration_s: .* plans .* expected duration_s <= 60[0-9]{2} s"):
        prepare(s, "mpc", 0)


def test_one_status_vocabulary_the_exit_status_follows_from_the_state():
    """Status.exit_status is the one mapping: every state has exactly one exit status, the
    terminal failures keep their own, and the ones still flying have not failed."""
    from mjquad.errors import ExitStatus
    from mjquad.simulation.status import Status

    assert {s: s.exit_status for s in Status} == {
        Status.RUNNING: ExitStatus.COMPLETED, Status.COLLIDED: ExitStatus.COMPLETED, Status.COMPLETED: ExitStatus.COMPLETED,
        Status.LEFT_ARENA: ExitStatus.DIVERGED, Status.DIVERGED: ExitStatus.DIVERGED,
        Status.CONTROLLER_FAILED: ExitStatus.CONTROLLER_FAILED, Status.INTERRUPTED: ExitStatus.INTERRUPTED}
    assert all(s.exit_status.flew or s is Status.INTERRUPTED for s in Status)
