"""Tasks that need memory: the recurrent primitives against the feed-forward ones, flat PPO and sb3-contrib's
RecurrentPPO, same budget and hyperparameters (issue: recurrent primitives).

Each (env, method, seed) run appends one JSON line to ``--out`` (a rerun skips finished runs): the success rate of
the trained policy acting as in training (stochastic) over ``--eval-episodes`` episodes, and its wall time. The summary
prints per method the median / IQM with a bootstrap 95% CI over seeds.

    python benchmarks/recurrent_memory.py --env Primitives-FourRoomsOpposite-v0 --timesteps 100000 --seeds 0 1 2 3 4
    python benchmarks/recurrent_memory.py --env CueMemory --timesteps 10000 --seeds 0 1 2 3 4
    python benchmarks/recurrent_memory.py --report benchmarks/results/recurrent_memory.jsonl
"""

import argparse
import json
import os
import time

import numpy as np
import torch as th
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO as StockPPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import sb3_primitives  # noqa: F401  (registers the envs)
from sb3_primitives import PPO
from sb3_primitives.envs.memory import CueMemoryEnv
from sb3_primitives.recurrent import RecurrentPrimitivesPPO

NET = dict(net_arch=[64])
METHODS = {
    "recurrent_primitives": (RecurrentPrimitivesPPO, "MlpPolicy", dict(n_primitives=4, rnn_hidden_size=64, **NET)),
    "primitives": (PPO, "MlpPolicy", dict(n_primitives=4, **NET)),
    "flat_ppo": (StockPPO, "MlpPolicy", NET),
    "recurrent_ppo": (RecurrentPPO, "MlpLstmPolicy", dict(lstm_hidden_size=64, **NET)),
}
PPO_KWARGS = dict(n_steps=128, batch_size=256, n_epochs=4, learning_rate=1e-3, ent_coef=0.01)


def make_env(env_id: str, n_envs: int, seed: int):
    if env_id == "CueMemory":
        return make_vec_env(CueMemoryEnv, n_envs=n_envs, seed=seed, env_kwargs=dict(delay=4))
    return make_vec_env(env_id, n_envs=n_envs, seed=seed)


def run(env_id: str, method: str, seed: int, timesteps: int, eval_episodes: int) -> dict:
    algo, policy, policy_kwargs = METHODS[method]
    start = time.perf_counter()
    model = algo(policy, make_env(env_id, 8, seed), seed=seed, policy_kwargs=policy_kwargs, **PPO_KWARGS)
    model.learn(timesteps)
    successes: list[float] = []

    def on_step(local: dict, _: dict) -> None:
        if local["done"]:
            successes.append(float(local["info"].get("is_success", local["reward"] > 0)))

    evaluate_policy(
        model, make_env(env_id, 8, 10_000 + seed), n_eval_episodes=eval_episodes, deterministic=False, callback=on_step
    )
    return dict(env=env_id, method=method, seed=seed, timesteps=timesteps, success=float(np.mean(successes)),
                n_episodes=len(successes), seconds=time.perf_counter() - start)  # fmt: skip


def bootstrap_ci(values: np.ndarray, stat, n: int = 10_000, seed: int = 0) -> tuple[float, float]:
    rng = np.random.default_rng(seed)
    samples = [stat(rng.choice(values, len(values))) for _ in range(n)]
    return float(np.percentile(samples, 2.5)), float(np.percentile(samples, 97.5))


def iqm(values: np.ndarray) -> float:
    values = np.sort(values)
    cut = len(values) // 4
    return float(values[cut : len(values) - cut].mean())


def report(path: str) -> None:
    with open(path) as f:
        rows = [json.loads(line) for line in f]
    for env_id in sorted({r["env"] for r in rows}):
        for budget in sorted({r["timesteps"] for r in rows if r["env"] == env_id}):
            print(f"\n{env_id}, {budget} steps: success rate (stochastic), median / IQM [bootstrap 95% CI of the IQM]")
            for method in METHODS:
                values = np.array(
                    [r["success"] for r in rows if (r["env"], r["timesteps"], r["method"]) == (env_id, budget, method)]
                )
                if len(values) == 0:
                    continue
                lo, hi = bootstrap_ci(values, iqm)
                seconds = np.mean([r["seconds"] for r in rows if (r["env"], r["method"]) == (env_id, method)])
                print(f"  {method:<22} n={len(values)}  median {np.median(values):.2f}  IQM {iqm(values):.2f} "
                      f"[{lo:.2f}, {hi:.2f}]  per seed {np.round(values, 2).tolist()}  ({seconds:.0f} s / run)")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Primitives-FourRoomsOpposite-v0")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--out", default="benchmarks/results/recurrent_memory.jsonl")
    parser.add_argument("--report", metavar="JSONL", help="only print the summary of a results file")
    args = parser.parse_args()
    if args.report:
        report(args.report)
        return
    th.set_num_threads(1)
    done = set()
    if os.path.exists(args.out):
        with open(args.out) as f:
            done = {(r["env"], r["method"], r["seed"], r["timesteps"]) for r in map(json.loads, f)}
    for seed in args.seeds:
        for method in args.methods:
            if (args.env, method, seed, args.timesteps) in done:
                continue
            row = run(args.env, method, seed, args.timesteps, args.eval_episodes)
            print(json.dumps(row), flush=True)
            with open(args.out, "a") as f:
                f.write(json.dumps(row) + "\n")
    report(args.out)


if __name__ == "__main__":
    main()
