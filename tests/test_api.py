"""The public API: what ``import mjquad`` gives, what it does (and does not do) on import, and the
``__all__`` of every module."""

import ast
import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

import mjquad

ROOT = Path(__file__).resolve().parents[1]
#: What the README uses from the top level (docs/architecture.md lists the same).
API = ("Simulation", "Scenario", "load_scenario", "run", "compare", "Command", "register", "make", "names", "vehicles")


def _fresh(code: str, **env: str | None) -> str:
    e = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    e.update({k: v for k, v in env.items() if v is not None})
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=e, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_the_top_level_gives_what_the_readme_uses():
    assert set(API) <= set(mjquad.__all__)
    for name in API:
        assert getattr(mjquad, name) is not None
    from mjquad import Command, Simulation, compare, load_scenario, run  # noqa: F401  (the README's spelling)

    assert mjquad.Simulation.__module__ == "mjquad.simulation.simulation"
    assert "pd" in mjquad.names() and mjquad.make("pd") is not None
    assert "ardrone" in mjquad.scenario.vehicles.BUILTIN
    assert mjquad.load_scenario("square").name == "square"
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        mjquad.nonexistent  # noqa: B018


def test_import_sets_only_an_unset_mujoco_gl_and_imports_no_mujoco():
    """The one documented side effect, and the cheap import it promises."""
    out = _fresh("import os, sys, mjquad; print(os.environ['MUJOCO_GL'], 'mujoco' in sys.modules, 'numpy' in sys.modules)")
    assert out == f"{mjquad.gl.DEFAULT_GL} False False"
    assert _fresh("import os, mjquad; print(os.environ['MUJOCO_GL'])", MUJOCO_GL="osmesa") == "osmesa"  # the user's value wins


def _public_modules():
    for p in sorted((ROOT / "mjquad").rglob("*.py")):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        yield ".".join(parts), p


@pytest.mark.parametrize("name,path", list(_public_modules()), ids=lambda x: x if isinstance(x, str) else "")
def test_every_module_declares_all_and_every_name_in_it_exists(name, path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    declared = [n for n in tree.body if isinstance(n, (ast.Assign, ast.AnnAssign))
                and "__all__" in [getattr(t, "id", None) for t in (n.targets if isinstance(n, ast.Assign) else [n.target])]]
    assert declared, f"{name} has no __all__"
    mod = importlib.import_module(name)
    missing = [n for n in mod.__all__ if not hasattr(mod, n)]
    assert missing == []
    defined = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and not n.name.startswith("_")}
    assert defined <= set(mod.__all__) | _INTERNAL.get(name, set()), f"public definitions of {name} missing from __all__"


#: Public-looking definitions a module keeps out of its API on purpose (none so far).
_INTERNAL: dict[str, set[str]] = {}


#: The per-tick and per-physics-step kernels that keep positional parameters (docs/conventions.md,
#: "Arguments"): each takes the components of a vector, or a fixed tuple of operands, in a
#: documented order, on a path called once per tick or once per physics step per vehicle, where
#: binding keywords would cost more than the arithmetic. ``module:qualname``.
POSITIONAL_KERNELS = {
    "mjquad.dynamics.plant:quat_to_euler", "mjquad.dynamics.plant:euler_rates", "mjquad.dynamics.plant:read_state_into",
    "mjquad.dynamics.plant:read_state", "mjquad.dynamics.plant:quat_to_matrix", "mjquad.dynamics.plant:body_torques",
    "mjquad.dynamics.mixer:Mixer.mix", "mjquad.dynamics.mixer:Mixer.mix_unclamped",
    "mjquad.dynamics.mixer:GeneralMixer.mix", "mjquad.dynamics.mixer:GeneralMixer.mix_unclamped",
    "mjquad.control.base:Controller.inner", "mjquad.control.pd:SaturatedPD.inner", "mjquad.control.pd:attitude_terms",
    "mjquad.control.pd:SaturatedPD.position_terms",
    "mjquad.control.se3:GeometricSE3.inner", "mjquad.control.se3:attitude_law", "mjquad.control.mpc:MPCController.inner", "mjquad.control.mpc_variants:AttitudeMPCController.inner",
    "mjquad.control.mpc:MPCController.extra_step", "mjquad.control.mpc:MPCController.solve_step",
    "mjquad.control.obstacle_mpc:ObstacleMPCController.extra_step", "mjquad.control.obstacle_mpc:ObstacleMPCController.solve_step",
    "mjquad.control.obstacle_mpc:thesis_penalty", "mjquad.control.mpc_core:LinearMPC.solve", "mjquad.control.policy_io:RateLoop.inner",
    "mjquad.control.policy:PolicyController.inner", "mjquad.control.rti:RTISolver.solve_qp",
    "mjquad.scenario.formation:virtual_point", "mjquad.video.render:FrameRenderer.render",
}


def _functions(tree: ast.Module, prefix: str = ""):
    for n in tree.body:
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield prefix + n.name, n
        elif isinstance(n, ast.ClassDef):
            yield from _functions(n, f"{prefix}{n.name}.")


def test_functions_with_more_than_three_parameters_take_the_rest_keyword_only():
    found = set()
    for name, path in _public_modules():
        for qual, fn in _functions(ast.parse(path.read_text(encoding="utf-8"))):
            pos = [a.arg for a in fn.args.posonlyargs + fn.args.args]
            pos = pos[1:] if pos and pos[0] in ("self", "cls") else pos
            if len(pos) > 3 and not qual.split(".")[-1].startswith("_"):
                found.add(f"{name}:{qual}")
    assert found - POSITIONAL_KERNELS == set()
    assert POSITIONAL_KERNELS - found == set()  # the list is kept exact: a kernel that changed leaves it
