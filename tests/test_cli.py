"""The ``sb3-primitives`` command: train -> eval on a discrete and a continuous task, resume, and its error lines."""

import csv
import importlib.util
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th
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


FR = "Primitives-FourRooms2Goals-v0"
#: a short PPO run on Four-rooms (2 envs, 64-step rollouts)
SMALL_PPO = ["--n-envs", "2", "--num-threads", "1", "n_steps=64", "batch_size=64", "n_epochs=2"]


def run_folder(root: Path, algo: str, env_id: str, n: int = 1) -> Path:
    """rl-zoo3's numbered run folder ``<root>/<algo>/<env>_<n>``."""
    return root / algo / f"{env_id}_{n}"


def test_train_eval_resume_discrete(tmp_path):
    train = run_cli(
        "train", "--algo", "primitives_ppo", "--env", FR, "--seed", "1", "--timesteps", "512", "--log-dir", str(tmp_path),
        "--save-freq", "256", "--eval-freq", "256", "--eval-episodes", "2", *SMALL_PPO, "beta_ind=0.009",
        "policy_kwargs=dict(n_primitives=3)",
    )  # fmt: skip
    assert train.returncode == 0, train.stderr[-3000:]
    run = run_folder(tmp_path, "primitives_ppo", FR)
    model_path = run / f"{FR}.zip"
    assert saved_num_timesteps(model_path) == 512
    assert (run / "rl_model_256_steps.zip").is_file()  # rl-zoo3's CheckpointCallback
    assert (run / "evaluations.npz").is_file() and (run / "best_model.zip").is_file()  # its EvalCallback
    with np.load(run / "evaluations.npz") as evaluations:
        assert evaluations["successes"].shape == (2, 2)  # is_success read by SB3's EvalCallback
    # the logger's csv in the run folder, the algorithm's keys once (no usage/* copy of primitives/*)
    header = (run / "progress.csv").read_text().splitlines()[0].split(",")
    assert {"train/info_ind_loss", "primitives/usage_0", "eval/success_rate", "eval/usage_0"} <= set(header)
    assert not [key for key in header if key.startswith("usage/")]
    # the evaluation usage data for `plot`: per evaluation and for the final model
    assert (run / "usage_eval.npz").is_file()
    phases = [json.loads(line)["phase"] for line in (run / "primitive_usage.jsonl").read_text().splitlines()]
    assert phases.count("eval") == 3 and "train" in phases  # 2 evaluations + the final one
    assert list(run.glob("*.monitor.csv")) and "is_success" in next(run.glob("*.monitor.csv")).read_text().splitlines()[1]
    # the config rl-zoo3 saved; the policy_kwargs override updated the yaml's (net_arch kept)
    loaded = PPO.load(model_path, device="cpu")
    assert loaded.policy.n_primitives == 3 and loaded.policy.net_arch == [128] and loaded.beta_ind == 0.009
    assert (run / FR / "config.yml").is_file() and (run / FR / "args.yml").is_file()

    evaluation = run_cli(
        "eval", "--env", FR, "--model", str(run), "--episodes", "4", "--n-envs", "2", "--json", "--num-threads", "1",
    )  # fmt: skip
    assert evaluation.returncode == 0, evaluation.stderr
    assert "success rate:" in evaluation.stdout and "95% Wilson CI" in evaluation.stdout
    result = last_json(evaluation.stdout)
    assert result["model"] == str(model_path) and result["algo"] == "primitives_ppo"  # the run folder's final model
    assert result["deterministic"] is False  # the paper's task: stochastic is the reported mode
    assert set(result["modes"]) == {"stochastic", "deterministic"}  # and both are in the JSON
    assert result["success_rate"] == result["modes"]["stochastic"]["success_rate"]
    for mode in result["modes"].values():
        assert mode["n_episodes"] == 4 and mode["n_success_reported"] == 4
        assert 0.0 <= mode["ci_low"] <= mode["success_rate"] <= mode["ci_high"] <= 1.0
        assert len(mode["usage"]) == 3 and sum(mode["usage"]) == pytest.approx(1.0)

    # resume from the checkpoint (rl-zoo3's -i): the yaml's hyperparameters and the overrides apply to the loaded model
    resumed = run_cli(
        "train", "--algo", "primitives_ppo", "--env", FR, "--timesteps", "128", "--log-dir", str(tmp_path),
        "--resume", str(run / "rl_model_256_steps.zip"), "--eval-freq", "-1", *SMALL_PPO, "ent_coef=0.05",
    )  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    data = json.loads(zipfile.ZipFile(run_folder(tmp_path, "primitives_ppo", FR, 2) / f"{FR}.zip").read("data"))
    assert data["ent_coef"] == 0.05 and data["policy_kwargs"].get("n_primitives", None) in (None, 3)


