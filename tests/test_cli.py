"""The ``sb3-primitives`` command: train -> eval on a discrete and a continuous task, resume, and its error lines."""

import importlib.util
import json
import os
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th
import yaml
from stable_baselines3 import PPO as FlatPPO
from stable_baselines3 import SAC
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_primitives import PPO
from sb3_primitives.cli import main

th.set_num_threads(1)
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def run_cli(*args: str, module: str = "sb3_primitives", timeout: int = 240) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", module, *args], capture_output=True, text=True, env=ENV, timeout=timeout, check=False
    )


def saved_num_timesteps(path: Path) -> int:
    with zipfile.ZipFile(path) as archive:
        return json.loads(archive.read("data"))["num_timesteps"]


def last_json(stdout: str) -> dict:
    return json.loads(stdout.strip().splitlines()[-1])


def test_train_eval_resume_discrete(tmp_path):
    log_dir = tmp_path / "fr0"
    train = run_cli(
        "train", "--algo", "primitives_ppo", "--env", "Primitives-FourRooms-v0", "--seed", "1", "--timesteps", "512",
        "--n-envs", "2", "--log-dir", str(log_dir), "--save-freq", "256", "--eval-freq", "256", "--eval-episodes", "1",
        "--num-threads", "1", "n_steps=64", "batch_size=64", "n_epochs=2", "beta_ind=0.009",
    )  # fmt: skip
    assert train.returncode == 0, train.stderr
    if importlib.util.find_spec("rich") is not None and importlib.util.find_spec("tqdm") is not None:
        assert "━" in train.stdout + train.stderr  # SB3's (rich) progress bar
    if importlib.util.find_spec("tensorboard") is None:  # the csv / stdout fallback, said once
        assert train.stderr.count("tensorboard is not installed: logging to csv and stdout only") == 1
    else:
        assert list(log_dir.glob("events.out.tfevents.*"))
    assert (log_dir / "model.zip").is_file()
    assert saved_num_timesteps(log_dir / "model.zip") == 512
    assert (log_dir / "checkpoints" / "primitives_ppo_256_steps.zip").is_file()
    assert (log_dir / "eval" / "evaluations.npz").is_file()  # EvalCallback ran
    assert (log_dir / "progress.csv").is_file()
    # the config actually used, beside the model, readable as a --config
    used = yaml.safe_load((log_dir / "config.yml").read_text())["Primitives-FourRooms-v0"]
    assert used["beta_ind"] == 0.009 and used["n_steps"] == 64 and used["n_envs"] == 2 and used["n_timesteps"] == 512
    assert "train/info_ind_loss" in (log_dir / "progress.csv").read_text().splitlines()[0]  # the logger's csv

    evaluation = run_cli(
        "eval", "--env", "Primitives-FourRooms-v0", "--model", str(log_dir / "model.zip"), "--episodes", "4",
        "--n-envs", "3", "--json", "--num-threads", "1",
    )  # fmt: skip
    assert evaluation.returncode == 0, evaluation.stderr
    assert "success rate:" in evaluation.stdout and "95% Wilson CI" in evaluation.stdout
    result = last_json(evaluation.stdout)
    assert result["algo"] == "primitives_ppo" and result["deterministic"] is True
    assert result["n_episodes"] == 4 and result["n_success_reported"] == 4
    assert 0.0 <= result["ci_low"] <= result["success_rate"] <= result["ci_high"] <= 1.0
    assert 1 <= result["mean_length"] <= 300
    assert len(result["usage"]) == 2 and sum(result["usage"]) == pytest.approx(1.0)

    # resume from the checkpoint (with another number of envs): the step counter continues (reset_num_timesteps=False)
    resumed = run_cli(
        "train", "--algo", "primitives_ppo", "--env", "Primitives-FourRooms-v0", "--timesteps", "256", "--n-envs", "4",
        "--log-dir", str(tmp_path / "resumed"), "--resume", str(log_dir / "checkpoints" / "primitives_ppo_256_steps.zip"),
        "--save-freq", "0", "--eval-freq", "0", "--no-progress-bar", "--num-threads", "1", "n_steps=64", "batch_size=64",
        "ent_coef=0.05",
    )  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    assert saved_num_timesteps(tmp_path / "resumed" / "model.zip") == 512
    with zipfile.ZipFile(tmp_path / "resumed" / "model.zip") as archive:
        data = json.loads(archive.read("data"))
    assert data["ent_coef"] == 0.05 and data["beta_ind"] == 0.009  # the override applies, the checkpoint's values stay
    assert "resumed from" in (tmp_path / "resumed" / "config.yml").read_text()


