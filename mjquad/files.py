"""File helpers shared by runs and campaigns: atomic writes, unique directories, probes.

Every file mjquad writes goes to a temporary name in the same directory
(``.<stem>.tmp.<pid><suffix>``, the suffix kept for writers that choose the format by it),
is flushed and fsync'ed, and is then renamed into place, so a reader (or a resume) sees either
the old file or the whole new one, never half of it. A failed write removes its temporary file
and raises :class:`OSError` whose ``filename`` is the file that was being written, so the
message can name it (``mjquad: error: runs/x/log.npz: No space left on device``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import stat
import threading
import time
from pathlib import Path
from typing import Callable, Iterator

from mjquad.errors import ConfigError

__all__ = [
    "TMP_MARK",
    "tmp_name",
    "atomic_path",
    "fsync_replace",
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_write_with",
    "remove_leftovers",
    "remove_dead_leftovers",
    "describe_os_error",
    "describe_size",
    "input_file_size",
    "read_input_bytes",
    "read_metrics",
    "prepare_out_dir",
    "RUN_MARKERS",
    "LOCK_FILE",
    "DirectoryLock",
    "claim_run_dir",
    "unique_dir",
    "deferred_interrupts",
]

#: Marker in the names of temporary files (``.<stem>.tmp.<pid><suffix>``); see :func:`remove_leftovers`.
TMP_MARK = ".tmp."


def tmp_name(path: Path) -> Path:
    """The temporary sibling that :func:`atomic_write` writes before renaming."""
    path = Path(path)
    return path.with_name(f".{path.stem}{TMP_MARK}{os.getpid()}{path.suffix}")


def _named(e: OSError, path: Path) -> OSError:
    """``e`` with ``filename`` set to ``path`` (the file being written), same errno."""
    if e.filename == str(path):
        return e
    err = type(e)(e.errno, e.strerror or str(e), str(path)) if e.errno else OSError(str(e))
    if not e.errno:
        err.filename = str(path)
    return err


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path to write; on success it is fsync'ed and renamed to ``path``.

    On any exception (a full disk, an interrupt) the temporary file is removed and ``path``
    is left as it was. OSErrors are re-raised naming ``path``.
    """
    path = Path(path)
    tmp = tmp_name(path)
    try:
        yield tmp
        fsync_replace(tmp, path)
    except OSError as e:
        _unlink(tmp)
        raise _named(e, path) from None
    except BaseException:
        _unlink(tmp)
        raise


def fsync_replace(src: Path, dst: Path) -> None:
    """Flush ``src`` to disk, then rename it to ``dst`` (atomic within one file system)."""
    fd = os.open(src, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(src, dst)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see the module docstring)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (see the module docstring)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_with(path: Path, writer: Callable[[Path], None]) -> None:
    """Let ``writer(tmp)`` write a temporary file, then rename it to ``path`` atomically."""
    with atomic_path(path) as tmp:
        writer(tmp)


def _unlink(p: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(p)


def _remove_temporaries(directory: Path, which: Callable[[str], bool]) -> None:
    """Remove the temporary files and folders in ``directory`` (hidden names holding
    :data:`TMP_MARK`) whose name ``which`` selects; what cannot be removed stays.
    """
    with contextlib.suppress(OSError):
        for p in Path(directory).iterdir():
            if p.name.startswith(".") and TMP_MARK in p.name and which(p.name):
                if p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p, ignore_errors=True)
                else:
                    _unlink(p)


def remove_leftovers(directory: Path) -> None:
    """Remove what an interrupted write of *this* process left in ``directory``: its
    temporary files and folders (any hidden name holding ``.tmp.<pid>``).
    """
    mark = f"{TMP_MARK}{os.getpid()}"
    _remove_temporaries(directory, lambda name: mark in name)


def _pid_of(name: str) -> int | None:
    """The process id in a temporary name (``.<stem>.tmp.<pid>...``), or None."""
    digits = name.split(TMP_MARK, 1)[1] if TMP_MARK in name else ""
    n = len(digits) - len(digits.lstrip("0123456789"))
    return int(digits[:n]) if n else None


