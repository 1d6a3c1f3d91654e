"""The gradient norms of the loss's parts during a ``competition`` run (docs/DESIGN.md §1, ``selection_grad_ratio``).

For a random fifth of the minibatches of one run of a ``benchmarks/specialization.py`` task, the norm over the
policy's parameters of the gradient of: SB3's terms (surrogate, value, entropy), the surrogate alone, and each of the
selection's terms (information, reward share, balance, coherence), before any clipping; and tau. Prints their 10 / 50
/ 90 % quantiles over the run, and what SB3's one clip (``max_grad_norm`` over the whole loss) leaves of SB3's terms
and of the selection's.

    python benchmarks/results/competition_grad_norms_v0_9.py twocontext competition 0
    python benchmarks/results/competition_grad_norms_v0_9.py fourrooms2 '{"preset": "competition"}' 0
"""

from __future__ import annotations

import json
import os
import sys
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import specialization  # benchmarks/specialization.py

import sb3_primitives
import sb3_primitives.common.on_policy as on_policy
import sb3_primitives.envs  # registers the ids
from sb3_primitives.common.losses import loss_parts


def main(task_name: str, variant: str, seed: int) -> None:
    task = specialization.TASKS[task_name]
    config = specialization.VARIANTS[variant] if variant in specialization.VARIANTS else json.loads(variant)
    config = specialization.expand_variant(dict(config, policy_kwargs={"n_primitives": 2, **config.get("policy_kwargs", {})}))
    records: list[dict[str, float]] = []
    rng = np.random.default_rng(0)
    losses_of = on_policy.primitive_losses

    def recorded(policy: Any, rollout_data: Any, surrogate: Any, coefs: Any, clip_range_vf: Any = None) -> dict:
        out = losses_of(policy, rollout_data, surrogate, coefs, clip_range_vf)
        if rng.random() < 0.2:
            sb3_terms, selection_terms = loss_parts(out, coefs)
            params = list(policy.parameters())
            parts = dict(
                sb3=sb3_terms,
                surrogate=out["policy_loss"],
                information=coefs.beta_ind * out["info_ind"] + coefs.beta_reg * out["l_reg"],
                reward_share=coefs.reward_share_coef * out["reward_share_loss"],
                balance=coefs.balance_coef * out["balance_loss"],
                coherence=coefs.coherence_coef * out["coherence_loss"],
                selection=selection_terms,
                total=out["loss"],
            )
            record = {}
            for name, loss in parts.items():
                if not loss.requires_grad:
                    record[name] = 0.0
                    continue
                grads = th.autograd.grad(loss, params, retain_graph=True, allow_unused=True)
                record[name] = float(th.sqrt(sum((grad**2).sum() for grad in grads if grad is not None)))
            record["tau"] = float(policy.ensemble.log_temperature.exp())
            records.append(record)
        return out

    on_policy.primitive_losses = recorded  # type: ignore[assignment]
    _, kwargs = specialization.model_kwargs(task, config)
    kwargs = specialization._resolve(kwargs)
    th.set_num_threads(1)
    env = make_vec_env(task["env"], n_envs=task["n_envs"], seed=seed)
    model = sb3_primitives.PPO(task.get("policy", "MlpPolicy"), env, seed=seed, **kwargs)
    model.learn(task["budget"])
    print(f"{task_name} {variant} seed {seed}: {len(records)} minibatches; quantiles 10 / 50 / 90 %")
    for name in records[0]:
        values = np.array([record[name] for record in records])
        print(f"  {name:13s}", " / ".join(f"{q:.4g}" for q in np.quantile(values, [0.1, 0.5, 0.9])))
    # SB3's one clip (max_grad_norm over the whole loss): the scale it applies to every part
    scale = np.minimum(1.0, model.max_grad_norm / np.array([record["total"] for record in records]))
    for name in ("sb3", "selection"):
        values = np.array([record[name] for record in records]) * scale
        print(f"  {name} after one clip", " / ".join(f"{q:.4g}" for q in np.quantile(values, [0.1, 0.5, 0.9])))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
