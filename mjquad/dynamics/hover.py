"""Hover: every vehicle of a composed scene at rest, level, at its start, its rotors at hover thrust."""

from __future__ import annotations

from typing import Sequence

import mujoco

from mjquad.dynamics.mixer import make_mixer
from mjquad.model.world import World

__all__ = [
    "hover_state",
]


def hover_state(world: World, data: mujoco.MjData, starts: Sequence[Sequence[float]]) -> None:
    """Put every vehicle at rest, level, at its start; thrusts at hover (m g / 4 each)."""
    mujoco.mj_resetData(world.model, data)
    data.qpos[:] = world.initial_qpos(starts)
    data.qvel[:] = 0.0
    for h, p in zip(world.handles, world.vehicles):
        hover = make_mixer(p).mix(p.hover_thrust_n, 0.0, 0.0, 0.0)[:-1]
        for a, f in zip(h.ctrl_adr, hover):
            data.ctrl[a] = f
            if world.model.actuator_actadr[a] >= 0:  # rotor lag: the filter state starts at hover too
                data.act[world.model.actuator_actadr[a]] = f
    mujoco.mj_forward(world.model, data)
