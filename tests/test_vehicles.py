"""Vehicles as data: built-in and user MJCF vehicles read from the compiled model, the general
mixer, the plant with a full inertia tensor and an offset centre of mass, the errors for vehicles
that cannot be flown, and flights of every built-in vehicle."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest
from test_mpc_flight import attitude_l1_gain, euler_per_physics_step
from test_pd_square import attitude_overshoot

from mjquad.cli import main
from mjquad.control.mpc_params import MPCParams
from mjquad.control.pd import PDGains
from mjquad.dynamics.mixer import GeneralMixer, Mixer, make_mixer
from mjquad.dynamics.plant import STATE_ROW_SIZE, body_torques, read_state_into
from mjquad.flight import runner
from mjquad.model.world import build_world
from mjquad.scenario import builtin as scenarios
from mjquad.scenario.vehicles import BUILTIN

TEST_ASSETS = Path(__file__).resolve().parent / "assets"
WRENCH = TEST_ASSETS / "wrench_quad.xml"
HEXA = TEST_ASSETS / "hexa_plus.xml"
VEHICLES = {**{n: b.path for n, b in BUILTIN.items()}, "wrench": WRENCH, "hexa": HEXA}


def world_of(path: Path, start=(0.0, 0.0, 1.0)):
    return build_world(["uav1"], [start], vehicle_files=[path], vehicle_labels=[str(path)])


# --------------------------------------------------------------------------- read from the model


@pytest.mark.parametrize("name", list(VEHICLES))
def test_allocation_matches_the_compiled_models_own_actuation(name):
    """Each actuator alone, through MuJoCo's mj_fwdActuation: the free joint's generalized force
    (world force, and torque in body axes about the free body's origin), moved to the centre of
    mass, is the allocation matrix's column times the control, and the force is along body z."""
    w = world_of(VEHICLES[name])
    m, p, h = w.model, w.vehicles[0], w.handles[0]
    d = mujoco.MjData(m)
    d.qpos[:] = w.initial_qpos([(0.0, 0.0, 1.0)])
    A = np.array(p.allocation)
    c = np.array(p.com_m)
    for j, a in enumerate(h.ctrl_adr):
        lo, hi = m.actuator_ctrlrange[a]
        val = hi if hi != 0 else lo
        d.ctrl[:] = 0.0
        d.ctrl[a] = val
        mujoco.mj_forward(m, d)
        f = d.qfrc_actuator[h.qvel_adr : h.qvel_adr + 6]
        F, T0 = f[:3], f[3:]  # level: world axes = body axes
        T = T0 - np.cross(c, F)
        scale = max(abs(val) * np.abs(A[:, j]).max(), 1e-12)
        assert np.allclose(F[:2], 0.0, atol=1e-12 * scale)
        assert np.allclose([F[2], T[0], T[1], T[2]], A[:, j] * val, rtol=1e-9, atol=1e-12 * scale), (name, j)


@pytest.mark.parametrize("name", list(VEHICLES))
def test_mass_inertia_and_com_are_the_models(name):
    """Mass and COM against MuJoCo's own subtree values; the inertia tensor against the
    principal moments MuJoCo computed for the body (same eigenvalues)."""
    w = world_of(VEHICLES[name])
    m, p, h = w.model, w.vehicles[0], w.handles[0]
    d = mujoco.MjData(m)
    d.qpos[:] = w.initial_qpos([(0.0, 0.0, 1.0)])
    mujoco.mj_forward(m, d)
    assert p.mass_kg == pytest.approx(m.body_subtreemass[h.frame_body_id], rel=1e-12)
    assert np.allclose(np.array(p.com_m) + (0, 0, 1.0), d.subtree_com[h.frame_body_id], atol=1e-12)
    eig = np.sort(np.linalg.eigvalsh(np.array(p.inertia_tensor_kgm2).reshape(3, 3)))
    assert np.allclose(eig, np.sort(m.body_inertia[h.core_body_id]), rtol=1e-9)


def test_the_built_in_vehicles_are_what_the_issue_describes():
    ps = {n: world_of(b.path).vehicles[0] for n, b in BUILTIN.items()}
    a, micro, heavy = ps["ardrone"], ps["micro-x"], ps["heavy-x"]
    assert (a.layout, a.mass_kg, a.radius_m) == ("+", 0.42, 0.26)
    assert micro.layout == "x" and 0.027 <= micro.mass_kg <= 0.035
    assert heavy.layout == "x" and 1.2 <= heavy.mass_kg <= 1.4
    assert heavy.com_m[2] > 0.0  # centre of mass above the rotor plane (rotor sites at z = 0)
    assert not heavy.inertia_is_diagonal  # a product of inertia
    for p in ps.values():
        assert p.thrust_to_weight >= 1.3


def test_the_ardrone_keeps_the_closed_form_mixer():
    p = world_of(BUILTIN["ardrone"].path).vehicles[0]
    assert type(make_mixer(p)) is Mixer
    for name in ("micro-x", "heavy-x"):
        assert type(make_mixer(world_of(BUILTIN[name].path).vehicles[0])) is GeneralMixer


# --------------------------------------------------------------------------- the general mixer


def _mixers():
    out = {}
    for name, path in VEHICLES.items():
        p = world_of(path).vehicles[0]
        out[name] = GeneralMixer(np.array(p.allocation), np.array(p.ctrl_range))
    return out



@pytest.fixture(scope="module")
def mixers():
    return _mixers()


@pytest.mark.parametrize("name", list(VEHICLES))
def test_general_mixer_is_exact_when_feasible(mixers, name):
    mx = mixers[name]
    rng = np.random.default_rng(1)
    for _ in range(200):
        f = rng.uniform(mx.lo, mx.hi)
        w = mx.matrix @ f
        *g, sat = mx.mix(*w)
        g = np.array(g)
        assert not sat and np.allclose(mx.matrix @ g, w, rtol=1e-7, atol=1e-9 * np.abs(w).max())
        assert np.all(g >= mx.lo - 1e-12) and np.all(g <= mx.hi + 1e-12)
        if mx.m == 4:  # the only solution
            assert np.allclose(g, f, rtol=1e-9, atol=1e-12 * mx.hi.max())


@pytest.mark.parametrize("name", list(VEHICLES))
def test_general_mixer_priorities_when_not_feasible(mixers, name):
    """Limits never exceeded; thrust kept (clamped to what zero torque allows); the roll/pitch
    torque direction kept and scaled by s ≤ 1; yaw only where roll/pitch fit (then exact)."""
    mx = mixers[name]
    rng = np.random.default_rng(2)
    span = mx.matrix @ (mx.hi - mx.lo)  # the scale of each axis
    tau_scale = np.abs(mx.matrix[1:]).max(axis=1) * (mx.hi - mx.lo).max()
    for _ in range(400):
        u = rng.uniform(-0.2, 1.3) * abs(span[0])
        tau = rng.normal(size=3) * tau_scale * rng.choice([0.1, 0.5, 2.0])
        *f, sat = mx.mix(u, *tau)
        f = np.array(f)
        assert np.all(f >= mx.lo - 1e-12) and np.all(f <= mx.hi + 1e-12)
        w = mx.matrix @ f
        assert w[0] == pytest.approx(min(max(u, mx.u_min), mx.u_max), rel=1e-9, abs=1e-12 * abs(span[0]))
        rp, rp_cmd = w[1:3], tau[:2]  # roll and pitch (u, τφ, τθ, τψ)
        if np.linalg.norm(rp_cmd) > 0:
            s = rp @ rp_cmd / (rp_cmd @ rp_cmd)
            assert -1e-9 <= s <= 1 + 1e-9
            assert np.allclose(rp, s * rp_cmd, atol=1e-9 * np.linalg.norm(rp_cmd))
        if not sat:
            assert np.allclose(w, (u, *tau), rtol=1e-7, atol=1e-9 * max(np.abs(span).max(), 1e-12))


def test_general_mixer_agrees_with_the_closed_form_on_the_plus_layout(mixers):
    """Two implementations of the same priorities: the "+" closed form and the general one on
    the same allocation give the same thrusts (feasible or not)."""
    p = world_of(BUILTIN["ardrone"].path).vehicles[0]
    closed, general = Mixer(p), mixers["ardrone"]
    rng = np.random.default_rng(3)
    for _ in range(500):
        cmd = (rng.uniform(-1, 10), *rng.normal(size=3) * (0.05, 0.4, 0.4))
        a, b = closed.mix(*cmd), general.mix(*cmd)
        assert np.allclose(a[:4], b[:4], atol=1e-9), (cmd, a, b)
        assert a[4] == b[4]


# --------------------------------------------------------------------------- the plant


def test_body_torques_with_a_full_inertia_tensor():
    rng = np.random.default_rng(4)
    M = rng.normal(size=(3, 3))
    inertia = M @ M.T + 3 * np.eye(3)
    for _ in range(20):
        w, alpha = rng.normal(size=3), rng.normal(size=3)
        expect = inertia @ alpha + np.cross(w, inertia @ w)
        assert np.allclose(body_torques(tuple(inertia.ravel()), *w, *alpha), expect, rtol=1e-12)
        diag = np.diag(np.diag(inertia))
        assert np.allclose(body_torques(tuple(np.diag(inertia)), *w, *alpha), diag @ alpha + np.cross(w, diag @ w), rtol=1e-12)


def test_state_is_the_centre_of_mass_for_an_offset_com():
    """heavy-x's COM is 2.5 cm above its frame origin: the state's position and velocity are the
    COM's (MuJoCo's subtree_com and subtree_linvel) at any pose and motion."""
    w = world_of(BUILTIN["heavy-x"].path)
    m, p, h = w.model, w.vehicles[0], w.handles[0]
    d = mujoco.MjData(m)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.normal(size=4)
        d.qpos[h.qpos_adr : h.qpos_adr + 7] = (*rng.normal(size=3), *(q / np.linalg.norm(q)))
        d.qvel[h.qvel_adr : h.qvel_adr + 6] = rng.normal(size=6)
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        row = np.zeros(STATE_ROW_SIZE)
        st = read_state_into(d.qpos.tolist(), d.qvel.tolist(), h.qpos_adr, h.qvel_adr, row, p.com_m)
        assert np.allclose(st.pos, d.subtree_com[h.frame_body_id], atol=1e-12)
        assert np.allclose(st.vel, d.subtree_linvel[h.frame_body_id], atol=1e-12)


# --------------------------------------------------------------------------- flights


def _square_with(vehicle: str):
    s = scenarios.load_scenario("square")
    return dataclasses.replace(s, vehicles=tuple(dataclasses.replace(v, vehicle=vehicle) for v in s.vehicles))


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", ["micro-x", "heavy-x", str(WRENCH), str(HEXA)])
@pytest.mark.parametrize("controller", ["pd", "mpc"])
def test_every_vehicle_flies_the_thesis_square(vehicle, controller, tmp_path):
    """The thesis' square (4 m x 4 m, unscaled: at the controllers' ≈ 0.7 m/s cruise and ≤ 10°
    tilt it asks ≈ 1.7 m/s² of each vehicle, far inside the authority of all three): every
    waypoint, no collision, the tilt within the controller's bound."""
    res = runner.run(_square_with(vehicle), controller=controller, out_dir=tmp_path / "r", video=False, progress=False,
                     figures="none")
    v = res.metrics["vehicles"]["uav1"]
    assert res.metrics["exit_status"] == "completed"
    assert v["waypoints_reached"] == v["waypoints_total"] == 5 and v["collisions"] == 0
    if controller == "pd":
        g = PDGains()
        bound = math.degrees(g.max_tilt_rad * (1 + attitude_overshoot(g)))
    else:
        limit = MPCParams().angle_limit_deg
        bound = limit + limit * (attitude_l1_gain() - 1) + 0.02 * limit
    ang = np.degrees(np.abs(euler_per_physics_step(res.log)[:, :2]))
    assert ang.max() <= bound
    assert v["vehicle"]["name"] == vehicle and res.metrics["vehicles"]["uav1"]["vehicle"]["mass_kg"] > 0


# --------------------------------------------------------------------------- errors


def _variant(tmp_path: Path, src: Path, old: str, new: str, name: str = "v.xml") -> Path:
    text = src.read_text()
    assert old in text, old
    p = tmp_path / name
    p.write_text(text.replace(old, new))
    return p


def _run_error(tmp_path, vehicle: str, capsys) -> str:
    out = tmp_path / "o"
    code = main(["run", "square", "--vehicle", vehicle, "--out", str(out), "--no-video", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and not out.exists(), err
    return err[0]


def test_rank_deficient_allocation_is_rejected_with_the_yaw_signs(tmp_path, capsys):
    err = _run_error(tmp_path, str(TEST_ASSETS / "bad_yaw_signs.xml"), capsys)
    assert "cannot be separated" in err and "rotor yaw signs (−, +, +, −)" in err and "rank 3 < 4" in err


def test_a_vehicle_that_cannot_hover_is_rejected(tmp_path, capsys):
    p = _variant(tmp_path, WRENCH, 'ctrlrange="0 0.6"', 'ctrlrange="0 0.2"')  # m g = 0.294 N
    assert "cannot hover" in _run_error(tmp_path, str(p), capsys)


def test_too_little_thrust_to_manoeuvre_is_rejected(tmp_path, capsys):
    p = _variant(tmp_path, WRENCH, 'ctrlrange="0 0.6"', 'ctrlrange="0 0.33"')  # thrust-to-weight 1.12
    err = _run_error(tmp_path, str(p), capsys)
    assert "thrust-to-weight 1.12 is below 1.3" in err


def test_an_actuator_on_a_joint_is_rejected(tmp_path, capsys):
    p = _variant(tmp_path, WRENCH, '<site name="actuation"',
                 '<body name="gimbal"><joint name="tilt" type="hinge" axis="0 1 0"/><inertial pos="0 0 0" mass="0.001" diaginertia="1e-8 1e-8 1e-8"/></body>\n'
                 '      <site name="actuation"')
    p.write_text(p.read_text().replace("</actuator>", '  <motor name="gimbal_motor" joint="tilt" ctrlrange="-1 1"/>\n  </actuator>'))
    assert "joint transmission" in _run_error(tmp_path, str(p), capsys)


def test_a_free_joint_below_the_top_body_is_rejected(tmp_path, capsys):
    p = _variant(tmp_path, WRENCH, "<freejoint/>", "")
    p.write_text(p.read_text().replace('<site name="actuation"', '<body name="loose"><freejoint/><inertial pos="0 0 0" mass="0.001" diaginertia="1e-8 1e-8 1e-8"/></body>\n      <site name="actuation"'))
    assert "is not on the top-level body" in _run_error(tmp_path, str(p), capsys)


@pytest.mark.parametrize("content,expect", [("not xml at all", "not a usable MJCF file"), ("<html><body/></html>", "not a usable MJCF file")])
def test_a_file_that_is_not_mjcf_is_rejected(tmp_path, capsys, content, expect):
    p = tmp_path / "x.xml"
    p.write_text(content)
    assert expect in _run_error(tmp_path, str(p), capsys)


def test_an_unknown_vehicle_name_lists_the_built_ins(tmp_path, capsys):
    err = _run_error(tmp_path, "crazyflie", capsys)
    assert err.startswith("mjquad: error: --vehicle: expected a built-in vehicle (ardrone, micro-x, heavy-x)")


def test_a_hexarotor_uses_its_null_space_before_saturating():
    """Six rotors: a command the minimum-norm distribution cannot meet but another can (a hard
    roll at low thrust) is met exactly, without saturation."""
    p = world_of(HEXA).vehicles[0]
    mx = GeneralMixer(np.array(p.allocation), np.array(p.ctrl_range))
    found = 0
    for roll in np.linspace(0.5, 6.0, 12):
        w = (0.8 * p.hover_thrust_n, roll, 0.0, 0.0)
        f0 = np.array(mx.mix_unclamped(*w))
        if np.all((f0 >= mx.lo) & (f0 <= mx.hi)):
            continue
        *g, sat = mx.mix(*w)
        if not sat:
            found += 1
            assert np.allclose(mx.matrix @ np.array(g), w, rtol=1e-7, atol=1e-9)
    assert found >= 1


# --------------------------------------------------------------------------- files, runs, the CLI


def test_a_users_vehicle_file_relative_to_the_scenario_flies_and_renders_from_its_copy(tmp_path, capsys):
    """The scenario names its vehicle by a path relative to itself; the run directory keeps a
    copy of the file and what it includes, so `mjquad render` rebuilds the vehicle that flew
    after the original is gone. What the composition changed is written down."""
    own = tmp_path / "mine" / "vehicles"
    own.mkdir(parents=True)
    text = WRENCH.read_text()
    acts = text[text.index("  <actuator>") : text.index("</actuator>") + len("</actuator>")]
    (own / "actuators.xml").write_text(f"<mujoco>\n{acts}\n</mujoco>\n")
    (own / "quad.xml").write_text(text.replace(acts, '  <include file="actuators.xml"/>'))
    scen = tmp_path / "mine" / "hop.toml"
    scen.write_text('duration_s = 2.0\n[[vehicles]]\nname = "uav1"\nstart = [0.0, 0.0, 1.0]\n'
                    'waypoints = [[0.5, 0.0, 1.0]]\ndwell_s = 2.0\nvehicle = "vehicles/quad.xml"\n')
    out = tmp_path / "run"
    assert main(["run", str(scen), "--out", str(out), "--no-video", "--quiet", "--figures", "none"]) == 0
    assert sorted(p.name for p in (out / "vehicles" / "uav1").iterdir()) == ["actuators.xml", "quad.xml"]
    toml = (out / "scenario.toml").read_text()
    assert 'vehicle = "vehicles/uav1/quad.xml"' in toml and "integrator='RK4'" in toml  # the dropped <option>, reported
    m = json.loads((out / "metrics.json").read_text())
    assert m["vehicles"]["uav1"]["vehicle"]["layout"] == "wrench" and any("RK4" in n for n in m["vehicles"]["uav1"]["vehicle"]["notes"])
    flown = world_of(own / "quad.xml").model  # the vehicle as composed from the original file
    shutil.rmtree(tmp_path / "mine")
    prep, log = runner.load_run(out)
    assert prep.world.vehicles[0].mass_kg == pytest.approx(0.03) and prep.world.vehicles[0].layout == "wrench"
    for field in ("body_mass", "body_inertia", "actuator_gear", "actuator_ctrlrange", "geom_size"):
        assert np.array_equal(getattr(prep.world.model, field), getattr(flown, field)), field


def test_list_shows_the_vehicles(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in BUILTIN:
        line = next(ln for ln in out.splitlines() if ln.strip().startswith(name))
        assert " g " in line and "thrust/weight" in line


# --------------------------------------------------------------------------- the model against MuJoCo


@pytest.mark.parametrize("name", list(VEHICLES))
def test_the_controllers_hover_model_matches_mujocos_linearisation(name):
    """mjd_transitionFD of the composed scene (two vehicles, the second checked too) against the
    hover model through the mixer and the plant: within the documented tolerance."""
    from mjquad.control.model_check import MAX_ERROR, hover_model_error

    path = VEHICLES[name]
    w = build_world(["uav1", "uav2"], [(0.0, 0.0, 1.0), (2.0, 0.0, 1.5)], vehicle_files=[path, path])
    assert hover_model_error(w, 0) <= MAX_ERROR and hover_model_error(w, 1) <= MAX_ERROR


def test_the_check_finds_a_mass_the_controllers_do_not_know():
    """A 10 % heavier plant than the parameters say (what the mismatch disturbance does): the
    vertical acceleration per newton differs by 1/m - 1/(1.1 m), far beyond the tolerance."""
    from mjquad.control.model_check import MAX_ERROR, hover_model_error

    w = build_world(["uav1"], [(0.0, 0.0, 1.0)], mass_scale=1.1)
    assert hover_model_error(w, 0) > 100 * MAX_ERROR


def test_a_user_vehicle_the_model_does_not_capture_is_flown_with_a_recorded_warning(tmp_path, capsys):
    """A passive gimbal on a hinge: the vehicle is no longer one rigid body, so the rigid hover
    model is off; the run goes on and says so (stderr, scenario.toml, metrics.json)."""
    text = WRENCH.read_text().replace(
        '<site name="actuation"',
        '<body name="gimbal" pos="0 0 -0.03"><joint name="tilt" type="hinge" axis="0 1 0" damping="1e-5"/>'
        '<inertial pos="0 0 -0.02" mass="0.005" diaginertia="1e-7 1e-7 1e-7"/></body>\n      <site name="actuation"')
    p = tmp_path / "gimbal_quad.xml"
    p.write_text(text)
    out = tmp_path / "run"
    assert main(["run", str(_write_hop(tmp_path)), "--vehicle", str(p), "--out", str(out), "--no-video", "--quiet",
                 "--figures", "none"]) == 0
    assert "differs from MuJoCo's linearisation" in capsys.readouterr().err
    notes = json.loads((out / "metrics.json").read_text())["vehicles"]["uav1"]["vehicle"]["notes"]
    assert any(n.startswith("warning: the controllers' hover model differs") for n in notes)
    assert "warning: the controllers' hover model" in (out / "scenario.toml").read_text()


def _write_hop(tmp_path: Path) -> Path:
    from conftest import hop_toml

    p = tmp_path / "hop.toml"
    p.write_text(hop_toml())
    return p


def test_a_campaign_flies_several_vehicles_on_identical_physics_per_vehicle(tmp_path):
    """`--vehicles`: one scenario per vehicle (its own identical-physics cell), all in one table."""
    scen = _write_hop(tmp_path)
    out = tmp_path / "camp"
    code = main(["compare", str(scen), "--controllers", "pd,mpc", "--vehicles", f"micro-x,heavy-x,{WRENCH}", "--seeds", "0",
                 "--out", str(out), "--no-video", "--no-report", "--quiet", "--workers", "2", "--figures", "none"])
    assert code == 0
    md = (out / "table.md").read_text()
    assert "Identical physics: verified for 3 cell(s)" in md
    # --figures none: no run draws its own figures; the campaign's overlays are drawn all the same
    assert not list((out / "runs").rglob("*.png")) and list((out / "plots").glob("*.png"))
    for vehicle in ("micro-x", "heavy-x", "wrench_quad"):
        name = f"hop-{vehicle}"  # the run directories; the tables show scenario and vehicle apart
        # one seed, succeeded: 100 % with its Wilson interval [1/(1 + z²), 1] = [21 %, 100 %]
        assert all(f"| `hop` | `{vehicle}` | `{c}` | 1/1 | 100 [21, 100] |" in md for c in ("pd", "mpc")), md
        m = json.loads((out / "runs" / name / "mpc" / "seed0" / "metrics.json").read_text())
        assert m["vehicles"]["uav1"]["vehicle"]["mass_kg"] in (0.027, 1.325, 0.03)


def test_a_campaign_rejects_an_unflyable_vehicle_before_writing(tmp_path, capsys):
    out = tmp_path / "camp"
    code = main(["compare", str(_write_hop(tmp_path)), "--controllers", "pd", "--vehicles", str(TEST_ASSETS / "bad_yaw_signs.xml"),
                 "--seeds", "0", "--out", str(out), "--no-video", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "cannot be separated" in err[0] and not out.exists()


def test_a_shipped_run_directory_keeps_the_users_vehicle_file(tmp_path):
    """The Ray executor's path: a run flown in a temporary directory comes back as files, the
    copy of the user's vehicle under vehicles/ included, so the run rebuilds where it lands."""
    from mjquad.campaign import Job, is_finished
    from mjquad.campaign.rundir import write_shipped
    from mjquad.campaign.worker import execute
    from mjquad.scenario import load_scenario_file

    scen = load_scenario_file(_write_hop(tmp_path))
    scen = dataclasses.replace(scen, vehicles=tuple(dataclasses.replace(v, vehicle=str(WRENCH)) for v in scen.vehicles))
    job = Job(scen, "pd", 0, str(tmp_path / "runs" / "hop" / "pd" / "seed0"), (), True)
    res = execute(job)
    assert "vehicles/uav1/wrench_quad.xml" in res.files and "metrics.json" in res.files
    write_shipped(job, res.files)
    prep, _ = runner.load_run(Path(job.run_dir))
    assert prep.world.vehicles[0].layout == "wrench"
    assert is_finished(Path(job.run_dir))


@pytest.mark.parametrize("gear", ["0 0 1e300 0 0 0", "0 0 nan 0 0 0", "0 0 inf 0 0 0"])
def test_a_gear_that_is_not_a_sensible_finite_number_is_one_line_naming_the_actuator(tmp_path, capsys, gear):
    """An overflowing or non-finite gear would make the allocation's rank (and every torque)
    meaningless: refused by name, with no RuntimeWarning and no LinAlgError."""
    p = _variant(tmp_path, WRENCH, 'gear="0 0 1 0 0 0"', f'gear="{gear}"')
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        err = _run_error(tmp_path, str(p), capsys)
    assert "actuator 'uav1/thrust': its gear times gain is" in err and "expected finite numbers of at most 1e+06" in err, err
    assert "rank" not in err
