"""Plugins: modules or ``.py`` files imported before anything runs (``--plugin`` of
``mjquad run``, ``mjquad render`` and ``mjquad compare``), e.g. to register controllers.

A plugin's failure is one line that names the plugin and carries the plugin's own message,
whatever it raised: an exception, or :class:`SystemExit` (a plugin that calls ``sys.exit``).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import re
import sys
from pathlib import Path
from typing import Iterable

from mjquad.errors import ConfigError, describe

__all__ = [
    "load_plugins",
    "normalise_plugins",
]


def _is_file(spec: str) -> bool:
    return spec.endswith(".py") or os.sep in spec


def _why(e: BaseException) -> str:
    if isinstance(e, SystemExit):
        return f"it called sys.exit({e.code!r})"
    return describe(e)


def load_plugins(specs: Iterable[str], field: str = "--plugin") -> None:
    """Import plugin modules (a module name, or the path of a ``.py`` file). Idempotent; a file
    is imported once per process under a name derived from its absolute path. Errors are
    one-line :class:`ConfigError` s naming the plugin.
    """
    for spec in specs:
        if _is_file(spec):
            p = Path(spec).resolve()
            name = f"mjquad_plugin_{re.sub(r'[^A-Za-z0-9_]', '_', p.stem)}_{hashlib.sha1(str(p).encode()).hexdigest()[:10]}"
            if name in sys.modules:
                continue
            if not p.is_file():
                raise ConfigError(field, f"no such file {spec!r}")
            mspec = importlib.util.spec_from_file_location(name, p)
            mod = importlib.util.module_from_spec(mspec)
            sys.modules[name] = mod
            try:
                mspec.loader.exec_module(mod)
            except (Exception, SystemExit) as e:
                del sys.modules[name]
                raise ConfigError(field, f"importing {spec!r} failed: {_why(e)}") from None
        else:
            try:
                importlib.import_module(spec)
            except (Exception, SystemExit) as e:
                raise ConfigError(field, f"importing module {spec!r} failed: {_why(e)}") from None


def normalise_plugins(specs: Iterable[str]) -> tuple[str, ...]:
    """File plugins as absolute paths (workers may run elsewhere), module names unchanged."""
    return tuple(str(Path(s).resolve()) if _is_file(s) else s for s in specs)
