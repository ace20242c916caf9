"""Threads: one BLAS thread while a controller computes (the controllers' matrices are tiny, so
BLAS worker threads only add latency and, woken by one tick, keep spinning into the next), without
touching the user's own setting outside the tick; and the cores this process may use.
"""

from __future__ import annotations

import contextlib
import os

import threadpoolctl

__all__ = [
    "available_cores",
    "single_threaded_blas",
]


def available_cores() -> int:
    """The cores this process may run on (its affinity on Linux, else the machine's), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover (not Linux)
        return max(1, os.cpu_count() or 1)

_BLAS_LIBRARIES: list | None = None  # threadpoolctl's controllers of the BLAS libraries, found once


class _OneBlasThread(contextlib.AbstractContextManager):
    """Every BLAS library of the process on one thread; the previous counts restored on exit."""

    __slots__ = ("_libs", "_saved")

    def __enter__(self) -> "_OneBlasThread":
        global _BLAS_LIBRARIES
        if _BLAS_LIBRARIES is None:
            _BLAS_LIBRARIES = [lc for lc in threadpoolctl.ThreadpoolController().lib_controllers if lc.user_api == "blas"]
        self._libs = _BLAS_LIBRARIES
        self._saved = saved = [lc.get_num_threads() for lc in self._libs]
        for lc, n in zip(self._libs, saved):
            if n is not None and n != 1:
                lc.set_num_threads(1)
        return self

    def __exit__(self, *exc) -> None:
        for lc, n in zip(self._libs, self._saved):
            if n is not None and n != 1:
                lc.set_num_threads(n)


def single_threaded_blas(active: bool = True) -> contextlib.AbstractContextManager:
    """A context in which the BLAS libraries loaded in this process run one thread each
    (``active`` False: a context that changes nothing, for a controller without BLAS calls,
    :attr:`mjquad.control.base.Controller.uses_blas`).

    The controllers' matrices are small (tens to a few hundred rows): a BLAS call split over
    threads gains nothing and its hand-over adds latency and, on a loaded machine, a tail of
    milliseconds; workers woken by a larger call keep spinning for a while after it and take
    the cores the next ticks need. The simulator builds the controllers (``reset``), flies a
    flight (``fly``) and computes a tick of ``step`` inside this context; the previous thread
    counts are restored on exit, so the user's own setting (``OPENBLAS_NUM_THREADS``,
    threadpoolctl) is left as it was. The libraries are looked up once, at the first call
    (threadpoolctl), after which entering and leaving costs a few µs (the libraries' own
    get/set calls), not threadpoolctl's ≈ 45 µs scan.
    """
    return _OneBlasThread() if active else contextlib.nullcontext()
