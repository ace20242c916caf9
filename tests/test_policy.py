"""The ``policy`` controller: a policy ``obs -> action`` trained on an environment flies
``mjquad run`` on exactly the env's observation and action maps (mjquad.control.policy_io).

- ``mjquad run`` of HoverEnv's scenario from the env's drawn start, with the env's seed, flies
  the env episode of the same policy bit for bit (``Log.qpos`` = the env's states), and the
  controller sees the env's observations bit for bit; so for each action space (a short flight
  through the step API);
- the linear policy of tests/policy_plugin.py hovers (the tolerance is argued at the test);
- a policy returning a wrong shape or NaN is a controller failure: exit 4, one line, log kept;
- a policy's declared spaces that do not match the env's: exit 2, one line naming both;
- the policy's compute time per tick is in metrics.json like every controller's;
- the optional .zip / .onnx loaders: one line naming the extra when the library is missing, and
  their own tests skip with the reason.

The policies are in tests/policy_plugin.py (numpy only: no torch, no jax).
"""

import dataclasses
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import hop_toml

from mjquad import control
from mjquad.cli import main
from mjquad.control import policy_io
from mjquad.control.plugins import import_module, load_plugins
from mjquad.envs import HoverEnv
from mjquad.envs.quadrotor import hover_scenario
from mjquad.errors import ConfigError
from mjquad.scenario.files import to_toml
from mjquad.simulation.log import Log
from mjquad.simulation.prepare import prepare
from mjquad.simulation.simulation import Simulation

PLUGIN = str(Path(__file__).with_name("policy_plugin.py"))
#: The env episode and the run it is compared with [s]: long enough to settle (see the hover test).
DURATION_S = 6.0
SEED = 3


def _plugin():
    load_plugins([PLUGIN])
    return import_module("policy_plugin", "test")


def _run(args, capsys):
    code = main(["run", *args, "--plugin", PLUGIN, "--no-video", "--figures", "none"])
    return code, capsys.readouterr()


@pytest.fixture(scope="module")
def episode():
    """HoverEnv (thrust_accels, a start drawn within ±0.5 m) stepped by hand with hover_gain:
    the observations, the state after each step, and the env."""
    pol = _plugin().hover_gain
    env = HoverEnv(action="thrust_accels", duration_s=DURATION_S)
    obs, _ = env.reset(seed=SEED)
    sim = env.sim
    observations, states = [obs], []
    shared = [policy_io.observation(sim.measured_state(0), sim.reference_position(0),
                                    sim.references[0].position(sim.t + policy_io.PREVIEW_S))]
    while True:
        obs, _, terminated, truncated, _ = env.step(pol(obs))
        states.append(sim.data.qpos.copy())
        observations.append(obs)
        shared.append(policy_io.observation(sim.measured_state(0), sim.reference_position(0),
                                            sim.references[0].position(sim.t + policy_io.PREVIEW_S)))
        if terminated or truncated:
            break
    return env, np.array(observations), np.array(states), np.array(shared)


@pytest.fixture(scope="module")
def flown(episode, tmp_path_factory):
    """``mjquad run`` of the env's scenario from the env's start with the env's seed, flying the
    same gain (recording what it saw) through ``--plugin`` and ``--controller``."""
    env = episode[0]
    s = env.scenario
    s = dataclasses.replace(s, vehicles=(dataclasses.replace(s.vehicles[0], start=tuple(env.sim.starts[0])),))
    d = tmp_path_factory.mktemp("flown")
    (d / "hover.toml").write_text(to_toml(s.to_dict()))
    rec = _plugin().recorded_gain
    rec.seen.clear()
    code = main(["run", str(d / "hover.toml"), "--plugin", PLUGIN, "--controller",
                 "policy[policy=policy_plugin:recorded_gain,action=thrust_accels]", "--seed", str(env.sim.seed),
                 "--out", str(d / "run"), "--no-video", "--figures", "none", "--quiet"])
    assert code == 0
    return Log.load(d / "run" / "log.npz"), json.loads((d / "run" / "metrics.json").read_text()), np.array(rec.seen)


def test_env_observations_are_the_shared_builders_and_the_logged_states(episode):
    env, observations, _, shared = episode
    assert observations.tobytes() == shared.tobytes()
    log = env.sim.log()  # indices 0–8 from the log's own records of the same ticks
    k = len(log.pos)
    expect = np.concatenate([log.pos[:, 0] - log.ref[:, 0], log.vel[:, 0], log.euler[:, 0]], axis=1)
    assert observations[:k, :9].tobytes() == expect.tobytes()


def test_run_flies_the_env_episode_bit_for_bit(episode, flown):
    env, observations, states, _ = episode
    log, _, seen = flown
    S = env.sim.substeps
    assert log.qpos.shape == env.sim.log().qpos.shape
    assert log.qpos[S - 1 :: S].tobytes() == states.tobytes()  # the env's state after each step
    assert log.qpos.tobytes() == env.sim.log().qpos.tobytes()  # and every physics step between
    assert seen.tobytes() == observations[: len(seen)].tobytes() and len(seen) == len(observations) - 1


