"""Training throughput: SB3's PPO against PrimitivesPPO with K primitives, measured in the same run.

Each primitive has the same network as the stock policy (``net_arch`` 64-64 for the policy and the value trunks),
so K primitives do K times the stock network's work; the question is how much of SB3's per-step overhead the
ensemble adds. Prints frames per second (rollout + update) and the ratios; targets: K=4 >= 0.8x stock PPO and
K=16 >= 0.5x K=1.

    python benchmarks/throughput.py                 # CartPole-v1, Pickup (default and the paper's MiniGrid extractor)
    python benchmarks/throughput.py --envs CartPole-v1 --ks 1 4 --timesteps 8192
    python benchmarks/throughput.py --recurrent      # sb3-contrib's RecurrentPPO against RecurrentPrimitivesPPO

With ``--recurrent`` every model has an LSTM (or GRU) of ``--hidden`` units per actor / critic (per primitive), as
sb3-contrib's default (separate actor and critic LSTMs) unless stated; target: K=4 >= 0.6x RecurrentPPO.
"""

import argparse
import time

import stable_baselines3 as sb3
import torch as th
from stable_baselines3.common.env_util import make_vec_env

import sb3_primitives
from sb3_primitives import PPO
from sb3_primitives.envs import MiniGridFeaturesExtractor
from sb3_primitives.recurrent import RecurrentPrimitivesPPO

# case -> (env id, policy, policy_kwargs shared by stock and primitives)
CASES = {
    "CartPole-v1": ("CartPole-v1", "MlpPolicy", {}),
    "Primitives-Pickup-v0": ("Primitives-Pickup-v0", "MultiInputPolicy", {}),
    # the paper's MiniGrid encoder (CNN + mission GRU), where the ensemble was slowest (docs: closing notes)
    "Primitives-Pickup-v0+MiniGridFeaturesExtractor": (
        "Primitives-Pickup-v0",
        "MultiInputPolicy",
        {"features_extractor_class": MiniGridFeaturesExtractor},
    ),
}


def fps(algo, case: str, timesteps: int, n_envs: int, seed: int, policy_kwargs: dict | None = None) -> float:
    env_id, policy, shared_kwargs = CASES[case]
    env = make_vec_env(env_id, n_envs=n_envs, seed=seed)
    kwargs = dict(policy_kwargs={**shared_kwargs, **(policy_kwargs or {})})
    model = algo(policy, env, n_steps=256, batch_size=256, n_epochs=4, seed=seed, **kwargs)
    model.learn(n_envs * 256)  # warm-up iteration (allocations, first dispatches)
    start = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    return timesteps / (time.perf_counter() - start)


def recurrent_fps(algo, case: str, timesteps: int, n_envs: int, seed: int, policy_kwargs: dict) -> float:
    """Like :func:`fps` with sb3-contrib's RecurrentPPO defaults for the rollout (128 steps, minibatches of 128)."""
    env_id, policy, shared_kwargs = CASES[case]
    env = make_vec_env(env_id, n_envs=n_envs, seed=seed)
    if policy not in algo.policy_aliases:  # sb3-contrib's names: MlpLstmPolicy, MultiInputLstmPolicy
        policy = policy.replace("Policy", "LstmPolicy")
    kwargs = dict(policy_kwargs={**shared_kwargs, **policy_kwargs})
    model = algo(policy, env, n_steps=128, batch_size=128, n_epochs=4, seed=seed, **kwargs)
    model.learn(n_envs * 128)  # warm-up iteration
    start = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    return timesteps / (time.perf_counter() - start)


def main_recurrent(args: argparse.Namespace) -> None:
    from sb3_contrib import RecurrentPPO

    h = args.hidden
    variants = {
        "RecurrentPPO (LSTM)": (RecurrentPPO, dict(lstm_hidden_size=h)),
        "K=1 LSTM, pi/vf cells": (RecurrentPrimitivesPPO, dict(n_primitives=1, rnn_type="lstm", rnn_hidden_size=h,
                                                                   share_features_extractor=False)),
        "K=4 LSTM, pi/vf cells": (RecurrentPrimitivesPPO, dict(n_primitives=4, rnn_type="lstm", rnn_hidden_size=h,
                                                                   share_features_extractor=False)),
        "K=4 GRU (default)": (RecurrentPrimitivesPPO, dict(n_primitives=4, rnn_hidden_size=h)),
    }  # fmt: skip
    for env_id in args.envs:
        # every variant --repeats times, in alternating order, best of the repeats (robust to bursts of load)
        results: dict[str, float] = {}
        for _ in range(args.repeats):
            for name, (algo, kwargs) in variants.items():
                value = recurrent_fps(algo, env_id, args.timesteps, args.n_envs, args.seed, kwargs)
                results[name] = max(results.get(name, 0.0), value)
        stock = results["RecurrentPPO (LSTM)"]
        print(f"\n{env_id} (recurrent, hidden {h}, best of {args.repeats})\n{'policy':<26}{'fps':>9}{'vs RecurrentPPO':>17}")
        for name, value in results.items():
            print(f"{name:<26}{value:>9.0f}{value / stock:>17.2f}")
        ratio = results["K=4 LSTM, pi/vf cells"] / stock
        print(f"target K=4 >= 0.6x RecurrentPPO: {'met' if ratio >= 0.6 else 'NOT met'} ({ratio:.2f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=list(CASES), choices=list(CASES), metavar="CASE")
    parser.add_argument("--ks", nargs="+", type=int, default=[1, 2, 4, 8, 16])
    parser.add_argument("--timesteps", type=int, default=16_384)
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--recurrent", action="store_true", help="RecurrentPPO vs RecurrentPrimitivesPPO")
    parser.add_argument("--hidden", type=int, default=128, help="recurrent cell size (--recurrent)")
    parser.add_argument("--repeats", type=int, default=2, help="measurements per variant, best kept (--recurrent)")
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    print(f"sb3-primitives {sb3_primitives.__version__}, stable-baselines3 {sb3.__version__}, torch {th.__version__}, "
          f"{args.threads} thread(s), {args.n_envs} envs, {args.timesteps} timesteps per measurement")  # fmt: skip
    if args.recurrent:
        main_recurrent(args)
        return
    for env_id in args.envs:
        stock = fps(sb3.PPO, env_id, args.timesteps, args.n_envs, args.seed)
        results = {k: fps(PPO, env_id, args.timesteps, args.n_envs, args.seed, policy_kwargs=dict(n_primitives=k))
                   for k in args.ks}  # fmt: skip
        print(f"\n{env_id}\n{'policy':<22}{'fps':>9}{'vs stock':>10}{'vs K=1':>9}")
        print(f"{'SB3 PPO':<22}{stock:>9.0f}{1.0:>10.2f}{'':>9}")
        base = results.get(1)
        for k, value in results.items():
            vs_k1 = f"{value / base:>9.2f}" if base else f"{'':>9}"
            print(f"{f'PrimitivesPPO K={k}':<22}{value:>9.0f}{value / stock:>10.2f}{vs_k1}")
        if 4 in results:
            print(f"target K=4 >= 0.8x stock: {'met' if results[4] >= 0.8 * stock else 'NOT met'} ({results[4] / stock:.2f})")
        if 16 in results and base:
            print(f"target K=16 >= 0.5x K=1: {'met' if results[16] >= 0.5 * base else 'NOT met'} ({results[16] / base:.2f})")


if __name__ == "__main__":
    main()
