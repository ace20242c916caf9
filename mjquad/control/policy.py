"""``policy``: a learned (or any) policy ``obs -> action`` flown as a controller, on the
observation and with the action maps of the Gymnasium environments (:mod:`mjquad.control.policy_io`),
so that a policy trained on ``mjquad/Hover-v0`` or ``mjquad/Track-v0`` flies ``mjquad run`` and
``mjquad compare`` like any controller (docs/gymnasium.md#train-on-an-environment-fly-as-a-controller-compare).

At each control tick: the observation of the vehicle's measured state and its reference, exactly
as the environment builds it; the policy called on it; the action checked (its length, finite:
anything else is a controller failure, ``controller_failed`` with the reason, exit 4; values
outside [−1, 1] are clipped, as the environment clips them, and counted in ``metrics.json``);
then mapped to a command by the environment's own map. With ``action = "thrust_rates"`` the rate
loop runs as this controller's inner loop, at the physics rate, as in the environment.

The policy (``policy``) is one of

- ``"module:attr"``: a callable ``obs -> action``, or an object with ``predict(obs,
  deterministic=True) -> (action, state)`` (a stable-baselines3 model made in Python), in an
  importable module or a ``--plugin`` file (by its stem: ``--plugin my_policies.py`` and
  ``my_policies:hover``);
- a ``.zip`` file of a stable-baselines3 (or sbx) model, tried as each algorithm of
  :data:`SB3_ALGORITHMS` in turn; or an ``.onnx`` file (onnxruntime, on the CPU, its first input
  the observation as a batch of one, its first output the action). Both libraries are optional
  (``pip install 'mjquad[rl]'``); without them such a path is a one-line ConfigError saying so.

A policy that declares ``observation_space`` or ``action_space`` (as SB3 models do) is checked
against the environment's definition for its ``action`` when the controller is made (the
action's length for ``rotor_thrusts`` when the vehicle is known, in ``prepare``): a mismatch is a
ConfigError naming both spaces (exit 2). The dtype is not compared.

The control period is the scenario's (``control_dt_s`` of the scenario file), the env's
``control_dt_s`` equivalent: ``control_dt_s`` here only states the period the policy was trained
at, and a scenario flown at another one is refused in ``prepare``.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mjquad.control import register
from mjquad.control.base import Command, Controller, ControllerContext, RotorThrusts
from mjquad.control.params import check_knobs, knob
from mjquad.control.plugins import import_module
from mjquad.control.policy_io import (
    ACTIONS,
    PREVIEW_S,
    ActionMap,
    RateLoop,
    SpaceBounds,
    format_bounds,
    observation,
    observation_bounds,
    space_mismatch,
)
from mjquad.dynamics.plant import VehicleState
from mjquad.errors import ConfigError, one_line
from mjquad.reference.base import Reference

__all__ = [
    "RL_EXTRA",
    "SB3_ALGORITHMS",
    "PolicyParams",
    "LoadedPolicy",
    "zero_action",
    "load_policy",
    "PolicyController",
]

#: What to install for the optional loaders.
RL_EXTRA = "pip install 'mjquad[rl]'"
#: The algorithms a ``.zip`` is tried as, in this order: (module, class names).
SB3_ALGORITHMS = (("stable_baselines3", ("PPO", "SAC", "TD3", "A2C", "DDPG")), ("sbx", ("PPO", "SAC", "TD3", "TQC", "DroQ", "CrossQ")))
#: The default policy (a placeholder that flies nothing in particular).
DEFAULT_POLICY = "mjquad.control.policy:zero_action"


def zero_action(obs: np.ndarray) -> np.ndarray:
    """The action 0 whatever the observation (``thrust_accels``: half the largest thrust, no
    angular acceleration): the default ``policy``, a placeholder to name your own in.
    """
    return np.zeros(4)


@dataclasses.dataclass(frozen=True)
class PolicyParams:
    """The ``policy`` controller's parameters (module docstring)."""

    policy: str = knob(DEFAULT_POLICY, "-", None,
                       doc="the policy: 'module:attr' of a callable obs -> action (a --plugin file by its stem), or a .zip (SB3) or .onnx file")
    action: str = knob("thrust_accels", "-", None, doc="its action space: rotor_thrusts, thrust_rates or thrust_accels (docs/gymnasium.md)")
    control_dt_s: float | None = knob(None, "s", "(0, 1]",
                                      doc="the control period it was trained at; none: the scenario's (another one is refused)")

    def __post_init__(self) -> None:
        check_knobs(self, "policy")
        if self.action not in ACTIONS:
            raise ConfigError("policy.action", f"expected one of {list(ACTIONS)}, got {self.action!r}")
        if not self.policy.strip():
            raise ConfigError("policy.policy", "expected 'module:attr' or a .zip or .onnx file, got ''")


