"""Train a competitive ensemble of information-constrained primitives and print what it learned.

python examples/quickstart.py                      # PrimitivesPPO, 2 primitives, CartPole-v1, 10k steps
python examples/quickstart.py --algo a2c --env Primitives-FourRooms2Goals-v0 --timesteps 100000
"""

import argparse

import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import sb3_primitives
from sb3_primitives import A2C, PPO


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="CartPole-v1")
    parser.add_argument("--algo", choices=["ppo", "a2c"], default="ppo")
    parser.add_argument("--timesteps", type=int, default=10_000)
    parser.add_argument("--n-primitives", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    env = make_vec_env(args.env, n_envs=4, seed=args.seed)
    if args.algo == "ppo":
        model = PPO("MlpPolicy", env, n_steps=128, batch_size=128, learning_rate=1e-3, seed=args.seed,
                    policy_kwargs=dict(n_primitives=args.n_primitives))  # fmt: skip
    else:
        model = A2C("MlpPolicy", env, n_steps=8, learning_rate=1e-3, seed=args.seed,
                    policy_kwargs=dict(n_primitives=args.n_primitives))  # fmt: skip
    model.learn(args.timesteps)
    mean_reward, std_reward = evaluate_policy(model, model.get_env(), n_eval_episodes=20)
    values = model.logger.name_to_value
    usage = [values[f"primitives/usage_{k}"] for k in range(args.n_primitives)]
    costs = [values[f"primitives/info_cost_{k}"] for k in range(args.n_primitives)]
    print(f"sb3-primitives {sb3_primitives.__version__}: {type(model).__name__} on {args.env}, {args.timesteps} steps")
    print(f"mean reward over 20 episodes: {mean_reward:.1f} +/- {std_reward:.1f}")
    print("acting share per primitive (last rollout):", np.round(usage, 3).tolist())
    print("mean information cost L_k (nats):", np.round(costs, 3).tolist())


if __name__ == "__main__":
    main()
