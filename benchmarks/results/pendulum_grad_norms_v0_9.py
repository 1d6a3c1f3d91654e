"""Pendulum, the competition preset with selection_grad_ratio=0.25 (learning.py's pendulum-ppo, K=4, seed 0): median
over 16 minibatches of the gradient norm of the policy's terms (surrogate + entropy), the value loss, SB3's terms
together and the selection's terms, every 8192 frames (pendulum_grad_norms_v0_9.txt)."""

from functools import partial

import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_primitives import PPO
from sb3_primitives.common.losses import loss_parts, primitive_losses

th.set_num_threads(1)
env = make_vec_env("Pendulum-v1", n_envs=4, seed=0)
model = PPO("MlpPolicy", env, n_steps=1024, gae_lambda=0.95, gamma=0.9, n_epochs=10, ent_coef=0.0, learning_rate=1e-3,
            seed=0, policy_kwargs=dict(n_primitives=4, temperature="auto", target_alpha_entropy=0.2), balance_coef=1.0,
            coherence_coef=0.3, balance_horizon=50, selection_grad_ratio=0.25)  # fmt: skip
params = list(model.policy.parameters())


def norm(loss: th.Tensor) -> float:
    grads = th.autograd.grad(loss, params, retain_graph=True, allow_unused=True)
    return float(th.linalg.vector_norm(th.stack([th.linalg.vector_norm(g) for g in grads if g is not None])))


for _ in range(6):
    model.learn(8192, reset_num_timesteps=False)
    rows = []
    for batch in model.rollout_buffer.get(64):
        coefs = model._loss_coefficients()
        losses = primitive_losses(model.policy, batch, partial(model._policy_loss, clip_range=0.2), coefs)
        sb3, selection = loss_parts(losses, coefs)
        policy = losses["policy_loss"] + coefs.ent_coef * losses["entropy_loss"]
        rows.append((norm(policy), norm(coefs.vf_coef * losses["value_loss"]), norm(sb3), norm(selection)))
        if len(rows) >= 16:
            break
    med = np.median(np.array(rows), 0)
    tau = float(model.policy.ensemble.log_temperature.exp())
    print(f"frames {model.num_timesteps}: policy {med[0]:.3g} value {med[1]:.3g} sb3 {med[2]:.3g} selection {med[3]:.3g}"
          f"  tau {tau:.3g}", flush=True)  # fmt: skip
