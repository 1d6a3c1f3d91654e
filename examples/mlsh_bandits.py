"""MLSH (Frans et al. 2018) on the 2D moving **bandits**: shared sub-policies, a fresh master per task.

``MLSHPPO`` is meta-trained over tasks (a task fixes which of the two points is correct; the positions are drawn per
episode): for each task the master is re-initialised, trained alone for ``warmup_time`` rollouts, then with the two
sub-policies for ``train_time`` rollouts. Afterwards, for each task, a fresh master is trained alone (sub-policies
frozen) for a small budget and evaluated (deterministic), with the share of steps each sub-policy acted: after
meta-training, each sub-policy should go to one point and the master only has to pick the right one.

    python examples/mlsh_bandits.py                       # ~3 min on one core
    python examples/mlsh_bandits.py --meta-tasks 200 --seeds 0 1 2
"""

import numpy as np
from _common import parse, parser, write_json
from stable_baselines3.common.env_util import make_vec_env

from sb3_primitives.envs.bandits import MovingBanditsEnv
from sb3_primitives.mlsh import MLSHPPO, FixedTask, subpolicy_usage_statistics


def evaluate(model: MLSHPPO, task: int, episodes: int, seed: int) -> tuple[float, dict[str, float]]:
    """Mean deterministic return on ``task`` and the sub-policy usage over the evaluation steps."""
    env = make_vec_env(MovingBanditsEnv, n_envs=1, seed=seed, env_kwargs=dict(task=task))
    obs, state, start = env.reset(), None, np.ones(1, dtype=bool)
    returns, current, chosen = [], 0.0, []
    while len(returns) < episodes:
        action, state = model.predict(obs, state=state, episode_start=start, deterministic=True)
        chosen.append(int(state[0][0]))
        obs, reward, start, _ = env.step(action)
        current += float(reward[0])
        if start[0]:
            returns.append(current)
            current = 0.0
    return float(np.mean(returns)), subpolicy_usage_statistics(np.array(chosen), model.policy.n_subpolicies)


def main() -> None:
    p = parser(__doc__, timesteps=4_000, eval_episodes=50)
    p.add_argument("--meta-tasks", type=int, default=100, help="meta-training tasks (default %(default)s)")
    args = parse(p)
    n_envs = 16 if not args.smoke else 2
    meta_tasks = 2 if args.smoke else args.meta_tasks
    report = dict(runs=[])
    for seed in args.seeds:
        env = make_vec_env(MovingBanditsEnv, n_envs=n_envs, seed=seed)
        model = MLSHPPO(
            "MlpPolicy", env, n_steps=50, batch_size=200, learning_rate=1e-3, master_learning_rate=1e-2,
            gae_lambda=0.98, macro_duration=10, warmup_time=3, train_time=3, seed=seed, verbose=args.verbose,
            policy_kwargs=dict(n_subpolicies=2, net_arch=[64, 64], master_net_arch=[32, 32]),
        )  # fmt: skip
        model.learn_tasks(meta_tasks)
        print(f"seed {seed}: meta-trained over {meta_tasks} tasks ({model.num_timesteps} steps)")
        rollouts = max(1, args.timesteps // (50 * n_envs))
        model.warmup_time, model.train_time = rollouts, 0  # a fresh master, sub-policies frozen
        run = dict(seed=seed, meta_tasks=meta_tasks, adapt_steps=rollouts * 50 * n_envs, tasks=[])
        for task in (0, 1):
            model.task_distribution = FixedTask(task)
            model.learn(rollouts * 50 * n_envs)
            mean_return, usage = evaluate(model, task, args.eval_episodes, seed + 1000)
            shares = ", ".join(f"{usage[f'usage_{k}']:.2f}" for k in range(model.policy.n_subpolicies))
            print(f"  task {task} (point {task} correct): return {mean_return:.1f} / 50, sub-policy usage [{shares}]")
            run["tasks"].append(dict(task=task, mean_return=mean_return, usage=usage))
        report["runs"].append(run)
    write_json(args.json, report)


if __name__ == "__main__":
    main()
