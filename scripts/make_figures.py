"""Regenerate the example figures in docs/images/ from short real runs (a few minutes on 2 CPU cores).

    python scripts/make_figures.py [--out docs/images] [--runs /tmp/sb3_primitives_figures] [--steps 20000]

1. Four-rooms continual run, ``Primitives-FourRooms2Goals-v0 -> v1 -> v2`` (2, 4, then 8 goals), one PPO with K = 4
   primitives, the task label switched between ``learn()`` calls: usage over training (rollouts, and the
   ``EvalCallback``'s deterministic episodes) and per task (evaluation); then evaluation episodes on v2: the spatial
   map.
2. Learning curves on ``Primitives-FourRooms2Goals-v0``: primitives (K = 4) against flat SB3 PPO, 3 seeds each, read from
   ``Monitor`` files laid out as ``RUNS/curves/<method>/<seed>/``.
3. MiniGrid Pickup ("go fetch a yellow box"): a short run, its spatial map, the embeddings (goals: the mission
   tokens) and a GIF of one episode with the acting primitive and alpha. It uses ``MultiInputPolicy``'s default
   extractor (SB3's ``CombinedExtractor``): with the paper's ``MiniGridFeaturesExtractor`` one primitive acted in
   every cell at this budget (10k frames), which makes a poor illustration.
4. AntCross3 (MuJoCo, needs ``MUJOCO_GL=egl``; skipped with ``--no-mujoco``): a GIF of the first steps.

The runs are short: the figures show what the tools draw, not the paper's results.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import stable_baselines3 as sb3
import torch as th
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.env_util import make_vec_env

import sb3_primitives
from sb3_primitives.analysis.callbacks import PrimitiveUsageCallback
from sb3_primitives.analysis.plots import (
    plot_embedding,
    plot_learning_curves,
    plot_spatial_usage,
    plot_usage_over_training,
    plot_usage_per_task,
)
from sb3_primitives.analysis.usage import evaluate_usage
from sb3_primitives.analysis.video import record_rollout

PPO_KWARGS = dict(n_steps=256, batch_size=256, n_epochs=4, learning_rate=1e-3, gamma=0.95, ent_coef=0.01)
POLICY_KWARGS = dict(n_primitives=4, latent_dim=8, net_arch=[64])


def four_rooms_continual(out: str, runs: str, steps: int, seed: int) -> None:
    log_dir = os.path.join(runs, "continual")
    callback = PrimitiveUsageCallback(log_dir=log_dir)
    model = None
    for version in ("v0", "v1", "v2"):
        env = make_vec_env(f"Primitives-FourRooms-{version}", n_envs=4, seed=seed)
        if model is None:
            model = sb3_primitives.PPO("MlpPolicy", env, policy_kwargs=POLICY_KWARGS, seed=seed, **PPO_KWARGS)
        else:
            model.set_env(env)
        callback.task = version
        eval_env = make_vec_env(f"Primitives-FourRooms-{version}", n_envs=2, seed=seed + 100)
        usage_eval = PrimitiveUsageCallback(log_dir=log_dir, task=version)
        evaluation = EvalCallback(eval_env, n_eval_episodes=10, eval_freq=steps // 8, callback_after_eval=usage_eval)
        model.learn(steps, callback=[callback, evaluation], reset_num_timesteps=False)
    assert model is not None
    plot_usage_over_training(log_dir, os.path.join(out, "usage_over_training.png"))
    # evaluation episodes are deterministic: the most informed primitive (argmax alpha) acts
    plot_usage_over_training(log_dir, os.path.join(out, "usage_over_training_eval.png"), phase="eval")
    plot_usage_per_task(log_dir, os.path.join(out, "usage_per_task.png"), phase="eval", last=2)
    result = evaluate_usage(model, make_vec_env("Primitives-FourRooms8Goals-v0", n_envs=4, seed=seed + 200), n_episodes=40)
    result.save(os.path.join(log_dir, "usage_eval.npz"))
    plot_spatial_usage(result, os.path.join(out, "spatial_usage_fourrooms.png"))
    # (no embedding here: one-hot states embed poorly with PCA; the MiniGrid one is drawn below)


def learning_curves(out: str, runs: str, steps: int, seeds: int) -> None:
    root = os.path.join(runs, "curves")
    for seed in range(seeds):
        for method in ("primitives", "ppo"):
            monitor_dir = os.path.join(root, method, str(seed))
            env = make_vec_env(
                "Primitives-FourRooms2Goals-v0",
                n_envs=4,
                seed=seed,
                monitor_dir=monitor_dir,
                monitor_kwargs=dict(info_keywords=("is_success",)),
            )
            if method == "primitives":
                model = sb3_primitives.PPO("MlpPolicy", env, policy_kwargs=POLICY_KWARGS, seed=seed, **PPO_KWARGS)
            else:
                model = sb3.PPO("MlpPolicy", env, policy_kwargs=dict(net_arch=[64]), seed=seed, **PPO_KWARGS)
            model.learn(steps)
    plot_learning_curves(root, os.path.join(out, "learning_curves.png"), window=20)


def minigrid(out: str, runs: str, steps: int, seed: int) -> None:
    env_id = "Primitives-Pickup-v0"
    env = make_vec_env(env_id, n_envs=4, seed=seed, env_kwargs=dict(max_steps=100))
    policy_kwargs = dict(n_primitives=3, latent_dim=8, net_arch=[64])
    model = sb3_primitives.PPO("MultiInputPolicy", env, policy_kwargs=policy_kwargs, seed=seed, **PPO_KWARGS)
    model.learn(steps, callback=PrimitiveUsageCallback(log_dir=os.path.join(runs, "minigrid"), task="pickup"))
    result = evaluate_usage(model, make_vec_env(env_id, n_envs=4, seed=seed + 1, env_kwargs=dict(max_steps=100)), 40)
    plot_spatial_usage(result, os.path.join(out, "spatial_usage_minigrid.png"))
    plot_embedding(result, os.path.join(out, "embedding_minigrid.png"))
    record_rollout(
        model,
        gym.make(env_id, render_mode="rgb_array", max_steps=25),
        os.path.join(out, "rollout_minigrid.gif"),
        n_episodes=4,
        max_steps=60,
        fps=6,
        min_height=160,
        seed=seed,
    )


def ant(out: str, seed: int) -> None:
    env = gym.make("Primitives-AntCross3-v0", render_mode="rgb_array", width=240, height=240)
    model = sb3_primitives.PPO("MlpPolicy", env, policy_kwargs=dict(n_primitives=3, latent_dim=8, net_arch=[64]), seed=seed)
    record_rollout(model, env, os.path.join(out, "rollout_ant.gif"), max_steps=30, fps=10, min_height=160, seed=seed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "docs", "images"))
    parser.add_argument("--runs", default="/tmp/sb3_primitives_figures")
    parser.add_argument("--steps", type=int, default=20_000, help="frames per Four-rooms task (and per curve run)")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-mujoco", action="store_true", help="skip the AntMaze GIF")
    args = parser.parse_args()
    th.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    for name, job in (
        ("four-rooms continual", lambda: four_rooms_continual(args.out, args.runs, args.steps, args.seed)),
        ("learning curves", lambda: learning_curves(args.out, args.runs, args.steps, args.seeds)),
        ("minigrid", lambda: minigrid(args.out, args.runs, args.steps // 2, args.seed)),
        ("ant", lambda: None if args.no_mujoco else ant(args.out, args.seed)),
    ):
        start = time.time()
        job()
        print(f"{name}: {time.time() - start:.0f} s")


if __name__ == "__main__":
    main()
