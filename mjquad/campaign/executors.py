"""Executors: where a campaign's runs are flown. Both yield ``(item, result)`` pairs as the
runs finish (``imap``; the result is the exception a run raised, when it raised) and free
their workers with ``close(cancel)`` (``cancel=True``: stop at once).

- :class:`LocalExecutor` (``--executor local``, the default): a
  :class:`concurrent.futures.ProcessPoolExecutor` with the ``spawn`` start method (a worker
  forked after its parent created an OpenGL context hangs), one worker per core by default;
  SIGINT is ignored in the workers, so an interrupt is handled by the campaign alone. Each
  worker watches the campaign's process and exits within a second of its death (a ``kill -9``
  of the campaign leaves no worker behind; the resource tracker then exits too). A worker that
  dies breaks the pool: the runs that were in flight are then run again one at a time, each in
  a fresh single-worker pool, so that only the run that kills its worker is recorded as
  ``crashed``.
- :class:`RayExecutor` (``--executor ray [--address ADDR]``, extra ``mjquad[cluster]``): one Ray
  task per run. Without an address it starts its own local Ray instance (never joining one that
  runs already) and shuts it down at the end; a Ray already initialised in this process is used
  as it is. ``--workers N`` keeps at most N runs in flight (and gives a local instance N CPUs).
  The task runs in a temporary directory on its node and returns the run directory's files,
  which the campaign writes (``metrics.json`` last), so no shared file system is needed; mjquad
  (and any ``--plugin``) must be installed on every node.
"""

from __future__ import annotations

import importlib.util
import re
import signal
from collections import deque
from typing import Any, Callable, Iterable, Iterator, Sequence

from mjquad.campaign import worker
from mjquad.control.threads import available_cores
from mjquad.errors import ConfigError, MjquadError, one_line

__all__ = [
    "INFLIGHT_PER_WORKER",
    "RAY_PROBE_TIMEOUT_S",
    "EXECUTORS",
    "WorkerCrashed",
    "WorkersCouldNotStart",
    "how_it_died",
    "default_workers",
    "LocalExecutor",
    "RayExecutor",
    "probe_address",
    "check_executor",
    "make_executor",
]

#: Jobs kept in flight per local worker (a bounded queue: an interrupt or a crash has little to undo).
INFLIGHT_PER_WORKER = 2
#: Seconds to wait for a Ray head's port to answer before giving up (Ray itself retries for minutes).
RAY_PROBE_TIMEOUT_S = 5.0
#: The executors by their ``--executor`` name.
EXECUTORS = ("local", "ray")
_RAY_MISSING = "ray is not installed; install the extra: pip install 'mjquad[cluster]'"
_UNGUARDED_MESSAGE = (
    "the campaign's worker processes could not start: each one imports the main script again "
    "(start method spawn), and the script started a campaign while being imported; put the call "
    'under if __name__ == "__main__":'
)


class WorkerCrashed(RuntimeError):
    """The worker process running a job died."""


class WorkersCouldNotStart(MjquadError):
    """The worker processes died before any of them could run a job; ``unguarded``: because
    the main script starts a campaign when it is imported (no ``if __name__ == "__main__":``).
    """

    def __init__(self, message: str, unguarded: bool = False):
        super().__init__(message)
        self.unguarded = unguarded


def how_it_died(codes: Sequence[int | None]) -> str:
    """A worker's exit, in words: ``killed by SIGSEGV``, ``exit status 13``."""
    out = []
    for c in codes:
        if c is None:
            continue
        if c < 0:
            try:
                name = signal.Signals(-c).name
            except ValueError:
                name = f"signal {-c}"
            out.append(f"killed by {name}" + (" (out of memory?)" if -c == signal.SIGKILL else ""))
        else:
            out.append(f"exit status {c}")
    return ", ".join(dict.fromkeys(out)) or "exit status unknown"


def default_workers() -> int:
    """One worker per core available to this process."""
    return available_cores()