def console_script() -> list[str]:
    """The installed ``sb3-primitives`` console script, or ``python -m sb3_primitives``."""
    script = shutil.which("sb3-primitives", path=os.path.dirname(sys.executable))
    return [script] if script is not None else [sys.executable, "-m", "sb3_primitives"]


def test_train_eval_continuous(tmp_path):
    log_dir = tmp_path / "pendulum"
    common = dict(capture_output=True, text=True, env=ENV, timeout=240, check=False)
    train = subprocess.run(
        [*console_script(), "train", "--algo", "primitives_a2c", "--env", "Pendulum-v1", "--timesteps", "400",
         "--n-envs", "2", "--log-dir", str(log_dir), "--save-freq", "0", "--eval-freq", "0", "--no-progress-bar",
         "--num-threads", "1", "policy_kwargs=dict(n_primitives=3, net_arch=[16])", "learning_rate=lin_1e-3"],
        **common,
    )  # fmt: skip
    assert train.returncode == 0, train.stderr
    evaluation = run_cli(
        "eval", "--env", "Pendulum-v1", "--model", str(log_dir / "model.zip"), "--algo", "primitives_a2c",
        "--episodes", "2", "--n-envs", "2", "--stochastic", "--json", "--num-threads", "1",
    )  # fmt: skip
    assert evaluation.returncode == 0, evaluation.stderr
    result = last_json(evaluation.stdout)
    assert result["deterministic"] is False and result["n_episodes"] == 2
    assert result["mean_length"] == 200  # Pendulum's time limit
    assert result["success_rate"] is None  # Pendulum reports no is_success
    assert "n/a" in evaluation.stdout
    assert len(result["usage"]) == 3 and sum(result["usage"]) == pytest.approx(1.0)


def test_flat_baseline_through_the_same_path(tmp_path, capsys):
    argv = ["train", "--algo", "ppo", "--env", "CartPole-v1", "--timesteps", "256", "--n-envs", "2", "--log-dir",
            str(tmp_path), "--save-freq", "0", "--eval-freq", "0", "--no-progress-bar", "n_steps=64",
            "batch_size=64"]  # fmt: skip
    assert main(argv) == 0
    assert FlatPPO.load(tmp_path / "model.zip", device="cpu").num_timesteps == 256
    capsys.readouterr()
    assert main(["eval", "--env", "CartPole-v1", "--model", str(tmp_path / "model.zip"), "--episodes", "3", "--json"]) == 0
    out = capsys.readouterr().out
    result = last_json(out)
    assert result["algo"] == "ppo" and result["usage"] is None and result["n_episodes"] == 3
    assert "primitive usage" not in out


# --- errors: one line on stderr, exit code 2 ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def saved_models(tmp_path_factory):
    folder = tmp_path_factory.mktemp("models")
    PPO("MlpPolicy", "Primitives-FourRooms-v0", n_steps=8, batch_size=8, device="cpu").save(folder / "primitives.zip")
    FlatPPO("MlpPolicy", "CartPole-v1", n_steps=8, batch_size=8, device="cpu").save(folder / "flat.zip")
    (folder / "not_a_model.zip").write_text("hello")
    return folder


