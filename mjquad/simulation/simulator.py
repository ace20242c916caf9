"""A whole flight with its controllers and an optional progress bar: what ``mjquad run`` flies."""

from __future__ import annotations

import sys
from typing import Any

from mjquad.simulation.log import Log
from mjquad.simulation.simulation import Simulation
from mjquad.simulation.status import Status

__all__ = [
    "PROGRESS_EVERY_TICKS",
    "Simulator",
]


#: The progress bar (on a terminal) advances every this many control ticks.
PROGRESS_EVERY_TICKS = 50


class Simulator(Simulation):
    """A whole flight in one call (``mjquad run``): :meth:`Simulation.reset`, then
    :meth:`Simulation.fly`, the ticks of :meth:`Simulation.step` with the scenario's
    controllers until the flight is over.

    Args: those of :class:`Simulation`, and ``progress``: show a progress bar (default: when
    stderr is a terminal).
    """

    def __init__(self, *args: Any, progress: bool | None = None, **kw: Any):
        super().__init__(*args, **kw)
        self.progress = sys.stderr.isatty() if progress is None else progress

    def run(self) -> Log:
        """Fly the scenario; returns the log (complete, or up to the stop). An interrupt
        (Ctrl-C) ends the flight with status ``interrupted`` and keeps the whole ticks.
        """
        self.reset()
        bar = self._progress_bar(self.n_ticks)
        tick = None if bar is None else (lambda k: bar.update(PROGRESS_EVERY_TICKS) if k % PROGRESS_EVERY_TICKS == 0 else None)
        try:
            self.fly(tick)
        except KeyboardInterrupt:
            if self._status is not Status.INTERRUPTED:  # between two steps
                self._interrupted()
        finally:
            if bar is not None:
                bar.close()
        return self.log()

    def _progress_bar(self, total: int):
        if not self.progress:
            return None
        try:
            from tqdm import tqdm
        except ImportError:  # pragma: no cover
            return None
        return tqdm(total=total, unit="tick", desc="simulating", leave=False, file=sys.stderr)
