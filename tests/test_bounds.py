"""Limits on a scenario (mjquad.scenario): log memory, rates, formation geometry, names.

Each case is reproduced at the command line (exit 2, one line naming the field, nothing written)
and each bound is checked on both sides.
"""

import dataclasses
import math
import re
import textwrap

import numpy as np
import pytest

from mjquad import scenario as config
from mjquad.cli import main
from mjquad.errors import ConfigError, ExitStatus
from mjquad.flight import runner
from mjquad.scenario import Formation, Scenario, VehicleSpec, scenario_from_dict
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.disturbances import Disturbances
from mjquad.scenario.formation import max_formation_spacing_m, min_formation_spacing_m, virtual_point
from mjquad.scenario.limits import (
    ARENA_LIMIT_M,
    FORMATION_MARGIN_M,
    MAX_CONTROL_DT_S,
    MAX_LOG_BYTES,
    MAX_NAME_LENGTH,
    MAX_PHYSICS_DT_S,
    MIN_PHYSICS_DT_S,
    log_size_bytes,
)
from mjquad.scenario.validate import check_geometry
from mjquad.simulation.log import Log
from mjquad.simulation.prepare import prepare

ONE = """
duration_s = {duration}
physics_dt_s = {physics}
control_dt_s = {control}
{extra}
[[vehicles]]
name = "uav1"
start = [0.0, 0.0, 1.0]
waypoints = [[0.5, 0.0, 1.0]]
dwell_s = 1.0
"""

FORMATION = """
duration_s = 2.0
[[vehicles]]
name = "uav1"
start = [2.0, 0.0, 1.0]
waypoints = [[2.0, -2.0, 1.0], [0.0, 0.0, 1.0]]
[[vehicles]]
name = "uav2"
start = [0.874, 0.65, 1.0]
[[vehicles]]
name = "uav3"
start = [0.874, -0.65, 1.0]
[formation]
leader = "uav1"
followers = ["uav2", "uav3"]
spacing_m = {spacing}
{targets}
"""


def one(duration=1.0, physics=0.002, control=0.02, extra=""):
    return ONE.format(duration=duration, physics=physics, control=control, extra=extra)


def formation(spacing=1.3, targets=""):
    return FORMATION.format(spacing=spacing, targets=targets)


def cli_rejects(tmp_path, capsys, text, field, filename="s.toml", out_arg=True):
    """Run the scenario file through `mjquad run`: exit 2, one line naming ``field``, nothing written
    (in --out, or, without it, under the default runs/ of the working directory, tmp_path)."""
    p = tmp_path / filename
    p.write_text(textwrap.dedent(text))
    out = tmp_path / "out"
    code = main(["run", str(p), *(["--out", str(out)] if out_arg else []), "--no-video", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"mjquad: error: {field}: "), err
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())  # nothing written
    assert not (tmp_path / "runs").exists()  # not even under the default directory
    return lines[0]


def load(text, default_name="s"):
    import tomllib

    return scenario_from_dict(tomllib.loads(textwrap.dedent(text)), default_name=default_name)


def hull():
    """The compiled vehicle's hull radius and half-height [m] (read back from the MJCF)."""
    from mjquad.model.world import build_world

    p = build_world(["uav1"], [(0.0, 0.0, 1.0)]).vehicles[0]
    return p.radius_m, p.half_height_m


# ----------------------------------------------------------------------------- 1. log memory


@pytest.mark.parametrize("duration", [1e9, 1e5])
def test_huge_duration_rejected_at_the_cli(tmp_path, capsys, duration):
    line = cli_rejects(tmp_path, capsys, one(duration=duration), "duration_s")
    # the message says the estimate, the bound and the largest duration that fits
    assert "MAX_LOG_BYTES = 1 GiB" in line and "expected duration_s <= " in line
    est = log_size_bytes(duration, 0.002, 0.02, n_vehicles=1)
    assert est > MAX_LOG_BYTES