class LocalExecutor:
    """Process pool on this machine (``spawn``), see the module docstring.

    Args:
        workers: worker processes (default: one per core available to this process).
        context: multiprocessing start method, ``spawn`` or ``forkserver`` (never ``fork``).
        plugins: imported by each worker when it starts (:func:`~mjquad.campaign.worker.worker_init`).

    Each pool shares a counter with its workers that says how far their start went, so that
    workers dying before any could run a job raise :class:`WorkersCouldNotStart` (or a
    ``--plugin`` ConfigError when they died importing the plugins) instead of crash records.
    """

    name = "local"
    ship = False

    def __init__(self, workers: int | None = None, context: str = "spawn", plugins: Sequence[str] = ()):
        import multiprocessing

        if context not in ("spawn", "forkserver"):
            raise ValueError(f"expected start method 'spawn' or 'forkserver', got {context!r}")
        self.workers = int(workers or default_workers())
        self.plugins = tuple(plugins)
        self._ctx = multiprocessing.get_context(context)
        self._pool = None
        self._started = None
        self._procs: dict[int, Any] = {}

    def describe(self) -> str:
        return f"{self.workers} worker(s), local executor"

    def _new_pool(self, n: int):
        from concurrent.futures import ProcessPoolExecutor

        worker.check_not_bootstrapping()
        self._started = self._ctx.RawValue("i", worker.STARTING)
        self._procs = {}
        return ProcessPoolExecutor(max_workers=n, mp_context=self._ctx, initializer=worker.worker_init,
                                   initargs=(self._started, self.plugins))

    def _submit(self, fn: Callable[[Any], Any], item: Any):
        with worker.sigint_blocked():  # submit starts the worker processes
            fut = self._pool.submit(fn, item)
        self._procs.update(getattr(self._pool, "_processes", None) or {})
        return fut

    def _exit_codes(self) -> list[int | None]:
        return [p.exitcode for p in self._procs.values()]

    def _raise_if_never_started(self) -> None:
        """After the pool broke (and was shut down): raise if no worker got to run a job."""
        stage = self._started.value if self._started is not None else worker.READY
        if stage >= worker.READY:
            return
        codes = self._exit_codes()
        if worker.EXIT_UNGUARDED_MAIN in codes:
            raise WorkersCouldNotStart(_UNGUARDED_MESSAGE, unguarded=True)
        how = how_it_died([c for c in codes if c])
        if stage == worker.LOADING_PLUGINS and self.plugins:
            raise ConfigError("--plugin", f"the worker processes died while importing {', '.join(map(repr, self.plugins))} "
                                          f"({how}); no run was started")
        raise WorkersCouldNotStart(f"the campaign's worker processes could not start ({how}); no run was started")

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        """Yield (item, fn(item) or the exception it raised) as they finish."""
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        pending = deque(items)
        if not pending:
            return
        n = max(1, min(self.workers, len(pending)))
        self._pool = self._new_pool(n)
        inflight: dict = {}
        while pending or inflight:
            while pending and len(inflight) < INFLIGHT_PER_WORKER * n:
                it = pending.popleft()
                inflight[self._submit(fn, it)] = it
            done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
            suspects = []
            for f in done:
                it = inflight.pop(f)
                try:
                    yield it, f.result()
                except BrokenProcessPool:
                    suspects.append(it)
                except Exception as e:
                    yield it, e
            if suspects:  # a worker died: rerun what was in flight one by one to find which
                suspects += list(inflight.values())
                inflight.clear()
                self._pool.shutdown(wait=True)
                self._raise_if_never_started()
                for it in suspects:
                    self._pool = self._new_pool(1)
                    try:
                        r = self._submit(fn, it).result()
                    except BrokenProcessPool:
                        self._pool.shutdown(wait=True)
                        self._raise_if_never_started()
                        r = WorkerCrashed(f"the worker process died while running this run ({how_it_died(self._exit_codes())})")
                    except Exception as e:
                        r = e
                    self._pool.shutdown(wait=True)
                    yield it, r
                self._pool = self._new_pool(n)
        self._pool.shutdown(wait=True)
        self._pool = None

    def close(self, cancel: bool = False) -> None:
        """Free the pool; ``cancel``: drop pending work and stop the workers at once."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if not cancel:
            pool.shutdown(wait=True)
            return
        if hasattr(pool, "terminate_workers"):  # Python >= 3.14
            pool.terminate_workers()
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())  # Python < 3.14
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(5)
            if p.is_alive():
                p.kill()
                p.join(5)


class RayExecutor:
    """One Ray task per job (see the module docstring).

    Args:
        address: a Ray cluster address (``auto``, ``ray://host:10001``, ``host:6379``); None
            starts a local instance of this process's own (Ray's ``address="local"``). When
            Ray is already initialised in this process it is used as it is (and not shut down).
        workers: at most this many runs in flight (default: as many as the cluster has CPUs);
            also the CPUs of a local instance (default: Ray's own, all cores).
    """

    name = "ray"
    ship = True

    def __init__(self, address: str | None = None, workers: int | None = None):
        try:
            import ray
        except ImportError:
            raise ConfigError("--executor", _RAY_MISSING) from None
        self._ray = ray
        self._own = not ray.is_initialized()
        if self._own:
            kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address is None and workers:
                kw["num_cpus"] = int(workers)
            if address is not None:
                probe_address(address)
            try:
                ray.init(address=address if address is not None else "local", **kw)
            except Exception as e:
                where = f"connect to the Ray cluster at {address!r}" if address else "start a local Ray instance"
                raise ConfigError("--address" if address else "--executor", f"cannot {where}: {one_line(str(e)) or type(e).__name__}") from None
        self.cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = min(int(workers), self.cpus) if workers else self.cpus
        self._limit = int(workers) if workers else None
        self._refs: dict = {}

    def describe(self) -> str:
        if self._limit:
            return f"at most {self._limit} run(s) at once on {self.cpus} Ray CPU(s), ray executor"
        return f"{self.cpus} Ray CPU(s), ray executor"

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        ray = self._ray
        remote = ray.remote(num_cpus=1, max_retries=1)(fn)
        pending = deque(items)
        self._refs = {}
        while pending or self._refs:
            while pending and (self._limit is None or len(self._refs) < self._limit):
                it = pending.popleft()
                self._refs[remote.remote(it)] = it
            done, _ = ray.wait(list(self._refs), num_returns=1)
            for r in done:
                it = self._refs.pop(r)
                try:
                    yield it, ray.get(r)
                except ray.exceptions.WorkerCrashedError as e:
                    yield it, WorkerCrashed(f"the Ray worker died while running this run ({one_line(str(e))})")
                except ray.exceptions.RayTaskError as e:
                    cause = e.cause if isinstance(getattr(e, "cause", None), BaseException) else RuntimeError(one_line(str(e)))
                    yield it, cause
                except Exception as e:
                    yield it, e

    def close(self, cancel: bool = False) -> None:
        ray = self._ray
        if cancel:
            for r in list(self._refs):
                try:
                    ray.cancel(r, force=True)
                except Exception:
                    pass
        self._refs = {}
        if self._own and ray.is_initialized():
            ray.shutdown()


def probe_address(address: str) -> None:
    """A ``host:port`` or ``ray://host:port`` address must accept a TCP connection; ``auto``
    and other forms are left to Ray.
    """
    import socket

    m = re.fullmatch(r"(?:ray://)?\[?([^\]/]+?)\]?:(\d+)", address.strip())
    if not m:
        return
    try:
        socket.create_connection((m.group(1), int(m.group(2))), timeout=RAY_PROBE_TIMEOUT_S).close()
    except OSError as e:
        raise ConfigError("--address", f"no Ray cluster answers at {address!r}: {e.strerror or e}") from None


def check_executor(kind: str, address: str | None) -> None:
    """Bad executor options, before anything is written."""
    if kind not in EXECUTORS:
        raise ConfigError("--executor", f"expected 'local' or 'ray', got {kind!r}")
    if kind == "local" and address is not None:
        raise ConfigError("--address", "only with --executor ray")
    if kind == "ray" and importlib.util.find_spec("ray") is None:
        raise ConfigError("--executor", _RAY_MISSING)


def make_executor(kind: str = "local", workers: int | None = None, address: str | None = None, *, plugins: Sequence[str] = ()):
    """The executor named ``kind`` (after :func:`check_executor`)."""
    check_executor(kind, address)
    if kind == "local":
        return LocalExecutor(workers, plugins=plugins)
    return RayExecutor(address, workers)
