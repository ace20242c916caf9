"""mjquad: a MuJoCo testbed for model predictive control of quadrotor UAVs.

Units are SI throughout (m, s, kg, N, N·m, rad); quaternions are MuJoCo's, w first.
See README.md for the set-up, docs/architecture.md for the layers and docs/conventions.md for
the conventions.

The public API (each name is imported when first used, so ``import mjquad`` stays cheap):

- :class:`Simulation`: a flight advanced one control period at a time (the step API);
- :class:`Scenario` and :func:`load_scenario` (a built-in name or a TOML file);
- :func:`run`: one flight to a run directory (log, metrics, figures, video);
- :func:`compare`: a campaign of controllers × scenarios × seeds on identical physics;
- :class:`Command`: what a controller returns (u [N], τ̃φ, τ̃θ, τ̃ψ [rad/s²]: thrust and body angular accelerations);
- the controller registry: :func:`register`, :func:`make`, :func:`names`;
- :mod:`vehicles`: the built-in vehicles and the rules for a user's MJCF file.

**Side effect.** Importing mjquad sets the environment variable ``MUJOCO_GL`` to
:data:`mjquad.gl.DEFAULT_GL` (``egl``, headless off-screen rendering) when it is unset, because
mujoco reads it once, when it is first imported. A value the user set is kept. Nothing else.
"""

import importlib as _importlib
import os as _os

from mjquad.gl import DEFAULT_GL as _DEFAULT_GL
from mjquad.version import __version__

_os.environ.setdefault("MUJOCO_GL", _DEFAULT_GL)

#: public name → (module, attribute; None: the module itself)
_API = {
    "Simulation": ("mjquad.simulation.simulation", "Simulation"),
    "Scenario": ("mjquad.scenario.schema", "Scenario"),
    "load_scenario": ("mjquad.scenario.builtin", "load_scenario"),
    "run": ("mjquad.flight.runner", "run"),
    "compare": ("mjquad.campaign.command", "compare"),
    "Command": ("mjquad.control.base", "Command"),
    "register": ("mjquad.control", "register"),
    "make": ("mjquad.control", "make"),
    "names": ("mjquad.control", "names"),
    "vehicles": ("mjquad.scenario.vehicles", None),
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    # The API is imported on first use (PEP 562): the command line, `mjquad list` and a campaign's
    # data modules do not pay for MuJoCo, the controllers and matplotlib unless they use them.
    try:
        module, attr = _API[name]
    except KeyError:
        raise AttributeError(f"module 'mjquad' has no attribute {name!r}") from None
    mod = _importlib.import_module(module)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
