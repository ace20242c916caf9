"""``mjquad view``: a run replayed in MuJoCo's interactive viewer."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from mjquad.errors import ConfigError
from mjquad.gl import VIEWER_GL
from mjquad.video.render import replay_state

__all__ = [
    "KEY_SPACE",
    "KEY_RIGHT",
    "KEY_LEFT",
    "KEY_HOME",
    "KEY_END",
    "KEY_PERIOD",
    "KEY_COMMA",
    "SCRUB_S",
    "VIEW_PERIOD_S",
    "VIEW_HELP",
    "Replay",
    "has_display",
    "VIEW_CLOSE_TIMEOUT_S",
    "view_run",
]

#: GLFW key codes the replay answers to (MuJoCo's viewer passes GLFW's codes to key callbacks).
KEY_SPACE, KEY_RIGHT, KEY_LEFT, KEY_HOME, KEY_END, KEY_PERIOD, KEY_COMMA = 32, 262, 263, 268, 269, 46, 44



#: Scrub step of the arrow keys [s]; the viewer loop's period [s] (about 60 Hz).
SCRUB_S = 1.0


VIEW_PERIOD_S = 1.0 / 60.0


VIEW_HELP = (
    "space: play/pause, left/right: -/+1 s, ',' '.': one physics step back/forward (paused), home/end: start/end"
)


class Replay:
    """Playback state of a saved run: which physics step is shown, playing or paused, scrubbing.

    ``index`` is a physics index as in :func:`frame_indices` (−1 = the initial state, n = the
    state after step n). :meth:`key` is the viewer's key callback, :meth:`advance` moves on by
    wall time when playing (at real time; it pauses at the end), :meth:`apply` sets ``qpos`` and
    what drawing needs (:func:`replay_state`).
    """

    def __init__(self, log):
        self.log = log
        self.last = len(log.qpos) - 1
        self.index = -1
        self.playing = True
        self._carry = 0.0

    @property
    def t(self) -> float:
        """Time shown [s]."""
        return (self.index + 1) * self.log.physics_dt_s

    def seek(self, index: int) -> None:
        self.index = int(min(max(index, -1), self.last))
        self._carry = 0.0

    def key(self, keycode: int) -> None:
        steps = int(round(SCRUB_S / self.log.physics_dt_s))
        if keycode == KEY_SPACE:
            if not self.playing and self.index >= self.last:
                self.seek(-1)  # play again from the start
            self.playing = not self.playing
        elif keycode == KEY_RIGHT:
            self.seek(self.index + steps)
        elif keycode == KEY_LEFT:
            self.seek(self.index - steps)
        elif keycode == KEY_HOME:
            self.seek(-1)
        elif keycode == KEY_END:
            self.seek(self.last)
        elif keycode == KEY_PERIOD and not self.playing:
            self.seek(self.index + 1)
        elif keycode == KEY_COMMA and not self.playing:
            self.seek(self.index - 1)

    def advance(self, wall_dt_s: float) -> None:
        if not self.playing:
            return
        self._carry += wall_dt_s / self.log.physics_dt_s
        n = int(self._carry)
        self._carry -= n
        self.index = min(self.index + n, self.last)
        if self.index >= self.last:
            self.playing = False

    def qpos(self) -> np.ndarray:
        init = self.log.qpos_initial
        if self.index < 0 or not len(self.log.qpos):
            return init if init is not None and len(init) else self.log.qpos[0]
        return self.log.qpos[self.index]

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        replay_state(model, data, self.qpos())
        data.time = self.t


def has_display() -> bool:
    """Whether a window can be opened (an X or Wayland display is set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


#: How long to wait for the viewer's own thread to close its window [s] (it takes a few frames;
#: a process that exits while GLFW tears the window down can crash).
VIEW_CLOSE_TIMEOUT_S = 10.0


def view_run(model: mujoco.MjModel, log, run_dir: Path, *, once: bool = False) -> Replay:
    """Replay a saved run in MuJoCo's interactive viewer (``mujoco.viewer.launch_passive``)
    until its window is closed; keys as :data:`VIEW_HELP`. ``once``: play it once from the
    start to the end at real time, then close the viewer. Returns the replay as it ended (the
    physics step last shown: ``index``). Raises ConfigError (one line) when there is no
    display, or when mujoco was imported with another backend than :data:`mjquad.gl.VIEWER_GL`.
    """
    if not has_display():
        raise ConfigError(
            "DISPLAY",
            "no display to open the viewer on (DISPLAY and WAYLAND_DISPLAY are unset); "
            f"run it on a desktop or under `xvfb-run`, or make a video with `mjquad render {run_dir}`",
        )
    if os.environ.get("MUJOCO_GL") != VIEWER_GL:
        raise ConfigError("MUJOCO_GL", f"the viewer needs MUJOCO_GL={VIEWER_GL}, but mujoco was imported in this process with "
                                       f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}; run `mjquad view` in a process of its own")
    import threading

    import mujoco.viewer

    data = mujoco.MjData(model)
    rp = Replay(log)
    rp.apply(model, data)
    print(f"mjquad view: {run_dir} ({len(log.qpos) * log.physics_dt_s:.1f} s); {VIEW_HELP}", file=sys.stderr)
    before = set(threading.enumerate())
    with mujoco.viewer.launch_passive(model, data, key_callback=rp.key) as v:
        last = time.perf_counter()
        while v.is_running():
            now = time.perf_counter()
            rp.advance(now - last)
            last = now
            with v.lock():
                rp.apply(model, data)
            v.sync()
            if once and rp.index >= rp.last:
                break
            time.sleep(VIEW_PERIOD_S)
    # leaving the block closes the window in the viewer's own thread: wait for it to finish
    for t in set(threading.enumerate()) - before:
        t.join(timeout=VIEW_CLOSE_TIMEOUT_S)
    return rp
