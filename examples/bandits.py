"""2D moving **bandits** (paper appendix D, Fig. "Performance on the 2D bandits task").

Two primitives are trained with PPO on the moving-bandits task (two points are shown, one of them, unknown to the agent,
gives reward 1 while the agent is near it). The paper asks two questions: do both primitives remain active throughout
training (if one did all the work, the model would be a flat policy), and does the ensemble succeed more often than a
flat policy? The script trains ``sb3_primitives.PPO`` (2 primitives) and stock ``stable_baselines3.PPO`` for the same
frames and prints, at each checkpoint, the success rate and, for the primitives, the share of training steps and of
evaluation steps each primitive acted.

Hyperparameters: appendix D (PPO, 10 epochs, Adam, batch 64, gamma 0.99, entropy 0, value coefficient 1, gradient
clip 0.5) except the learning rate: the paper's 3e-5 is the ``--learning-rate 3e-5`` of a 10M-frame run; the small
default budget uses 3e-4.

    python examples/bandits.py
    python examples/bandits.py --timesteps 10000000 --seeds 0 1 2 --eval-episodes 500 --learning-rate 3e-5
"""

import numpy as np
import stable_baselines3 as sb3
from _common import Timer, evaluate, fmt, make_env, mean_std, parse, parser, write_json

import sb3_primitives
from sb3_primitives.experiments.definitions import PPO_BANDITS

ENV_ID = "Primitives-MovingBandits-v0"


def main() -> None:
    p = parser(__doc__, timesteps=50_000, eval_episodes=100)
    p.add_argument("--learning-rate", type=float, default=3e-4, help="Adam learning rate (paper: 3e-5)")
    p.add_argument("--n-points", type=int, default=5, help="checkpoints along training (default %(default)s)")
    args = parse(p)
    n_points = 1 if args.smoke else args.n_points
    # appendix D's PPO (sb3_primitives.experiments.definitions.PPO_BANDITS, the harness's settings)
    ppo = dict(PPO_BANDITS, learning_rate=args.learning_rate, n_steps=32 if args.smoke else PPO_BANDITS["n_steps"])
    print(f"Moving bandits: 2 primitives (PPO) vs flat PPO, {args.timesteps} frames, seeds {args.seeds}")
    report: dict = {"timesteps": args.timesteps, "runs": []}
    final: dict[str, list[float]] = {"primitives": [], "flat": []}
    min_usage: list[float] = []
    for seed in args.seeds:
        for method in ("primitives", "flat"):
            env = make_env(ENV_ID, args.n_envs, seed)
            if method == "primitives":
                kwargs = dict(n_primitives=2, net_arch=[64, 64], latent_dim=16)
                model = sb3_primitives.PPO("MlpPolicy", env, seed=seed, policy_kwargs=kwargs, verbose=args.verbose, **ppo)
            else:
                model = sb3.PPO(
                    "MlpPolicy", env, seed=seed, policy_kwargs=dict(net_arch=[64, 64]), verbose=args.verbose, **ppo
                )
            checkpoints = []
            with Timer() as timer:
                for i in range(n_points):
                    chunk = args.timesteps * (i + 1) // n_points - args.timesteps * i // n_points
                    model.learn(chunk, reset_num_timesteps=False)
                    result = evaluate(model, ENV_ID, args.eval_episodes, seed)
                    train_usage = None
                    if method == "primitives":  # share of the last rollout's steps each primitive acted (sampled)
                        chosen = model.rollout_buffer.chosen.reshape(-1)
                        train_usage = (np.bincount(chosen, minlength=2) / chosen.size).tolist()
                        min_usage.append(min(train_usage))
                    extra = "" if train_usage is None else ", training usage " + "/".join(f"{u:.2f}" for u in train_usage)
                    print(f"[seed {seed}] {method:10s} {model.num_timesteps:>8d} frames: {fmt(result)}{extra}")
                    checkpoints.append(dict(frames=model.num_timesteps, result=result, training_usage=train_usage))
            print(f"[seed {seed}] {method:10s} [{timer.seconds:.0f}s]")
            final[method].append(checkpoints[-1]["result"].success_rate)
            report["runs"].append(dict(seed=seed, method=method, checkpoints=checkpoints))
    print(f"final success rate after {args.timesteps} frames:")
    for method, values in final.items():
        print(f"  {method:10s} {mean_std(values)}")
    print(f"least-used primitive's share of training steps, over all checkpoints: {min(min_usage):.2f} (0.5 = equal use)")
    write_json(args.json, report)


if __name__ == "__main__":
    main()
