"""Controller parameters as data: specs, validation, scenario entries, --param, what a run
records, sweeps, and docs/parameters.md."""

from __future__ import annotations

import dataclasses
import json
import re
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import hop_toml

from mjquad import control
from mjquad.cli import main
from mjquad.control import params as P
from mjquad.control.mpc import MPCController
from mjquad.control.mpc_params import MPCParams
from mjquad.control.mpc_variants import AttitudeMPCController, OffsetFreeMPCController
from mjquad.control.obstacle_mpc import ObstacleMPCController
from mjquad.control.pd import SaturatedPD
from mjquad.errors import ConfigError
from mjquad.flight import runner
from mjquad.scenario import load_scenario_file, scenario_from_dict, specs, to_toml
from mjquad.simulation.log import Log
from mjquad.simulation.prepare import resolve_controllers

ROOT = Path(__file__).resolve().parent.parent

HOP = hop_toml("hop", duration_s=1.0, dwell_s=1.0)
TWO = HOP + """controller = { name = "mpc", horizon_s = 1.5 }
[[vehicles]]
name = "uav2"
start = [0.0, 2.0, 1.0]
waypoints = [[0.5, 2.0, 1.0]]
controller = "pd[kp_xy=5]"
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


# ----------------------------------------------------------------------------- defaults are today's

def test_defaults_are_the_controllers_own():
    """make(name) builds exactly what the classes build without arguments (the thesis flights)."""
    t = dataclasses.astuple
    assert control.make("pd").gains == SaturatedPD().gains
    assert t(control.make("mpc").params) == t(MPCController().params)
    assert t(control.make("mpc-of").params) == t(OffsetFreeMPCController().params)
    a, b = control.make("mpc-att"), AttitudeMPCController()
    assert t(a.params) == t(b.params) and a.attitude_mpc == b.attitude_mpc
    a, b = control.make("obstacle-mpc"), ObstacleMPCController()
    assert t(a.params) == t(b.params) and a.obstacle == b.obstacle
    assert control.resolve("obstacle-mpc")[1]["angle_limit_deg"] == 6.0
    assert control.resolve("mpc-of")[1]["disturbance_gain"] == 0.1


def test_overrides_reach_the_controller():
    c = control.make("mpc[horizon_s=1.5]", {"q_xy": 20})
    assert c.params.horizon_s == 1.5 and c.params.q_xy == 20.0 and isinstance(c.params.q_xy, float)
    o = control.make("obstacle-mpc", {"danger_m": 0.7, "horizon_s": 1.5, "constraint_times_s": [0.1, 0.5]})
    assert o.obstacle.danger_m == 0.7 and o.params.horizon_s == 1.5 and o.obstacle.constraint_times_s == (0.1, 0.5)
    assert o.params.angle_limit_deg == 6.0  # its own default kept
    assert control.make("pd", {"kp_xy": 5}).gains.kp_xy == 5.0
    assert control.make("mpc-att[att_horizon_s=0.08,att_control_horizon_s=0.008]").attitude_mpc.steps(0.002) == (40, 4)


# ----------------------------------------------------------------------------- specs

@pytest.mark.parametrize("text, name, over", [
    ("mpc", "mpc", {}),
    (" mpc [ horizon_s = 1 , q_xy=20 ] ", "mpc", {"horizon_s": 1, "q_xy": 20}),
    ("obstacle-mpc[constraint_times_s=[0.1, 0.2],penalty_horizon_s=none]", "obstacle-mpc",
     {"constraint_times_s": [0.1, 0.2], "penalty_horizon_s": "none"}),
    ('x[a="b,c]",d=true]', "x", {"a": "b,c]", "d": True}),
    ("mpc[]", "mpc", {}),
])
def test_parse_spec(text, name, over):
    assert control.parse_spec(text) == (name, over)


@pytest.mark.parametrize("text", ["", "mpc[", "mpc]", "mpc[horizon_s]", "mpc[horizon_s=]", "mpc[=1]", "[h=1]",
                                  "mpc[a=1]x", "mp c", "mpc[1a=2]"])
def test_bad_specs_are_one_line_errors(text):
    with pytest.raises(ConfigError) as e:
        control.parse_spec(text)
    assert str(e.value).startswith("controller") and "\n" not in str(e.value)


def test_spec_key_twice():
    with pytest.raises(ConfigError, match=r"^controller\.q_xy: given twice"):
        control.parse_spec("mpc[q_xy=1,q_xy=2]")


@pytest.mark.parametrize("v", [1.5, 1e-05, 2, True, False, None, "shifted", "two words", "none", "1.5", [0.1, 0.2],
                               1e300])
def test_format_value_round_trips(v):
    got = specs.parse_value(specs.format_value(v))
    assert (got == v and type(got) is type(v)) or (v is None and got == "none")


# ----------------------------------------------------------------------------- validation

@pytest.mark.parametrize("over, msg", [
    ({"horizon_s": 0}, "controller.horizon_s: expected a number in (0, 10] s, got 0"),
    ({"horizon_s": 11.0}, "controller.horizon_s: expected a number in (0, 10] s, got 11.0"),
    ({"horizon_s": "abc"}, "controller.horizon_s: expected a number in (0, 10] s, got 'abc'"),
    ({"horizon_s": True}, "controller.horizon_s: expected a number in (0, 10] s, got True"),
    ({"horizon_s": float("nan")}, "controller.horizon_s: expected a number in (0, 10] s, got nan"),
    ({"hw": 1.5}, "controller.hw: expected an integer in [1, inf) steps, got 1.5"),
    ({"angle_limit_deg": 45}, "controller.angle_limit_deg: expected a number in (0, 45) deg, got 45"),
    ({"tilt_slew_degps": -1}, "controller.tilt_slew_degps: expected a number in (0, inf) deg/s or none, got -1"),
    ({"horizn_s": 1}, "controller.horizn_s: unknown parameter of mpc; expected one of ['horizon_s',"),
    ({"control_horizon_s": 3.0}, "controller.control_horizon_s: the control horizon (3.0 s) must not exceed"),
])
def test_bad_values(over, msg):
    with pytest.raises(ConfigError) as e:
        control.make("mpc", over)
    assert str(e.value).startswith(msg) and "\n" not in str(e.value)


def test_none_and_text_values():
    assert control.resolve("mpc", {"tilt_slew_degps": "none"})[1]["tilt_slew_degps"] is None
    assert control.resolve("mpc", {"tilt_slew_degps": "30"})[1]["tilt_slew_degps"] == 30.0
    assert control.make("mpc[tilt_slew_degps=30]").params.tilt_slew_degps == 30.0
    with pytest.raises(ConfigError, match=r"^controller\.constraint_times_s: expected a list of numbers each in \("):
        control.make("obstacle-mpc", {"constraint_times_s": [0.1, -0.2]})
    with pytest.raises(ConfigError, match=r"^controller\.constraint_times_s: expected a non-empty, strictly"):
        control.make("obstacle-mpc", {"constraint_times_s": [0.2, 0.1]})


def test_unknown_controller_names_the_field():
    with pytest.raises(ConfigError, match=r"^vehicles\[0\]\.controller: unknown controller 'lqr9'"):
        control.resolve("lqr9[h=1]", where="vehicles[0].controller")


def test_a_controller_without_parameters():
    class Bare(control.Controller):
        def reset(self, ctx):
            pass

        def compute(self, t, state, ref):
            return None

    assert P.resolve(Bare, {}) == {} and isinstance(P.build(Bare, {}), Bare)
    with pytest.raises(ConfigError, match="has no parameters"):
        P.resolve(Bare, {"k": 1})


def test_declared_bounds_hold_however_the_parameters_are_made():
    """The bounds are declared once (knob) and checked by the dataclass itself: a Python user
    constructing the parameters gets the same one-line error as a scenario file; values the code
    derives from checked ones (a fit to a weak vehicle stretches horizons by 1/λ) are exempt."""
    for cls in {c for n in control.names() for c in P.groups(control.get(n))}:
        for p in P.group_parameters(cls):
            if p.bounds is None or p.kind == "tuple":
                continue
            b = p.bounds  # just outside the lower bound (every declared bound has a finite one)
            bad = b.lo if b.lo_open else b.lo - 1.0
            assert np.isfinite(b.lo) and bad not in b
            with pytest.raises(ConfigError, match=rf"\.{p.name}: expected .* in [\[(]"):
                cls(**{p.name: int(bad) if p.kind == "int" else float(bad)})
    with pytest.raises(ConfigError, match=r"^mpc\.horizon_s: expected a number in \(0, 10\] s, got 20"):
        MPCParams(horizon_s=20.0)
    stretched = P.derive(MPCParams(horizon_s=5.0), horizon_s=5.0 / 0.3)  # derived: no user bound applies
    assert stretched.horizon_s == pytest.approx(16.67, abs=0.01)
    with pytest.raises(ConfigError, match="control_horizon_s"):  # the cross-field checks still run
        P.derive(MPCParams(), control_horizon_s=3.0)


def test_declaration_errors():
    @dataclasses.dataclass(frozen=True)
    class Bad:
        x: float | None = P.knob(1.0, "s", "(0, 1]", doc="an optional one that is not None by default")

    class C(control.Controller):
        Params = Bad

        def reset(self, ctx):
            pass

        def compute(self, t, state, ref):
            return None

    with pytest.raises(TypeError, match="must default to None"):
        P.parameters(C)
    with pytest.raises(ValueError):
        P.knob(1.0, "s", "(0 1]", doc="bad interval")


# ----------------------------------------------------------------------------- scenario files

def test_scenario_entries_name_spec_and_table(tmp_path):
    s = load_scenario_file(write(tmp_path, TWO))
    v1, v2 = s.vehicles
    assert (v1.controller, dict(v1.controller_params)) == ("mpc", {"horizon_s": 1.5})
    assert (v2.controller, dict(v2.controller_params)) == ("pd", {"kp_xy": 5})
    again = scenario_from_dict(tomllib.loads(to_toml(s.to_dict())), "x")
    assert again.vehicles == s.vehicles
    assert load_scenario_file(write(tmp_path, HOP + 'controller = "mpc"\n')).vehicles[0].controller_params == ()


@pytest.mark.parametrize("entry, msg", [
    ('{ horizon_s = 1.5 }', "vehicles[0].controller.name: missing required key"),
    ('{ name = "mpc[q_xy=1]", q_xy = 2 }', "vehicles[0].controller.q_xy: given twice"),
    ('3', "vehicles[0].controller: expected a controller name, a spec"),
    ('"mpc[q_xy"', "vehicles[0].controller: expected a controller name or spec"),
])
def test_bad_scenario_entries(tmp_path, entry, msg):
    with pytest.raises(ConfigError) as e:
        load_scenario_file(write(tmp_path, HOP + f"controller = {entry}\n"))
    assert str(e.value).startswith(msg)


# ----------------------------------------------------------------------------- runs: --param, what is recorded

def run_cli(args, capsys):
    code = main([str(a) for a in args])
    return code, capsys.readouterr().err


@pytest.mark.parametrize("args, msg", [
    (["--param", "horizon_s=0"], "controller.horizon_s: expected a number in (0, 10] s, got 0"),
    (["--param", "horizon_s=1"], "controller.horizon_s: unknown parameter of pd"),  # uav2 flies pd
    (["--param", "mpc-att.att_horizon_s=0.05"], "--param mpc-att.att_horizon_s: no vehicle flies 'mpc-att'"),
    (["--param", "nonsense"], "--param: expected KEY=VALUE or CONTROLLER.KEY=VALUE"),
    (["--controller", "mpc[horizon_s=20]"], "controller.horizon_s: expected a number in (0, 10] s, got 20"),
    (["--controller", "mpc[horizon_s"], "--controller: expected a controller name or spec"),
])
def test_bad_run_input_exit_2_nothing_written(tmp_path, capsys, args, msg):
    out = tmp_path / "o"
    code, err = run_cli(["run", write(tmp_path, TWO), "--out", out, "--no-video", "--quiet", *args], capsys)
    assert code == 2 and err.startswith(f"mjquad: error: {msg}") and err.count("\n") == 1, err
    assert not out.exists()


def _log_arrays(path: Path) -> dict[str, np.ndarray]:
    log = Log.load(path)
    return {f.name: v for f in dataclasses.fields(log) if isinstance(v := getattr(log, f.name), np.ndarray)}


@pytest.mark.slow
def test_a_run_records_what_flew_and_a_rerun_flies_it_again(tmp_path, capsys):
    """--param and scenario values end in scenario.toml and metrics.json; flying that
    scenario.toml again (no options) gives a bit-identical log; `render` rebuilds them."""
    a, b = tmp_path / "a", tmp_path / "b"
    code, err = run_cli(["run", write(tmp_path, TWO), "--out", a, "--no-video", "--quiet", "--param", "mpc.q_xy=20",
                         "--param", "pd.kd_xy=7", "--figures", "none"], capsys)
    assert code == 0, err
    m = json.loads((a / "metrics.json").read_text())
    c1, c2 = m["controllers"]["uav1"], m["controllers"]["uav2"]
    assert c1["name"] == "mpc" and c1["params"]["horizon_s"] == 1.5 and c1["params"]["q_xy"] == 20.0
    assert c1["params"] == control.resolve("mpc", {"horizon_s": 1.5, "q_xy": 20})[1]
    assert c2 == {"name": "pd", "params": control.resolve("pd", {"kp_xy": 5, "kd_xy": 7})[1]}
    s = load_scenario_file(a / "scenario.toml")
    assert dict(s.vehicles[0].controller_params) == {k: v for k, v in c1["params"].items() if v is not None}
    code, err = run_cli(["run", a / "scenario.toml", "--out", b, "--no-video", "--quiet", "--figures", "none"], capsys)
    assert code == 0, err
    assert json.loads((b / "metrics.json").read_text())["controllers"] == m["controllers"]
    la, lb = _log_arrays(a / "log.npz"), _log_arrays(b / "log.npz")
    # bit for bit (the plan is NaN-padded: compare bytes, not values)
    assert la.keys() == lb.keys() and all(la[k].shape == lb[k].shape and la[k].tobytes() == lb[k].tobytes() for k in la)
    prep, _ = runner.load_run(a)
    assert [{"name": n, "params": p} for n, p in zip(prep.controller_names, prep.controller_params)] == [c1, c2]
    assert prep.controllers[0].params.q_xy == 20.0 and prep.controllers[1].gains.kd_xy == 7.0


def test_controller_override_replaces_the_scenario_entry():
    s = scenario_from_dict(tomllib.loads(TWO), "two")
    names, vals = resolve_controllers(s, "mpc[q_z=100]", ["mpc.horizon_s=1"])
    assert names == ("mpc", "mpc")
    assert all(v == control.resolve("mpc", {"q_z": 100, "horizon_s": 1})[1] for v in vals)
    names, vals = resolve_controllers(s, None, ["pd.kp_att=50"])
    assert vals[0]["horizon_s"] == 1.5 and vals[1]["kp_att"] == 50.0 and vals[1]["kp_xy"] == 5.0


# ----------------------------------------------------------------------------- sweeps

#: What a campaign accepts as a directory name (letters, digits, '.', '_', '+', '-').
SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]*$")


def test_sweep_expansion_and_labels():
    vs = control.expand_sweep(["pd", "mpc"], ["mpc.horizon_s=0.5,1,2"])
    assert [(v.spec, v.label) for v in vs] == [
        ("pd", "pd"),
        ("mpc[horizon_s=0.5]", "mpc+horizon_s-0.5"),
        ("mpc[horizon_s=1]", "mpc+horizon_s-1"),
        ("mpc[horizon_s=2]", "mpc+horizon_s-2"),
    ]
    sweeps = ["mpc.horizon_s=1,2", "mpc.q_xy=20,50", "obstacle-mpc.constraint_times_s=[0.1,0.2],[0.2]"]
    vs = control.expand_sweep(["pd"], sweeps)
    assert [v.spec for v in vs] == [
        "pd",
        "mpc[horizon_s=1,q_xy=20]", "mpc[horizon_s=1,q_xy=50]", "mpc[horizon_s=2,q_xy=20]", "mpc[horizon_s=2,q_xy=50]",
        "obstacle-mpc[constraint_times_s=[0.1,0.2]]", "obstacle-mpc[constraint_times_s=[0.2]]",
    ]
    assert vs[-2].label == "obstacle-mpc+constraint_times_s-0.1_0.2"
    for v in vs:
        assert SAFE_NAME.match(v.label), v.label
        assert control.resolve(v.spec)[0] == v.label.split("+")[0]
        assert control.make(v.spec) is not None
    # a base spec keeps its values; the sweep adds to them
    (v,) = control.expand_sweep(["mpc[q_z=100]"], ["mpc.horizon_s=1"])
    assert v.spec == "mpc[q_z=100,horizon_s=1]" and v.label == "mpc+q_z-100+horizon_s-1"


def test_split_specs():
    assert control.split_specs("pd, mpc[horizon_s=1,q_xy=20],obstacle-mpc[constraint_times_s=[0.1,0.2]]") == [
        "pd", "mpc[horizon_s=1,q_xy=20]", "obstacle-mpc[constraint_times_s=[0.1,0.2]]"]
    for bad in ("pd,", ",", "pd,mpc[h=1"):
        with pytest.raises(ConfigError, match="^--controllers: expected"):
            control.split_specs(bad)


@pytest.mark.parametrize("sweeps, msg", [
    (["mpc.horizon_s=0.5,0,2"], "--sweep mpc.horizon_s: expected a number in (0, 10] s, got 0"),
    (["mpc.horizn_s=1,2"], "--sweep mpc.horizn_s: unknown parameter of mpc"),
    (["lqr.k=1,2"], "--sweep lqr: unknown controller 'lqr'"),
    (["horizon_s=1,2"], "--sweep: expected CONTROLLER.KEY=V1,V2,..."),
    (["mpc.horizon_s=1,,2"], "--sweep mpc.horizon_s: expected comma-separated values"),
    (["mpc.horizon_s=1,1"], "--sweep mpc.horizon_s: a value is listed twice"),
    (["mpc.horizon_s=1", "mpc.horizon_s=2"], "--sweep mpc.horizon_s: swept twice"),
])
def test_bad_sweeps(sweeps, msg):
    with pytest.raises(ConfigError) as e:
        control.expand_sweep(["pd"], sweeps)
    assert str(e.value).startswith(msg) and "\n" not in str(e.value)


# ----------------------------------------------------------------------------- docs

def test_parameters_doc_is_up_to_date():
    """Regenerate with
    python -c "from mjquad import control; print(control.parameters_markdown(), end='')" > docs/parameters.md
    """
    assert (ROOT / "docs" / "parameters.md").read_text(encoding="utf-8") == control.parameters_markdown()


def test_every_controller_is_in_the_doc():
    doc = (ROOT / "docs" / "parameters.md").read_text(encoding="utf-8")
    for name in control.builtin_names():  # a test plugin loaded in this process registers more
        assert f"## `{name}`" in doc
        for p in control.parameters(name):
            assert f"| `{p.name}` |" in doc
