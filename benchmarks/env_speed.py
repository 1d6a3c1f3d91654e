"""Raw steps per second of every registered env (random actions, one process, one thread).

Usage::

    python benchmarks/env_speed.py                 # all ids
    python benchmarks/env_speed.py --steps 20000 --ids Primitives-FourRooms2Goals-v0 Primitives-MovingBandits-v0

Measures ``gym.make(id)`` (with gymnasium's default wrappers: order enforcing, passive checker, time limit) and the
bare ``env.unwrapped``; action sampling is done beforehand so it is not counted.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np

import sb3_primitives.envs as E


def steps_per_second(env: gym.Env, n_steps: int, seed: int = 0) -> float:
    """
    :param env: the env to time
    :param n_steps: number of steps
    :param seed: seed of the reset and the action sampling
    :return: steps per second, resets included
    """
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(n_steps)]
    env.reset(seed=seed)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return n_steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ids", nargs="*", default=list(E.ENV_IDS), help="env ids (default: all registered)")
    parser.add_argument("--steps", type=int, default=0, help="steps per env (default: 50k grid, 10k MiniGrid, 3k ant)")
    args = parser.parse_args()
    print(f"{'env id':34s} {'gym.make steps/s':>17s} {'unwrapped steps/s':>18s}")
    for env_id in args.ids:
        n = args.steps or (3_000 if env_id in E.ANT_IDS else 10_000 if env_id in E.MINIGRID_IDS else 50_000)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                wrapped = gym.make(env_id)
                bare = gym.make(env_id).unwrapped
        except ImportError as err:  # gymnasium-robotics / mujoco missing
            print(f"{env_id:34s} skipped ({err})")
            continue
        rates = [steps_per_second(wrapped, n), steps_per_second(bare, n)]
        print(f"{env_id:34s} {rates[0]:17,.0f} {rates[1]:18,.0f}")
        wrapped.close()
        bare.close()
    print(f"(numpy {np.__version__}, gymnasium {gym.__version__}, {os.cpu_count()} cpus)")


if __name__ == "__main__":
    main()
