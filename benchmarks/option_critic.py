"""Option-Critic (``OptionCriticPPO``) against flat SB3 PPO on Four-rooms with a goal switch, and their throughput.

The result shape of Bacon, Harb & Precup 2017 (sec. 5.1, fig. 4): one fixed goal in the east doorway (the hallway
between the two right rooms, cell (7, 9) of the 13x13 map); after ``--switch-episodes`` episodes (counted over all
envs) the goal moves to a random cell of the lower-right room (drawn per seed, the same cell for every method). The
goal is set on each env's next reset (:class:`GoalSwitch`, a wrapper whose ``move_goal`` the callback calls through
``VecEnv.env_method``). Curves: steps per episode (lower is better; 300 = time limit) against the episode index, in
bins of ``--bin`` episodes, mean over seeds with 95% percentile-bootstrap intervals (2000 resamples of the seeds).
Summary per method: mean steps per episode in the ``--window`` episodes before and after the switch, and the
difference after - before (the cost of the switch), each with its bootstrap interval.

Methods (same rollout / optimiser settings, ``COMMON``): ``ppo`` (stable_baselines3 PPO, MlpPolicy 64x64) and
``option_critic`` (OptionCriticPPO, 4 options, softmax policy over options, xi = 0.01, 64x64 networks); ``--methods``
adds ``option_critic_egreedy`` (epsilon-greedy over Q_Omega).

Throughput: every training run logs its steps / s (whole ``learn``, updates included); the ``throughput`` section
also times each method alone on the same machine, in alternating order, ``--throughput-steps`` steps,
``--throughput-reps`` times (median), one torch thread.

    nohup nice -n 10 python benchmarks/option_critic.py --seeds 8 > logs/option_critic.log 2>&1 &
    python benchmarks/option_critic.py --quick        # 2 seeds, short: checks the script
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_primitives.envs import FourRoomsEnv
from sb3_primitives.option_critic import OptionCriticPPO

RESULTS = os.path.join(os.path.dirname(__file__), "results")
FIRST_GOAL = (7, 9)  # the east doorway
LOWER_RIGHT = [(r, c) for r in range(8, 12) for c in range(7, 12)]  # the lower-right room's cells
COMMON: dict[str, Any] = dict(
    n_steps=128, batch_size=256, n_epochs=4, learning_rate=1e-3, gamma=0.99, gae_lambda=0.95, ent_coef=0.01
)
METHODS: dict[str, tuple[type, dict[str, Any]]] = {
    "ppo": (PPO, dict(policy_kwargs=dict(net_arch=[64, 64]))),
    "option_critic": (OptionCriticPPO, dict(termination_reg=0.01, policy_kwargs=dict(n_options=4, net_arch=[64, 64]))),
    "option_critic_egreedy": (
        OptionCriticPPO,
        dict(termination_reg=0.01, policy_kwargs=dict(n_options=4, net_arch=[64, 64], option_policy="epsilon_greedy")),
    ),
}


class GoalSwitch(gym.Wrapper):
    """Four-rooms with a movable goal set: :meth:`move_goal` takes effect at the next reset."""

    def move_goal(self, cell: tuple[int, int]) -> None:
        env = self.env.unwrapped
        assert isinstance(env, FourRoomsEnv)
        env.goals = (tuple(cell),)
        env.goal_states = np.array([env.cell_to_state[tuple(cell)]], dtype=np.int64)


class GoalSwitchCallback(BaseCallback):
    """Records every episode's length; moves the goal after ``switch_episodes`` episodes, stops after ``total``."""

    def __init__(self, switch_episodes: int, total_episodes: int, second_goal: tuple[int, int]) -> None:
        super().__init__()
        self.switch_episodes, self.total_episodes, self.second_goal = switch_episodes, total_episodes, second_goal
        self.lengths: list[int] = []
        self.goals: list[tuple[int, int]] = []
        self.switched_at: int | None = None

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done and "episode" in info:
                self.lengths.append(int(info["episode"]["l"]))
        if self.switched_at is None and len(self.lengths) >= self.switch_episodes:
            self.training_env.env_method("move_goal", self.second_goal)
            self.switched_at = len(self.lengths)
        return len(self.lengths) < self.total_episodes


def make_env(seed: int, n_envs: int):
    return make_vec_env(FourRoomsEnv, n_envs=n_envs, seed=seed, env_kwargs=dict(goals=[FIRST_GOAL]), wrapper_class=GoalSwitch)


def run(method: str, seed: int, args: argparse.Namespace) -> dict[str, Any]:
    cls, kwargs = METHODS[method]
    second_goal = LOWER_RIGHT[np.random.default_rng(1000 + seed).integers(len(LOWER_RIGHT))]
    env = make_env(seed, args.n_envs)
    model = cls("MlpPolicy", env, seed=seed, device="cpu", **COMMON, **kwargs)
    callback = GoalSwitchCallback(args.switch_episodes, 2 * args.switch_episodes, second_goal)
    start = time.perf_counter()
    model.learn(args.max_steps, callback=callback)
    seconds = time.perf_counter() - start
    env.close()
    return dict(
        method=method,
        seed=seed,
        second_goal=list(second_goal),
        lengths=callback.lengths,
        switched_at=callback.switched_at,
        timesteps=model.num_timesteps,
        seconds=seconds,
        steps_per_second=model.num_timesteps / seconds,
    )