@dataclasses.dataclass
class LoadedPolicy:
    """A policy ready to call: ``act(obs) -> action``, the spaces it declares (None: none) and
    where it came from (for messages).
    """

    act: Callable[[np.ndarray], Any]
    source: str
    observation_space: Any = None
    action_space: Any = None


def _callable_of(obj: Any) -> Callable[[np.ndarray], Any] | None:
    predict = getattr(obj, "predict", None)
    if callable(predict):  # a stable-baselines3 / sbx model: predict(obs, deterministic=True) -> (action, state)
        return lambda obs: predict(obs, deterministic=True)[0]
    return obj if callable(obj) else None


def _need(module: str, what: str, field: str) -> None:
    if importlib.util.find_spec(module) is None:
        raise ConfigError(field, f"{what} needs {module}, which is not installed: {RL_EXTRA}")


def _load_zip(path: Path, field: str) -> LoadedPolicy:
    have = [m for m, _ in SB3_ALGORITHMS if importlib.util.find_spec(m) is not None]
    if not have:
        raise ConfigError(field, f"a .zip policy needs stable-baselines3 (or sbx), which is not installed: {RL_EXTRA}")
    tried = []
    for mod_name, classes in SB3_ALGORITHMS:
        if mod_name not in have:
            continue
        mod = importlib.import_module(mod_name)  # optional, heavy (torch or jax): only for a .zip policy
        for cls_name in classes:
            cls = getattr(mod, cls_name, None)
            if cls is None:
                continue
            try:
                model = cls.load(str(path), device="cpu") if mod_name == "stable_baselines3" else cls.load(str(path))
            except Exception as e:  # not this algorithm's file: try the next
                tried.append(f"{mod_name}.{cls_name} ({type(e).__name__})")
                continue
            return LoadedPolicy(_callable_of(model), f"{path} ({mod_name}.{cls_name})",
                                getattr(model, "observation_space", None), getattr(model, "action_space", None))
    raise ConfigError(field, f"{str(path)!r} is no model of {', '.join(tried) or 'any algorithm tried'}")


def _load_onnx(path: Path, field: str) -> LoadedPolicy:
    _need("onnxruntime", "an .onnx policy", field)
    import onnxruntime  # optional: only for an .onnx policy

    try:
        sess = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    except Exception as e:
        raise ConfigError(field, f"onnxruntime cannot load {str(path)!r}: {one_line(str(e))}") from None
    inp, out = sess.get_inputs()[0], sess.get_outputs()[0]
    dtype = np.float64 if "double" in inp.type else np.float32
    n_obs = observation_bounds().shape[0]
    if inp.shape and isinstance(inp.shape[-1], int) and inp.shape[-1] != n_obs:
        raise ConfigError(field, f"the model's input {inp.name} {list(inp.shape)} does not take the env's observation "
                                 f"{format_bounds(observation_bounds())}")
    name = inp.name

    def act(obs: np.ndarray) -> np.ndarray:
        return sess.run([out.name], {name: obs.reshape(1, -1).astype(dtype)})[0].reshape(-1)

    return LoadedPolicy(act, str(path))


