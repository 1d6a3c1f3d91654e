import os

import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

import sb3_primitives

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(autouse=True)
def _one_thread():
    """Tests run in parallel (pytest-xdist) on 2 cores: one torch thread each."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)


USAGE_ENV_ID = "Primitives-FourRooms4Goals-v0"
USAGE_K = 3
USAGE_N_ENVS, USAGE_N_STEPS = 2, 32


@pytest.fixture(scope="session")
def make_usage_model():
    """Builds the small Four-rooms model the usage / callback tests share (K=3, 2 envs x 32 steps per rollout)."""

    def make(seed: int = 0) -> sb3_primitives.PPO:
        env = make_vec_env(USAGE_ENV_ID, n_envs=USAGE_N_ENVS, seed=seed, env_kwargs=dict(max_steps=40))
        return sb3_primitives.PPO(
            "MlpPolicy",
            env,
            n_steps=USAGE_N_STEPS,
            batch_size=64,
            n_epochs=2,
            learning_rate=3e-3,
            policy_kwargs=dict(n_primitives=USAGE_K, latent_dim=4, net_arch=[16]),
            seed=seed,
        )

    return make
