"""Plugins: modules or ``.py`` files imported before anything runs (``--plugin`` of
``mjquad run``, ``mjquad render`` and ``mjquad compare``), e.g. to register controllers.

A module loaded from a file is importable by its file's stem afterwards wherever mjquad imports
a ``module:attr`` of the user's (:func:`import_module`: the ``policy`` controller's policy), so
``--plugin tests/policy_plugin.py`` makes ``policy_plugin:hover_gain`` reachable.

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
    "import_module",
]

#: The modules loaded from plugin files, by the file's stem: stem → (sys.modules name, path).
_FILES: dict[str, list[tuple[str, str]]] = {}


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
                _remember(p, name)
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
            _remember(p, name)
        else:
            try:
                importlib.import_module(spec)
            except (Exception, SystemExit) as e:
                raise ConfigError(field, f"importing module {spec!r} failed: {_why(e)}") from None


def normalise_plugins(specs: Iterable[str]) -> tuple[str, ...]:
    """File plugins as absolute paths (workers may run elsewhere), module names unchanged."""
    return tuple(str(Path(s).resolve()) if _is_file(s) else s for s in specs)


def _remember(path: Path, name: str) -> None:
    entries = _FILES.setdefault(path.stem, [])
    if (name, str(path)) not in entries:
        entries.append((name, str(path)))


def import_module(name: str, field: str):
    """The module ``name``: an importable one, or else a plugin file of that stem loaded by
    :func:`load_plugins`. A module that cannot be found, or whose import fails, is a one-line
    :class:`ConfigError` naming ``field``.
    """
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as e:
        if e.name is None or not (name == e.name or name.startswith(e.name + ".")):  # the module exists; an import inside it failed
            raise ConfigError(field, f"importing module {name!r} failed: {_why(e)}") from None
    except (Exception, SystemExit) as e:
        raise ConfigError(field, f"importing module {name!r} failed: {_why(e)}") from None
    found = _FILES.get(name, [])
    if len(found) > 1:
        raise ConfigError(field, f"{name!r} names {len(found)} plugin files ({', '.join(p for _, p in found)}); rename one")
    if found and found[0][0] in sys.modules:
        return sys.modules[found[0][0]]
    raise ConfigError(field, f"no module named {name!r} (neither importable nor loaded with --plugin)")
