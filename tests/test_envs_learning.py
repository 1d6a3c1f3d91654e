"""Stock SB3 PPO on every env family: smoke runs, and learning Four-rooms-v0 and the bandits to a threshold.

Budgets and thresholds were measured on the 2-core machine (see the numbers in each test) and are seeded.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecTransposeImage

import sb3_primitives.envs as E
from sb3_primitives.envs import MiniGridFeaturesExtractor

FOURROOMS_PPO = dict(n_steps=128, batch_size=256, n_epochs=4, learning_rate=1e-3, ent_coef=0.01)
FOURROOMS_STEPS = 30_000
BANDITS_PPO = dict(n_steps=256, batch_size=256, n_epochs=4, learning_rate=1e-3, ent_coef=0.01, gamma=0.95)
BANDITS_STEPS = 60_000


@pytest.fixture(autouse=True)
def _one_thread():
    threads = th.get_num_threads()
    th.set_num_threads(1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium: "FourRooms-v0 is out of date" (v0/v1/v2 are distinct tasks)
        yield
    th.set_num_threads(threads)


def _evaluate(model: PPO, env_id: str, n_episodes: int, seed: int = 10_000) -> tuple[float, float]:
    """Success rate and mean return of the stochastic policy."""
    env = gym.make(env_id)
    successes, returns = [], []
    for episode in range(n_episodes):
        obs, _ = env.reset(seed=seed + episode)
        done, total, info = False, 0.0, {}
        while not done:
            action, _ = model.predict(obs, deterministic=False)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            done = terminated or truncated
        successes.append(info["is_success"])
        returns.append(total)
    return float(np.mean(successes)), float(np.mean(returns))


@pytest.mark.parametrize(
    ("env_id", "steps"), [("Primitives-Pickup-v0", 2048), ("Primitives-Unlock-v0", 512), ("Primitives-UnlockPickup-v0", 512)]
)
def test_ppo_minigrid_smoke(env_id, steps):
    venv = make_vec_env(env_id, n_envs=2, seed=0)
    model = PPO(
        "MultiInputPolicy",
        venv,
        n_steps=256,
        batch_size=128,
        n_epochs=2,
        policy_kwargs=dict(features_extractor_class=MiniGridFeaturesExtractor),
        seed=0,
        device="cpu",
    )
    assert not isinstance(model.get_env(), VecTransposeImage)  # the float image is not treated as pixels
    assert isinstance(model.policy.features_extractor, MiniGridFeaturesExtractor)
    before = [p.detach().clone() for p in model.policy.features_extractor.parameters()]
    model.learn(steps)
    assert model.num_timesteps >= steps
    after = list(model.policy.features_extractor.parameters())
    assert all(th.isfinite(p).all() for p in after)
    assert any(not th.equal(p0, p1) for p0, p1 in zip(before, after, strict=True))  # the extractor is trained


@pytest.mark.parametrize("env_id", ["Primitives-FourRooms8Goals-v0", "Primitives-AntArena-v0", "Primitives-AntCross10-v0"])
def test_ppo_smoke(env_id):
    if env_id in E.ANT_IDS:
        pytest.importorskip("gymnasium_robotics")
    venv = make_vec_env(env_id, n_envs=2, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=512, batch_size=256, n_epochs=2, seed=0, device="cpu")
    model.learn(2048)
    assert model.num_timesteps >= 2048


@pytest.mark.slow
def test_ppo_learns_fourrooms_v0():
    # measured (200 eval episodes): random policy 0.32-0.42 success; PPO 25k steps, seeds 0/1/2 -> 0.985/0.995/1.0, 10-15 s
    venv = make_vec_env("Primitives-FourRooms2Goals-v0", n_envs=8, seed=0)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", **FOURROOMS_PPO)
    model.learn(FOURROOMS_STEPS)
    success, _ = _evaluate(model, "Primitives-FourRooms2Goals-v0", n_episodes=100)
    assert success >= 0.9


@pytest.mark.slow
def test_ppo_learns_moving_bandits():
    # measured (200 eval episodes): random policy return 3.9-4.3, success 0.27-0.41;
    # PPO 60k steps, seeds 0/1 -> return 8.4/18.5, success 0.63/0.70, ~15 s alone. A memoryless policy cannot tell
    # the correct point, so ~0.5 success (walk to one point, stay) is the first plateau.
    venv = make_vec_env("Primitives-MovingBandits-v0", n_envs=8, seed=0)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", **BANDITS_PPO)
    model.learn(BANDITS_STEPS)
    success, mean_return = _evaluate(model, "Primitives-MovingBandits-v0", n_episodes=100)
    assert mean_return >= 6.5 and success >= 0.5
