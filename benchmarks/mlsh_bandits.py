"""MLSH's qualitative result on the 2D moving bandits (Frans et al. 2018, §6.1, Fig. 3).

After meta-training ``MLSHPPO`` over tasks (task = which of the two points is correct, fixed for a task while the
positions are drawn per episode), a **fresh master** on a task trains alone (sub-policies frozen: warm-up only) for a
small budget; a **flat SB3 PPO** learner from scratch gets the same budget on the same task. Both are then evaluated
(deterministic, ``--eval-episodes`` episodes per task); per seed the score is the mean episode return over both tasks.
Reported: the mean over seeds with a 95% bootstrap CI, per method, and of the paired difference.

    python benchmarks/mlsh_bandits.py --seeds 5 --jobs 2 --out benchmarks/results/mlsh_bandits   # ~20 min, 2 cores

By default meta-training is one task at a time (MLSH's schedule for one group of workers); with one task at a time a
sub-policy can stay unused (the master never picks it), so ``subpolicy_returns`` (return of each sub-policy alone,
per task) is reported too. ``--task-groups G`` runs MLSH's concurrent task groups (``MLSHPPO(n_task_groups=G)``: the
``--n-envs`` envs in G groups, each on its own task with its own master and a staggered schedule, the sub-policy
gradients averaged over the groups in their joint phase) for the same total frames (``--meta-tasks`` task cycles of
every group, each group with ``n_envs / G`` envs); the fresh master is then a one-group ``MLSHPPO`` with the
meta-trained sub-policies.

    python benchmarks/mlsh_bandits.py --seeds 5 --jobs 2 --task-groups 2 --out benchmarks/results/mlsh_bandits_groups

Writes ``<out>.json`` (config, per-seed numbers, summary) and ``<out>.txt`` (the summary), and ``<out>.png`` when
matplotlib is installed.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
from functools import partial
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_primitives.envs.bandits import MovingBanditsEnv
from sb3_primitives.mlsh import MLSHPPO, BalancedTasks, FixedTask

TASKS = (0, 1)


def bootstrap_ci(values: np.ndarray, n_resamples: int = 10_000, seed: int = 0) -> tuple[float, float]:
    """95% percentile bootstrap interval of the mean."""
    rng = np.random.default_rng(seed)
    values = np.asarray(values, dtype=np.float64)
    means = rng.choice(values, size=(n_resamples, len(values)), replace=True).mean(1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def evaluate(model: Any, task: int, episodes: int, seed: int, force: int | None = None, deterministic: bool = True) -> float:
    """
    Mean return of deterministic (or stochastic) episodes on ``task`` (MLSHPPO holds sub-policies through predict's
    state); ``force=k``: sub-policy k acts throughout (the master never chooses).
    """
    env = make_vec_env(MovingBanditsEnv, n_envs=min(episodes, 10), seed=seed, env_kwargs=dict(task=task))
    obs: Any = env.reset()
    returns: list[float] = []
    current = np.zeros(env.num_envs)
    state = None
    starts = np.ones(env.num_envs, dtype=bool)
    while len(returns) < episodes:
        if isinstance(model, MLSHPPO) and force is not None:
            held = (np.full(env.num_envs, force), np.full(env.num_envs, 10**9))
            actions, _ = model.predict(
                obs, state=held, episode_start=np.zeros(env.num_envs, dtype=bool), deterministic=deterministic
            )
        elif isinstance(model, MLSHPPO):
            actions, state = model.predict(obs, state=state, episode_start=starts, deterministic=deterministic)
        else:
            actions, _ = model.predict(obs, deterministic=deterministic)
        obs, rewards, dones, _ = env.step(actions)
        current += rewards
        for i in np.flatnonzero(dones):
            returns.append(float(current[i]))
            current[i] = 0.0
        starts = dones
    return float(np.mean(returns[:episodes]))


class Routing(BaseCallback):
    """The masters' choices per task: decisions of sub-policy k in the rollouts of groups on task j (``counts[j][k]``)."""

    def __init__(self) -> None:
        super().__init__()
        self.counts = np.zeros((len(TASKS), 2))

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        model, buffer = self.model, self.model.rollout_buffer
        groups = model.n_task_groups
        tasks = model.group_tasks if groups > 1 else [model.current_task]
        for g, task in enumerate(tasks):
            cols = buffer.env_groups == g if groups > 1 else slice(None)
            chosen = buffer.chosen[:, cols][buffer.decisions[:, cols]]
            self.counts[int(task)] += np.bincount(chosen.astype(np.int64), minlength=2)


