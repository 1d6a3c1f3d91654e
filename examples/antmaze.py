"""**AntMaze**: walking primitive -> four copies -> cross maze with 3 / 10 goals (paper §4.2, Table; appendix F).

Phase 1: one primitive (``sb3_primitives.PPO`` with ``n_primitives=1``) learns to walk in an open arena from a motion
reward; its observation is the robot state. Phase 2: the policy is copied four times into a model for the cross maze
(``transfer_to_env(model, env, primitives=[0, 0, 0, 0])``), whose observation is the same robot state with the goal xy
appended: the new input weights start at zero, so the four copies act exactly like the walker until they learn to use
the goal (the script prints that check), and the value heads are scaled by 1/4 so that V is preserved. The model is then
trained on the maze with 3 goals and, separately, with 10 goals. The baseline is a flat PPO policy pretrained the same
way and transferred with the same observation growth. Printed: phase-1 return, the copy check and the success rate on
each maze (the paper's Table: 68 % / 40 % for the primitives, 11 % / 4 % for flat PPO, 500 trajectories).

    python examples/antmaze.py
    python examples/antmaze.py --timesteps 5000000 --seeds 0 1 2 --eval-episodes 500   # paper scale
"""

import numpy as np
import stable_baselines3 as sb3
import torch as th
from _common import Timer, evaluate, fmt, make_env, mean_std, parse, parser, write_json
from stable_baselines3.common.utils import obs_as_tensor

import sb3_primitives
from sb3_primitives.tools.transfer import transfer_to_env

ARENA = "Primitives-AntArena-v0"
MAZES = {3: "Primitives-AntCross3-v0", 10: "Primitives-AntCross10-v0"}


def copy_gap(walker, model, env) -> float:
    """Max |difference| of log-probs between the walker on the robot obs and the transferred model on [robot, goal]."""
    obs = env.reset()
    robot_dim = walker.observation_space.shape[0]
    with th.no_grad():
        actions = th.as_tensor(np.stack([env.action_space.sample() for _ in range(env.num_envs)]), dtype=th.float32)
        robot = obs_as_tensor(obs[:, :robot_dim], walker.device).float()
        full = obs_as_tensor(obs, model.device).float()
        log_p = walker.policy.get_distribution(robot).log_prob(actions)
        log_q = model.policy.get_distribution(full).log_prob(actions)
    return float((log_p - log_q).abs().max())


def main() -> None:
    p = parser(__doc__, timesteps=15_000, eval_episodes=20)
    p.add_argument("--pretrain-timesteps", type=int, default=None, help="phase-1 frames (default: --timesteps)")
    p.add_argument("--goals", type=int, nargs="+", default=[3, 10], choices=sorted(MAZES), help="maze goal sets")
    args = parse(p)
    pretrain = args.timesteps if args.pretrain_timesteps is None or args.smoke else args.pretrain_timesteps
    n_steps = 32 if args.smoke else max(2048 // args.n_envs, 16)  # 2048 frames per rollout (SB3 default)
    ppo = dict(n_steps=n_steps, batch_size=64 if args.smoke else 256, n_epochs=5, learning_rate=3e-4)
    net = dict(net_arch=[64, 64])
    print(
        f"AntMaze: walk ({pretrain} frames, 1 primitive) -> 4 copies -> cross maze {args.goals} goals "
        f"({args.timesteps} frames)"
    )
    report: dict = {"timesteps": args.timesteps, "pretrain_timesteps": pretrain, "runs": []}
    final: dict[str, dict[int, list[float]]] = {}
    for seed in args.seeds:
        for method in ("primitives", "flat"):
            with Timer() as timer:
                arena = make_env(ARENA, args.n_envs, seed)
                if method == "primitives":
                    kwargs = dict(net, n_primitives=1, latent_dim=16)
                    walker = sb3_primitives.PPO(
                        "MlpPolicy", arena, seed=seed, policy_kwargs=kwargs, verbose=args.verbose, **ppo
                    )
                else:
                    walker = sb3.PPO("MlpPolicy", arena, seed=seed, policy_kwargs=net, verbose=args.verbose, **ppo)
                walker.learn(pretrain)
                walk = evaluate(walker, ARENA, max(args.eval_episodes // 4, 1), seed)
            print(f"[seed {seed}] {method:10s} phase 1 (arena): mean return {walk.mean_reward:.1f} [{timer.seconds:.0f}s]")
            run = dict(seed=seed, method=method, arena_return=walk.mean_reward, mazes={})
            for n_goals in args.goals:
                with Timer() as timer:
                    maze = make_env(MAZES[n_goals], args.n_envs, seed + n_goals)
                    primitives = [0, 0, 0, 0] if method == "primitives" else None
                    model = transfer_to_env(walker, maze, primitives=primitives)
                    gap = copy_gap(walker, model, maze)
                    model.learn(args.timesteps)
                    result = evaluate(model, MAZES[n_goals], args.eval_episodes, seed)
                print(f"[seed {seed}] {method:10s} {n_goals:2d} goals: copy check max |dlog pi| {gap:.1e}; {fmt(result)}")
                print(
                    f"[seed {seed}] {method:10s} {n_goals:2d} goals: mean return {result.mean_reward:.2f} "
                    f"[{timer.seconds:.0f}s]"
                )
                final.setdefault(method, {}).setdefault(n_goals, []).append(result.success_rate)
                run["mazes"][n_goals] = dict(copy_gap=gap, result=result)
            report["runs"].append(run)
    print("success rate on the cross maze:")
    for method, per_goal in final.items():
        print(f"  {method:10s} " + "  ".join(f"{n} goals: {mean_std(v)}" for n, v in per_goal.items()))
    write_json(args.json, report)


if __name__ == "__main__":
    main()
