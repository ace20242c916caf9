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