def test_largest_duration_in_the_message_fits_and_one_tick_more_does_not():
    for physics, control, nveh in [(0.002, 0.02, 1), (0.001, 0.01, 1), (0.01, 0.1, 1)]:
        with pytest.raises(ConfigError, match="duration_s") as e:
            load(one(duration=1e7, physics=physics, control=control))
        d_max = float(re.search(r"expected duration_s <= ([0-9.e+]+) s", str(e.value)).group(1))
        s = load(one(duration=d_max, physics=physics, control=control))  # just inside: accepted
        assert log_size_bytes(s.duration_s, physics, control, n_vehicles=nveh) <= MAX_LOG_BYTES
        with pytest.raises(ConfigError, match="duration_s: the flight's log would take"):
            load(one(duration=d_max + 1.01 * control, physics=physics, control=control))  # one tick more


def test_log_bound_counts_vehicles_and_disturbance_arrays():
    s1 = scenarios.load_scenario("square")
    s3 = scenarios.load_scenario("formation")
    per_s = [log_size_bytes(1000.0, 0.002, 0.02, n_vehicles=v) / 1000.0 for v in (1, 3)]
    assert per_s[1] > 2.5 * per_s[0]  # nearly proportional to V (the time columns are shared)
    base = log_size_bytes(100.0, 0.002, 0.02, n_vehicles=2)
    assert log_size_bytes(100.0, 0.002, 0.02, n_vehicles=2, wind=True) > base
    assert log_size_bytes(100.0, 0.002, 0.02, n_vehicles=2, noise=True) > log_size_bytes(100.0, 0.002, 0.02, n_vehicles=2, wind=True)
    # the thesis' flights are far inside the bound (several hours fit, for one vehicle at 500 Hz)
    for s in (s1, s3):
        assert log_size_bytes(s.duration_s, s.physics_dt_s, s.control_dt_s, n_vehicles=len(s.vehicles)) < MAX_LOG_BYTES / 50
    assert MAX_LOG_BYTES / (log_size_bytes(3600.0, 0.002, 0.02, n_vehicles=1) / 3600.0) > 3 * 3600.0


@pytest.mark.parametrize(
    "nveh, dist, control_dt, duration",
    [
        (1, Disturbances(), 0.02, 0.3),
        (2, Disturbances(wind_mps=(1.0, 0.0, 0.0), drag_coefficient_nspm=0.15, noise_pos_m=0.01), 0.01, 0.25),
        (1, Disturbances(), 0.004, 0.1),
    ],
)
def test_log_estimate_matches_a_real_logs_arrays(nveh, dist, control_dt, duration):
    """The estimate against the arrays a real (short) flight's Log holds, every ndarray field of it.

    Tolerance: none. The estimate uses the loop's own tick and step counts (K = round(T/Tc),
    N = K·S) and the arrays' exact layout; the only things it leaves out are the contact
    events and scalars, which are not arrays. A new array in the Log, or a changed shape or
    dtype, makes this fail instead of silently outgrowing the bound. The obstacle checks that
    static geometry adds nothing to qpos.
    """
    vs = tuple(VehicleSpec(f"uav{i + 1}", (0.0, 1.5 * i, 1.0), ((0.3, 1.5 * i, 1.0),), 1.0) for i in range(nveh))
    s = Scenario(name="est", duration_s=duration, vehicles=vs, control_dt_s=control_dt, disturbances=dist,
                 obstacles=(config.Obstacle((4.0, 4.0), 0.2, 1.0),))
    prep = prepare(s, "pd")
    log, _ = runner.simulate(prep, progress=False)
    assert log.exit_status is ExitStatus.COMPLETED
    actual = sum(getattr(log, f.name).nbytes for f in dataclasses.fields(Log) if isinstance(getattr(log, f.name), np.ndarray))
    assert actual == log_size_bytes(s.duration_s, s.physics_dt_s, s.control_dt_s, n_vehicles=nveh, wind=dist.wind_on, noise=dist.noise_on)


