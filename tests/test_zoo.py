"""The rl-zoo3 launcher: registration, samplers, ``train`` / ``enjoy`` and a 2-trial ``-optimize`` with a storage."""

import importlib.util
import os
import subprocess
import sys

import pytest

pytest.importorskip("rl_zoo3")
optuna = pytest.importorskip("optuna")

import rl_zoo3  # noqa: E402
import rl_zoo3.exp_manager  # noqa: E402
import rl_zoo3.hyperparams_opt  # noqa: E402
import rl_zoo3.train  # noqa: E402

from sb3_primitives import (  # noqa: E402
    A2C,
    PPO,
    zoo,
)

FR = "Primitives-FourRooms2Goals-v0"
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def run_zoo(*args: str, module: str = "sb3_primitives.zoo", timeout: int = 240) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", module, *args], capture_output=True, text=True, env=ENV, timeout=timeout, check=False
    )


def test_register_algorithms_samplers_and_namespace():
    zoo.register()
    for module in (rl_zoo3, rl_zoo3.train, rl_zoo3.exp_manager, rl_zoo3.utils):
        assert module.ALGOS["primitives_ppo"] is PPO
        assert module.ALGOS["primitives_a2c"] is A2C
    for name in ("primitives_ppo", "primitives_a2c"):
        assert name in rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER
        assert name in rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER
    assert rl_zoo3.train.ExperimentManager is zoo.PrimitivesExperimentManager
    # policy_kwargs strings are eval'ed in rl_zoo3.exp_manager's namespace: both spellings resolve there
    namespace = vars(rl_zoo3.exp_manager)
    from sb3_primitives.envs import MiniGridFeaturesExtractor

    assert eval("sb3_primitives.envs.MiniGridFeaturesExtractor", namespace) is MiniGridFeaturesExtractor
    assert eval("__import__('sb3_primitives.envs').envs.MiniGridFeaturesExtractor", namespace) is MiniGridFeaturesExtractor


@pytest.mark.parametrize("algo", ["primitives_ppo", "primitives_a2c"])
def test_sampler_paper_grid_and_base_policy_kwargs(algo):
    sampler = {"primitives_ppo": zoo.sample_primitives_ppo_params, "primitives_a2c": zoo.sample_primitives_a2c_params}[algo]
    zoo._BASE_POLICY_KWARGS.clear()
    zoo._BASE_POLICY_KWARGS.update(latent_dim=8, features_extractor_class="kept")
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(5):
        trial = study.ask()
        params = sampler(trial, 1, 4, {})
        assert params["beta_ind"] in zoo.BETA_GRID and params["beta_reg"] in zoo.BETA_GRID
        kwargs = params["policy_kwargs"]
        assert kwargs["n_primitives"] in zoo.N_PRIMITIVES_GRID
        assert kwargs["latent_dim"] == 8 and kwargs["features_extractor_class"] == "kept"  # the yaml's, kept
        assert set(kwargs["net_arch"]) == {"pi", "vf"}
        assert 0.97 <= params["gamma"] < 1.0
        # the converter turns the stored trial params back into the same hyperparameters (rl-zoo3's --trial-id)
        converted = zoo.convert_primitives_params(trial.params)
        assert converted["beta_ind"] == params["beta_ind"]
        assert converted["policy_kwargs"]["n_primitives"] == kwargs["n_primitives"]
        study.tell(trial, 0.0)
    zoo._BASE_POLICY_KWARGS.clear()


def test_zoo_train_and_enjoy(tmp_path):
    # no -conf: the launcher passes the packaged yaml (rl-zoo3 alone would look inside its own package)
    train = run_zoo(
        "train", "--algo", "primitives_ppo", "--env", FR, "-n", "256", "-f", str(tmp_path),
        "--eval-freq", "-1", "--num-threads", "1", "--seed", "3", "-params", "n_envs:2", "n_steps:64", "batch_size:64",
        "n_epochs:1",
    )  # fmt: skip
    assert train.returncode == 0, train.stderr[-3000:]
    assert "Using the packaged hyperparameters" in train.stdout
    run_dir = tmp_path / "primitives_ppo" / f"{FR}_1"
    model_path = run_dir / f"{FR}.zip"
    assert model_path.is_file()
    loaded = PPO.load(model_path, device="cpu")
    assert loaded.policy.n_primitives == 2 and loaded.num_timesteps == 256  # n_primitives from the packaged yaml
    assert (run_dir / FR / "config.yml").is_file()
    if importlib.util.find_spec("requests") is None:
        pytest.skip("rl-zoo3's enjoy imports its Hugging Face helpers, which need `requests`")
    enjoy = run_zoo(
        "enjoy", "--algo", "primitives_ppo", "--env", FR, "-f", str(tmp_path), "--no-render",
        "-n", "60", "--num-threads", "1",
    )  # fmt: skip
    assert enjoy.returncode == 0, enjoy.stderr[-3000:]
    assert f"Loading {model_path}" in enjoy.stdout


