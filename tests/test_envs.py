"""Gymnasium environments (mjquad.envs): the checker, seeding, episode ends, vector envs,
rendering, and a controller plugin flying an env as ``mjquad run`` does."""

import dataclasses
import math
import os
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mjquad.envs
from mjquad.envs import ACTIONS, ControllerPolicy, HoverEnv
from mjquad.errors import ConfigError
from mjquad.flight import runner
from mjquad.scenario import builtin as scenarios
from mjquad.simulation.prepare import prepare


def _hover_action(env) -> np.ndarray:
    """The action that commands hover: u = m g, no rotation."""
    u = env.unwrapped
    if u.action_kind == "rotor_thrusts":
        return 2.0 * (u.params.hover_thrust_n / len(u._lo) - u._lo) / (u._hi - u._lo) - 1.0
    a = np.zeros(4)
    a[0] = 2.0 * u.params.hover_thrust_n / u.max_thrust_n - 1.0
    return a


@pytest.mark.parametrize("action", ACTIONS)
def test_check_env_passes(action):
    env = gymnasium.make("mjquad/Hover-v0", action=action, duration_s=1.0)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.action_space.shape == ((4,) if action != "rotor_thrusts" else (len(env.unwrapped._lo),))


@pytest.mark.parametrize("action", ACTIONS)
def test_seeded_resets_are_bit_reproducible(action):
    env = gymnasium.make("mjquad/Hover-v0", action=action, duration_s=1.0)

    def episode(seed):
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [obs]
        for _ in range(20):
            obs, r, term, trunc, _ = env.step(env.action_space.sample())
            out.append(np.append(obs, r))
            if term or trunc:
                break
        return np.concatenate(out)

    a, b, a2 = episode(7), episode(8), episode(7)
    assert a.tobytes() == a2.tobytes() and (a.shape != b.shape or a.tobytes() != b.tobytes())


def test_hover_action_holds_and_the_time_limit_truncates():
    env = gymnasium.make("mjquad/Hover-v0", action="thrust_accels", duration_s=0.5, start_offset_m=0.0)
    env.reset(seed=0)
    steps = 0
    while True:
        obs, r, term, trunc, info = env.step(_hover_action(env))
        steps += 1
        if term or trunc:
            break
    # 0.5 s at 50 Hz; u = m g at the target: the error stays ~0 and the reward ~1 = exp(0)
    assert (steps, term, trunc, info["status"]) == (25, False, True, "completed")
    assert info["error_m"] < 1e-6 and r == pytest.approx(1.0, abs=1e-5)


@pytest.mark.parametrize("action", ACTIONS)
def test_zero_thrust_crash_terminates(action):
    env = gymnasium.make("mjquad/Hover-v0", action=action, start_offset_m=0.0)
    env.reset(seed=0)
    a = -np.ones(env.action_space.shape)  # no thrust (rotor_thrusts: every rotor at its minimum)
    if action != "rotor_thrusts":
        a[1:] = 0.0
    steps = 0
    while True:
        obs, r, term, trunc, info = env.step(a)
        steps += 1
        if term or trunc:
            break
    # free fall from 1 m to the hull's half-height: t = sqrt(2 (1 - 0.04) / g) = 0.44 s, within a tick
    assert term and not trunc and info["status"] == "collided" and r == -mjquad.envs.quadrotor.CRASH_PENALTY
    assert steps * 0.02 == pytest.approx(math.sqrt(2 * 0.96 / 9.81), abs=0.03)


def test_bad_options_are_one_line_config_errors():
    with pytest.raises(ConfigError, match="action: expected one of"):
        HoverEnv(action="torques")
    with pytest.raises(ConfigError, match="agent"):
        gymnasium.make("mjquad/Track-v0", scenario="square", agent=3)


def test_track_takes_any_scenario_and_vehicle():
    env = gymnasium.make("mjquad/Track-v0", scenario="formation", vehicle="micro-x", agent=1, duration_s=0.2)
    obs, info = env.reset(seed=1)
    u = env.unwrapped
    assert u.params.vehicle == "micro-x" and u.sim.names[u.agent] == "uav2"
    for _ in range(3):
        obs, r, term, trunc, info = env.step(_hover_action(env))
    assert not term and np.isfinite(obs).all()


