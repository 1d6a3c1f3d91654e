"""Invariants of all six algorithms (PrimitivesPPO / A2C, RecurrentPrimitivesPPO / A2C, OptionCriticPPO, MLSHPPO).

The PPO ratio is 1 at learning rate 0 (and no parameter moves), an update keeps everything finite, a model saved and
loaded in a fresh process acts identically, and ``predict`` has SB3's shapes and state handling. A NaN / inf from the
env (observation, reward) raising a ``ValueError`` that names the rollout step and the env index is
``tests/test_reliability.py::test_nan_in_env_raises``, parametrised over the same six algorithms.
"""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_primitives import A2C, MLSHPPO, PPO, OptionCriticPPO, RecurrentPrimitivesA2C, RecurrentPrimitivesPPO

ALGOS = [PPO, A2C, RecurrentPrimitivesPPO, RecurrentPrimitivesA2C, OptionCriticPPO, MLSHPPO]
PPO_LIKE = (PPO, RecurrentPrimitivesPPO, OptionCriticPPO, MLSHPPO)
RECURRENT = (RecurrentPrimitivesPPO, RecurrentPrimitivesA2C)
ENV_IDS = ["CartPole-v1", "Pendulum-v1"]  # Discrete and Box actions
N_STEPS = 8


def small_model(algo, env_id="CartPole-v1", **kwargs):
    """One of the six algorithms, tiny: one 8-step rollout, one epoch over one minibatch."""
    params = dict(n_steps=N_STEPS, seed=0, **({"batch_size": N_STEPS, "n_epochs": 1} if algo in PPO_LIKE else {}))
    if algo is MLSHPPO:
        params.update(macro_duration=4, warmup_time=0, master_batch_size=4)
    params.update(kwargs)
    return algo("MlpPolicy", make_vec_env(env_id, n_envs=1, seed=0), device="cpu", **params)


def parameters(model):
    return {name: value.detach().clone() for name, value in model.policy.state_dict().items()}


@pytest.mark.parametrize("algo", ALGOS, ids=lambda algo: algo.__name__)
def test_ratio_at_zero_learning_rate(algo):
    """At learning rate 0 an update moves no parameter, and PPO's ratio of new to old probabilities is 1."""
    zero = dict(master_learning_rate=0.0) if algo is MLSHPPO else {}
    model = small_model(algo, learning_rate=0.0, **zero)
    before = parameters(model)
    model.learn(N_STEPS)
    assert model._n_updates >= 1
    for name, value in parameters(model).items():
        if algo is MLSHPPO and name.startswith("master_"):
            continue  # MLSH re-initialises its master at every new task (learn starts one)
        th.testing.assert_close(value, before[name], rtol=0, atol=0, msg=name)
    logged = model.logger.name_to_value
    if algo is MLSHPPO:  # its master and sub-policy updates each keep the largest |ratio - 1|
        deviations = model.last_ratio_deviation
        assert deviations and all(d == pytest.approx(0.0, abs=1e-6) for d in deviations.values()), deviations
    elif algo in PPO_LIKE:
        assert logged["train/clip_fraction"] == 0.0
        assert abs(logged["train/approx_kl"]) < 1e-6


@pytest.mark.parametrize("algo", ALGOS, ids=lambda algo: algo.__name__)
def test_update_is_finite(algo):
    """After updates at the default learning rate, every parameter and every logged training value is finite."""
    model = small_model(algo)
    model.learn(2 * N_STEPS)
    assert all(th.isfinite(value).all() for value in model.policy.state_dict().values() if value.is_floating_point())
    logged = {key: value for key, value in model.logger.name_to_value.items() if isinstance(value, (int, float, np.number))}
    assert any(key.startswith("train/") for key in logged)
    assert all(math.isfinite(float(value)) for value in logged.values()), logged


# The same two deterministic steps in this process and in a fresh one: three envs, the state carried between them.
PREDICT_TWICE = """
def predict_twice(model, obs):
    first, state = model.predict(obs[0], state=None, episode_start=np.ones(3, dtype=bool), deterministic=True)
    second, _ = model.predict(obs[1], state=state, episode_start=np.zeros(3, dtype=bool), deterministic=True)
    return [first.tolist(), second.tolist()]
"""
namespace: dict = {"np": np}
exec(PREDICT_TWICE, namespace)
predict_twice = namespace["predict_twice"]


@pytest.fixture(scope="module")
def saved_and_reloaded(tmp_path_factory):
    """Per algorithm: the actions of a trained model, and those of its saved copy loaded in one fresh process."""
    folder = tmp_path_factory.mktemp("save_load")
    expected = {}
    for algo in ALGOS:
        model = small_model(algo)
        model.learn(N_STEPS)
        obs = np.stack([[model.observation_space.sample() for _ in range(3)] for _ in range(2)])
        expected[algo.__name__] = predict_twice(model, obs)
        model.save(folder / f"{algo.__name__}.zip")
        np.save(folder / f"{algo.__name__}.npy", obs)
    code = (
        f"import json, numpy as np, sb3_primitives\n{PREDICT_TWICE}\n"
        f"print(json.dumps({{name: predict_twice(getattr(sb3_primitives, name).load(r'{folder}/' + name + '.zip', "
        f"device='cpu'), np.load(r'{folder}/' + name + '.npy')) for name in {sorted(expected)!r}}}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return expected, json.loads(out.strip().splitlines()[-1])


@pytest.mark.parametrize("algo", ALGOS, ids=lambda algo: algo.__name__)
def test_save_load(algo, saved_and_reloaded):
    """A trained model saved and loaded in a fresh process (``sys.executable``) takes the same deterministic actions."""
    expected, reloaded = saved_and_reloaded
    assert reloaded[algo.__name__] == expected[algo.__name__]


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("algo", ALGOS, ids=lambda algo: algo.__name__)
def test_predict(algo, env_id):
    """SB3's shapes: one observation gives one action of the action space's shape, a batch of 3 gives 3; the state
    is None for a feed-forward policy and the next state (to pass back) for a recurrent / option / MLSH one."""
    model = small_model(algo, env_id)
    space = model.action_space
    single = model.observation_space.sample()
    action, state = model.predict(single, deterministic=True)
    assert action.shape == space.shape and space.contains(action.astype(space.dtype))
    if algo in (PPO, A2C):
        assert state is None
    else:
        assert state is not None
        action, _ = model.predict(single, state=state, episode_start=np.zeros(1, dtype=bool), deterministic=True)
        assert action.shape == space.shape
    batch = np.stack([model.observation_space.sample() for _ in range(3)])
    for deterministic in (True, False):
        actions, state = model.predict(batch, episode_start=np.ones(3, dtype=bool), deterministic=deterministic)
        assert actions.shape == (3, *space.shape)
        assert all(space.contains(a.astype(space.dtype)) for a in actions)
        if algo in RECURRENT:  # sb3-contrib's layout: (h, c), each (n_layers, n_envs, hidden)
            assert all(s.shape[1] == 3 for s in state)