# ----------------------------------------------------------------------------- 2. rates


@pytest.mark.parametrize("physics", [1e-7, 0.02])
def test_physics_step_out_of_range_rejected_at_the_cli(tmp_path, capsys, physics):
    line = cli_rejects(tmp_path, capsys, one(physics=physics, control=0.02), "physics_dt_s")
    assert f"{MIN_PHYSICS_DT_S:g} s to {MAX_PHYSICS_DT_S:g} s" in line


def test_control_period_too_long_rejected_at_the_cli(tmp_path, capsys):
    line = cli_rejects(tmp_path, capsys, one(duration=2.0, control=0.2), "control_dt_s")
    assert f"at most {MAX_CONTROL_DT_S:g} s" in line


def test_rate_bounds_on_both_sides():
    for ok in (MIN_PHYSICS_DT_S, MAX_PHYSICS_DT_S, 0.002):
        load(one(physics=ok, control=ok * 2))
    for bad in (MIN_PHYSICS_DT_S * 0.99, MAX_PHYSICS_DT_S * 1.01):
        with pytest.raises(ConfigError, match="^physics_dt_s: expected a physics step from"):
            load(one(physics=bad, control=0.02))
    load(one(control=MAX_CONTROL_DT_S))  # 50 physics steps: just inside
    with pytest.raises(ConfigError, match="^control_dt_s: expected a control period of at most"):
        load(one(duration=2.0, control=MAX_CONTROL_DT_S + 0.002))
    with pytest.raises(ConfigError, match="^control_dt_s: expected a whole multiple"):  # under one step
        load(one(physics=0.002, control=0.001))


# ----------------------------------------------------------------------------- 3. formation


def test_target_cycle_rejected_at_the_cli(tmp_path, capsys):
    line = cli_rejects(tmp_path, capsys, formation(targets='targets = { uav2 = "uav3", uav3 = "uav2" }'), "formation.targets")
    assert "uav2 -> uav3 -> uav2" in line


def test_chains_without_cycle_accepted():
    for t in ('targets = { uav3 = "uav2" }', 'targets = { uav2 = "uav3" }', ""):
        s = load(formation(targets=t))
        r, h = hull()
        check_geometry(s, r, h)


def test_spacing_too_small_for_the_hull_rejected_at_the_cli(tmp_path, capsys):
    line = cli_rejects(tmp_path, capsys, formation(spacing=0.01), "formation.spacing_m")
    r, _ = hull()
    assert f"{2 * r + FORMATION_MARGIN_M:.3f} m" in line


def test_spacing_too_large_for_the_arena_rejected_at_the_cli(tmp_path, capsys):
    line = cli_rejects(tmp_path, capsys, formation(spacing=100), "formation.spacing_m")
    assert "leave the arena" in line


@pytest.mark.parametrize("targets", ["", 'targets = { uav3 = "uav2" }'])
def test_spacing_lower_bound_on_both_sides(targets):
    r, h = hull()
    fm = load(formation(targets=targets)).formation
    lmin = min_formation_spacing_m(fm, r)
    # the closest pair of slots is spacing_m apart in the triangle and in a chain
    assert lmin == pytest.approx(2 * r + FORMATION_MARGIN_M)
    check_geometry(load(formation(spacing=lmin * (1 + 1e-9), targets=targets)), r, h)
    with pytest.raises(ConfigError, match="^formation.spacing_m: two vehicles on their formation slots"):
        check_geometry(load(formation(spacing=lmin * (1 - 1e-6), targets=targets)), r, h)


