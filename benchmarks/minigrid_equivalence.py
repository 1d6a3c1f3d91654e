"""Seeded Pickup runs of the paper's MiniGrid configuration (K=4, ``MiniGridFeaturesExtractor``) with this checkout.

Run it in two checkouts to compare what two versions learn where their arithmetic differs only in summation order
(0.7's batched extractor against 0.6's vmap): success over the last 100 training episodes, seeds 0-2.

    python benchmarks/minigrid_equivalence.py LABEL FRAMES      # writes logs/minigrid_equiv_LABEL.json
"""

import json
import os
import sys
import time

import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_primitives import PPO
from sb3_primitives.envs import MiniGridFeaturesExtractor


def main() -> None:
    th.set_num_threads(1)
    label, frames = sys.argv[1], int(sys.argv[2])
    out = []
    for seed in (0, 1, 2):
        env = make_vec_env("Primitives-Pickup-v0", n_envs=8, seed=seed)
        model = PPO(
            "MultiInputPolicy", env, n_steps=128, batch_size=256, n_epochs=4, learning_rate=1e-3, ent_coef=0.01, seed=seed,
            policy_kwargs=dict(features_extractor_class=MiniGridFeaturesExtractor, n_primitives=4),
        )  # fmt: skip
        start = time.perf_counter()
        model.learn(frames)
        wall = time.perf_counter() - start
        returns = [episode["r"] for episode in model.ep_info_buffer]
        success = [float(r > 0) for r in returns]
        out.append(dict(seed=seed, mean_return_last100=float(np.mean(returns)), success_last100=float(np.mean(success)),
                        fps=frames / wall))  # fmt: skip
        print(label, out[-1], flush=True)
    os.makedirs("logs", exist_ok=True)
    with open(f"logs/minigrid_equiv_{label}.json", "w") as file:
        json.dump(out, file, indent=1)


if __name__ == "__main__":
    main()