def mlsh_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    return dict(
        n_steps=50,
        batch_size=args.batch_size,
        master_batch_size=64,
        n_epochs=10,
        learning_rate=args.sub_lr,
        master_learning_rate=args.master_lr,
        gamma=0.99,
        gae_lambda=0.98,
        macro_duration=10,
        master_random_prob=args.master_random_prob,
        ent_coef=args.ent_coef,
        subpolicy_weighting=args.subpolicy_weighting,
        policy_kwargs=dict(n_subpolicies=2, net_arch=[64, 64], master_net_arch=[32, 32]),
    )


def adaptation_rollouts(args: argparse.Namespace) -> int:
    """:return: the fresh learners' whole rollouts of ``50 * n_envs`` steps within ``--adapt-budget`` (at least 1)"""
    rollouts = args.adapt_budget // (50 * args.n_envs)
    if rollouts < 1:
        raise SystemExit(f"--adapt-budget {args.adapt_budget} is less than one rollout (50 x --n-envs {args.n_envs} steps)")
    return rollouts


def run_seed(args: argparse.Namespace, seed: int) -> dict[str, Any]:
    th.manual_seed(seed)
    budget_rollouts = adaptation_rollouts(args)
    out: dict[str, Any] = dict(seed=seed)
    start = time.time()
    env = make_vec_env(MovingBanditsEnv, n_envs=args.n_envs, seed=seed)
    groups = args.task_groups
    tasks = BalancedTasks() if args.tasks == "balanced" else None
    mlsh = MLSHPPO(
        "MlpPolicy",
        env,
        warmup_time=args.warmup,
        train_time=args.train,
        seed=seed,
        n_task_groups=groups,
        task_distribution=tasks,
        **mlsh_kwargs(args),
    )
    curve = []  # mean training episode return at the end of each meta-training task (last 100 episodes)
    routing = Routing()  # over the second half of meta-training
    for i in range(args.meta_tasks):
        late = i >= args.meta_tasks // 2
        mlsh.learn(mlsh.timesteps_per_task, reset_num_timesteps=i == 0, callback=routing if late else None)
        curve.append(float(np.mean([info["r"] for info in mlsh.ep_info_buffer or []])))
    out["meta_curve"] = curve
    # share of the masters' decisions (warm-up and joint, random picks included) per task and sub-policy
    out["routing"] = (routing.counts / routing.counts.sum(1, keepdims=True).clip(min=1)).round(3).tolist()
    # what each sub-policy does alone: return of sub-policy k on task j
    out["subpolicy_returns"] = [[evaluate(mlsh, task, 20, seed + 2000, force=k) for task in TASKS] for k in range(2)]
    best = np.max(out["subpolicy_returns"], axis=0)
    out["best_subpolicy_per_task"] = np.argmax(out["subpolicy_returns"], axis=0).tolist()
    out["split"] = bool((best >= 25).all() and len(set(out["best_subpolicy_per_task"])) == len(TASKS))
    # the same, acting stochastically (as in training)
    stochastic = [[evaluate(mlsh, task, 20, seed + 2000, force=k, deterministic=False) for task in TASKS] for k in range(2)]
    out["subpolicy_returns_stochastic"] = stochastic
    out["best_subpolicy_per_task_stochastic"] = np.argmax(stochastic, axis=0).tolist()
    out["split_stochastic"] = bool(
        (np.max(stochastic, axis=0) >= 25).all() and len(set(out["best_subpolicy_per_task_stochastic"])) == len(TASKS)
    )
    out["meta_train_s"] = time.time() - start
    out["meta_timesteps"] = mlsh.num_timesteps
    # adaptation: a fresh master per task, master-only updates (warm-up) for the budget
    if groups > 1:  # a one-group MLSHPPO with the meta-trained sub-policies (its master is re-initialised per task)
        meta = mlsh
        mlsh = MLSHPPO("MlpPolicy", meta.env, warmup_time=budget_rollouts, train_time=0, seed=seed, **mlsh_kwargs(args))
        mlsh.policy.load_state_dict(meta.policy.state_dict(), strict=False)  # (no group masters 1..G-1 there)
    mlsh.warmup_time, mlsh.train_time = budget_rollouts, 0
    mlsh_scores, flat_scores = [], []
    for task in TASKS:
        mlsh.task_distribution = FixedTask(task)
        mlsh.learn(budget_rollouts * 50 * args.n_envs)
        mlsh_scores.append(evaluate(mlsh, task, args.eval_episodes, seed + 1000))
        flat_env = make_vec_env(MovingBanditsEnv, n_envs=args.n_envs, seed=seed, env_kwargs=dict(task=task))
        flat = PPO(
            "MlpPolicy",
            flat_env,
            n_steps=50,
            batch_size=args.batch_size,
            n_epochs=10,
            learning_rate=args.flat_lr,
            gamma=0.99,
            gae_lambda=0.98,
            ent_coef=args.ent_coef,
            policy_kwargs=dict(net_arch=[64, 64]),
            seed=seed,
        )
        flat.learn(budget_rollouts * 50 * args.n_envs)
        flat_scores.append(evaluate(flat, task, args.eval_episodes, seed + 1000))
    out["mlsh_per_task"], out["flat_per_task"] = mlsh_scores, flat_scores
    out["mlsh"], out["flat"] = float(np.mean(mlsh_scores)), float(np.mean(flat_scores))
    out["total_s"] = time.time() - start
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=5, help="number of seeds")
    parser.add_argument("--first-seed", type=int, default=0, help="seeds first-seed .. first-seed + seeds - 1")
    parser.add_argument("--n-envs", type=int, default=16)
    parser.add_argument("--meta-tasks", type=int, default=80)
    parser.add_argument("--warmup", type=int, default=3, help="master-only updates per meta-training task")
    parser.add_argument("--train", type=int, default=3, help="joint updates per meta-training task")
    parser.add_argument("--adapt-budget", type=int, default=4000, help="env steps of the fresh learner per task")
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--batch-size", type=int, default=200)
    parser.add_argument("--sub-lr", type=float, default=1e-3)
    parser.add_argument("--master-lr", type=float, default=1e-2)
    parser.add_argument("--flat-lr", type=float, default=1e-3)
    parser.add_argument("--ent-coef", type=float, default=0.0)
    parser.add_argument("--master-random-prob", type=float, default=0.1)
    parser.add_argument(
        "--subpolicy-weighting",
        choices=("mean", "share"),
        default="mean",
        help="MLSHPPO subpolicy_weighting: mean (MLSH: each sub-policy's loss a mean over its own samples) or share",
    )
    parser.add_argument(
        "--tasks",
        choices=("uniform", "balanced"),
        default="uniform",
        help="meta-training task draws: uniform (UniformTasks, MLSH's) or balanced across the groups (BalancedTasks)",
    )
    parser.add_argument("--task-groups", type=int, default=1, help="MLSH's concurrent task groups (n_task_groups)")
    parser.add_argument("--jobs", type=int, default=1, help="seeds run in parallel processes")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", default="benchmarks/results/mlsh_bandits")
    args = parser.parse_args(argv)
    th.set_num_threads(args.threads)
    adaptation_rollouts(args)  # refuse a budget below one rollout before any training
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    results = []  # each seed's JSON printed as it is done (in seed order), so a stopped run keeps what it did
    if args.jobs > 1:
        with multiprocessing.get_context("spawn").Pool(
            args.jobs, initializer=th.set_num_threads, initargs=(args.threads,)
        ) as pool:
            for result in pool.imap(partial(run_seed, args), seeds):
                results.append(result)
                print(json.dumps(result), flush=True)
    else:
        for seed in seeds:
            results.append(run_seed(args, seed))
            print(json.dumps(results[-1]), flush=True)
    mlsh = np.array([r["mlsh"] for r in results])
    flat = np.array([r["flat"] for r in results])
    summary: dict[str, Any] = dict(
        mlsh_mean=float(mlsh.mean()),
        mlsh_ci95=bootstrap_ci(mlsh),
        flat_mean=float(flat.mean()),
        flat_ci95=bootstrap_ci(flat),
        diff_mean=float((mlsh - flat).mean()),
        diff_ci95=bootstrap_ci(mlsh - flat),
        mlsh_higher_in_seeds=int((mlsh > flat).sum()),
        seeds_both_tasks_covered=int(sum((np.max(r["subpolicy_returns"], axis=0) >= 25).all() for r in results)),
        seeds_split=int(sum(r["split"] for r in results)),
        seeds_split_stochastic=int(sum(r.get("split_stochastic", False) for r in results)),
        n_seeds=len(results),
    )
    lines = [
        "MLSH vs flat PPO on Primitives-MovingBandits-v0 (fixed-task adaptation, deterministic eval return, max 50)",
        f"meta-training ({args.task_groups} task group{'s' if args.task_groups > 1 else ''} of "
        f"{args.n_envs // args.task_groups} envs): {args.meta_tasks} tasks (per group) x "
        f"({args.warmup} warm-up + {args.train} joint) rollouts x "
        f"{50 * args.n_envs} steps = {results[0]['meta_timesteps']} steps; adaptation budget "
        f"{adaptation_rollouts(args) * 50 * args.n_envs} steps (whole rollouts within {args.adapt_budget}) per task; "
        f"{args.eval_episodes} eval episodes per task; {len(results)} seeds; bootstrap 95% CI; "
        f"subpolicy_weighting={args.subpolicy_weighting!r}, tasks={args.tasks!r}",
        f"MLSH fresh master: {summary['mlsh_mean']:.2f} [{summary['mlsh_ci95'][0]:.2f}, {summary['mlsh_ci95'][1]:.2f}]",
        f"flat PPO (scratch): {summary['flat_mean']:.2f} [{summary['flat_ci95'][0]:.2f}, {summary['flat_ci95'][1]:.2f}]",
        f"difference: {summary['diff_mean']:.2f} [{summary['diff_ci95'][0]:.2f}, {summary['diff_ci95'][1]:.2f}]; "
        f"MLSH higher in {summary['mlsh_higher_in_seeds']}/{len(results)} seeds",
        "best sub-policy alone per task (task 0, task 1) per seed: "
        + "; ".join(str(np.max(r["subpolicy_returns"], axis=0).round(1).tolist()) for r in results)
        + f" (both tasks covered by a sub-policy (>= 25) in {summary['seeds_both_tasks_covered']}/{len(results)} seeds)",
        "best sub-policy (task 0, task 1) per seed: "
        + "; ".join(str(r["best_subpolicy_per_task"]) for r in results)
        + f" (split between the tasks, both >= 25: {summary['seeds_split']}/{len(results)} seeds)",
        "acting stochastically, best sub-policy alone per task (task 0, task 1) per seed: "
        + "; ".join(str(np.max(r["subpolicy_returns_stochastic"], axis=0).round(1).tolist()) for r in results)
        + "; which: "
        + "; ".join(str(r["best_subpolicy_per_task_stochastic"]) for r in results)
        + f" (split, both >= 25: {summary['seeds_split_stochastic']}/{len(results)} seeds)",
        "masters' decisions per task, share of sub-policy 0 (task 0, task 1), second half of meta-training: "
        + "; ".join(str([round(row[0], 2) for row in r["routing"]]) for r in results),
        "fresh master per seed (MLSH, flat): "
        + "; ".join(f"({r['mlsh']:.1f}, {r['flat']:.1f})" for r in results),
    ]
    text = "\n".join(lines)
    print(text)
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out + ".json", "w") as f:
        json.dump(dict(config=vars(args), command=" ".join(sys.argv), seeds=results, summary=summary), f, indent=2)
    with open(args.out + ".txt", "w") as f:
        f.write(text + "\n")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return 0
    fig, ax = plt.subplots(figsize=(4, 3))
    for i, (name, values) in enumerate((("MLSH (fresh master)", mlsh), ("flat PPO (scratch)", flat))):
        low, high = bootstrap_ci(values)
        ax.bar(i, values.mean(), yerr=[[values.mean() - low], [high - values.mean()]], capsize=6, color=f"C{i}", label=name)
        ax.scatter(np.full(len(values), i) + np.linspace(-0.15, 0.15, len(values)), values, color="k", s=10, zorder=3)
    ax.set_xticks([0, 1], ["MLSH\n(fresh master)", "flat PPO\n(scratch)"])
    ax.legend(loc="upper right", fontsize=7)
    ax.set_ylabel(f"eval return after {adaptation_rollouts(args) * 50 * args.n_envs} steps")
    ax.set_title("Moving bandits, new task" + (f" ({args.task_groups} task groups)" if args.task_groups > 1 else ""))
    fig.tight_layout()
    fig.savefig(args.out + ".png", dpi=120)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