def test_second_run_gets_a_new_folder_and_verbose_0_prints_no_table(tmp_path, capsys):
    argv = ["train", "--algo", "ppo", "--env", "CartPole-v1", "--seed", "0", "--timesteps", "128", "--log-dir",
            str(tmp_path), "--eval-freq", "64", "--eval-episodes", "1", "--n-envs", "2", "n_steps=32", "batch_size=64",
            "--log-interval", "1"]  # fmt: skip
    assert main([*argv, "--verbose", "0"]) == 0
    out = capsys.readouterr().out
    assert "total_timesteps" not in out and "| time/" not in out and "Eval num_timesteps" not in out  # no logger table
    first = run_folder(tmp_path, "ppo", "CartPole-v1")
    from sb3_primitives.cli import _zoo_file

    saved_args = _zoo_file(first / "CartPole-v1.zip", "CartPole-v1", "args.yml")  # rl-zoo3's record of the command line
    assert saved_args is not None and saved_args["seed"] == 0 and saved_args["n_timesteps"] == 128
    assert saved_args["log_interval"] == 1 and saved_args["verbose"] == 0
    before = {path.name: path.read_bytes() for path in first.iterdir() if path.is_file()}
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "total_timesteps" in out and "Eval num_timesteps" in out  # verbose 1: the tables and the evaluation lines
    second = run_folder(tmp_path, "ppo", "CartPole-v1", 2)
    assert (second / "CartPole-v1.zip").is_file() and (second / "progress.csv").is_file()
    assert {path.name: path.read_bytes() for path in first.iterdir() if path.is_file()} == before  # first run untouched
    with open(second / "progress.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert [row["time/iterations"] for row in rows if row["time/iterations"]] == ["1", "2"]  # --log-interval 1
    assert FlatPPO.load(second / "CartPole-v1.zip", device="cpu").num_timesteps == 128


def test_sigint_during_training_leaves_a_loadable_model(tmp_path):
    command = [sys.executable, "-m", "sb3_primitives", "train", "--algo", "primitives_ppo", "--env", FR, "--seed", "0",
               "--timesteps", "10000000", "--log-dir", str(tmp_path), "--eval-freq", "-1", "--eval-episodes", "1",
               "--log-interval", "1", *SMALL_PPO]  # fmt: skip
    # The child's output goes to files: a full pipe cannot block it while this test waits. Its SIGINT disposition is
    # reset: an ignored SIGINT is inherited through exec (seen under pytest-xdist in CI: the child trained on for
    # 120 s after the signal), and a user's Ctrl-C reaches a CLI started from a terminal with the default one.
    # Unbuffered, with faulthandler: if it does not exit, SIGABRT makes it print every thread's stack (in the message).
    out_path, err_path = tmp_path / "stdout.txt", tmp_path / "stderr.txt"
    with open(out_path, "w") as out, open(err_path, "w") as err:
        process = subprocess.Popen(
            command,
            stdout=out,
            stderr=err,
            text=True,
            env={**ENV, "PYTHONUNBUFFERED": "1", "PYTHONFAULTHANDLER": "1"},
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
        progress = run_folder(tmp_path, "primitives_ppo", FR) / "progress.csv"

        def rows() -> int:
            return len(progress.read_text().splitlines()) if progress.is_file() else 0

        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and rows() <= 2:
            time.sleep(0.2)
        rows_at_signal = rows()
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=120)
        except subprocess.TimeoutExpired:
            rows_after = rows()
            process.send_signal(signal.SIGABRT)
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            raise AssertionError(
                f"no exit 120 s after SIGINT (progress.csv rows: {rows_at_signal} at the signal, {rows_after} 120 s "
                f"later); stdout: {out_path.read_text()[-1500:]}; stderr: {err_path.read_text()[-6000:]}"
            ) from None
    stderr = err_path.read_text()
    assert process.returncode == 0, stderr[-3000:]
    model = PPO.load(run_folder(tmp_path, "primitives_ppo", FR) / f"{FR}.zip", device="cpu")
    assert 0 < model.num_timesteps < 10_000_000
    assert (run_folder(tmp_path, "primitives_ppo", FR) / "usage_eval.npz").is_file()  # written after the interruption


@pytest.mark.parametrize("flag, deterministic", [(None, False), ("--deterministic-eval", True), ("--stochastic-eval", False)])
def test_stochastic_is_the_default_evaluation_mode_of_the_paper_tasks(tmp_path, monkeypatch, flag, deterministic):
    from sb3_primitives import zoo
    from sb3_primitives.analysis import callbacks

    for env_id in zoo.PAPER_TASKS:
        assert zoo.deterministic_eval_default(env_id) is False
    assert zoo.deterministic_eval_default("CartPole-v1") is True  # elsewhere rl-zoo3's rule
    modes = []
    original = callbacks.evaluate_usage

    def recording(model, env, n_episodes, mode):
        modes.append(mode)
        return original(model, env, n_episodes, mode)

    monkeypatch.setattr(callbacks, "evaluate_usage", recording)  # the evaluation callback's usage recorder
    argv = ["train", "--algo", "primitives_ppo", "--env", FR, "--timesteps", "128", "--log-dir", str(tmp_path),
            "--eval-freq", "128", "--eval-episodes", "1", "--verbose", "0", *SMALL_PPO, *([flag] if flag else [])]  # fmt: skip
    assert main(argv) == 0
    assert modes == [deterministic]


def test_eval_with_vecnormalize_uses_the_saved_statistics(tmp_path, monkeypatch, capsys):
    """normalize: True in the yaml (rl-zoo3's VecNormalize); eval loads <run>/<env>/vecnormalize.pkl, frozen."""
    argv = ["train", "--algo", "primitives_ppo", "--env", "CartPole-v1", "--timesteps", "128", "--log-dir", str(tmp_path),
            "--eval-freq", "-1", "--eval-episodes", "1", "--verbose", "0", "--n-envs", "2", "n_steps=32",
            "batch_size=64", "normalize=True"]  # fmt: skip
    assert main(argv) == 0
    run = run_folder(tmp_path, "primitives_ppo", "CartPole-v1")
    venv = DummyVecEnv([lambda: __import__("gymnasium").make("CartPole-v1")])
    saved = VecNormalize.load(str(run / "CartPole-v1" / "vecnormalize.pkl"), venv)
    assert saved.obs_rms.count > 100  # statistics of the training run
    from sb3_primitives.cli import evaluate

    seen = []
    original = evaluate.evaluate_success

    def recording(model, env, n_episodes, deterministic, **kwargs):
        seen.append(env)
        return original(model, env, n_episodes=n_episodes, deterministic=deterministic, **kwargs)

    monkeypatch.setattr(evaluate, "evaluate_success", recording)
    capsys.readouterr()
    assert main(["eval", "--env", "CartPole-v1", "--model", str(run), "--episodes", "2", "--n-envs", "1", "--json"]) == 0
    out = capsys.readouterr().out
    assert last_json(out)["vecnormalize"] == str(run / "CartPole-v1" / "vecnormalize.pkl")
    assert len(seen) == 2  # both modes
    for env in seen:
        assert isinstance(env, VecNormalize) and not env.training and not env.norm_reward
        np.testing.assert_allclose(env.obs_rms.mean, saved.obs_rms.mean)
        np.testing.assert_allclose(env.obs_rms.var, saved.obs_rms.var)


def console_script() -> list[str]:
    """The installed ``sb3-primitives`` console script, or ``python -m sb3_primitives``."""
    script = shutil.which("sb3-primitives", path=os.path.dirname(sys.executable))
    return [script] if script is not None else [sys.executable, "-m", "sb3_primitives"]


def test_train_eval_continuous(tmp_path):
    common = dict(capture_output=True, text=True, env=ENV, timeout=240, check=False)
    train = subprocess.run(
        [*console_script(), "train", "--algo", "primitives_a2c", "--env", "Pendulum-v1", "--timesteps", "400",
         "--n-envs", "2", "--log-dir", str(tmp_path), "--eval-freq", "-1", "--num-threads", "1",
         "policy_kwargs=dict(n_primitives=3, net_arch=[16])", "learning_rate=lin_1e-3"],
        **common,
    )  # fmt: skip
    assert train.returncode == 0, train.stderr[-3000:]
    evaluation = run_cli(
        "eval", "--env", "Pendulum-v1", "--model", str(run_folder(tmp_path, "primitives_a2c", "Pendulum-v1")),
        "--episodes", "2", "--n-envs", "2", "--stochastic", "--one-mode", "--json", "--num-threads", "1",
    )  # fmt: skip
    assert evaluation.returncode == 0, evaluation.stderr
    result = last_json(evaluation.stdout)
    assert result["deterministic"] is False and result["n_episodes"] == 2 and list(result["modes"]) == ["stochastic"]
    assert result["mean_length"] == 200  # Pendulum's time limit
    assert result["success_rate"] is None  # Pendulum reports no is_success
    assert "n/a" in evaluation.stdout
    assert len(result["usage"]) == 3 and sum(result["usage"]) == pytest.approx(1.0)


def test_flat_baseline_through_the_same_path(tmp_path, capsys):
    argv = ["train", "--algo", "ppo", "--env", "CartPole-v1", "--timesteps", "256", "--n-envs", "2", "--log-dir",
            str(tmp_path), "--eval-freq", "-1", "n_steps=64", "batch_size=64"]  # fmt: skip
    assert main(argv) == 0
    model_path = run_folder(tmp_path, "ppo", "CartPole-v1") / "CartPole-v1.zip"
    assert FlatPPO.load(model_path, device="cpu").num_timesteps == 256
    capsys.readouterr()
    assert main(["eval", "--env", "CartPole-v1", "--model", str(model_path), "--episodes", "3", "--json"]) == 0
    out = capsys.readouterr().out
    result = last_json(out)
    assert result["algo"] == "ppo" and result["usage"] is None and result["n_episodes"] == 3
    assert result["deterministic"] is True  # not a paper task: rl-zoo3's rule
    assert "primitive usage" not in out


def test_eval_progress_bar(capsys, monkeypatch, saved_models):
    """eval shows a bar of the finished episodes per mode on stderr: on a terminal by default, or when asked;
    none with --verbose 0, --no-progress-bar, or when stderr is not a terminal; the results on stdout either way."""
    argv = ["eval", "--env", "CartPole-v1", "--model", str(saved_models / "flat.zip"), "--episodes", "3", "--n-envs", "1"]
    assert main([*argv, "--progress-bar"]) == 0
    captured = capsys.readouterr()
    assert "stochastic: 100%" in captured.err and "deterministic: 100%" in captured.err and "3/3" in captured.err
    assert "success rate" in captured.out and "100%" not in captured.out
    assert main(argv) == 0  # capsys' stderr is not a terminal
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main([*argv, "--one-mode"]) == 0
    assert "deterministic: 100%" in capsys.readouterr().err
    for quiet in (["--verbose", "0"], ["--no-progress-bar"]):
        assert main([*argv, *quiet]) == 0
        assert capsys.readouterr().err == ""


def test_eval_says_which_episodes_its_usage_counts(tmp_path, capsys, saved_models):
    """eval's usage is over its own episodes; beside a run's usage_eval.npz it says `plot` counts those instead."""
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_primitives.analysis.usage import evaluate_usage

    shutil.copy(saved_models / "primitives.zip", tmp_path / "model.zip")
    argv = ["eval", "--env", FR, "--model", str(tmp_path / "model.zip"), "--episodes", "2", "--n-envs", "1", "--one-mode",
            "--num-threads", "1"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "primitive usage (share of the steps of these 2 episodes): 0: " in out and "usage_eval.npz" not in out
    env = make_vec_env(FR, n_envs=1, seed=0, env_kwargs=dict(max_steps=20))
    evaluate_usage(PPO.load(tmp_path / "model.zip", device="cpu"), env, 3).save(str(tmp_path / "usage_eval.npz"))
    assert main(argv) == 0
    out = capsys.readouterr().out
    expected = "(the usage figures of `sb3-primitives plot` count the 3 episodes of the run's last evaluation during training"
    assert expected in out and str(tmp_path / "usage_eval.npz") in out


def test_eval_writes_its_results_beside_the_model(tmp_path, capsys, saved_models, monkeypatch):
    """<model>_eval.json beside the model, the --json object, written atomically (no temporary file left); none with
    --no-save; a folder that cannot be written is a warning, the results still on stdout."""
    shutil.copy(saved_models / "primitives.zip", tmp_path / "model.zip")
    argv = ["eval", "--env", FR, "--model", str(tmp_path / "model.zip"), "--episodes", "2", "--n-envs", "1", "--one-mode",
            "--json"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    saved = tmp_path / "model_eval.json"
    assert f"results: {saved}" in out
    assert json.loads(saved.read_text()) == last_json(out)
    assert last_json(out)["n_episodes"] == 2 and last_json(out)["seed"] == 0 and last_json(out)["n_envs"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.zip", "model_eval.json"]
    saved.unlink()
    assert main([*argv, "--no-save"]) == 0
    assert "results:" not in capsys.readouterr().out and not saved.exists()

    def refuse(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "replace", refuse)
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert f"sb3-primitives eval: warning: cannot write {saved}" in captured.err and last_json(captured.out)["n_episodes"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.zip"]  # the temporary file is removed


def test_eval_default_episodes_and_the_papers_500():
    """50 episodes per mode by default (both modes of a barely trained Pickup model in 44 s: about a minute), the
    paper's 500 with --paper; one torch thread unless asked."""
    from sb3_primitives.cli import build_parser

    parser = build_parser()
    base = ["eval", "--env", FR, "--model", "m.zip"]
    args = parser.parse_args(base)
    assert args.episodes == 50 and args.num_threads == 1 and args.save
    assert parser.parse_args([*base, "--paper"]).episodes == 500
    assert parser.parse_args([*base, "--episodes", "7"]).episodes == 7
    assert main([*base, "--paper", "--episodes", "7"]) == 2  # one or the other


def test_record_a_video_as_rl_zoo3_finds_and_names_it(tmp_path, capsys, saved_models):
    """record (alias enjoy): -f LOG --algo A (latest run, or --exp-id), --load-best / --load-last-checkpoint, or
    --model; one annotated frame per step, at most -n, in <run>/videos/<final-model|best-model|checkpoint-N>-<algo>-<env>."""
    import imageio.v3 as iio

    logs = tmp_path / "logs"
    for n in (1, 2):
        run = run_folder(logs, "primitives_ppo", FR, n)
        run.mkdir(parents=True)
        for name in (f"{FR}.zip", "best_model.zip", "rl_model_64_steps.zip", "rl_model_128_steps.zip"):
            shutil.copy(saved_models / "primitives.zip", run / name)
    common = ["--env", FR, "-n", "6", "--format", "gif"]
    assert main(["record", *common, "-f", str(logs), "--algo", "primitives_ppo"]) == 0
    out = capsys.readouterr().out
    video = run_folder(logs, "primitives_ppo", FR, 2) / "videos" / f"final-model-primitives_ppo-{FR}.gif"
    assert f"wrote {video}: 6 frames (-n 6 reached), 1 episode" in out and "acting primitive's share" in out
    assert iio.imread(video, index=None).shape[0] == 6
    assert main(["enjoy", *common, "-f", str(logs), "--algo", "primitives_ppo", "--exp-id", "1", "--load-best"]) == 0
    assert (run_folder(logs, "primitives_ppo", FR, 1) / "videos" / f"best-model-primitives_ppo-{FR}.gif").is_file()
    run = run_folder(logs, "primitives_ppo", FR, 1)
    assert main(["record", *common, "--model", str(run), "--load-last-checkpoint", "-o", str(tmp_path / "v")]) == 0
    assert (tmp_path / "v" / f"checkpoint-128-primitives_ppo-{FR}.gif").is_file()
    capsys.readouterr()
    for argv, message in (
        (["--model", str(saved_models / "flat.zip"), "--env", "CartPole-v1"], "has no primitives to show"),
        (["-f", str(logs)], "-f LOG_FOLDER needs --algo"),
        (["-f", str(tmp_path / "none"), "--algo", "primitives_ppo"], "no run of primitives_ppo on"),
        (["--model", str(run), "--load-checkpoint", "7"], "rl_model_7_steps.zip' not found"),
        ([], "give --model"),
    ):
        check_error(capsys, ["record", *common, *argv], message)


# --- errors: one line on stderr, exit code 2 ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def saved_models(tmp_path_factory):
    folder = tmp_path_factory.mktemp("models")
    PPO("MlpPolicy", FR, n_steps=8, batch_size=8, device="cpu").save(folder / "primitives.zip")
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
    argv = ["eval", "--env", FR, "--model", str(saved_models / "primitives.zip"), "--algo", "a2c"]
    check_error(capsys, argv, "is a primitives_ppo model, not --algo a2c")
    argv = ["eval", "--env", "CartPole-v1", "--model", str(saved_models / "not_a_model.zip")]
    check_error(capsys, argv, "is not a Stable-Baselines3 model zip")
    argv = [
        "train",
        "--algo",
        "primitives_a2c",
        "--env",
        FR,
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
        ("sac", "was saved by an algorithm other than ppo"),
    ],
)
def test_error_broken_model_file(capsys, broken_models, tmp_path, name, message):
    path = str(broken_models[name])
    eval_message = "cannot tell which algorithm saved" if name == "sac" else message  # eval: no --algo given
    check_error(capsys, ["eval", "--env", "CartPole-v1", "--model", path, "--episodes", "1"], eval_message)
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
        (["train", "--algo", "nope", "--env", "CartPole-v1"], "unknown --algo 'nope'; choose from"),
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


def test_crash_while_training_keeps_its_traceback(monkeypatch, tmp_path, capsys):
    """An error inside learn() is not a config error: it is raised, not turned into a one-line exit code 2. The run
    folder of a run that trained nothing is removed (the next run takes its number); one with a model is kept."""

    def crash(self, *args, **kwargs):
        raise RuntimeError("boom inside learn")

    monkeypatch.setattr(FlatPPO, "learn", crash)
    argv = ["train", "--algo", "ppo", "--env", "CartPole-v1", "--timesteps", "64", "--log-dir", str(tmp_path),
            "--eval-freq", "-1", "--verbose", "0", "n_steps=32", "batch_size=32"]  # fmt: skip
    with pytest.raises(RuntimeError, match="boom inside learn"):
        main(argv)
    assert not (tmp_path / "ppo").exists()  # neither CartPole-v1_1 (monitor files, configs) nor ppo/
    assert "removed the run folder" in capsys.readouterr().err

    def crash_after_a_checkpoint(self, *args, **kwargs):
        self.save(os.path.join(self.logger.dir, "rl_model_32_steps.zip"))
        raise RuntimeError("boom after a checkpoint")

    monkeypatch.setattr(FlatPPO, "learn", crash_after_a_checkpoint)
    with pytest.raises(RuntimeError, match="boom after a checkpoint"):
        main(argv)
    assert (run_folder(tmp_path, "ppo", "CartPole-v1", 1) / "rl_model_32_steps.zip").is_file()  # number 1 again, kept
    monkeypatch.undo()
    assert main(argv) == 0
    assert run_folder(tmp_path, "ppo", "CartPole-v1", 2).is_dir()
    assert not run_folder(tmp_path, "ppo", "CartPole-v1", 3).exists()


@pytest.mark.parametrize(
    "extra, yaml_entry, message",
    [
        (["policy_kwargs=dict(n_primitive=4)"], None,
         "in the override policy_kwargs='dict(n_primitive=4)': unknown policy_kwargs key 'n_primitive' for "
         "InfoBottleneckEnsemblePolicy (did you mean 'n_primitives'?)"),
        (["policy_kwargs=dict(n_primitives=0)"], None, "bad policy_kwargs: n_primitives must be an integer >= 1, got 0"),
        (["policy_kwargs=dict(selection='best')"], None, "selection must be one of ('mixture', 'sample', 'argmax')"),
        (["policy_kwargs={'n_primitives': 2, 7: 1}"], None, "unknown policy_kwargs key 7"),
        ([], "  policy: 'MlpPolcy'\n",
         "unknown policy 'MlpPolcy' for primitives_ppo (did you mean 'MlpPolicy'?); choose from MlpPolicy, CnnPolicy"),
        ([], "  policy_kwargs: 'dict(n_primitives=2, net_arhc=[8])'\n",
         "entry 'Primitives-FourRooms2Goals-v0': unknown policy_kwargs key 'net_arhc' for InfoBottleneckEnsemblePolicy "
         "(did you mean 'net_arch'?)"),
        ([], "  policy_kwargs: {n_primitives: 2, latent_dim: -3}\n",
         "bad policy_kwargs: latent_dim must be an integer >= 1, got -3"),
        (["n_steps=1", "n_envs=1"], None, "in the override n_steps=1: primitives_ppo refuses these values: AssertionError"),
    ],
)  # fmt: skip
def test_error_bad_policy_or_policy_kwargs_leaves_no_folder(capsys, tmp_path, extra, yaml_entry, message):
    """Mistakes inside policy_kwargs or the policy name: one line naming the key and what is allowed, exit code 2,
    before any run folder is made."""
    argv = ["train", "--algo", "primitives_ppo", "--env", FR, "--timesteps", "64", "--log-dir", str(tmp_path / "logs")]
    if yaml_entry is not None:
        config = tmp_path / "mine.yml"
        config.write_text(f"{FR}:\n  n_timesteps: 64\n{yaml_entry}")
        argv += ["--config", str(config)]
    check_error(capsys, [*argv, *extra], message)
    assert not (tmp_path / "logs").exists()


def test_error_bad_policy_kwargs_in_a_process(tmp_path):
    """The console script itself: exit code 2, one line on stderr (no traceback), no folder."""
    result = run_cli("train", "--algo", "primitives_ppo", "--env", FR, "--log-dir", str(tmp_path / "logs"),
                     "policy_kwargs=dict(n_primitive=4)")  # fmt: skip
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "unknown policy_kwargs key 'n_primitive'" in result.stderr and "did you mean 'n_primitives'?" in result.stderr
    assert not (tmp_path / "logs").exists()


def test_error_exit_code_in_a_process():
    result = run_cli("train", "--algo", "primitives_ppo", "--env", "NoSuchEnv-v0")
    assert result.returncode == 2
    assert result.stderr.startswith("sb3-primitives train: error: unknown env id 'NoSuchEnv-v0'")
    assert len(result.stderr.strip().splitlines()) == 1  # no traceback


def test_train_help_names_n_and_key_value(capsys):
    """train --help lists -n (rl-zoo3's short flag for the budget) and the KEY=VALUE overrides; -n is --timesteps."""
    from sb3_primitives.cli import build_parser, zoo_train_argv

    assert main(["train", "--help"]) == 0
    help_text = capsys.readouterr().out
    assert "--timesteps TIMESTEPS, -n TIMESTEPS" in help_text
    assert "[KEY=VALUE ...]" in help_text.split("\n\n")[0] and "KEY=VALUE (any number, anywhere on the line)" in help_text
    args, rest = build_parser().parse_known_args(["train", "--algo", "ppo", "--env", "CartPole-v1", "-n", "64"])
    assert args.timesteps == 64 and rest == []
    argv = zoo_train_argv(args, rest)
    assert argv[argv.index("--n-timesteps") + 1] == "64"
    check_error(capsys, ["train", "--algo", "ppo", "--env", "CartPole-v1", "-n", "0"], "argument --timesteps/-n")


def test_every_subcommand_registered():
    """Each sub-command's module adds it (``register(subparsers)``), in the order of ``--help``."""
    from sb3_primitives.cli import build_parser

    parser = build_parser()
    choices = next(action.choices for action in parser._subparsers._group_actions)  # type: ignore[union-attr]
    assert list(choices) == ["train", "eval", "record", "enjoy", "plot", "reproduce"]


def test_import_loads_no_plots_video_or_zoo():
    """``import sb3_primitives.cli`` (and building the parser) imports neither matplotlib, the video writer nor rl-zoo3."""
    heavy = ["matplotlib", "sb3_primitives.analysis.plots", "sb3_primitives.analysis.video", "rl_zoo3", "imageio"]
    code = (
        "import sys; import sb3_primitives.cli as cli; cli.build_parser(); "
        f"print([name for name in {heavy!r} if name in sys.modules])"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=120, check=True)
    assert result.stdout.strip() == "[]"


def _imports(path: Path, package: str) -> set[str]:
    """:return: the modules of ``package`` a file imports, at its top and inside its functions."""
    import ast

    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)  # a submodule, if it is one
    return {name for name in names if name.startswith(package)}


def test_no_import_cycle_in_cli_and_experiments():
    """No module of ``cli/`` or ``experiments/`` imports one that imports it back, not even inside a function."""
    root = Path(__file__).resolve().parents[1] / "sb3_primitives"
    files = {
        ".".join(("sb3_primitives", *path.relative_to(root).with_suffix("").parts)).removesuffix(".__init__"): path
        for folder in ("cli", "experiments")
        for path in (root / folder).glob("*.py")
    }
    # a package's __init__ imports its submodules: only the modules' own imports count
    graph = {name: {dep for dep in _imports(path, "sb3_primitives") if dep in files and dep != name and not
                    name.startswith(dep + ".")} for name, path in files.items()}  # fmt: skip
    done: set[str] = set()

    def visit(name: str, stack: tuple[str, ...]) -> None:
        assert name not in stack, "import cycle: " + " -> ".join((*stack[stack.index(name) :], name))
        if name not in done:
            for dep in sorted(graph[name]):
                visit(dep, (*stack, name))
            done.add(name)

    for name in sorted(graph):
        visit(name, ())


@pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason="env_wrapper is parsed by rl-zoo3")
def test_env_wrapper_and_env_kwargs_reach_train_and_eval(tmp_path, capsys):
    """rl-zoo3's env_wrapper / env_kwargs keys; eval rebuilds the same env from the config.yml beside the model."""
    config = tmp_path / "mine.yml"
    config.write_text(
        "Primitives-FourRooms4Goals-v0:\n"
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
    env_id = "Primitives-FourRooms4Goals-v0"
    argv = ["train", "--algo", "primitives_ppo", "--env", env_id, "--config", str(config), "--log-dir", str(tmp_path),
            "--eval-freq", "-1", "--eval-episodes", "1"]  # fmt: skip
    assert main(argv) == 0
    log_dir = run_folder(tmp_path, "primitives_ppo", env_id)
    model = PPO.load(log_dir / f"{env_id}.zip", device="cpu")
    assert model.observation_space.shape == (2, 104)  # two stacked one-hot observations
    capsys.readouterr()
    argv = ["eval", "--env", env_id, "--model", str(log_dir / f"{env_id}.zip"), "--episodes", "2", "--json"]
    assert main(argv) == 0
    assert last_json(capsys.readouterr().out)["mean_length"] <= 20  # env_kwargs max_steps=20 from rl-zoo3's config.yml
    # without the config beside it, the plain env does not match the model
    (log_dir / env_id / "config.yml").unlink()
    check_error(capsys, argv, "observation space mismatch")