def test_async_vector_env_works():
    """The call exactly as written, in a fresh interpreter (the default start method forks,
    which must not happen in a process that has made an OpenGL context, as this suite may)."""
    code = ("import gymnasium, numpy as np, mjquad.envs\n"
            "envs = gymnasium.make_vec('mjquad/Hover-v0', num_envs=2, vectorization_mode='async', duration_s=0.2)\n"
            "obs, info = envs.reset(seed=[1, 2])\n"
            "for _ in range(12):\n"
            "    obs, r, term, trunc, info = envs.step(envs.action_space.sample())\n"
            "envs.close()\n"
            "print(obs.shape, bool(np.isfinite(obs).all()), trunc.tolist())\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(_root()), os.environ.get("PYTHONPATH", "")) if p)}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    # 0.2 s = 10 steps: both envs truncated at step 10 and autoreset (gymnasium's next-step mode)
    assert r.stdout.strip().splitlines()[-1].startswith("(2, 15) True")


def _root():
    from pathlib import Path

    return Path(mjquad.envs.__file__).resolve().parents[2]


@pytest.mark.render
def test_render_returns_an_rgb_frame():
    env = gymnasium.make("mjquad/Hover-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.dtype == np.uint8 and frame.shape == (240, 320, 3)
    assert frame.std() > 5.0  # a scene, not a blank buffer


@pytest.mark.slow
def test_mpc_through_the_adapter_flies_track_as_mjquad_run():
    """The same controller, the same flight: an env stepped at the physics rate with the MPC's
    outer loop at 50 Hz and its inner loop at every step gives the positions of runner.simulate;
    they differ only by the normalisation of the action (a few ulp per command), so to 1e-9 m."""
    s = dataclasses.replace(scenarios.load_scenario("square"), duration_s=4.0)
    env = gymnasium.make("mjquad/Track-v0", scenario=s, control_dt_s=0.002)
    policy = ControllerPolicy(env, "mpc")
    obs, _ = env.reset(seed=0)
    policy.reset()
    u, pos = env.unwrapped, []
    while True:
        if u.sim.k % 10 == 0:
            pos.append(u.sim.state(0).pos.copy())
        obs, r, term, trunc, info = env.step(policy(obs))
        if term or trunc:
            break
    assert trunc and not term
    log, _ = runner.simulate(prepare(s, "mpc", 0), progress=False)
    assert np.abs(np.array(pos) - log.pos[:, 0]).max() < 1e-9


@pytest.mark.slow
def test_mpc_through_the_adapter_holds_hover():
    env = gymnasium.make("mjquad/Hover-v0", control_dt_s=0.002, duration_s=8.0)
    policy = ControllerPolicy(env, "mpc")
    obs, info = env.reset(seed=3)
    policy.reset()
    err = [info["error_m"]]
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        err.append(info["error_m"])
        if term or trunc:
            break
    err = np.array(err)
    assert trunc and not term and err[0] > 0.2  # a real offset to recover from
    # from an offset of at most 0.87 m the tilt-limited MPC (a <= g tan 10 deg = 1.7 m/s^2) is
    # back in 2-3 s; from 5 s on the vehicle holds the point well inside the reach tolerance
    assert err[2500:].max() < 0.1 * scenarios.load_scenario("square").reach_tolerance_m


def test_inner_loop_controller_needs_the_physics_rate():
    env = gymnasium.make("mjquad/Hover-v0", duration_s=0.2)
    with pytest.raises(ConfigError, match="control_dt_s=0.002"):
        ControllerPolicy(env, "mpc")
    pd = ControllerPolicy(env, "pd")  # the PD holds its law over the period: any env rate
    obs, _ = env.reset(seed=0)
    pd.reset()
    obs, r, term, trunc, info = env.step(pd(obs))
    assert not term