def check_error(capsys, argv: list[str], message: str) -> str:
    """Run the command in-process: exit code 2 and one line on stderr with ``message``; return that line."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "error:" in err and message in err, err
    assert "Traceback" not in err
    return err


def test_error_unknown_env_id(capsys):
    check_error(capsys, ["train", "--algo", "ppo", "--env", "FourRooms-v9"], "unknown env id 'FourRooms-v9'")
    check_error(capsys, ["eval", "--env", "Primitives-FourRoom-v0", "--model", "x.zip"], "did you mean")


def test_error_missing_yaml_entry(capsys, tmp_path):
    check_error(capsys, ["train", "--algo", "primitives_ppo", "--env", "Acrobot-v1"], "no entry for env 'Acrobot-v1'")
    config = tmp_path / "mine.yml"
    config.write_text("CartPole-v1:\n  n_timesteps: 100\n")
    argv = ["train", "--algo", "a2c", "--env", "Pendulum-v1", "--config", str(config)]
    check_error(capsys, argv, "it has: CartPole-v1")
    check_error(capsys, [*argv[:-1], str(tmp_path / "missing.yml")], "not found")


def test_error_model_of_another_algorithm(capsys, saved_models):
    argv = ["eval", "--env", "CartPole-v1", "--model", str(saved_models / "flat.zip"), "--algo", "primitives_ppo"]
    check_error(capsys, argv, "is a ppo model, not --algo primitives_ppo")
    argv = ["eval", "--env", "Primitives-FourRooms-v0", "--model", str(saved_models / "primitives.zip"), "--algo", "a2c"]
    check_error(capsys, argv, "is a primitives_ppo model, not --algo a2c")
    argv = ["eval", "--env", "CartPole-v1", "--model", str(saved_models / "not_a_model.zip")]
    check_error(capsys, argv, "is not a Stable-Baselines3 model zip")
    argv = [
        "train",
        "--algo",
        "primitives_a2c",
        "--env",
        "Primitives-FourRooms-v0",
        "--resume",
        str(saved_models / "primitives.zip"),
    ]
    check_error(capsys, argv, "is a primitives_ppo model, not --algo primitives_a2c")


def test_error_observation_space_mismatch(capsys, saved_models):
    argv = ["eval", "--env", "CartPole-v1", "--model", str(saved_models / "primitives.zip"), "--episodes", "1"]
    check_error(capsys, argv, "observation space mismatch")
    argv = ["eval", "--env", "Primitives-MovingBandits-v0", "--model", str(saved_models / "flat.zip")]
    check_error(capsys, argv, "observation space mismatch")


@pytest.mark.parametrize(
    "override, message",
    [
        ("n_steps", "bad override 'n_steps': expected key=value"),
        ("=3", "bad override '=3'"),
        ("n_steps=many", "the value must be a Python literal"),
        ("n_step=8", "unknown hyperparameter 'n_step' for ppo (did you mean 'n_steps'?)"),
        ("learning_rate=fast", "bad learning_rate 'fast'"),
        ("policy_kwargs=dict(net_arch=[64]", "cannot evaluate policy_kwargs"),
        ("n_envs=0", "in the override n_envs=0: n_envs must be an integer >= 1, got 0"),
        ("n_epochs=2.5", "in the override n_epochs=2.5: n_epochs must be an integer, got 2.5"),
        ("gamma=True", "gamma must be a finite number, got True"),
        ("normalize_advantage='False'", "normalize_advantage must be a bool (True or False), got 'False'"),
        ("target_kl='0.1'", "target_kl must be None or a finite number, got '0.1'"),
        ("learning_rate=lin_1e999", "bad learning_rate 'lin_1e999'"),
        ("policy=3", "bad policy 3"),
        ("normalize=True", "handled by the rl-zoo3 launcher only"),
        ("n_steps=-4", "invalid hyperparameters for ppo on CartPole-v1"),
        ("seed=3", "'seed' is set on the command line: use --seed"),
    ],
)
def test_error_bad_override(capsys, tmp_path, override, message):
    argv = ["train", "--algo", "ppo", "--env", "CartPole-v1", "--log-dir", str(tmp_path), "--timesteps", "8", override]
    check_error(capsys, argv, message)


def spoil(source: Path, target: Path, member: str, content: bytes | None) -> Path:
    """Copy a model zip with ``member`` replaced by ``content`` (None: left out)."""
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(target, "w") as copy:
        for item in original.infolist():
            if item.filename != member:
                copy.writestr(item, original.read(item.filename))
            elif content is not None:
                copy.writestr(item, content)
    return target


def flip_bytes(source: Path, target: Path, member: str) -> Path:
    """Copy a model zip with some bytes of ``member`` overwritten in place (its CRC no longer matches)."""
    raw = bytearray(source.read_bytes())
    with zipfile.ZipFile(source) as archive:
        info = archive.getinfo(member)
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 64
    raw[start : start + 32] = bytes(32)
    target.write_bytes(bytes(raw))
    return target


@pytest.fixture(scope="module")
def broken_models(saved_models):
    """Damaged copies of a stock PPO CartPole model, and a model of another algorithm."""
    flat, folder = saved_models / "flat.zip", saved_models / "broken"
    folder.mkdir()
    with zipfile.ZipFile(flat) as archive:
        data = json.loads(archive.read("data"))
        policy = archive.read("policy.pth")
    data["observation_space"][":serialized:"] = "AAAA"
    SAC("MlpPolicy", "Pendulum-v1", buffer_size=100, device="cpu").save(folder / "sac.zip")
    return {
        "not_a_zip": saved_models / "not_a_model.zip",
        "crc": flip_bytes(flat, folder / "crc.zip", "policy.pth"),
        "garbage_policy": spoil(flat, folder / "garbage_policy.zip", "policy.pth", b"garbage"),
        "truncated_policy": spoil(flat, folder / "truncated_policy.zip", "policy.pth", policy[: len(policy) // 2]),
        "no_policy": spoil(flat, folder / "no_policy.zip", "policy.pth", None),
        "no_data": spoil(flat, folder / "no_data.zip", "data", None),
        "data_not_json": spoil(flat, folder / "data_not_json.zip", "data", b"{not json"),
        "data_a_list": spoil(flat, folder / "data_a_list.zip", "data", b"[1, 2]"),
        "bad_pickled_space": spoil(flat, folder / "bad_pickled_space.zip", "data", json.dumps(data).encode()),
        "sac": folder / "sac.zip",
    }


@pytest.mark.parametrize(
    "name, message",
    [
        ("not_a_zip", "is not a Stable-Baselines3 model zip"),
        ("crc", "is corrupted: its 'policy.pth' fails the CRC check"),
        ("garbage_policy", "is corrupted: torch cannot load its 'policy.pth'"),
        ("truncated_policy", "is corrupted: torch cannot load its 'policy.pth'"),
        ("no_policy", "has no 'policy.pth'"),
        ("no_data", "is not a Stable-Baselines3 model zip: it has no 'data'"),
        ("data_not_json", "is corrupted: its 'data' is not JSON"),
        ("data_a_list", "is corrupted: its 'data' is not a JSON object"),
        ("bad_pickled_space", "is corrupted: the objects in its 'data' cannot be read"),
        ("sac", "was saved by an algorithm other than primitives_ppo, primitives_a2c, ppo, a2c"),
    ],
)
def test_error_broken_model_file(capsys, broken_models, tmp_path, name, message):
    path = str(broken_models[name])
    check_error(capsys, ["eval", "--env", "CartPole-v1", "--model", path, "--episodes", "1"], f"{path!r} {message}")
    argv = ["train", "--algo", "ppo", "--env", "CartPole-v1", "--resume", path, "--timesteps", "8", "--log-dir", str(tmp_path)]
    check_error(capsys, argv, f"{path!r} {message}")


def test_error_model_needs_a_missing_module(capsys, tmp_path, monkeypatch):
    """A model whose policy class lives in a module that is not installed (cloudpickle saves classes by reference)."""
    (tmp_path / "gone_policy.py").write_text(
        "from stable_baselines3.common.policies import ActorCriticPolicy\n\n\nclass GonePolicy(ActorCriticPolicy):\n    pass\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    from gone_policy import GonePolicy

    FlatPPO(GonePolicy, "CartPole-v1", n_steps=8, batch_size=8, device="cpu").save(tmp_path / "model.zip")
    (tmp_path / "gone_policy.py").unlink()
    monkeypatch.delitem(sys.modules, "gone_policy")
    argv = ["eval", "--env", "CartPole-v1", "--model", str(tmp_path / "model.zip"), "--episodes", "1"]
    check_error(capsys, argv, "needs a module that is not installed: No module named 'gone_policy'")


def test_error_missing_model_file(capsys, tmp_path):
    missing = str(tmp_path / "missing.zip")
    check_error(capsys, ["eval", "--env", "CartPole-v1", "--model", missing], f"model file {missing!r} not found")
    argv = [
        "train",
        "--algo",
        "ppo",
        "--env",
        "CartPole-v1",
        "--resume",
        missing,
        "--timesteps",
        "8",
        "--log-dir",
        str(tmp_path),
    ]
    check_error(capsys, argv, f"model file {missing!r} not found")


def test_error_corrupted_policy_in_a_process(broken_models):
    """The issue's case: a damaged policy.pth gave a 29-line traceback and exit code 1."""
    result = run_cli("eval", "--env", "CartPole-v1", "--model", str(broken_models["truncated_policy"]), "--episodes", "1")
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert result.stderr.startswith("sb3-primitives eval: error: model file ") and "policy.pth" in result.stderr


