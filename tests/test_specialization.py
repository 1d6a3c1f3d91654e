"""The competition specialises: a seeded learning test on the two-context task (benchmarks/specialization.py).

Budget and thresholds from the benchmark's measurement (README "Specialisation",
``benchmarks/results/specialization_v0_9_grad_ratio.json``): the ``competition`` preset (0.9: the balance over a
running usage, ``balance_horizon=50``, and the selection's gradient at most SB3's terms', ``selection_grad_ratio=1``),
K=2, 50k frames, medians over seeds 0-4: NMI(acting primitive; context) 0.70, mean max alpha 0.97, least-used share
0.43, return 389; one seed in five or six collapses to one primitive (seed 4: least used 0.04). The thresholds here are
below those medians; the defaults' NMI is 0.00 (max alpha 0.54). Measured here (8 episodes, one thread) with the
trunks' tanh as ``2 sigmoid(2x) - 1`` (0.9, ``common.torch_layers.tanh``: the same function to 2e-7, so each seed's
run is another): seeds 0-4 NMI 0.65 / 0.69 / 0.84 / 0.80 / 0.80, max alpha 0.94-0.97, least used 0.43 / 0.08 / 0.48 /
0.48 / 0.47, return 343 / 202 / 500 / 293 / 500; seed 1, the test's seed before, is now the collapsed run, so the test
runs seed 0 (the lowest NMI of the other four).
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

import sb3_primitives.envs  # noqa: F401  (registers the ids)
from sb3_primitives import PPO, preset
from sb3_primitives.analysis.usage import specialization_statistics

# rl_zoo3 hyperparams/ppo.yml CartPole-v1 (benchmarks/specialization.py TASKS["twocontext"])
CARTPOLE_PPO = dict(n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98, n_epochs=20, ent_coef=0.0)


def _evaluate(model: PPO, n_episodes: int = 8, seed: int = 10_000) -> dict:
    """Episodes acting as in training; the context of every step is its label."""
    venv = DummyVecEnv([lambda: gym.make("Primitives-TwoContext-v0")])
    venv.seed(seed)
    obs = venv.reset()
    alphas, chosen, costs, labels, starts, returns = [], [], [], [], [], []
    start, total = True, 0.0
    while len(returns) < n_episodes:
        labels.append(venv.envs[0].unwrapped.context)
        with th.no_grad():
            step = model.policy.act(model.policy.obs_to_tensor(obs)[0])
        alphas.append(step.alpha[0].numpy())
        chosen.append(int(step.chosen[0]))
        costs.append(step.info_costs[0].numpy())
        starts.append(start)
        obs, reward, done, _ = venv.step(step.actions.numpy())
        total += float(reward[0])
        start = bool(done[0])
        if start:
            returns.append(total)
            total = 0.0
    stats = specialization_statistics(np.stack(alphas), np.array(chosen), np.stack(costs), np.array(labels), np.array(starts))
    stats["return"] = float(np.mean(returns))
    return stats


def test_two_context_specialises():
    """The competition preset gives each context its own primitive."""
    kwargs = dict(seed=0, learning_rate=lambda p: 1e-3 * p, clip_range=lambda p: 0.2 * p, **CARTPOLE_PPO)
    env = make_vec_env("Primitives-TwoContext-v0", n_envs=8, seed=0)
    model = PPO("MlpPolicy", env, **kwargs, **preset("competition", policy_kwargs=dict(n_primitives=2)))
    model.learn(50_000)
    stats = _evaluate(model)
    assert stats["max_alpha"] > 0.85
    assert stats["least_used"] > 0.2
    assert stats["nmi"] > 0.5
    assert stats["return"] > 150
