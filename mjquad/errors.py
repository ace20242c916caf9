"""Exceptions and exit statuses of mjquad.

Every run ends with one :class:`ExitStatus`; it is written to ``metrics.json`` as
``exit_status`` and becomes the process exit code of ``mjquad run``.
"""

from __future__ import annotations

import enum


class ExitStatus(enum.Enum):
    """How a run ended, with the process exit code that goes with it."""

    COMPLETED = ("completed", 0)
    CONFIG_ERROR = ("config_error", 2)
    DIVERGED = ("diverged", 3)
    CONTROLLER_FAILED = ("controller_failed", 4)
    IO_ERROR = ("io_error", 5)
    INTERRUPTED = ("interrupted", 130)

    @property
    def label(self) -> str:
        return self.value[0]

    @property
    def code(self) -> int:
        return self.value[1]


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