@pytest.mark.parametrize(
    "text, message",
    [
        ("CartPole-v1:\n  n_steps: [8\n", "is not valid yaml (line 3, column 1)"),
        ("CartPole-v1:\n  n_steps: 8\n n_epochs: 2\n", "is not valid yaml"),
        ("- CartPole-v1\n", "must map env ids to hyperparameters"),
        ("CartPole-v1: 3\n", "the entry for 'CartPole-v1'"),
        (
            "CartPole-v1:\n  n_step: 8\n",
            "entry 'CartPole-v1': unknown hyperparameter 'n_step' for ppo (did you mean 'n_steps'?)",
        ),
        ("CartPole-v1:\n  n_epochs: 2.5\n", "entry 'CartPole-v1': n_epochs must be an integer, got 2.5"),
        ("CartPole-v1:\n  ent_coef: 1e-8\n", "ent_coef must be a finite number, got '1e-8' (yaml reads 1e-8 as a string"),
        ("CartPole-v1:\n  use_sde: 'no'\n", "use_sde must be a bool (True or False), got 'no'"),
        ("CartPole-v1:\n  n_timesteps: lots\n", "n_timesteps must be an integer >= 1, got 'lots'"),
        ("CartPole-v1:\n  n_envs: 2.0\n", "n_envs must be an integer >= 1, got 2.0"),
        ("CartPole-v1:\n  env_kwargs: [1]\n", "bad env_kwargs [1]: must be a mapping"),
        ("CartPole-v1:\n  policy_kwargs: 'dict(net_arch='\n", "cannot evaluate policy_kwargs"),
        ("CartPole-v1:\n  env_kwargs: {size: 3}\n  n_timesteps: 8\n", "bad env_kwargs for 'CartPole-v1'"),
    ],
)
def test_error_bad_yaml(capsys, tmp_path, text, message):
    config = tmp_path / "mine.yml"
    config.write_text(text)
    argv = ["train", "--algo", "ppo", "--env", "CartPole-v1", "--config", str(config), "--log-dir", str(tmp_path / "run")]
    err = check_error(capsys, argv, message)
    assert str(config) in err or "bad env_kwargs for" in message  # the file is named (an env's refusal names the env)


