"""The simulation loop: rates, zero-order hold, divergence, failures, determinism."""

import math

import numpy as np
import pytest
from conftest import logs_equal, short_scenario

from mjquad import control
from mjquad.control.base import Command, Controller
from mjquad.errors import ConfigError, ExitStatus
from mjquad.model.world import build_scenario_world
from mjquad.scenario.limits import control_substeps
from mjquad.simulation.prepare import make_references
from mjquad.simulation.simulator import Simulator


def make_sim(s, ctrls=None, **kw):
    w = build_scenario_world(s)
    refs = make_references(s)
    ctrls = ctrls or [control.make("pd") for _ in s.vehicles]
    return Simulator(w, ctrls, refs, starts=[v.start for v in s.vehicles], duration_s=s.duration_s, control_dt_s=s.control_dt_s, progress=False, **kw)


@pytest.mark.parametrize("control_dt, physics_dt, n", [(0.02, 0.002, 10), (0.01, 0.002, 5), (0.002, 0.002, 1), (0.03, 0.001, 30)])
def test_whole_multiples_accepted(control_dt, physics_dt, n):
    assert control_substeps(control_dt, physics_dt) == n


@pytest.mark.parametrize("control_dt, physics_dt", [(0.021, 0.002), (0.001, 0.002), (0.0225, 0.005)])
def test_control_period_not_a_multiple_is_a_clear_error(control_dt, physics_dt):
    with pytest.raises(ConfigError, match="control_dt_s: expected a whole multiple of physics_dt_s"):
        control_substeps(control_dt, physics_dt)


class Recorder(Controller):
    """A held-command controller that records when it is called."""

    def __init__(self):
        self.calls = []

    def reset(self, ctx):
        self.ctx = ctx
        self.calls = []

    def compute(self, t, state, ref):
        self.calls.append(t)
        k = len(self.calls)
        # a different (small) command at every tick so that holding is visible
        return Command(self.ctx.params.hover_thrust_n, 0.5 * math.sin(k), 0.5 * math.cos(k), 0.0)


def test_commands_are_held_between_control_ticks():
    s = short_scenario(0.5, control_dt_s=0.01)
    rec = Recorder()
    sim = make_sim(s, [rec])
    log = sim.run()
    assert log.exit_status is ExitStatus.COMPLETED
    S = 5
    assert np.allclose(rec.calls, np.arange(50) * 0.01)
    ctrl = log.ctrl.reshape(-1, S, 4)
    assert np.all(ctrl == ctrl[:, :1, :])  # constant within each control period (zero-order hold)
    assert np.any(np.diff(ctrl[:, 0, :], axis=0) != 0)  # and it does change at the ticks
    np.testing.assert_array_equal(ctrl[:, 0, :], log.thrust[:, 0, :])
    assert len(log.qpos) == 250 and log.t_phys[-1] == pytest.approx(0.5)


def test_inner_loop_runs_at_the_physics_rate():
    s = short_scenario(0.2)
    pd = control.make("pd", attitude_at_physics_rate=True)
    calls = []
    inner = pd.inner

    def counting(*a):
        calls.append(a)
        return inner(*a)

    pd.inner = counting
    log = make_sim(s, [pd]).run()
    assert log.exit_status is ExitStatus.COMPLETED
    assert len(calls) == len(log.qpos) == 100


class NaNAt(Controller):
    """Commands hover, then a NaN thrust from t_bad on (a controller bug)."""

    def __init__(self, t_bad):
        self.t_bad = t_bad

    def reset(self, ctx):
        self.ctx = ctx

    def compute(self, t, state, ref):
        u = self.ctx.params.hover_thrust_n
        return Command(math.nan if t >= self.t_bad else u, 0.0, 0.0, 0.0)


def test_nonfinite_command_stops_with_controller_failed_and_keeps_the_log():
    s = short_scenario(1.0)
    log = make_sim(s, [NaNAt(0.5)]).run()
    assert log.exit_status is ExitStatus.CONTROLLER_FAILED
    assert "non-finite command" in log.message
    assert len(log.t) == 26 and log.t[-1] == pytest.approx(0.5)  # the failing tick is recorded
    assert len(log.qpos) == 250  # every physics step before it