def test_the_gain_hovers(episode, flown):
    """From a start up to 0.87 m off the target (±0.5 m per axis), the linear design's slowest
    mode, the horizontal loop at ω_p = 1.5 rad/s, ζ = 0.8, decays as exp(−ζ ω_p t) = exp(−1.2 t):
    to 0.07 % of the start after 6 s (< 1 mm). The tolerance, 1 cm at the end and a tilt below 15°
    (the design's largest set-point for 0.5 m is 6.5°, plus the attitude loop's overshoot), leaves
    room for what the design ignores (the mixer, the gyroscopic terms, the inner loop's lag)."""
    log, m, _ = flown
    start_err = np.linalg.norm(log.pos[0, 0] - log.ref[0, 0])
    assert start_err > 0.1  # a real start offset, not a hover in place
    v = m["vehicles"]["uav1"]
    assert m["exit_status"] == "completed" and v["collisions"] == 0
    assert np.linalg.norm(log.pos[-1, 0] - log.ref[-1, 0]) < 0.01
    assert v["max_tilt_deg"] < 15.0


def test_compute_time_is_in_metrics(flown):
    _, m, _ = flown
    solver = m["vehicles"]["uav1"]["solver"]
    assert solver["solve_time_median_us"] > 0 and solver["solve_time_max_us"] >= solver["solve_time_median_us"]
    assert solver["policy"] == "policy_plugin:recorded_gain" and solver["ticks"] == round(DURATION_S / 0.02)
    assert m["controllers"]["uav1"]["params"] == {"policy": "policy_plugin:recorded_gain", "action": "thrust_accels", "control_dt_s": None}


@pytest.mark.parametrize("action", policy_io.ACTIONS)
def test_each_action_space_flies_the_env_bit_for_bit(action):
    """1 s of ``wobble`` (depends on every part of the observation) in the env and as the
    controller through the step API: the same physics steps (thrust_rates: the rate loop runs as
    the controller's inner loop at the physics rate)."""
    pol = _plugin().wobble
    s = hover_scenario(1.0)
    s = dataclasses.replace(s, vehicles=(dataclasses.replace(s.vehicles[0], start=(0.2, -0.1, 0.8)),))
    env = HoverEnv(scenario=s, action=action, start_offset_m=0.0)
    obs, _ = env.reset(seed=SEED)
    while True:
        obs, _, terminated, truncated, _ = env.step(pol(obs))
        if terminated or truncated:
            break
    assert env.sim.status.value == "completed"
    sim = Simulation.from_prepared(prepare(s, f"policy[policy=policy_plugin:wobble,action={action}]", env.sim.seed))
    sim.reset()
    sim.fly()
    assert sim.controllers[0].inner_loop == (action == "thrust_rates")
    assert sim.log().qpos.tobytes() == env.sim.log().qpos.tobytes()


def test_every_vehicle_of_a_formation_flies_the_policy():
    """The leader on its waypoints, the followers on their virtual points: each its own observation."""
    from mjquad.scenario import builtin as scenarios

    _plugin()
    s = dataclasses.replace(scenarios.load_scenario("formation"), duration_s=2.0)
    sim = Simulation.from_prepared(prepare(s, "policy[policy=policy_plugin:hover_gain]", 0))
    sim.reset()
    assert sim.fly().value == "completed" and len(sim.names) == 3
    assert all(c.stats()["ticks"] == 100 for c in sim.controllers)


@pytest.mark.parametrize("policy,when,what", [
    ("wrong_shape", "t = 0.000 s", "returned array([0., 0., 0.]) of shape (3,); expected 4 finite numbers in [-1, 1] (action=thrust_accels)"),
    ("nan_when_moving", "t = 0.", "; expected 4 finite numbers in [-1, 1] (action=thrust_accels)"),
])
def test_a_bad_action_is_a_controller_failure_with_the_log_kept(policy, when, what, tmp_path, capsys):
    (tmp_path / "hop.toml").write_text(hop_toml(duration_s=2.0))
    code, cap = _run([str(tmp_path / "hop.toml"), "--controller", f"policy[policy=policy_plugin:{policy}]", "--out", str(tmp_path / "r")], capsys)
    assert code == 4, cap.err
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in cap.err, cap.err
    assert err[0].startswith(f"mjquad: run stopped: controller_failed: {when}") and "uav1: compute raised ValueError: the policy " \
        f"policy_plugin:{policy} returned" in err[0] and what in err[0], err[0]
    log = Log.load(tmp_path / "r" / "log.npz")
    assert json.loads((tmp_path / "r" / "metrics.json").read_text())["exit_status"] == "controller_failed"
    if policy == "nan_when_moving":  # what was flown before the NaN is kept
        assert len(log.t) > 5 and np.isfinite(log.pos).all()


