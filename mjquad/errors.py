"""Exceptions, the status vocabulary of mjquad, and one-line descriptions of exceptions.

Every run ends with one :class:`ExitStatus`; it is written to ``metrics.json`` as
``exit_status`` and becomes the process exit code of ``mjquad run``. A campaign adds the two
ends only it can see (:attr:`ExitStatus.ERROR`, :attr:`ExitStatus.CRASHED`) and says of each
run directory whether it holds a result with a :class:`RunState`. These two enums are the whole
vocabulary: ``metrics.json``, ``runs.csv`` and the campaign's tables use their labels.
"""

from __future__ import annotations

import contextlib
import enum
import sys
import warnings
from typing import Iterator

__all__ = [
    "MjquadWarning",
    "warn",
    "one_line_warnings",
    "print_warnings_as_lines",
    "ExitStatus",
    "RunState",
    "MjquadError",
    "ConfigError",
    "ControllerError",
    "RenderUnavailable",
    "MAX_LINE_CHARS",
    "one_line",
    "describe",
]


class ExitStatus(enum.Enum):
    """How a run ended, with the process exit code that goes with it."""

    COMPLETED = ("completed", 0)
    CONFIG_ERROR = ("config_error", 2)
    DIVERGED = ("diverged", 3)
    CONTROLLER_FAILED = ("controller_failed", 4)
    IO_ERROR = ("io_error", 5)
    INTERRUPTED = ("interrupted", 130)
    #: A campaign's run that raised (the traceback is in its ``error.txt``).
    ERROR = ("error", 1)
    #: A campaign's run whose worker process died (a segfault, ``os._exit``).
    CRASHED = ("crashed", 1)

    @property
    def label(self) -> str:
        return self.value[0]

    @property
    def code(self) -> int:
        return self.value[1]

    @property
    def flew(self) -> bool:
        """The run flew to its end or to a failure of the flight: its directory holds a log."""
        return self in (ExitStatus.COMPLETED, ExitStatus.DIVERGED, ExitStatus.CONTROLLER_FAILED)

    @classmethod
    def from_label(cls, label: str) -> "ExitStatus | None":
        """The status written as ``label`` (None for a label mjquad never writes)."""
        return _BY_LABEL.get(label)


_BY_LABEL = {s.label: s for s in ExitStatus}


class RunState(enum.Enum):
    """Whether a campaign's run directory holds a result (the resume rule of
    :func:`mjquad.campaign.rundir.run_state`). The value is the word the tables show for a run
    that is not :attr:`FINISHED` (a finished run shows its :class:`ExitStatus` label).
    """

    FINISHED = "finished"
    #: No ``metrics.json``: never run, or stopped before the flight ended.
    MISSING = "missing"
    #: Interrupted, or stopped while writing its plots.
    UNFINISHED = "unfinished"
    #: A write failed (a full disk): run it again.
    IO_ERROR = ExitStatus.IO_ERROR.label
    #: ``metrics.json`` does not parse, or the run flew and its log or model is missing or corrupt.
    UNREADABLE = "unreadable"


class MjquadError(Exception):
    """Base class of mjquad's own errors."""


class ConfigError(MjquadError, ValueError):
    """Bad input: a scenario, a parameter or a command-line value.

    The message is one line that names the field and what was expected; the CLI prints it
    as ``mjquad: error: <message>`` and exits with status 2.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}" if field else message)


class ControllerError(MjquadError):
    """A controller could not produce a command (raised only where a fallback is impossible)."""


class RenderUnavailable(MjquadError):
    """No off-screen OpenGL backend could be started; the message says what to install."""


#: A message shown in one line is cut to this many characters.
MAX_LINE_CHARS = 500


def one_line(text: str, limit: int = MAX_LINE_CHARS) -> str:
    """The first non-blank line of ``text``, stripped, at most ``limit`` characters ('' if none)."""
    return next((line.strip() for line in str(text).splitlines() if line.strip()), "")[:limit]


def describe(e: BaseException, limit: int = MAX_LINE_CHARS) -> str:
    """``Type: message`` of an exception in one line of at most ``limit`` characters (the type
    alone when the message is blank).
    """
    text = one_line(str(e), limit)
    return (f"{type(e).__name__}: {text}" if text else type(e).__name__)[:limit]


class MjquadWarning(UserWarning):
    """Something a run, a campaign or the registry noticed and went on with (a vehicle whose
    model the controllers do not capture exactly, a video that could not be made, a broken plugin
    entry point). Library code warns through :func:`warn`; the command line prints each as one
    line, ``mjquad: warning: <message>`` (:func:`one_line_warnings`); a Python caller gets it as
    a warning to filter, record or turn into an error as it likes.
    """


def warn(message: str) -> None:
    """Issue ``message`` as a :class:`MjquadWarning`, attributed to the caller's caller."""
    warnings.warn(message, MjquadWarning, stacklevel=3)


def _show_one_line(shown):
    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, MjquadWarning):
            print(f"mjquad: warning: {message}", file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)

    return show


@contextlib.contextmanager
def one_line_warnings() -> Iterator[None]:
    """Within the block, each :class:`MjquadWarning` is printed to stderr as one line,
    ``mjquad: warning: <message>``, every time it is issued (what the command line shows);
    other warnings keep Python's own handling.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("always", MjquadWarning)
        warnings.showwarning = _show_one_line(warnings.showwarning)
        yield


def print_warnings_as_lines() -> None:
    """:func:`one_line_warnings` for the rest of the process (a campaign's worker processes)."""
    warnings.simplefilter("always", MjquadWarning)
    warnings.showwarning = _show_one_line(warnings.showwarning)
