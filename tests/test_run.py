"""Learning tests: PrimitivesPPO / PrimitivesA2C train for real and reach a reward threshold.

Budgets and thresholds were measured on 2 cores (seeded): e.g. PPO CartPole 8k steps -> ~400, A2C CartPole 10k ->
~440, A2C IdentityEnvBox 10k -> ~34 (a random policy gets ~10 on IdentityEnvBox with eps=0.1 and ~20 on CartPole).
PPO IdentityEnvBox runs 20k steps: at 10k, stock SB3 PPO with the same arguments gets 19 / 32 / 22 (seeds 0-2), at 20k
37 / 100 / 39 and the primitives (0.4 defaults) 48 / 50 / 80. The thresholds keep a wide margin.
"""

import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnvBox
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_primitives import A2C, PPO


def box_env():
    return IdentityEnvBox(eps=0.1, ep_length=100)


CASES = {
    "ppo-discrete": (PPO, "CartPole-v1", 4, 8_000, 150, dict(n_steps=128, batch_size=128, learning_rate=1e-3), {}),
    "a2c-discrete": (A2C, "CartPole-v1", 8, 10_000, 100, dict(n_steps=8, learning_rate=1e-3), {}),
    "ppo-continuous": (PPO, box_env, 4, 20_000, 40, dict(n_steps=128, batch_size=128, learning_rate=1e-3), {}),
    "a2c-continuous": (
        A2C, box_env, 8, 10_000, 20, dict(n_steps=8, learning_rate=1e-3, normalize_advantage=True), dict(log_std_init=-0.5)
    ),
}  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_learns(case: str):
    algo, env_id, n_envs, steps, threshold, kwargs, policy_kwargs = CASES[case]
    env = make_vec_env(env_id, n_envs=n_envs, seed=0)
    model = algo("MlpPolicy", env, seed=0, policy_kwargs=dict(n_primitives=2, **policy_kwargs), **kwargs)
    model.learn(steps)
    mean_reward, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=10, deterministic=True)
    assert mean_reward >= threshold, f"{case}: mean reward {mean_reward:.1f} < {threshold}"
    # both primitives exist in the logs and alpha is a distribution
    values = model.logger.name_to_value
    assert abs(values["primitives/alpha_0"] + values["primitives/alpha_1"] - 1) < 1e-5