def load_policy(spec: str, field: str = "controller.policy") -> LoadedPolicy:
    """The policy named by ``spec`` (module docstring); a one-line ConfigError naming ``field``
    when it cannot be had.
    """
    s = spec.strip()
    if s.lower().endswith((".zip", ".onnx")):
        p = Path(s).expanduser()
        if s.lower().endswith(".zip"):
            if not any(importlib.util.find_spec(m) is not None for m, _ in SB3_ALGORITHMS):
                raise ConfigError(field, f"a .zip policy needs stable-baselines3 (or sbx), which is not installed: {RL_EXTRA}")
        else:
            _need("onnxruntime", "an .onnx policy", field)
        if not p.is_file():
            raise ConfigError(field, f"no such file {s!r}")
        return _load_zip(p, field) if s.lower().endswith(".zip") else _load_onnx(p, field)
    mod_name, colon, attr = s.partition(":")
    if not colon or not mod_name or not attr:
        raise ConfigError(field, f"expected 'module:attr' (a callable obs -> action) or a .zip or .onnx file, got {spec!r}")
    obj: Any = import_module(mod_name, field)
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ConfigError(field, f"module {mod_name!r} has no attribute {attr!r}") from None
    act = _callable_of(obj)
    if act is None:
        raise ConfigError(field, f"{spec!r} is a {type(obj).__name__}, not a callable obs -> action")
    return LoadedPolicy(act, s, getattr(obj, "observation_space", None), getattr(obj, "action_space", None))


def _check_space(space: Any, expected: SpaceBounds, what: str, kind: str, field: str) -> None:
    if space is not None and space_mismatch(space, expected):
        raise ConfigError(field, f"the policy's {what}_space {one_line(repr(space))} does not match the env's "
                                 f"{format_bounds(expected)} for action={kind}")


@register("policy")
class PolicyController(Controller):
    """A policy ``obs -> action`` as a controller (module docstring).

    Args:
        params: the policy, its action space and the control period it was trained at.
    """

    Params = PolicyParams
    #: a policy may multiply matrices (a network, a gain): on one BLAS thread, as the step API runs them
    uses_blas = True

    def __init__(self, params: PolicyParams | None = None):
        self.params = params if params is not None else PolicyParams()
        self.policy = load_policy(self.params.policy)
        kind = self.params.action
        #: thrust_rates: the environment's rate loop at the physics rate
        self.inner_loop = kind == "thrust_rates"
        self._rate_loop = RateLoop()
        _check_space(self.policy.observation_space, observation_bounds(), "observation", kind, "controller.policy")
        if kind != "rotor_thrusts":  # 4 numbers whatever the vehicle; rotor_thrusts' length is checked in check()
            _check_space(self.policy.action_space, SpaceBounds(-1.0, 1.0, (4,)), "action", kind, "controller.policy")
        self._map: ActionMap | None = None
        self._ticks = 0
        self._clipped = 0

    def check(self, ctx: ControllerContext) -> None:
        dt = self.params.control_dt_s
        if dt is not None and not math.isclose(dt, ctx.control_dt_s, rel_tol=1e-9, abs_tol=0.0):
            raise ConfigError("controller.control_dt_s", f"the policy was trained at {dt:g} s, the scenario flies at "
                                                         f"{ctx.control_dt_s:g} s; set the scenario's control_dt_s = {dt:g}")
        if self.params.action == "rotor_thrusts":
            _check_space(self.policy.action_space, ActionMap("rotor_thrusts", ctx.params).bounds(), "action", "rotor_thrusts",
                         "controller.policy")

    def reset(self, ctx: ControllerContext) -> None:
        self._map = ActionMap(self.params.action, ctx.params)
        self._rate_loop.reset(ctx)
        self._ticks = 0
        self._clipped = 0

    def compute(self, t: float, state: VehicleState, ref: Reference) -> Command | RotorThrusts | None:
        r = ref.position(t)
        obs = observation(state, r, ref.position(t + PREVIEW_S))
        out = self.policy.act(obs)
        m = self._map
        try:
            raw = np.asarray(out, dtype=np.float64).reshape(-1)
            a = m.check(raw)
        except (TypeError, ValueError):
            text = one_line(repr(out))
            shape = getattr(out, "shape", None)
            raise ValueError(f"the policy {self.policy.source} returned {text[:60] + '…' if len(text) > 60 else text}"
                             f"{f' of shape {tuple(shape)}' if shape is not None else ''}; expected {m.n} finite numbers "
                             f"in [-1, 1] (action={m.kind})") from None
        self._ticks += 1
        if (a != raw).any():
            self._clipped += 1
        return m.command(a, self._rate_loop)

    def inner(self, phi: float, theta: float, psi: float, dphi: float, dtheta: float, dpsi: float) -> Command:
        return self._rate_loop.inner(phi, theta, psi, dphi, dtheta, dpsi)

    def stats(self) -> dict[str, Any]:
        return {"policy": self.policy.source, "action": self.params.action, "ticks": self._ticks,
                "actions_clipped": self._clipped}