def test_error_yaml_messages_name_the_file(capsys, tmp_path):
    config = tmp_path / "mine.yml"
    config.write_text("CartPole-v1:\n  n_epochs: 2.5\n")
    argv = ["train", "--algo", "ppo", "--env", "CartPole-v1", "--config", str(config), "--log-dir", str(tmp_path / "run")]
    check_error(capsys, argv, f"in {str(config)!r}, entry 'CartPole-v1': n_epochs must be an integer, got 2.5")
    config.write_text("CartPole-v1: {n_steps: [8}\n")
    check_error(capsys, argv, f"config file {str(config)!r} is not valid yaml")
    config.write_bytes(b"\xff\xfe\x00binary")
    check_error(capsys, argv, f"config file {str(config)!r}")


def test_error_vecnormalize(capsys, saved_models, tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    shutil.copy(saved_models / "flat.zip", folder / "model.zip")
    argv = ["eval", "--env", "CartPole-v1", "--model", str(folder / "model.zip"), "--episodes", "2", "--n-envs", "1"]
    # beside the model, as rl-zoo3 saves it (in <env id>/): used
    (folder / "CartPole-v1").mkdir()
    stats = VecNormalize(DummyVecEnv([lambda: __import__("gymnasium").make("CartPole-v1")]))
    stats.obs_rms.mean = np.ones(4)
    stats.save(folder / "CartPole-v1" / "vecnormalize.pkl")
    assert main(argv) == 0
    assert f"normalized with {folder / 'CartPole-v1' / 'vecnormalize.pkl'}" in capsys.readouterr().out
    # one that cannot be unpickled
    (folder / "vecnormalize.pkl").write_bytes(b"not a pickle")
    check_error(capsys, argv, f"cannot load the vecnormalize file {str(folder / 'vecnormalize.pkl')!r}: UnpicklingError")
    (folder / "vecnormalize.pkl").write_bytes(pickle.dumps({"a": 1}))
    check_error(capsys, argv, "holds a dict, not a VecNormalize")
    missing = str(tmp_path / "missing.pkl")
    check_error(capsys, [*argv, "--vecnormalize", missing], f"vecnormalize file {missing!r} not found")
    # statistics of another env
    other = VecNormalize(DummyVecEnv([lambda: __import__("gymnasium").make("Pendulum-v1")]))
    other.save(tmp_path / "pendulum.pkl")
    check_error(capsys, [*argv, "--vecnormalize", str(tmp_path / "pendulum.pkl")], "does not fit the env")


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["eval", "--env", "CartPole-v1", "--model", "m.zip", "--episodes", "0"],
            "argument --episodes: must be an integer >= 1",
        ),
        (
            ["eval", "--env", "CartPole-v1", "--model", "m.zip", "--n-envs", "two"],
            "argument --n-envs: must be an integer >= 1",
        ),
        (["eval", "--env", "CartPole-v1"], "the following arguments are required: --model"),
        (["train", "--algo", "sac", "--env", "CartPole-v1"], "argument --algo: invalid choice: 'sac'"),
        (["train", "--algo", "ppo", "--env", "CartPole-v1", "--eval-envs", "0"], "argument --eval-envs"),
        (["fly"], "argument command: invalid choice: 'fly'"),
        ([], "the following arguments are required: command"),
    ],
)
def test_error_bad_command_line_is_one_line(capsys, argv, message):
    check_error(capsys, argv, message)


