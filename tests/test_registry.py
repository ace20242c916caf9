"""Controller plugins: the registry and the entry-point group."""

import sys
import textwrap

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
    finally:
        control._REGISTRY.clear()
        control._REGISTRY.update(saved)
        sys.modules.pop("myctrl", None)