def _running(pid: int) -> bool:
    """Whether a process ``pid`` runs on this machine (one of another user's counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True  # it exists (another user's), or the number is no pid: leave its files alone
    return True


def remove_dead_leftovers(directory: Path) -> None:
    """Remove the temporary files and folders in ``directory`` (hidden names holding
    ``.tmp.<pid>``) whose process no longer runs: what a killed process (``kill -9``) left.
    Those of a running process (a run writing there, this one) are kept, and so is a name
    without a pid. A pid reused by another process keeps its files until the next run's
    :func:`claim_run_dir`, which (holding the lock) removes them all.
    """
    def dead(name: str) -> bool:
        pid = _pid_of(name)
        return pid is not None and not _running(pid)

    _remove_temporaries(directory, dead)


def describe_size(n: int) -> str:
    """A size in bytes for a message: ``512 bytes``, ``1.5 MiB``, ``8 GiB``."""
    if n < 1024:
        return f"{n} bytes"
    for unit, shift in (("TiB", 40), ("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if n >= 1 << shift:
            return f"{n / (1 << shift):.3g} {unit}"
    return f"{n} bytes"  # pragma: no cover


def _file_kind(mode: int) -> str:
    for test, what in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return "not a regular file"


def input_file_size(path: Path, field: str, *, what: str, max_bytes: int, limit: str) -> int:
    """The size [bytes] of the input file ``path``, checked *before* it is opened (``os.stat``):
    a one-line :class:`ConfigError` naming ``field`` when it is not a regular file (a directory,
    a FIFO, ``/dev/zero``: nothing is read from it, so nothing can block or fill the memory) or
    holds more than ``max_bytes`` (the named limit ``limit``). ``what`` says what the file was
    expected to be. A path that cannot be stat'ed raises its OSError (the caller's message).
    """
    p = Path(path)
    st = os.stat(p)
    if not stat.S_ISREG(st.st_mode):
        kind = _file_kind(st.st_mode)
        raise ConfigError(field, f"{str(p)!r} is {kind}" + ("" if kind.startswith("not") else ", not a regular file")
                                 + f"; expected {what}")
    if st.st_size > max_bytes:
        raise ConfigError(field, f"{str(p)!r} holds {describe_size(st.st_size)}, more than {limit} = "
                                 f"{describe_size(max_bytes)}; expected {what} of at most that size")
    return st.st_size


def read_input_bytes(path: Path, field: str, *, what: str, max_bytes: int, limit: str) -> bytes:
    """The content of the input file ``path``, checked by :func:`input_file_size` before it is
    opened; opened without blocking (a file swapped for a FIFO after the check cannot hang it)
    and read to at most ``max_bytes`` + 1 bytes (one that grew meanwhile is refused likewise).
    OSErrors of the stat, the open and the read are the caller's to describe.
    """
    p = Path(path)
    input_file_size(p, field, what=what, max_bytes=max_bytes, limit=limit)
    fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as f:
        mode = os.fstat(f.fileno()).st_mode
        if not stat.S_ISREG(mode):
            raise ConfigError(field, f"{str(p)!r} is {_file_kind(mode)} (replaced while it was read); expected {what}")
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise ConfigError(field, f"{str(p)!r} holds more than {limit} = {describe_size(max_bytes)} (it grew while it "
                                 f"was read); expected {what} of at most that size")
    return data


def describe_os_error(e: OSError) -> str:
    """``<file>: <reason>`` for a one-line message (the file is what the write named)."""
    return f"{e.filename or ''}: {e.strerror or e}"


def read_metrics(run_dir: Path) -> dict | None:
    """A run directory's metrics.json as a dict, or None (missing, unreadable, not an object)."""
    import json

    try:
        m = json.loads((Path(run_dir) / "metrics.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return m if isinstance(m, dict) else None


def prepare_out_dir(out: Path, field: str = "--out") -> Path:
    """Create the run directory and prove it is writable; ConfigError otherwise."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ConfigError(field, f"cannot write to output directory {str(out)!r}: {e.strerror or e}") from None
    return out


#: Files whose presence makes a directory a run's (``mjquad run`` writes them first, before the flight).
RUN_MARKERS = ("scenario.toml", "scene.xml", "metrics.json", "log.npz")
#: The lock file of a run or campaign directory: held (``flock``) by the process writing into it,
#: released by the kernel when that process ends, however it ends, so a crash never leaves it
#: stuck (the file itself is removed when the lock is released; a killed process leaves it, unlocked).
LOCK_FILE = ".mjquad.lock"


class DirectoryLock:
    """An exclusive, non-blocking lock on ``directory`` (:data:`LOCK_FILE`), held until :meth:`release`.

    Raises ConfigError naming ``field`` when another process holds it. Where ``fcntl`` does not
    exist (Windows) nothing is locked.
    """

    def __init__(self, directory: Path, field: str = "--out"):
        self.path = Path(directory) / LOCK_FILE
        self._f = None
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not on Linux or macOS
            return
        f = open(self.path, "a+b")
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            # the holder before removed the file as it released it: this lock is on a dead inode
            if os.fstat(f.fileno()).st_ino != os.stat(self.path).st_ino:
                raise OSError("lock file replaced")
        except OSError:
            f.close()
            raise ConfigError(field, f"another mjquad process is writing to {str(Path(directory))!r} (it holds "
                                     f"{LOCK_FILE}); wait for it to finish or choose another directory") from None
        self._f = f

    def release(self) -> None:
        """Remove the lock file (still holding it, so no one locks the old one after) and unlock."""
        if self._f is not None:
            with contextlib.suppress(OSError):
                self.path.unlink()
            self._f.close()
            self._f = None


def claim_run_dir(out: Path, *, overwrite: bool = False, field: str = "--out") -> DirectoryLock:
    """Make ``out`` the directory of one new run, locked (:class:`DirectoryLock`; release it
    when the run is written). A new or empty directory is used; one that holds another run
    (:data:`RUN_MARKERS`) is refused unless ``overwrite``, and then emptied first, so no file of
    the old run sits beside the new one's; one that holds anything else (the user's own files) is
    never written into. What a killed process left there (temporary files) is removed. Every
    refusal is a one-line ConfigError naming ``field``; nothing is written then.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(field, f"{str(out)!r} is a file; expected a directory for the run")
    if out.is_dir():
        names = sorted(p.name for p in out.iterdir() if p.name != LOCK_FILE and TMP_MARK not in p.name)
        if names and not any((out / m).is_file() for m in RUN_MARKERS):
            shown = ", ".join(names[:3]) + (", …" if len(names) > 3 else "")
            raise ConfigError(field, f"{str(out)!r} holds files that are not a run's ({shown}); "
                                     "expected a new or empty directory, or one that holds a run")
        if names and not overwrite:
            raise ConfigError(field, f"{str(out)!r} holds another run; give --overwrite to replace it, "
                                     "or choose another directory")
    prepare_out_dir(out, field)
    lock = DirectoryLock(out, field)
    try:
        _remove_temporaries(out, lambda name: True)  # with the lock held, every one is a killed process's
        if overwrite:
            for p in out.iterdir():
                if p.name != LOCK_FILE:
                    shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
    except OSError as e:
        lock.release()
        raise ConfigError(field, f"cannot clear the old run in {str(out)!r}: {e.strerror or e}") from None
    except BaseException:
        lock.release()
        raise
    return lock


def unique_dir(parent: Path, name: str) -> Path:
    """parent/<name>-<UTC time>[-n]: a directory name that does not exist yet."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    base = Path(parent) / f"{name}-{stamp}"
    p, i = base, 1
    while p.exists():
        p = base.with_name(f"{base.name}-{i}")
        i += 1
    return p


class deferred_interrupts:
    """Hold SIGINT and SIGTERM while the block runs (writing the results of a flight), then
    deliver them: a second Ctrl-C cannot cut a log or metrics file in half or lose it.

    Only the main thread can install signal handlers; elsewhere this does nothing, and a signal
    that is ignored stays ignored. A signal that arrived during the block is re-raised as
    :class:`KeyboardInterrupt` when it ends.
    """

    _SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __enter__(self) -> "deferred_interrupts":
        self.pending: list[int] = []
        self._old: dict[int, object] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in self._SIGNALS:
                if signal.getsignal(sig) is signal.SIG_IGN:  # e.g. SIGINT in a campaign worker: stays ignored
                    continue
                self._old[sig] = signal.signal(sig, lambda s, f: self.pending.append(s))
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        if self.pending and exc_type is None:
            raise KeyboardInterrupt