def test_error_bad_gym_package_and_log_dir(capsys, tmp_path):
    argv = ["train", "--algo", "ppo", "--env", "CartPole-v1", "--gym-packages", "no_such_module_here"]
    check_error(capsys, argv, "cannot import --gym-packages 'no_such_module_here'")
    (tmp_path / "file").write_text("")
    argv = ["train", "--algo", "ppo", "--env", "CartPole-v1", "--timesteps", "8", "--log-dir", str(tmp_path / "file" / "run")]
    check_error(capsys, argv, f"cannot create the log folder {str(tmp_path / 'file' / 'run')!r}")


def test_crash_while_training_keeps_its_traceback(monkeypatch, tmp_path):
    """An error inside learn() is not a config error: it is raised, not turned into a one-line exit code 2."""

    def crash(self, *args, **kwargs):
        raise RuntimeError("boom inside learn")

    monkeypatch.setattr(FlatPPO, "learn", crash)
    argv = ["train", "--algo", "ppo", "--env", "CartPole-v1", "--timesteps", "64", "--log-dir", str(tmp_path), "--save-freq",
            "0", "--eval-freq", "0", "--no-progress-bar", "n_steps=32", "batch_size=32"]  # fmt: skip
    with pytest.raises(RuntimeError, match="boom inside learn"):
        main(argv)


