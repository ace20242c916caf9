"""Test-only controllers for tests/test_compare.py, loaded by file path with ``--plugin`` /
:func:`mjquad.control.plugins.load_plugins` in the campaign's process and in every spawned worker.

Not collected by pytest (no ``test_`` prefix). Never import it directly in a test: load it only
through ``load_plugins`` so that each process registers its controllers once.
"""

import os
import time

from mjquad import control
from mjquad.control.base import Command, Controller
from mjquad.control.pd import SaturatedPD


@control.register("hover-thrust")
class HoverThrust(Controller):
    """Uncontrolled: the nominal hover thrust, no torque (drifts with the wind)."""

    def reset(self, ctx):
        self.u = ctx.params.hover_thrust_n

    def compute(self, t, state, ref):
        return Command(self.u, 0.0, 0.0, 0.0)


@control.register("fly-away")
class FlyAway(Controller):
    """Diverges on purpose: three times the hover thrust, straight up, out of the arena."""

    def reset(self, ctx):
        self.u = 3.0 * ctx.params.hover_thrust_n

    def compute(self, t, state, ref):
        return Command(self.u, 0.0, 0.0, 0.0)


@control.register("nan-thrust")
class NanThrust(Controller):
    """Fails on purpose: a NaN thrust command."""

    def reset(self, ctx):
        pass

    def compute(self, t, state, ref):
        return Command(float("nan"), 0.0, 0.0, 0.0)


@control.register("crash")
class Crash(Controller):
    """Kills its worker process on purpose (as a segfault in a native solver would)."""

    def reset(self, ctx):
        pass

    def compute(self, t, state, ref):
        os._exit(13)


@control.register("slow-pd")
class SlowPD(SaturatedPD):
    """The PD, 10 ms slower per control tick (for interrupt tests)."""

    def compute(self, t, state, ref):
        time.sleep(0.01)
        return super().compute(t, state, ref)


#: Every OVERRUN_EVERY-th control tick of ``overrun-pd`` sleeps OVERRUN_FACTOR control periods.
OVERRUN_EVERY, OVERRUN_FACTOR = 10, 1.5


@control.register("overrun-pd")
class OverrunPD(SaturatedPD):
    """The PD, but every OVERRUN_EVERY-th tick (from the fifth) takes OVERRUN_FACTOR control
    periods of wall time: ``time.sleep`` sleeps at least as long as asked, so each of those ticks
    overruns the control period; the commands, hence the flight, are the PD's.
    """

    def reset(self, ctx):
        super().reset(ctx)
        self.overrun_sleep_s = OVERRUN_FACTOR * ctx.control_dt_s
        self.overrun_tick = 0

    def compute(self, t, state, ref):
        if self.overrun_tick % OVERRUN_EVERY == OVERRUN_EVERY // 2:
            time.sleep(self.overrun_sleep_s)
        self.overrun_tick += 1
        return super().compute(t, state, ref)
