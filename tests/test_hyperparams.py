"""Every packaged yaml entry loads and builds its model and env (no training); the paper's values are in place."""

import importlib.util

import pytest
import torch as th
import yaml

from sb3_primitives.cli import algorithms, get_algo_class, load_hyperparams, make_env, prepare_hyperparams
from sb3_primitives.common.policies import InfoBottleneckEnsemblePolicy
from sb3_primitives.envs import ANT_IDS, DEPRECATED_IDS, ENV_IDS, MINIGRID_IDS
from sb3_primitives.zoo import HYPERPARAMS_DIR, ZOO_ALGOS

th.set_num_threads(1)
PAPER_GRID = (0.001, 0.005, 0.009)


def entries(algo: str) -> dict:
    with open(HYPERPARAMS_DIR / f"{algo}.yml") as file:
        return yaml.safe_load(file)


#: the packaged yaml files of the registered algorithms (this package's and the flat baselines)
ALGOS = sorted(path.stem for path in HYPERPARAMS_DIR.glob("*.yml") if path.stem in algorithms())
CASES = [(algo, env_id) for algo in ALGOS for env_id in entries(algo)]


def test_one_registry_and_one_yaml_per_algorithm():
    """ZOO_ALGOS is the registry: each entry has its packaged yaml (and with it every test of this file)."""
    assert set(ZOO_ALGOS) <= set(ALGOS)
    assert {"ppo", "a2c"} <= set(ALGOS)  # the flat baselines' yaml
    for algo, cls in ZOO_ALGOS.items():
        assert algorithms()[algo] is cls and get_algo_class(algo) is cls


@pytest.mark.parametrize("algo", ["primitives_ppo", "primitives_a2c", "ppo", "a2c"])  # later algorithms: their tasks
def test_every_paper_task_has_an_entry(algo):
    assert set(ENV_IDS) <= set(entries(algo))
    for old_id, new_id in DEPRECATED_IDS.items():  # the deprecated ids keep their entries, equal to the new ids'
        assert entries(algo)[old_id] == entries(algo)[new_id]


@pytest.mark.parametrize("algo, env_id", CASES, ids=[f"{a}-{e}" for a, e in CASES])
def test_entry_builds_model_and_env(algo, env_id):
    if env_id in ANT_IDS and importlib.util.find_spec("gymnasium_robotics") is None:
        pytest.skip("AntMaze needs gymnasium_robotics")
    hyperparams = load_hyperparams(algo, env_id)
    assert {"n_envs", "n_timesteps", "policy"} <= set(hyperparams)
    kwargs, settings = prepare_hyperparams(algo, hyperparams)
    assert settings["n_timesteps"] >= 1e5
    # fewer envs than the yaml's (up to 64) only to keep the test fast: the model does not depend on the count
    env = make_env(env_id, min(settings["n_envs"], 2), 0, settings)
    try:
        model = get_algo_class(algo)(env=env, device="cpu", **kwargs)
        is_primitives = isinstance(model.policy, InfoBottleneckEnsemblePolicy)
        assert is_primitives == ("primitives_" in algo)
        if is_primitives:
            assert model.policy.n_primitives == kwargs["policy_kwargs"].get("n_primitives", 4)
            assert model.beta_ind in PAPER_GRID and model.beta_reg in PAPER_GRID
            if not model.policy.recurrent:  # the encoder the README's benchmarks measure: mu_k = the trunk's output
                assert model.policy.encoder_mean == "trunk"
        if env_id in MINIGRID_IDS:
            from sb3_primitives.envs import MiniGridFeaturesExtractor

            assert kwargs["policy_kwargs"]["features_extractor_class"] is MiniGridFeaturesExtractor  # the paper's CNN + GRU
        obs = env.reset()
        actions, _ = model.predict(obs, deterministic=True)
        assert env.action_space.contains(actions[0])
    finally:
        env.close()


@pytest.mark.parametrize("algo", ["primitives_a2c", "recurrent_primitives_a2c", "a2c"])
@pytest.mark.parametrize("env_id", [*MINIGRID_IDS, "Primitives-FourRooms2Goals-v0"])
def test_minigrid_a2c_paper_values(algo, env_id):
    """Appendix B/C: A2C, RMSProp, lr 7e-4, 64 envs, 5 steps, gamma 0.99, GAE 0.95, entropy 0.01, value 0.5, grad 0.5."""
    hyperparams = load_hyperparams(algo, env_id)
    expected = dict(n_envs=64, n_steps=5, learning_rate=7e-4, gamma=0.99, gae_lambda=0.95, ent_coef=0.01, vf_coef=0.5)
    assert {key: hyperparams[key] for key in expected} == expected
    assert hyperparams["max_grad_norm"] == 0.5
    kwargs, settings = prepare_hyperparams(algo, hyperparams)
    env = make_env(env_id, 1, 0, settings)
    model = get_algo_class(algo)(env=env, device="cpu", **kwargs)
    assert isinstance(model.policy.optimizer, th.optim.RMSprop)  # SB3 A2C's use_rms_prop=True
    env.close()


@pytest.mark.parametrize("algo", ["primitives_ppo", "ppo"])
def test_bandits_ppo_paper_values(algo):
    """Appendix D: PPO, Adam lr 3e-5, 10 epochs, batch 64, gamma 0.99, entropy 0, value coefficient 1.0."""
    hyperparams = load_hyperparams(algo, "Primitives-MovingBandits-v0")
    expected = dict(learning_rate=3e-5, n_epochs=10, batch_size=64, gamma=0.99, ent_coef=0.0, vf_coef=1.0, max_grad_norm=0.5)
    assert {key: hyperparams[key] for key in expected} == expected
    kwargs, settings = prepare_hyperparams(algo, hyperparams)
    env = make_env("Primitives-MovingBandits-v0", 1, 0, settings)
    model = get_algo_class(algo)(env=env, device="cpu", **kwargs)
    assert isinstance(model.policy.optimizer, th.optim.Adam)
    assert model.policy.optimizer.defaults["betas"] == (0.9, 0.999)
    env.close()


@pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason="needs rl-zoo3")
@pytest.mark.parametrize("algo, env_id", CASES, ids=[f"{a}-{e}" for a, e in CASES])
def test_policy_kwargs_resolve_in_rl_zoo3_namespace(algo, env_id):
    """rl-zoo3 evals policy_kwargs in rl_zoo3.exp_manager's globals (nn is there, sb3_primitives is not)."""
    import rl_zoo3.exp_manager

    namespace = {key: value for key, value in vars(rl_zoo3.exp_manager).items() if key != "sb3_primitives"}
    text = entries(algo)[env_id].get("policy_kwargs", "dict()")
    assert isinstance(eval(text, namespace), dict)