def throughput(methods: list[str], steps: int, reps: int, n_envs: int) -> dict[str, Any]:
    times: dict[str, list[float]] = {m: [] for m in methods}
    for rep in range(reps):
        for method in methods if rep % 2 == 0 else methods[::-1]:
            cls, kwargs = METHODS[method]
            env = make_env(rep, n_envs)
            model = cls("MlpPolicy", env, seed=rep, device="cpu", **COMMON, **kwargs)
            start = time.perf_counter()
            model.learn(steps)
            times[method].append(model.num_timesteps / (time.perf_counter() - start))
            env.close()
    return {m: dict(steps_per_second=float(np.median(v)), runs=v) for m, v in times.items()}


def bootstrap_ci(values: np.ndarray, n_resamples: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95% percentile-bootstrap interval of the mean over the first axis (seeds)."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(len(values), size=(n_resamples, len(values)))
    means = values[idx].mean(axis=1)
    return float(np.percentile(means, 2.5, axis=0)), float(np.percentile(means, 97.5, axis=0))


def summarise(runs: list[dict[str, Any]], args: argparse.Namespace) -> dict[str, Any]:
    n_bins = 2 * args.switch_episodes // args.bin
    out: dict[str, Any] = {}
    for method in dict.fromkeys(r["method"] for r in runs):
        mine = [r for r in runs if r["method"] == method]
        complete = [r for r in mine if len(r["lengths"]) >= 2 * args.switch_episodes]
        curves = np.array(
            [np.asarray(r["lengths"][: n_bins * args.bin], float).reshape(n_bins, args.bin).mean(1) for r in complete]
        )
        w, s = args.window, args.switch_episodes
        before = np.array([np.mean(r["lengths"][s - w : s]) for r in complete])
        after = np.array([np.mean(r["lengths"][r["switched_at"] : r["switched_at"] + w]) for r in complete])
        lows, highs = zip(*(bootstrap_ci(curves[:, b]) for b in range(n_bins))) if len(complete) else ((), ())
        out[method] = dict(
            n_seeds=len(complete),
            incomplete_seeds=[r["seed"] for r in mine if r not in complete],
            curve_mean=curves.mean(0).tolist() if len(complete) else [],
            curve_ci=[list(lows), list(highs)],
            before=float(before.mean()) if len(complete) else None,
            before_ci=bootstrap_ci(before) if len(complete) else None,
            after=float(after.mean()) if len(complete) else None,
            after_ci=bootstrap_ci(after) if len(complete) else None,
            switch_cost=float((after - before).mean()) if len(complete) else None,
            switch_cost_ci=bootstrap_ci(after - before) if len(complete) else None,
            steps_per_second=float(np.median([r["steps_per_second"] for r in mine])),
        )
    # paired by seed (same second goal): after-switch steps per episode minus PPO's
    ppo = {r["seed"]: r for r in runs if r["method"] == "ppo" and len(r["lengths"]) >= 2 * args.switch_episodes}
    for method, s in out.items():
        pairs = [
            (r, ppo[r["seed"]])
            for r in runs
            if r["method"] == method and method != "ppo" and r["seed"] in ppo and len(r["lengths"]) >= 2 * args.switch_episodes
        ]
        if pairs:
            w = args.window
            diff = np.array(
                [
                    np.mean(a["lengths"][a["switched_at"] : a["switched_at"] + w])
                    - np.mean(b["lengths"][b["switched_at"] : b["switched_at"] + w])
                    for a, b in pairs
                ]
            )
            s["after_minus_ppo"] = float(diff.mean())
            s["after_minus_ppo_ci"] = bootstrap_ci(diff)
            s["seeds_faster_than_ppo"] = int((diff < 0).sum())
    return out


def report(summary: dict[str, Any], speed: dict[str, Any], args: argparse.Namespace) -> str:
    w = args.window
    lines = [
        f"Four-rooms goal switch after {args.switch_episodes} episodes ({args.n_envs} envs); "
        "steps per episode, mean over seeds [95% bootstrap CI]",
        f"{'method':<24}{'seeds':>6}  {'last ' + str(w) + ' before':>22}  {'first ' + str(w) + ' after':>22}  "
        f"{'after - before':>22}  {'train steps/s':>14}",
    ]
    for method, s in summary.items():
        if not s["n_seeds"]:
            lines.append(f"{method:<24}{0:>6}  (no seed completed {2 * args.switch_episodes} episodes)")
            continue

        def cell(mean: float, ci: tuple[float, float]) -> str:
            return f"{mean:6.1f} [{ci[0]:6.1f}, {ci[1]:6.1f}]"

        lines.append(
            f"{method:<24}{s['n_seeds']:>6}  {cell(s['before'], s['before_ci']):>22}  {cell(s['after'], s['after_ci']):>22}  "
            f"{cell(s['switch_cost'], s['switch_cost_ci']):>22}  {s['steps_per_second']:>14.0f}"
        )
    for method, s in summary.items():
        if "after_minus_ppo" in s:
            low, high = s["after_minus_ppo_ci"]
            lines.append(
                f"{method}: first {w} after the switch minus PPO's, paired by seed: {s['after_minus_ppo']:.1f} "
                f"[{low:.1f}, {high:.1f}] steps per episode; fewer steps than PPO in {s['seeds_faster_than_ppo']} of "
                f"{s['n_seeds']} seeds"
            )
    lines.append("")
    lines.append(
        f"Throughput alone ({args.throughput_steps} steps, median of {args.throughput_reps}, 1 torch thread, "
        "learn() incl. updates):"
    )
    base = speed.get("ppo", {}).get("steps_per_second")
    for method, s in speed.items():
        ratio = f"  ({s['steps_per_second'] / base:.2f}x PPO)" if base else ""
        lines.append(f"  {method:<24}{s['steps_per_second']:8.0f} steps/s{ratio}")
    return "\n".join(lines)


def plot(summary: dict[str, Any], args: argparse.Namespace, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for method, s in summary.items():
        if not s["n_seeds"]:
            continue
        x = (np.arange(len(s["curve_mean"])) + 0.5) * args.bin
        ax.plot(x, s["curve_mean"], label=f"{method} ({s['n_seeds']} seeds)")
        ax.fill_between(x, s["curve_ci"][0], s["curve_ci"][1], alpha=0.25)
    ax.axvline(args.switch_episodes, color="k", ls="--", lw=1, label="goal moved")
    ax.set_xlabel("episode")
    ax.set_ylabel(f"steps per episode (mean of {args.bin})")
    ax.set_yscale("log")
    ax.set_title("Four-rooms, goal moved (Bacon et al. 2017 fig. 4 setting)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--methods", nargs="+", default=["ppo", "option_critic"], choices=list(METHODS))
    parser.add_argument("--switch-episodes", type=int, default=1000)
    parser.add_argument("--max-steps", type=int, default=400_000, help="step cap per run (a run stops at 2x switch episodes)")
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--bin", type=int, default=50)
    parser.add_argument("--window", type=int, default=200)
    parser.add_argument("--throughput-steps", type=int, default=20_480)
    parser.add_argument("--throughput-reps", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="2 seeds, 200-episode phases: checks the script")
    parser.add_argument("--prefix", default=os.path.join(RESULTS, "option_critic_fourrooms"))
    parser.add_argument(
        "--from-runs",
        action="store_true",
        help="no training: recompute the summary from PREFIX_runs.json (and PREFIX.json's throughput)",
    )
    args = parser.parse_args(argv)
    if args.from_runs:
        with open(args.prefix + "_runs.json") as file:
            saved = json.load(file)
        with open(args.prefix + ".json") as file:
            speed = json.load(file)["throughput"]
        for key, value in saved["config"].items():
            if key not in ("from_runs", "prefix"):
                setattr(args, key, value)
        finish(saved["runs"], speed, args)
        return
    if args.quick:
        args.seeds, args.switch_episodes, args.bin, args.window = 2, 200, 20, 50
        args.throughput_steps, args.throughput_reps = 4096, 1
    th.set_num_threads(1)
    runs: list[dict[str, Any]] = []
    for seed in range(args.seeds):
        for method in args.methods:
            result = run(method, seed, args)
            runs.append(result)
            print(
                f"{method} seed {seed}: {len(result['lengths'])} episodes, {result['timesteps']} steps, "
                f"{result['steps_per_second']:.0f} steps/s",
                flush=True,
            )
            with open(args.prefix + "_runs.json", "w") as file:
                json.dump(dict(config=vars(args), runs=runs), file)
    speed = throughput(args.methods, args.throughput_steps, args.throughput_reps, args.n_envs)
    finish(runs, speed, args)


def finish(runs: list[dict[str, Any]], speed: dict[str, Any], args: argparse.Namespace) -> None:
    summary = summarise(runs, args)
    text = report(summary, speed, args)
    print(text)
    config = dict(
        vars(args), common=COMMON, methods={m: METHODS[m][1] for m in args.methods}, first_goal=FIRST_GOAL, python=sys.version
    )
    with open(args.prefix + ".json", "w") as file:
        json.dump(dict(config=config, summary=summary, throughput=speed), file, indent=1, default=str)
    with open(args.prefix + ".txt", "w") as file:
        file.write(text + "\n")
    plot(summary, args, args.prefix + ".png")


if __name__ == "__main__":
    main()