def test_zoo_optimize_two_trials_with_storage(tmp_path):
    storage = tmp_path / "study.log"  # an Optuna journal file: many workers can share it (--storage)
    result = run_zoo(
        "train", "--algo", "primitives_a2c", "--env", "CartPole-v1", "-n", "200", "-f", str(tmp_path), "-optimize",
        "--n-trials", "2", "--n-jobs", "1", "--sampler", "random", "--pruner", "none", "--n-evaluations", "1",
        "--eval-episodes", "2", "--storage", str(storage), "--study-name", "cartpole", "--no-optim-plots",
        "--num-threads", "1", "--seed", "0", "-params", "n_envs:2",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert "Number of finished trials:  2" in result.stdout
    study = optuna.load_study(
        study_name="cartpole",
        storage=optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(storage))),
    )
    trials = study.get_trials(states=[optuna.trial.TrialState.COMPLETE])
    assert len(trials) == 2
    for trial in trials:
        assert trial.params["beta_ind"] in zoo.BETA_GRID and trial.params["beta_reg"] in zoo.BETA_GRID
        assert trial.params["n_primitives"] in zoo.N_PRIMITIVES_GRID


def test_plain_rl_zoo3_trains_the_flat_baseline_yaml(tmp_path):
    """The documented plain rl-zoo3 command: a flat baseline, package envs via --gym-packages, -conf explicit."""
    result = run_zoo(
        "--algo", "a2c", "--env", "Primitives-MovingBandits-v0", "--gym-packages", "sb3_primitives", "-conf",
        str(zoo.default_config("a2c")), "-n", "128", "-f", str(tmp_path), "--eval-freq", "-1", "--num-threads", "1",
        "-params", "n_envs:2",
        module="rl_zoo3.train",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert (tmp_path / "a2c" / "Primitives-MovingBandits-v0_1" / "Primitives-MovingBandits-v0.zip").is_file()


def test_zoo_usage_errors(capsys):
    with pytest.raises(SystemExit) as no_script:
        zoo.main([])
    assert no_script.value.code == 2
    assert "python -m sb3_primitives.zoo" in capsys.readouterr().out
    with pytest.raises(SystemExit) as unknown:
        zoo.main(["fly"])
    assert unknown.value.code == 2
    assert "unknown script 'fly'" in capsys.readouterr().err


def test_adding_an_algorithm_is_one_registry_entry(monkeypatch):
    """A new class in ZOO_ALGOS reaches rl-zoo3, its Optuna sampler (by signature) and the CLI's --algo."""
    from sb3_primitives import cli

    class MyPrimitivesPPO(PPO):
        pass

    class MyPrimitivesA2C(A2C):
        pass

    monkeypatch.setitem(zoo.ZOO_ALGOS, "my_primitives_ppo", MyPrimitivesPPO)
    monkeypatch.setitem(zoo.ZOO_ALGOS, "my_primitives_a2c", MyPrimitivesA2C)
    zoo.register()
    try:
        assert rl_zoo3.train.ALGOS["my_primitives_ppo"] is MyPrimitivesPPO
        samplers = rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER
        assert samplers["my_primitives_ppo"] is zoo.sample_primitives_ppo_params  # takes n_epochs: PPO's space
        assert samplers["my_primitives_a2c"] is zoo.sample_primitives_a2c_params
        assert cli.get_algo_class("my_primitives_a2c") is MyPrimitivesA2C
        assert zoo.default_config("my_primitives_ppo").name == "my_primitives_ppo.yml"  # the one file to add
    finally:
        for name in ("my_primitives_ppo", "my_primitives_a2c"):
            for table in (rl_zoo3.utils.ALGOS, rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER,
                          rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER):  # fmt: skip
                table.pop(name, None)


def test_policy_kwargs_override_updates_the_yaml_dict():
    merged = zoo._merge_policy_kwargs("dict(n_primitives=2, net_arch=[128])", "dict(n_primitives=4)")
    assert eval(merged, vars(rl_zoo3.exp_manager)) == {"n_primitives": 4, "net_arch": [128]}
    assert zoo._merge_policy_kwargs({"net_arch": [8]}, "dict(latent_dim=4)") == {"net_arch": [8], "latent_dim": 4}
