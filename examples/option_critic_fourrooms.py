"""Option-Critic on Four-rooms with a moved goal (Bacon, Harb & Precup 2017, sec. 5.1 and fig. 4), against flat PPO.

Option-Critic's own first result: the goal sits in the east doorway (the hallway between the two right rooms); after
``--switch-episodes`` episodes (paper: 1000) it moves to a random cell of the lower-right room. The paper's claim is
about the shape of the curves: options learned on the first goal let the agent adapt faster to the second one than a
flat learner (fewer steps per episode right after the switch). Here: ``OptionCriticPPO`` (PPOC, 4 options, softmax
policy over options, termination regularizer 0.01) against stock ``stable_baselines3.PPO`` with the same rollout and
optimiser settings, both acting as in training; the goal is an env attribute that a callback moves (through the
:class:`GoalSwitch` wrapper) once the episode count is reached, effective at each env's next reset.

Printed per method: steps per episode over the last ``--window`` episodes before the switch and the first
``--window`` after, and the option usage. ``benchmarks/option_critic.py`` runs the same experiment over many seeds with
bootstrap intervals, the curves' plot and the throughput.

    python examples/option_critic_fourrooms.py
    python examples/option_critic_fourrooms.py --seeds 0 1 2 3 4 --switch-episodes 1000 --json logs/oc_fourrooms.json
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import stable_baselines3 as sb3
from _common import Timer, mean_std, parse, parser, write_json
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_primitives.envs import FourRoomsEnv
from sb3_primitives.option_critic import OptionCriticPPO, option_usage_statistics

EAST_DOORWAY = (7, 9)
LOWER_RIGHT_ROOM = [(r, c) for r in range(8, 12) for c in range(7, 12)]
PPO_KWARGS: dict[str, Any] = dict(
    n_steps=128, batch_size=256, n_epochs=4, learning_rate=1e-3, gamma=0.99, gae_lambda=0.95, ent_coef=0.01
)


class GoalSwitch(gym.Wrapper):
    """Four-rooms with a movable goal: :meth:`move_goal` sets the goal the next reset draws."""

    def move_goal(self, cell: tuple[int, int]) -> None:
        env = self.env.unwrapped
        assert isinstance(env, FourRoomsEnv)
        env.goals = (tuple(cell),)
        env.goal_states = np.array([env.cell_to_state[tuple(cell)]], dtype=np.int64)


class MoveGoalAfter(BaseCallback):
    """Episode lengths; moves the goal after ``switch_episodes`` episodes; stops after twice as many."""

    def __init__(self, switch_episodes: int, second_goal: tuple[int, int]) -> None:
        super().__init__()
        self.switch_episodes, self.second_goal = switch_episodes, second_goal
        self.lengths: list[int] = []
        self.switched_at: int | None = None
        self.usage: list[dict[str, float]] = []

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done and "episode" in info:
                self.lengths.append(int(info["episode"]["l"]))
        if self.switched_at is None and len(self.lengths) >= self.switch_episodes:
            self.training_env.env_method("move_goal", self.second_goal)
            self.switched_at = len(self.lengths)
        return len(self.lengths) < 2 * self.switch_episodes

    def _on_rollout_end(self) -> None:
        if isinstance(self.model, OptionCriticPPO):  # the buffer still has its (n_steps, n_envs) layout here
            self.usage.append(option_usage_statistics(self.model.rollout_buffer))


def run(method: str, seed: int, args: Any) -> dict[str, Any]:
    second_goal = LOWER_RIGHT_ROOM[np.random.default_rng(1000 + seed).integers(len(LOWER_RIGHT_ROOM))]
    env = make_vec_env(
        FourRoomsEnv,
        n_envs=args.n_envs,
        seed=seed,
        env_kwargs=dict(goals=[EAST_DOORWAY], max_steps=30 if args.smoke else 300),
        wrapper_class=GoalSwitch,
    )
    if method == "option_critic":
        model: Any = OptionCriticPPO(
            "MlpPolicy",
            env,
            termination_reg=0.01,
            policy_kwargs=dict(n_options=args.n_options, net_arch=[64, 64]),
            seed=seed,
            verbose=args.verbose,
            **PPO_KWARGS,
        )
    else:
        model = sb3.PPO("MlpPolicy", env, policy_kwargs=dict(net_arch=[64, 64]), seed=seed, verbose=args.verbose, **PPO_KWARGS)
    callback = MoveGoalAfter(args.switch_episodes, second_goal)
    with Timer() as timer:
        model.learn(args.timesteps, callback=callback)
    env.close()
    lengths, at, w = callback.lengths, callback.switched_at, args.window
    result: dict[str, Any] = dict(
        method=method,
        seed=seed,
        second_goal=list(second_goal),
        episodes=len(lengths),
        timesteps=model.num_timesteps,
        seconds=timer.seconds,
        switched_at=at,
        before=float(np.mean(lengths[max(0, (at or len(lengths)) - w) : at])) if lengths else None,
        after=float(np.mean(lengths[at : at + w])) if at is not None and len(lengths) > at else None,
        lengths=lengths,
    )
    if callback.usage:
        last = callback.usage[-1]
        result["usage"] = [last[f"usage_{k}"] for k in range(args.n_options)]
        result["mean_duration"] = last["mean_duration"]
    return result


def main() -> None:
    p = parser(__doc__, timesteps=400_000, eval_episodes=1)
    p.add_argument("--switch-episodes", type=int, default=1000, help="episodes before the goal moves (paper: 1000)")
    p.add_argument("--window", type=int, default=200, help="episodes averaged before / after the switch")
    p.add_argument("--n-options", type=int, default=4, help="options (paper: 4)")
    args = parse(p, smoke_timesteps=1024)
    if args.smoke:
        args.switch_episodes, args.window = 6, 3
    print(
        f"Four-rooms: goal {EAST_DOORWAY} moved after {args.switch_episodes} episodes to a lower-right-room cell; "
        f"at most {args.timesteps} frames per run"
    )
    report: dict[str, Any] = dict(switch_episodes=args.switch_episodes, window=args.window, runs=[])
    for seed in args.seeds:
        for method in ("option_critic", "ppo"):
            result = run(method, seed, args)
            report["runs"].append(result)
            extra = (
                f", usage {np.round(result['usage'], 2).tolist()}, mean option duration {result['mean_duration']:.1f}"
                if "usage" in result
                else ""
            )
            print(
                f"  {method:<14} seed {seed}: {result['episodes']} episodes in {result['timesteps']} frames "
                f"({result['seconds']:.0f} s); steps / episode: last {args.window} before {result['before']:.1f}, "
                f"first {args.window} after {result['after']:.1f}{extra}"
            )
    for method in ("option_critic", "ppo"):
        runs = [r for r in report["runs"] if r["method"] == method and r["after"] is not None]
        if runs:
            print(
                f"{method:<14} steps / episode before the switch {mean_std([r['before'] for r in runs], 1)}, "
                f"after {mean_std([r['after'] for r in runs], 1)}"
            )
    write_json(args.json, report)


if __name__ == "__main__":
    main()
