"""A2C at a high learning rate (0.01) on CartPole-v1: stock SB3 against PrimitivesA2C with one primitive and no
information terms, 8 seeds each, the same budget. Prints one JSON line per variant: per seed the training episode
return at the end (``ep_rew_mean``), the mean return of 10 stochastic evaluation episodes, and the entropy loss.

    python benchmarks/a2c_high_lr.py stock 30000
    python benchmarks/a2c_high_lr.py k1 30000
    python benchmarks/a2c_high_lr.py k1 30000 '{"encoder_init_gain": 1.0, "encoder_log_std_init": -2.0}'

Results (benchmarks/results/a2c_cartpole_lr0.01.jsonl): both collapse to ~9.3 (the pole falls in ~9 steps, one
action): at 30k steps stock 7 / 8 seeds, one primitive 7 / 8; at 10k stock 6 / 8, one primitive 7 / 8.
"""

import json
import sys

import numpy as np
import stable_baselines3 as sb3
import torch as th
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_primitives import A2C


def main() -> None:
    th.set_num_threads(1)
    variant, steps = sys.argv[1], int(sys.argv[2])
    kwargs = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
    runs = []
    for seed in range(8):
        if variant == "stock":
            model = sb3.A2C("MlpPolicy", "CartPole-v1", learning_rate=0.01, seed=seed)
        else:
            model = A2C(
                "MlpPolicy",
                "CartPole-v1",
                learning_rate=0.01,
                seed=seed,
                beta_ind=0,
                beta_reg=0,
                reward_share_coef=0,
                policy_kwargs=dict(n_primitives=1, **kwargs),
            )
        model.learn(steps)
        episodes = [info["r"] for info in model.ep_info_buffer]
        env = model.get_env()
        assert env is not None
        mean_return, _ = evaluate_policy(model, env, n_eval_episodes=10, deterministic=False)
        runs.append(
            dict(
                seed=seed,
                ep_rew_mean=round(float(np.mean(episodes)), 1) if episodes else None,
                eval=round(float(mean_return), 1),
                entropy_loss=float(model.logger.name_to_value.get("train/entropy_loss", np.nan)),
            )
        )
    print(json.dumps(dict(variant=variant, kw=kwargs, steps=steps, runs=runs)))


if __name__ == "__main__":
    main()