def test_error_exit_code_in_a_process():
    result = run_cli("train", "--algo", "primitives_ppo", "--env", "NoSuchEnv-v0")
    assert result.returncode == 2
    assert result.stderr.startswith("sb3-primitives train: error: unknown env id 'NoSuchEnv-v0'")
    assert len(result.stderr.strip().splitlines()) == 1  # no traceback


def test_plot_subcommand_registered():
    """``plot`` comes from sb3_primitives.plots.register_cli when that module exists."""
    from sb3_primitives.cli import build_parser

    parser = build_parser()
    choices = next(action.choices for action in parser._subparsers._group_actions)  # type: ignore[union-attr]
    assert {"train", "eval"} <= set(choices)
    try:
        import sb3_primitives.plots as plots
    except ModuleNotFoundError:
        assert "plot" not in choices
    else:
        if hasattr(plots, "register_cli"):
            assert "plot" in choices


@pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason="env_wrapper is parsed by rl-zoo3")
def test_env_wrapper_and_env_kwargs_reach_train_and_eval(tmp_path, capsys):
    """rl-zoo3's env_wrapper / env_kwargs keys; eval rebuilds the same env from the config.yml beside the model."""
    config = tmp_path / "mine.yml"
    config.write_text(
        "Primitives-FourRooms-v1:\n"
        "  n_envs: 2\n"
        "  n_timesteps: 64\n"
        "  policy: MlpPolicy\n"
        "  n_steps: 32\n"
        "  batch_size: 64\n"
        "  env_kwargs: {max_steps: 20}\n"
        "  env_wrapper:\n"
        "    - gymnasium.wrappers.FrameStackObservation: {stack_size: 2}\n"
        "  policy_kwargs: 'dict(n_primitives=2, net_arch=[8])'\n"
    )
    log_dir = tmp_path / "run"
    argv = ["train", "--algo", "primitives_ppo", "--env", "Primitives-FourRooms-v1", "--config", str(config), "--log-dir",
            str(log_dir), "--save-freq", "0", "--eval-freq", "0", "--no-progress-bar"]  # fmt: skip
    assert main(argv) == 0
    model = PPO.load(log_dir / "model.zip", device="cpu")
    assert model.observation_space.shape == (2, 104)  # two stacked one-hot observations
    capsys.readouterr()
    argv = ["eval", "--env", "Primitives-FourRooms-v1", "--model", str(log_dir / "model.zip"), "--episodes", "2", "--json"]
    assert main(argv) == 0
    assert last_json(capsys.readouterr().out)["mean_length"] <= 20  # env_kwargs max_steps=20 from config.yml
    # without the config beside it, the plain env does not match the model
    (log_dir / "config.yml").unlink()
    check_error(capsys, argv, "observation space mismatch")
