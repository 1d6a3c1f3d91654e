"""The continual-learning runner (sb3_primitives/tools/continual.py, paper appendix E)."""

import json

import gymnasium as gym
import numpy as np
import pytest
import stable_baselines3 as sb3
from gymnasium import spaces

from sb3_primitives import A2C
from sb3_primitives.tools.continual import ContinualResult, Stage, four_rooms_stages, run_continual


class OneStepEnv(gym.Env):
    """Episodes of one step; ``info["is_success"]`` is always ``success``."""

    def __init__(self, success: bool = True, obs_dim: int = 3) -> None:
        self.success = success
        self.observation_space = spaces.Box(-1.0, 1.0, (obs_dim,), np.float32)
        self.action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), float(self.success), True, False, {"is_success": self.success}


def succeeding() -> gym.Env:
    return OneStepEnv(True)


def failing() -> gym.Env:
    return OneStepEnv(False)


def make_model(primitives: bool = True):
    env = OneStepEnv()
    if primitives:
        return A2C("MlpPolicy", env, n_steps=8, seed=0, policy_kwargs=dict(n_primitives=3, net_arch=[8], latent_dim=2))
    return sb3.A2C("MlpPolicy", env, n_steps=8, seed=0, policy_kwargs=dict(net_arch=[8]))


def test_run_continual_stops_at_threshold_or_budget(tmp_path):
    model = make_model()
    stages = [Stage(succeeding, 1.0, 400), Stage(failing, 0.5, 48), Stage(failing, 0.0, 400)]
    result = run_continual(model, stages, eval_freq=16, n_eval_episodes=5, seed=0, json_path=tmp_path / "result.json")
    assert isinstance(result, ContinualResult) and result.algorithm == "PrimitivesA2C"
    first, second, third = result.stages
    # succeeds at its first evaluation (after 16 frames, one A2C rollout = 8 frames)
    assert first.reached and first.frames == 16 and len(first.evaluations) == 1 and first.success_rate == 1.0
    # never succeeds: uses its whole budget, evaluated every 16 frames
    assert not second.reached and second.frames == 48 and second.success_rate == 0.0
    assert [e.timesteps for e in second.evaluations] == [16, 32, 48]
    # threshold 0: reached at the first evaluation
    assert third.reached and third.frames == 16
    assert result.frames_per_stage == [16, 48, 16] and result.total_frames == 80
    assert model.num_timesteps == 80  # one model, trained across the stages
    assert len(first.usage) == 3 and np.isclose(sum(first.usage), 1.0)
    saved = json.loads((tmp_path / "result.json").read_text())
    assert saved["total_frames"] == 80 and saved["stages"][1]["evaluations"][2]["timesteps"] == 48


def test_run_continual_runs_the_flat_baseline():
    result = run_continual(make_model(primitives=False), [Stage(succeeding, 1.0, 64)], eval_freq=8, n_eval_episodes=2)
    assert result.algorithm == "A2C" and result.stages[0].reached and result.stages[0].usage is None


def test_run_continual_final_evaluation_when_budget_is_not_a_multiple():
    result = run_continual(make_model(), [Stage(failing, 1.0, 24)], eval_freq=16, n_eval_episodes=2)
    assert [e.timesteps for e in result.stages[0].evaluations] == [16, 24]


def test_run_continual_custom_evaluate_function():
    calls = []

    class Result:
        success_rate, ci_low, ci_high, mean_reward, usage = 0.9, 0.8, 1.0, 1.0, None

    def evaluate(model, env, n_episodes, deterministic):
        calls.append((n_episodes, deterministic))
        return Result()

    result = run_continual(make_model(), [Stage(failing, 0.85, 64)], eval_freq=8, n_eval_episodes=7, evaluate=evaluate)
    assert result.stages[0].reached and calls == [(7, False)]  # the paper's mode by default: stochastic


def test_run_continual_between_stages_changes_the_model():
    from sb3_primitives.tools.transfer import add_primitives

    def grow(model, stage, env):
        return add_primitives(model, copies=[0])

    model = make_model()
    result = run_continual(model, [Stage(succeeding, 1.0, 8)] * 3, eval_freq=8, n_eval_episodes=2, between_stages=grow)
    assert [len(stage.usage) for stage in result.stages] == [3, 4, 5]
    assert result.model.policy.n_primitives == 5 and result.model.num_timesteps == 24
    with pytest.raises(TypeError, match="between_stages"):
        run_continual(model, [Stage(succeeding, 1.0, 8)] * 2, eval_freq=8, between_stages=lambda m, s, e: None)


def test_four_rooms_stages_are_the_papers():
    stages = four_rooms_stages([10, 20, 30])
    assert [s.env_id for s in stages] == [f"Primitives-FourRooms{n}Goals-v0" for n in (2, 4, 8)]
    assert [s.threshold for s in stages] == [1.0, 1.0, 0.6]
    assert [s.max_timesteps for s in stages] == [10, 20, 30]
    with pytest.raises(ValueError, match="max_timesteps"):
        four_rooms_stages([1, 2])


def test_stage_and_runner_errors():
    with pytest.raises(ValueError, match="threshold"):
        Stage("CartPole-v1", 1.5, 10)
    with pytest.raises(ValueError, match="max_timesteps"):
        Stage("CartPole-v1", 0.5, 0)
    with pytest.raises(TypeError, match="env_id"):
        Stage(3, 0.5, 10)
    with pytest.raises(ValueError, match="stages"):
        run_continual(make_model(), [])
    with pytest.raises(ValueError, match="eval_freq"):
        run_continual(make_model(), [Stage(succeeding, 1.0, 8)], eval_freq=0)
    with pytest.raises(TypeError, match="model"):
        run_continual("PPO", [Stage(succeeding, 1.0, 8)])
    with pytest.raises(ValueError):  # SB3's set_env: a stage with other spaces needs transfer_to_env first
        run_continual(make_model(), [Stage(lambda: OneStepEnv(obs_dim=5), 1.0, 8)])
