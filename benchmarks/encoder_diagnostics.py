"""What the bottleneck does during training: one line per rollout of a ``benchmarks/learning.py`` case.

Prints, after each rollout, on that rollout's observations: the encoder's mean sigma and |mu|, the information costs
L_k (per primitive), the spread of the primitives' decoder outputs across K, and, from the rollout buffer, the
correlation of each primitive's share advantage A_k with the total advantage A and the explained variance of the K
value heads (docs/DESIGN.md §1: why sigma is clamped at sigma_0 and why the decoders learn from A). At the end, the
final score (deterministic and stochastic, 20 episodes). Not part of CI.

    python benchmarks/encoder_diagnostics.py --case pendulum-ppo --timesteps 40000
    python benchmarks/encoder_diagnostics.py --case pendulum-ppo --timesteps 40000 \
        --variant '{"policy_kwargs": {"encoder_log_std_max": 2}, "reward_split": true}'   # 0.3's update
"""

import argparse
import json
import os
import sys
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.utils import explained_variance

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from learning import HYPERPARAMS, _algo_class, make_env, model_kwargs


class RolloutDiagnostics(BaseCallback):
    """Prints the encoder's and the advantages' statistics after every rollout (module docstring)."""

    def __init__(self, n_obs: int = 512) -> None:
        super().__init__()
        self.n_obs = n_obs
        self.rows: list[dict[str, Any]] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        buffer = self.model.rollout_buffer
        policy = self.model.policy
        advantages = buffer.advantages.reshape(-1)
        advantages_k = buffer.advantages_k.reshape(-1, buffer.advantages_k.shape[-1])
        n_primitives = advantages_k.shape[1]
        observations = buffer.observations
        if isinstance(observations, dict):
            return  # dict observations: not summarised here
        obs = th.as_tensor(observations.reshape(-1, *observations.shape[2:])[: self.n_obs])
        with th.no_grad():
            outputs = policy.ensemble(policy.obs_to_tensor(obs.numpy())[0])
        row = dict(
            timesteps=self.num_timesteps,
            sigma=float(outputs.log_std.exp().mean()),
            mean_abs_mu=float(outputs.mean.abs().mean()),
            info_costs=outputs.info_costs.mean(0).tolist(),
            decoder_spread=float(outputs.action_params.std(1).mean()) if n_primitives > 1 else 0.0,
            corr_share_total=[
                float(np.corrcoef(advantages_k[:, k], advantages)[0, 1]) if n_primitives > 1 else 1.0
                for k in range(n_primitives)
            ],
            explained_variance=[
                float(explained_variance(buffer.values_k[..., k].ravel(), buffer.returns_k[..., k].ravel()))
                for k in range(n_primitives)
            ],
        )
        self.rows.append(row)
        print(
            f"t={row['timesteps']:>7}  sigma {row['sigma']:.3f}  |mu| {row['mean_abs_mu']:.3f}  "
            f"L_k {np.round(row['info_costs'], 2)}  decoder spread {row['decoder_spread']:.3f}  "
            f"corr(A_k, A) {np.round(row['corr_share_total'], 2)}  EV_k {np.round(row['explained_variance'], 2)}",
            flush=True,
        )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--case", default="pendulum-ppo", choices=sorted(HYPERPARAMS))
    parser.add_argument("--variant", default="{}", help="JSON: the primitives' keywords over the case's (learning.py)")
    parser.add_argument("--timesteps", type=int, default=40_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", help="write the rows and the final scores to this JSON file")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    case = HYPERPARAMS[args.case]
    variant = json.loads(args.variant)
    if not isinstance(variant, dict) or variant.get("stock"):
        parser.error("--variant must be a JSON object of the primitives' keywords (not stock)")
    _, kwargs = model_kwargs(case, variant)
    env = make_env(case, case["n_envs"], args.seed)
    model = _algo_class(case["algo"], stock=False)("MlpPolicy", env, seed=args.seed, **kwargs)
    diagnostics = RolloutDiagnostics()
    model.learn(args.timesteps, callback=diagnostics)
    eval_env = make_env(case, case["n_envs"], 10_000 + args.seed)
    scores = {}
    for deterministic in (True, False):
        mean, std = evaluate_policy(model, eval_env, n_eval_episodes=20, deterministic=deterministic)
        scores["deterministic" if deterministic else "stochastic"] = [float(mean), float(std)]
        print(f"final ({'deterministic' if deterministic else 'stochastic'}): {mean:.1f} +/- {std:.1f}", flush=True)
    if args.out:
        with open(args.out, "w") as file:
            json.dump(
                dict(case=args.case, variant=variant, seed=args.seed, rows=diagnostics.rows, final=scores), file, indent=1
            )


if __name__ == "__main__":
    main()
