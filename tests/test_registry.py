"""Controller plugins: the registry and the entry-point group."""

import importlib
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from mjquad import control
from mjquad.control.base import Controller
from mjquad.errors import ConfigError


def test_unknown_name_lists_valid_ones():
    with pytest.raises(ConfigError) as e:
        control.get("nope")
    assert "unknown controller 'nope'" in str(e.value) and "'pd'" in str(e.value)


def test_duplicate_registration_rejected():
    class Other(Controller):
        def reset(self, ctx):
            pass

        def compute(self, t, state, ref):
            return None

    with pytest.raises(ValueError, match="already registered"):
        control.register("pd")(Other)


def test_only_controller_subclasses_register():
    with pytest.raises(TypeError):
        control.register("not-a-controller")(dict)


def test_entry_point_plugin_from_another_package(tmp_path, monkeypatch):
    """An installed distribution declaring `mjquad.controllers` adds a controller unchanged."""
    pkg = tmp_path / "site"
    (pkg / "myctrl").mkdir(parents=True)
    (pkg / "myctrl" / "__init__.py").write_text(
        textwrap.dedent(
            """
            from mjquad.control.base import Command, Controller

            class Hover(Controller):
                def reset(self, ctx):
                    self.u = ctx.params.hover_thrust_n

                def compute(self, t, state, ref):
                    return Command(self.u, 0.0, 0.0, 0.0)
            """
        )
    )
    dist = pkg / "myctrl-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: myctrl\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[mjquad.controllers]\nhover-test = myctrl:Hover\n")
    monkeypatch.syspath_prepend(str(pkg))
    saved = dict(control._REGISTRY)
    monkeypatch.setattr(control, "_loaded", False)
    try:
        assert "hover-test" in control.names()
        c = control.make("hover-test")
        assert type(c).__name__ == "Hover" and c.name == "hover-test"
    finally:  # drop what the plugin added; built-ins imported meanwhile stay registered (their modules stay imported)
        for name in set(control._REGISTRY) - set(saved):
            if control._REGISTRY[name].__module__ not in control.BUILTIN_MODULES:
                del control._REGISTRY[name]
        sys.modules.pop("myctrl", None)


def test_the_builtin_table_is_what_the_modules_register():
    """control.BUILTIN names each built-in's class without importing it; importing every built-in
    module registers exactly those names, each with the class the table names."""
    for mod in control.BUILTIN_MODULES:
        importlib.import_module(mod)
    registered = {n: f"{c.__module__}:{c.__qualname__}" for n, c in control._REGISTRY.items() if c.__module__ in control.BUILTIN_MODULES}
    assert registered == control.BUILTIN
    assert control.builtin_names() == sorted(control.BUILTIN)
    for name in control.BUILTIN:
        assert control.get(name).name == name


def test_listing_imports_no_controller_module_and_no_scipy():
    """`mjquad list` (the names of scenarios, controllers and vehicles) imports no controller
    module and no scipy: a built-in is imported when it is asked for by name, and the built-in
    vehicles' four rotors need no linear program."""
    root = Path(__file__).resolve().parent.parent
    code = ("import sys; from mjquad.cli import main; assert main(['list']) == 0; "
            "print(sorted(m for m in sys.modules if m.startswith(('scipy', 'mjquad.control.')) and m != 'mjquad.control.base'))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, PYTHONPATH=str(root)))
    assert r.returncode == 0, r.stderr
    loaded = eval(r.stdout.strip().splitlines()[-1])
    assert not [m for m in loaded if m.startswith("scipy")], loaded
    assert not [m for m in loaded if m.split(".")[-1] in {mod.split(".")[-1] for mod in control.BUILTIN_MODULES}], loaded
