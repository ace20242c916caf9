"""What runs in a worker process: one job flown into its run directory (:func:`execute`), and
the start of a local worker (:func:`worker_init`: interrupts left to the campaign, the
campaign's process watched, the plugins imported).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import tempfile
import threading
import time
import traceback
import warnings
from pathlib import Path

from mjquad.campaign.rundir import clear_partial, is_io_error, write_failure_record
from mjquad.campaign.spec import Job
from mjquad.control.plugins import load_plugins
from mjquad.errors import ConfigError, ExitStatus, MjquadWarning, describe, print_warnings_as_lines

__all__ = [
    "PARENT_POLL_S",
    "EXIT_UNGUARDED_MAIN",
    "EXIT_PARENT_GONE",
    "STARTING",
    "LOADING_PLUGINS",
    "READY",
    "JobResult",
    "PluginFailed",
    "execute",
    "worker_init",
    "check_not_bootstrapping",
    "sigint_blocked",
]

#: A worker checks this often [s] that the campaign's process is still alive (besides waiting on it).
PARENT_POLL_S = 1.0
#: Exit status of a spawned worker that was asked to start a campaign while it imported the
#: main script (the call is not guarded by ``if __name__ == "__main__":``).
EXIT_UNGUARDED_MAIN = 86
#: Exit status of a worker whose campaign process died.
EXIT_PARENT_GONE = 87
#: Stages of a local worker's start, in the pool's shared counter (see the local executor).
STARTING, LOADING_PLUGINS, READY = 0, 1, 2
#: The failure of this worker's plugins (:func:`worker_init`), reported by every job.
_PLUGIN_ERROR: ConfigError | None = None


@dataclasses.dataclass
class JobResult:
    """What a worker sends back: the run's exit status and, when shipped, its files."""

    exit_status: ExitStatus
    message: str
    wall_s: float
    files: dict[str, bytes] | None = None


class PluginFailed(Exception):
    """A ``--plugin`` failed to import in a worker (raised by :func:`execute`): the campaign
    stops with the plugin's own message instead of recording a run.
    """

    def __init__(self, field: str, message: str):
        super().__init__(field, message)
        self.field, self.message = field, message

    def __str__(self) -> str:
        return f"{self.field}: {self.message}" if self.field else self.message


def _run_into(job: Job, out: Path) -> JobResult:
    from mjquad.flight import runner  # local: a worker imports the flight stack when its first job runs, after its plugins

    t0 = time.perf_counter()
    try:
        # the run's own figures as the campaign asks (the thesis' by default; the campaign draws
        # its own overlays of every run from the logs)
        # the campaign owns its run directories: a run it flies again (a resume) replaces what was there.
        # mjquad's warnings about a run (a controller's limits below its reference, a user vehicle's
        # model) are in its metrics.json notes: not one stderr line per run of the campaign
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MjquadWarning)
            res = runner.run(job.scenario, controller=job.controller.spec, out_dir=out, seed=job.seed, video=False,
                             progress=False, figures=job.figures, overwrite=True)
        return JobResult(res.status, res.metrics.get("message", ""), time.perf_counter() - t0)
    except KeyboardInterrupt:
        raise
    except Exception as e:
        status = ExitStatus.IO_ERROR if is_io_error(e) else ExitStatus.CONFIG_ERROR if isinstance(e, ConfigError) else ExitStatus.ERROR
        msg = describe(e)
        try:
            write_failure_record(out, job, status, message=msg, traceback_text=traceback.format_exc())
        except OSError:  # no room even for the record: the run must not look finished
            with contextlib.suppress(OSError):
                (out / "metrics.json").unlink()
            status = ExitStatus.IO_ERROR
        return JobResult(status, msg, time.perf_counter() - t0)


def execute(job: Job) -> JobResult:
    """Fly one job and write (or, with ``job.ship``, return) its run directory. Runs in a worker.

    Raises :class:`PluginFailed` when the job's plugins cannot be imported here.
    """
    try:
        if _PLUGIN_ERROR is not None:
            raise _PLUGIN_ERROR
        load_plugins(job.plugins)
    except ConfigError as e:
        text = str(e)
        prefix = f"{e.field}: " if e.field else ""
        raise PluginFailed(e.field, text[len(prefix):] if prefix and text.startswith(prefix) else text) from None
    if not job.ship:
        out = Path(job.run_dir)
        clear_partial(out)
        return _run_into(job, out)
    with tempfile.TemporaryDirectory(prefix="mjquad-run-") as td:
        out = Path(td) / "run"
        res = _run_into(job, out)
        # every file, sub-folders included (a user's vehicle file and what it uses, under vehicles/)
        res.files = {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()} if out.is_dir() else {}
        return res


def _watch_parent() -> None:
    """Exit this worker (``os._exit``) as soon as the campaign's process is gone: a daemon
    thread waits on the parent's sentinel (readable when it dies) and checks the parent pid.
    """
    import multiprocessing
    from multiprocessing.connection import wait

    parent = multiprocessing.parent_process()
    sentinel = getattr(parent, "sentinel", None)
    ppid = os.getppid()

    def watch() -> None:
        s = sentinel
        while os.getppid() == ppid:
            if s is None:
                time.sleep(PARENT_POLL_S)
                continue
            try:
                if wait([s], timeout=PARENT_POLL_S):
                    break
            except (OSError, ValueError):
                s = None
        os._exit(EXIT_PARENT_GONE)

    threading.Thread(target=watch, name="mjquad-parent-watch", daemon=True).start()


def worker_init(started=None, plugins: tuple[str, ...] = ()) -> None:
    """Start a local worker: it leaves interrupts to the campaign (which stops it); it started
    with SIGINT blocked (:class:`sigint_blocked`), so a Ctrl-C while it imports is dropped here
    too. It watches the campaign's process, then imports the plugins; their failure is kept
    and reported by every job (:func:`execute`). ``started`` (shared with the campaign) tells
    how far the start went. Never raises.
    """
    global _PLUGIN_ERROR
    print_warnings_as_lines()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    _watch_parent()
    if started is not None:
        started.value = LOADING_PLUGINS
    try:
        load_plugins(plugins)
    except ConfigError as e:
        _PLUGIN_ERROR = e
    except BaseException as e:  # load_plugins turns everything into ConfigError; be sure anyway
        _PLUGIN_ERROR = ConfigError("--plugin", describe(e))
    if started is not None:
        started.value = READY


def check_not_bootstrapping() -> None:
    """A spawned worker that is importing the main script must not start a campaign (the call
    is not guarded by ``if __name__ == "__main__":``): end it quietly with a status the
    campaign recognises (:data:`EXIT_UNGUARDED_MAIN`).
    """
    import multiprocessing

    if getattr(multiprocessing.current_process(), "_inheriting", False):
        os._exit(EXIT_UNGUARDED_MAIN)


class sigint_blocked:
    """Block SIGINT in this thread while worker processes are started (they inherit the mask);
    a Ctrl-C meanwhile is delivered when the block ends.
    """

    def __enter__(self):
        self._old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if hasattr(signal, "pthread_sigmask") else None

    def __exit__(self, *exc):
        if self._old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, self._old)
