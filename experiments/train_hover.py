"""Train a hover policy with PPO on ``mjquad/Hover-v0``, then compare it with ``pd`` and ``mpc`` on identical physics.

Needs the ``rl`` extra (``pip install 'mjquad[rl]'``: stable-baselines3 and its torch).

Run: .venv/bin/python experiments/train_hover.py [--steps N] [--seed S] [--out DIR] [--seeds LIST] [--task hover|track]

1. trains Stable-Baselines3's PPO (its default MLP policy) on ``mjquad/Hover-v0`` with the
   ``thrust_rates`` action (collective thrust and body rates, the rate loop at the physics rate),
   ``N_ENVS`` environments at once, and saves ``DIR/hover_ppo.zip``;
2. writes the comparison's scenario, ``DIR/hover_gusts.toml``: Hover-v0's task (hold (0, 0, 1) m
   for 10 s) from a start 0.4 m off in each axis, inside the box the training starts were drawn
   from, in gusts the policy never saw in training (σ = GUST_STD_MPS);
3. runs ``mjquad compare`` of ``pd``, ``mpc`` and ``policy[policy=DIR/hover_ppo.zip,action=thrust_rates]``
   over the seeds (each seed its own gusts, the same for every controller): ``DIR/compare/table.md``.

The training time and the table it gave on this project's 2-core machine are in the README.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: Environments stepped together during training (one process: the 2 cores go to torch and MuJoCo).
N_ENVS = 4
#: Training steps (environment steps of 20 ms, summed over the environments): about 3 minutes here.
DEFAULT_STEPS = 200_000
#: The comparison's start offset from the target, per axis [m] (Hover-v0 draws its within ±0.5 m).
START_OFFSET_M = 0.4
#: Gust standard deviation of the comparison [m/s] (training had none).
GUST_STD_MPS = 0.3
#: What to train on: the environment id, and the comparison's scenario (None: the gusty hover below).
TASKS = {"hover": ("mjquad/Hover-v0", None), "track": ("mjquad/Track-v0", "square")}


def scenario_text(name: str) -> str:
    x, y, z = START_OFFSET_M, -START_OFFSET_M, 1.0 + START_OFFSET_M
    return (f'name = "{name}"\nduration_s = 10.0\n[[vehicles]]\nname = "uav1"\nstart = [{x}, {y}, {z}]\n'
            f"waypoints = [[0.0, 0.0, 1.0]]\ndwell_s = 10.0\n[disturbances]\ngust_std_mps = {GUST_STD_MPS}\n")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=DEFAULT_STEPS, help=f"training steps (default {DEFAULT_STEPS})")
    p.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    p.add_argument("--seeds", default="0-4", help="the comparison's seeds (default 0-4)")
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "experiments" / "train_hover")
    p.add_argument("--task", choices=TASKS, default="hover",
                   help="hover: mjquad/Hover-v0, compared in gusts (default); track: mjquad/Track-v0 on the thesis' square, "
                        "compared on the square")
    a = p.parse_args()
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.env_util import make_vec_env
    except ImportError:
        print("train_hover: needs the rl extra (stable-baselines3 and torch): pip install 'mjquad[rl]'", file=sys.stderr)
        return 2
    import mjquad.envs  # noqa: F401  (registers the environments)
    from mjquad.cli import main as mjquad

    a.out.mkdir(parents=True, exist_ok=True)
    env_id, compared_on = TASKS[a.task]
    env = make_vec_env(env_id, n_envs=N_ENVS, seed=a.seed, env_kwargs={"action": "thrust_rates"})
    model = PPO("MlpPolicy", env, seed=a.seed, verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=a.steps)
    train_s = time.perf_counter() - t0
    model_path = a.out / f"{a.task}_ppo.zip"
    model.save(model_path)
    env.close()
    print(f"train_hover: {a.steps} steps of PPO in {train_s:.0f} s; the policy is {model_path}")
    if compared_on is None:
        scen = a.out / "hover_gusts.toml"
        scen.write_text(scenario_text("hover-gusts"))
    else:
        scen = compared_on
    policy = f"policy[policy={model_path},action=thrust_rates]"
    shutil.rmtree(a.out / "compare", ignore_errors=True)  # a new policy: its comparison starts over
    code = mjquad(["compare", str(scen), "--controllers", f"pd,mpc,{policy}", "--seeds", a.seeds, "--out",
                   str(a.out / "compare"), "--no-video", "--figures", "none", "--quiet"])
    if code == 0:
        print(f"train_hover: the comparison is in {a.out / 'compare' / 'table.md'}")
    return code


if __name__ == "__main__":
    sys.exit(main())