def test_divergence_detected_from_the_physics_state():
    """A NaN injected into qvel (autoreset disabled) is caught at the next tick, log kept."""
    s = short_scenario(1.0)
    sim = make_sim(s)

    def inject(d, n):
        if n == 300:
            d.qvel[3] = math.nan

    sim.after_step = inject
    log = sim.run()
    assert log.exit_status is ExitStatus.DIVERGED
    assert log.t[-1] == pytest.approx(0.62)  # step 300 ends at 0.602 s: the tick at 0.62 s sees it
    assert len(log.qpos) >= 301 and np.isfinite(log.qpos[:300]).all()


def test_leaving_the_arena_is_divergence():
    s = short_scenario(1.0)
    sim = make_sim(s)

    def kick(d, n):
        if n == 10:
            d.qpos[0] = 50.0

    sim.after_step = kick
    log = sim.run()
    assert log.exit_status is ExitStatus.DIVERGED and "left the arena" in log.message


class Raises(Controller):
    def reset(self, ctx):
        pass

    def compute(self, t, state, ref):
        if t > 0.1:
            raise RuntimeError("boom")
        return Command(4.12, 0, 0, 0)


def test_controller_exception_is_recorded_not_raised():
    log = make_sim(short_scenario(0.5), [Raises()]).run()
    assert log.exit_status is ExitStatus.CONTROLLER_FAILED and "RuntimeError: boom" in log.message


class RaisesLines(Controller):
    def reset(self, ctx):
        pass

    def compute(self, t, state, ref):
        raise ValueError("first line\nsecond line")


def test_a_controller_exception_of_several_lines_is_recorded_in_one():
    """The stop message is printed as one line (``mjquad run``, a campaign's progress) and
    fills one table cell: the exception's first line."""
    log = make_sim(short_scenario(0.5), [RaisesLines()]).run()
    assert log.exit_status is ExitStatus.CONTROLLER_FAILED
    assert log.message == "t = 0.000 s: uav1: compute raised ValueError: first line"


def test_interrupt_keeps_whole_ticks():
    sim = make_sim(short_scenario(1.0))

    def stop(d, n):
        if n == 123:
            raise KeyboardInterrupt

    sim.after_step = stop
    log = sim.run()
    assert log.exit_status is ExitStatus.INTERRUPTED
    assert len(log.qpos) == 120 and len(log.t) == 12


def test_contacts_are_counted_as_events():
    """A vehicle commanded with zero thrust falls onto the floor: one contact event with it."""

    class Off(Controller):
        def reset(self, ctx):
            pass

        def compute(self, t, state, ref):
            return Command(0.0, 0.0, 0.0, 0.0)

    s = short_scenario(1.0)
    log = make_sim(s, [Off()]).run()
    assert [(v, g) for _, v, g in log.contacts][:1] == [(0, "floor")]
    # free fall from 1 m to the hull's half-height: t = sqrt(2 (1 - 0.04) / g) = 0.44 s
    assert log.contacts[0][0] == pytest.approx(math.sqrt(2 * 0.96 / 9.81), abs=0.01)


def test_same_run_twice_gives_bit_identical_logs():
    s = short_scenario(2.0)
    a = make_sim(s).run()
    b = make_sim(s).run()
    assert logs_equal(a, b)


def test_log_round_trips_through_npz(tmp_path):
    from mjquad.scenario.disturbances import Disturbances
    from mjquad.simulation.log import Log

    s = short_scenario(0.5, disturbances=Disturbances(wind_mps=(1.0, 0.0, 0.0), noise_pos_m=0.01))
    w = build_scenario_world(s)
    sim = Simulator(w, [control.make("pd")], make_references(s), starts=[v.start for v in s.vehicles], duration_s=s.duration_s,
                    control_dt_s=s.control_dt_s, progress=False, disturbances=s.disturbances)
    log = sim.run()
    log.save(tmp_path / "log.npz")
    assert logs_equal(log, Log.load(tmp_path / "log.npz"))
