"""sb3_primitives.analysis.evaluation: Wilson interval, unbiased episode counting over a VecEnv, per-primitive usage."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO as FlatPPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_primitives import PPO
from sb3_primitives.analysis.evaluation import SuccessResult, evaluate_success, wilson_interval

th.set_num_threads(1)


class FixedLengthEnv(gym.Env):
    """Episodes of a fixed length, each ending with a fixed ``is_success``."""

    def __init__(self, length: int, success: bool) -> None:
        self.observation_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.action_space = spaces.Discrete(2)
        self.length, self.success, self.t = length, success, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(3, np.float32), {}

    def step(self, action):
        self.t += 1
        done = self.t >= self.length
        info = {"is_success": self.success} if done else {}
        return np.zeros(3, np.float32), float(self.success), done, False, info


@pytest.mark.parametrize(
    "n_success, n_trials, low, high",
    [(0, 10, 0.0, 0.277533), (5, 10, 0.236593, 0.763407), (10, 10, 0.722467, 1.0), (450, 500, 0.870578, 0.923322)],
)
def test_wilson_interval(n_success, n_trials, low, high):
    ci_low, ci_high = wilson_interval(n_success, n_trials)
    assert ci_low == pytest.approx(low, abs=1e-5)
    assert ci_high == pytest.approx(high, abs=1e-5)
    assert ci_low <= n_success / n_trials <= ci_high


def test_wilson_interval_bad_input():
    with pytest.raises(ValueError, match="n_trials"):
        wilson_interval(0, 0)
    with pytest.raises(ValueError, match="n_success"):
        wilson_interval(11, 10)


def test_evaluate_success_not_biased_to_short_episodes():
    # env 0: 1-step successful episodes, env 1: 20-step failures. Stepping until N episodes are done in total would
    # count mostly short successes; with a target per env the success rate is exactly 1/2.
    env = DummyVecEnv([lambda: FixedLengthEnv(1, True), lambda: FixedLengthEnv(20, False)])
    model = PPO("MlpPolicy", env, n_steps=8, batch_size=8, policy_kwargs=dict(n_primitives=3, net_arch=[8]), device="cpu")
    result = evaluate_success(model, env, n_episodes=10)
    assert isinstance(result, SuccessResult)
    assert result.n_episodes == 10
    assert result.n_success_reported == 10
    assert result.success_rate == 0.5
    assert result.mean_length == pytest.approx((5 * 1 + 5 * 20) / 10)
    assert result.mean_reward == pytest.approx(0.5)
    assert (result.ci_low, result.ci_high) == pytest.approx(wilson_interval(5, 10))
    assert result.usage is not None and len(result.usage) == 3
    assert sum(result.usage) == pytest.approx(1.0)


def test_evaluate_success_usage_follows_the_acting_primitive():
    env = make_vec_env("Primitives-FourRooms2Goals-v0", n_envs=2, seed=0)
    model = PPO("MlpPolicy", env, n_steps=8, batch_size=8, policy_kwargs=dict(n_primitives=4, net_arch=[16]), device="cpu")
    # primitive 2's encoder noise far below the others' (log-std -10 vs -3): the largest KL, so it holds almost all
    # of alpha = softmax(L) and acts
    with th.no_grad():
        model.policy.ensemble.encoder.bias[2].fill_(-10.0)  # the log-std of primitive 2 (encoder_mean="trunk")
    for deterministic in (True, False):
        result = evaluate_success(model, env, n_episodes=2, deterministic=deterministic)
        assert result.usage is not None
        assert result.usage[2] > 0.99
        assert 0.0 <= result.success_rate <= 1.0
        assert result.ci_low <= result.success_rate <= result.ci_high


def test_evaluate_success_flat_model_and_no_success_info():
    model = FlatPPO("MlpPolicy", "CartPole-v1", n_steps=8, batch_size=8, device="cpu")
    result = evaluate_success(model, make_vec_env("CartPole-v1", n_envs=2, seed=0), n_episodes=3)
    assert result.usage is None
    assert result.n_episodes == 3
    assert np.isnan(result.success_rate)
    as_dict = result.to_dict()
    assert as_dict["success_rate"] is None and as_dict["usage"] is None
    assert "n/a" in result.summary()


def test_evaluate_success_bad_n_episodes():
    model = FlatPPO("MlpPolicy", "CartPole-v1", n_steps=8, batch_size=8, device="cpu")
    with pytest.raises(ValueError, match="n_episodes"):
        evaluate_success(model, model.get_env(), n_episodes=0)


def test_evaluate_success_progress_bar_counts_the_counted_episodes(capsys):
    """The bar (stderr) counts the episodes evaluate_policy counts: env 0 ends 20 short episodes while env 1 ends one
    long one, but only 5 of each are counted; the success rate so far is shown beside it."""
    env = DummyVecEnv([lambda: FixedLengthEnv(1, True), lambda: FixedLengthEnv(20, False)])
    model = FlatPPO("MlpPolicy", env, n_steps=8, batch_size=8, device="cpu")
    result = evaluate_success(model, env, n_episodes=10, progress_bar=True, desc="checking")
    err = capsys.readouterr().err
    assert result.n_episodes == 10
    assert "checking: 100%" in err and "10/10" in err and "success 0.500" in err and "11/10" not in err
    evaluate_success(model, env, n_episodes=2)
    assert capsys.readouterr().err == ""  # no bar unless asked