def test_declared_spaces_are_checked(tmp_path, capsys):
    (tmp_path / "hop.toml").write_text(hop_toml(duration_s=0.1))
    code, cap = _run([str(tmp_path / "hop.toml"), "--controller", "policy[policy=policy_plugin:declared_three]",
                      "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and not (tmp_path / "r").exists()
    err = cap.err.strip().splitlines()
    assert err == ["mjquad: error: controller.policy: the policy's action_space Box(-1.0, 1.0, (3,), float32) does not match "
                   "the env's Box(-1.0, 1.0, (4,), float64) for action=thrust_accels"], err
    _plugin()
    control.make("policy[policy=policy_plugin:declared_ok]")  # the env's spaces (float32: the dtype is not compared)
    s = hover_scenario(0.1)
    with pytest.raises(ConfigError, match=r"^controller\.policy: the policy's action_space Box\(-1\.0, 1\.0, \(3,\), float32\) does not "
                                          r"match the env's Box\(-1\.0, 1\.0, \(4,\), float64\) for action=rotor_thrusts$"):
        prepare(s, "policy[policy=policy_plugin:declared_three,action=rotor_thrusts]")  # its length is the vehicle's: checked in prepare
    prepare(s, "policy[policy=policy_plugin:declared_ok,action=rotor_thrusts]")


def test_the_control_period_and_bad_names_are_config_errors():
    _plugin()
    s = hover_scenario(0.1)
    with pytest.raises(ConfigError, match=r"^controller\.control_dt_s: the policy was trained at 0\.04 s, the scenario flies at 0\.02 s; "
                                          r"set the scenario's control_dt_s = 0\.04$"):
        prepare(s, "policy[policy=policy_plugin:hover_gain,control_dt_s=0.04]")
    prepare(s, "policy[policy=policy_plugin:hover_gain,control_dt_s=0.02]")
    for spec, msg in [("no_such_module:f", "no module named 'no_such_module'"), ("policy_plugin:nope", "has no attribute 'nope'"),
                      ("policy_plugin", "expected 'module:attr'"), ("policy_plugin:G", "is a float, not a callable")]:
        with pytest.raises(ConfigError, match=rf"^controller\.policy: .*{msg}"):
            control.make(f"policy[policy={spec!r}]".replace("'", '"'))
    with pytest.raises(ConfigError, match=r"^controller\.action: expected one of \['rotor_thrusts', 'thrust_rates', 'thrust_accels'\]"):
        control.make("policy[action=torques]")


@pytest.mark.parametrize("suffix,module", [(".zip", "stable_baselines3"), (".onnx", "onnxruntime")])
def test_an_optional_loader_without_its_library_says_which_extra(suffix, module, tmp_path):
    if importlib.util.find_spec(module) is not None or (suffix == ".zip" and importlib.util.find_spec("sbx") is not None):
        pytest.skip(f"{module} is installed: the missing-library message cannot be seen")
    p = tmp_path / f"model{suffix}"
    p.write_bytes(b"")
    with pytest.raises(ConfigError) as e:
        control.make("policy", policy=str(p))
    assert "\n" not in str(e.value) and f"{module}" in str(e.value).replace("-", "_") and "pip install 'mjquad[rl]'" in str(e.value)


def test_an_sb3_zip_loads_with_its_spaces(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed (pip install 'mjquad[rl]')")
    env = HoverEnv(action="thrust_accels", duration_s=0.2)
    model = sb3.PPO("MlpPolicy", env, n_steps=8, batch_size=8, device="cpu", seed=0)  # untrained: the loader is the subject
    model.save(tmp_path / "ppo.zip")
    c = control.make("policy", policy=str(tmp_path / "ppo.zip"))
    obs, _ = env.reset(seed=0)
    assert c.policy.act(obs).shape == (4,) and c.policy.observation_space.shape == (15,)
    assert np.array_equal(c.policy.act(obs), model.predict(obs, deterministic=True)[0])


def test_an_onnx_file_loads(tmp_path):
    pytest.importorskip("onnxruntime", reason="onnxruntime is not installed (pip install 'mjquad[rl]')")
    onnx = pytest.importorskip("onnx", reason="onnx (to write the test's model) is not installed")
    from onnx import TensorProto, helper, numpy_helper

    K = np.arange(60, dtype=np.float32).reshape(15, 4) / 1000.0  # action = obs @ K
    graph = helper.make_graph([helper.make_node("MatMul", ["obs", "K"], ["action"])], "linear",
                              [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, 15])],
                              [helper.make_tensor_value_info("action", TensorProto.FLOAT, [1, 4])],
                              [numpy_helper.from_array(K, "K")])
    onnx.save(helper.make_model(graph), tmp_path / "lin.onnx")
    c = control.make("policy", policy=str(tmp_path / "lin.onnx"))
    obs = np.linspace(-1, 1, 15)
    assert np.allclose(c.policy.act(obs), obs.astype(np.float32) @ K, atol=1e-6)