def test_spacing_upper_bound_is_the_arena_on_both_sides():
    s = load(formation())
    lmax = max_formation_spacing_m(s)
    # independently: the virtual points of the thesis' geometry (yaw 0) for the leader's start and
    # waypoints; at lmax one of them is on the limit, none beyond
    leader = s.vehicle("uav1")
    pts = [virtual_point(p[0], p[1], 0.0, lmax, slot) for p in (leader.start, *leader.waypoints) for slot in (1, -1)]
    extreme = max(max(abs(x), abs(y)) for x, y in pts)
    assert extreme == pytest.approx(ARENA_LIMIT_M)
    load(formation(spacing=lmax * (1 - 1e-9)))
    with pytest.raises(ConfigError, match="^formation.spacing_m: a follower's virtual point would leave the arena"):
        load(formation(spacing=lmax * (1 + 1e-6)))


def test_spacing_upper_bound_follows_a_chain():
    """In a chain the second follower sits √3·l_d behind the leader: the bound is tighter."""
    tri = max_formation_spacing_m(load(formation()))
    chain = max_formation_spacing_m(load(formation(targets='targets = { uav3 = "uav2" }')))
    assert chain < tri
    # leader at x = 0 (last waypoint), chain follower at x = -√3·l: l <= 9/√3
    assert chain == pytest.approx(ARENA_LIMIT_M / math.sqrt(3))


# ----------------------------------------------------------------------------- 4. names


@pytest.mark.parametrize("name", ["../../../x", "a/b", "..", ".hidden", "x" * (MAX_NAME_LENGTH + 1), "my run", "con", "x."])
def test_scenario_name_not_a_plain_file_name_rejected_at_the_cli(tmp_path, capsys, name):
    line = cli_rejects(tmp_path, capsys, f"name = {name!r}\n" + one(), "name")
    assert "expected a plain file name" in line


def test_name_escaping_runs_writes_nothing_without_out(tmp_path, capsys):
    """The default run directory is runs/<name>-...: '../../../x' would land above tmp_path."""
    cli_rejects(tmp_path, capsys, 'name = "../../x"\n' + one(), "name", out_arg=False)
    assert not list(tmp_path.parent.glob("x-*")) and not list(tmp_path.glob("*x-*"))


def test_default_name_from_the_file_name_is_checked_too(tmp_path, capsys):
    line = cli_rejects(tmp_path, capsys, one(), "name", filename="my flight.toml")
    assert "set name =" in line


@pytest.mark.parametrize("name", ["a/b", "../x", "uav.1", "x" * (MAX_NAME_LENGTH + 1), "1uav", "NUL"])
def test_vehicle_name_not_plain_rejected_at_the_cli(tmp_path, capsys, name):
    line = cli_rejects(tmp_path, capsys, one().replace('name = "uav1"', f"name = {name!r}"), "vehicles[0].name")
    assert "expected an identifier" in line


def test_name_bounds_on_both_sides():
    for ok in ("x" * MAX_NAME_LENGTH, "my-square", "run_2.v1", "9lives", "console"):
        load(f"name = {ok!r}\n" + one())
    load(one().replace('name = "uav1"', f"name = {'u' * MAX_NAME_LENGTH!r}"))
    with pytest.raises(ConfigError, match="^vehicles\\[0\\].name"):
        load(one().replace('name = "uav1"', f"name = {'u' * (MAX_NAME_LENGTH + 1)!r}"))


# ----------------------------------------------------------------------------- the thesis


@pytest.mark.parametrize("name", ["square", "obstacle", "formation"])
def test_builtin_scenarios_are_inside_every_bound(name):
    s = scenarios.load_scenario(name)
    r, h = hull()
    check_geometry(s, r, h)
    assert MIN_PHYSICS_DT_S <= s.physics_dt_s <= MAX_PHYSICS_DT_S and s.control_dt_s <= MAX_CONTROL_DT_S
    if s.formation is not None:
        assert min_formation_spacing_m(s.formation, r) <= s.formation.spacing_m <= max_formation_spacing_m(s)
    assert isinstance(s.formation, (Formation, type(None)))
