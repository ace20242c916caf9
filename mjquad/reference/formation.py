"""Leader–follower formation (thesis §7): virtual points and the follower reference.

Each follower tracks a virtual point computed, at every control tick, from the **measured**
position (x₁, y₁) and yaw α₁ of its target vehicle (the leader in the triangle) and the
spacing l_d. The triangle is equilateral with side l_d, the target at its apex:

    slot +1 (thesis' UAV#2):   x′ = x₁ − (√3/2)·l_d·cos α₁ − ½·l_d·sin α₁,
                               y′ = y₁ − (√3/2)·l_d·sin α₁ + ½·l_d·cos α₁
    slot −1 (thesis' UAV#3):   x′ = x₁ − (√3/2)·l_d·cos α₁ + ½·l_d·sin α₁,
                               y′ = y₁ − (√3/2)·l_d·sin α₁ − ½·l_d·cos α₁

i.e. the point (−(√3/2)·l_d, ±½·l_d) of the target's yaw-aligned frame. The follower keeps the
target's altitude. Tracking a moving point from its position alone lags, so the reference
also provides the virtual point's velocity, from the target's measured velocity and yaw rate
(v′ = v₁ + α̇₁ ẑ × offset), as a feed-forward. For an MPC's preview the virtual point is
predicted over the horizon: from the target's own plan when its controller has one
(:meth:`~mjquad.control.base.Controller.planned_positions`, e.g. the leader's MPC prediction,
with the offset at the target's current yaw), else extrapolated along that velocity.
"""

from __future__ import annotations

import numpy as np

from mjquad.reference.base import Reference
from mjquad.scenario.formation import virtual_point

__all__ = [
    "VirtualPointReference",
]


class VirtualPointReference(Reference):
    """The reference of one follower: its virtual point, updated from the target's measured state.

    Args:
        target: name of the vehicle whose state places the point.
        spacing_m: l_d [m].
        slot: +1 (left, the thesis' UAV#2) or −1 (right, its UAV#3).
        initial: (x, y, z) [m] used before the first update (the follower's start).
    """

    follows_states = True  # placed from the target's measured state at every tick

    def __init__(self, target: str, spacing_m: float, slot: int, initial, plan=None):
        self.target = target
        self.plan = plan  # callable returning the target's planned_positions(), or None
        self.spacing_m = float(spacing_m)
        self.slot = int(slot)
        self._t = 0.0
        self._pos = np.asarray(initial, dtype=float).copy()
        self._vel = np.zeros(3)
        self._offset = np.zeros(3)

    def update(self, t: float, states) -> None:
        s = states[self.target]
        x, y, z = s.pos.tolist()
        vx, vy, vz = s.vel.tolist()
        yaw, yaw_rate = float(s.euler[2]), float(s.euler_rates[2])
        px, py = virtual_point(x, y, yaw, self.spacing_m, self.slot)
        ox, oy = px - x, py - y  # offset from the target, world frame
        self._t = t
        self._offset = np.array([ox, oy, 0.0])
        self._pos = np.array([px, py, z])
        self._vel = np.array([vx - yaw_rate * oy, vy + yaw_rate * ox, vz])

    def position(self, t: float) -> np.ndarray:
        return self._pos + self._vel * (t - self._t)

    def velocity(self, t: float) -> np.ndarray:
        return self._vel.copy()

    def preview(self, t: float, dt: float, n: int) -> np.ndarray:
        plan = self.plan() if self.plan is not None else None
        if plan is None:
            steps = (t - self._t) + dt * np.arange(1, n + 1)
            return self._pos + steps[:, None] * self._vel
        t0, pdt, pts = plan
        if t == t0 and dt == pdt and n <= len(pts):  # planned this tick at this period
            return pts[:n] + self._offset
        # the target's planned position at each preview time (held after the plan's end)
        j = np.clip(np.rint((t + dt * np.arange(1, n + 1) - t0) / pdt).astype(np.intp) - 1, 0, len(pts) - 1)
        return pts[j] + self._offset
