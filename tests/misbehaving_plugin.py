"""Test-only controllers that misbehave in every way a user's plugin can (tests/test_misbehaving.py),
loaded with ``--plugin`` (never imported directly: each process registers them once).

Each flies like ``pd`` until ``FAIL_AT_S`` and then does its one bad thing.
"""

import sys

import numpy as np

from mjquad import control
from mjquad.control.base import Command
from mjquad.control.pd import SaturatedPD

#: When the misbehaviour starts [s]: after some flight, so there is something to keep.
FAIL_AT_S = 1.0


class _PD(SaturatedPD):
    def compute(self, t, state, ref):
        cmd = super().compute(t, state, ref)
        return self.bad(t, cmd) if t >= FAIL_AT_S else cmd

    def bad(self, t, cmd):
        return cmd


@control.register("bad-stats-raises")
class StatsRaises(_PD):
    def stats(self):
        raise RuntimeError("stats exploded")


@control.register("bad-stats-json")
class StatsNotJson(_PD):
    def stats(self):
        return {"gains": np.arange(3), "when": object()}


@control.register("bad-returns-str")
class ReturnsStr(_PD):
    def bad(self, t, cmd):
        return "full throttle"


@control.register("bad-sys-exit")
class SysExit(_PD):
    def bad(self, t, cmd):
        sys.exit(9)


@control.register("bad-reset")
class ResetRaises(_PD):
    def reset(self, ctx):
        raise ValueError("no gains for this vehicle")


@control.register("bad-nan-at-start")
class NanAtStart(_PD):
    def compute(self, t, state, ref):
        return Command(float("nan"), 0.0, 0.0, 0.0)


@control.register("bad-none-at-start")
class NoneAtStart(_PD):
    def compute(self, t, state, ref):
        return None


@control.register("bad-keyboard-interrupt")
class RaisesKeyboardInterrupt(_PD):
    def bad(self, t, cmd):
        raise KeyboardInterrupt


@control.register("bad-inner-raises")
class InnerRaises(_PD):
    """Its attitude loop at the physics rate fails after FAIL_AT_S."""

    def __init__(self, *a, **kw):
        super().__init__(*a, attitude_at_physics_rate=True, **kw)
        self.t = 0.0

    def compute(self, t, state, ref):
        self.t = t
        return super().compute(t, state, ref)

    def inner(self, *eta):
        if self.t >= FAIL_AT_S:
            raise ZeroDivisionError("no attitude today")
        return super().inner(*eta)
