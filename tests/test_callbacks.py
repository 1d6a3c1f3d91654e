"""PrimitiveUsageCallback: what is written equals what the rollout buffer holds (evaluate_usage: test_usage.py)."""

import csv
import os

import numpy as np
import pytest
import stable_baselines3 as sb3
import torch as th
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

import sb3_primitives
import sb3_primitives.analysis.callbacks
import sb3_primitives.analysis.usage
from sb3_primitives.analysis.callbacks import PrimitiveUsageCallback
from sb3_primitives.analysis.usage import EVAL_FILE, USAGE_FILE, UsageEvaluation, load_usage

ENV_ID = "Primitives-FourRooms4Goals-v0"
K = 3
N_ENVS, N_STEPS = 2, 32


class CaptureBuffer(BaseCallback):
    """Copies the buffer's per-primitive fields at every rollout end (before train() flattens them)."""

    def __init__(self):
        super().__init__()
        self.rollouts = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        buffer = self.model.rollout_buffer
        self.rollouts.append(
            dict(
                alphas=buffer.alphas.copy(),
                chosen=buffer.chosen.copy(),
                info_costs=buffer.info_costs.copy(),
                timesteps=self.num_timesteps,
            )
        )


def expected_stats(alphas, chosen, costs):
    """Independent computation: alphas / costs (T, E, K), chosen (T, E)."""
    usage = np.array([(chosen == k).mean() for k in range(alphas.shape[-1])])
    entropy = -(alphas * np.log(alphas)).sum(-1).mean()
    return usage, alphas.mean((0, 1)), costs.mean((0, 1)), entropy


@pytest.fixture(scope="module")
def trained(tmp_path_factory, make_usage_model):
    th.set_num_threads(1)
    log_dir = str(tmp_path_factory.mktemp("usage"))
    model = make_usage_model()
    model.set_logger(configure(log_dir, ["csv"]))
    usage = PrimitiveUsageCallback(log_dir=log_dir, task="v1")
    capture = CaptureBuffer()
    model.learn(3 * N_ENVS * N_STEPS, callback=[usage, capture])
    return model, log_dir, usage, capture


def test_records_equal_rollout_buffer(trained):
    _, log_dir, usage, capture = trained
    records = load_usage(log_dir)
    assert len(records) == len(capture.rollouts) == 3
    assert records == usage.records
    for record, rollout in zip(records, capture.rollouts, strict=True):
        usage_k, alpha_k, cost_k, entropy = expected_stats(rollout["alphas"], rollout["chosen"], rollout["info_costs"])
        assert record["phase"] == "train" and record["task"] == "v1"
        assert record["timesteps"] == rollout["timesteps"]
        assert record["n_steps"] == N_ENVS * N_STEPS and record["n_primitives"] == K
        np.testing.assert_allclose(record["usage"], usage_k, rtol=0, atol=1e-12)
        np.testing.assert_allclose(record["alpha"], alpha_k, rtol=1e-6)
        np.testing.assert_allclose(record["info_cost"], cost_k, rtol=1e-6)
        assert record["alpha_entropy"] == pytest.approx(entropy, rel=1e-6)
    # training moved the information costs: the rollouts differ
    assert records[0]["info_cost"] != records[-1]["info_cost"]


def test_logger_keys_equal_algorithm_keys(trained):
    """Each figure once: the callback logs no copy of the algorithm's primitives/* keys, only the per-task ones."""
    _, log_dir, _, capture = trained
    with open(os.path.join(log_dir, "progress.csv"), newline="") as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == len(capture.rollouts)
    assert not [key for key in rows[0] if key.startswith("usage/")]  # the old duplicate prefix is gone
    for i, (row, rollout) in enumerate(zip(rows, capture.rollouts, strict=True)):
        usage_k, _, cost_k, entropy = expected_stats(rollout["alphas"], rollout["chosen"], rollout["info_costs"])
        assert int(row["time/total_timesteps"]) == rollout["timesteps"]
        for k in range(K):
            # per task (the callback's): dumped with the rollout's own row
            assert float(row[f"primitives/v1/usage_{k}"]) == pytest.approx(usage_k[k])
            assert float(row[f"primitives/v1/info_cost_{k}"]) == pytest.approx(cost_k[k], rel=1e-5)
            # the algorithm's own key is recorded in train(), after SB3 dumped the row: it lands one row later
            if i + 1 < len(rows):
                assert float(rows[i + 1][f"primitives/usage_{k}"]) == pytest.approx(usage_k[k])
                assert float(rows[i + 1][f"primitives/info_cost_{k}"]) == pytest.approx(cost_k[k], rel=1e-5)
        assert float(row["primitives/v1/alpha_entropy"]) == pytest.approx(entropy, rel=1e-6)
    assert rows[0]["primitives/usage_0"] == ""


def test_task_per_env_and_switching_task(trained, tmp_path):
    model, *_ = trained
    usage = PrimitiveUsageCallback(log_dir=str(tmp_path), task=["a", "b"])
    capture = CaptureBuffer()
    model.learn(N_ENVS * N_STEPS, callback=[usage, capture], reset_num_timesteps=False)
    usage.task = "c"  # continual: relabel between learn() calls
    model.learn(N_ENVS * N_STEPS, callback=[usage, capture], reset_num_timesteps=False)
    records = load_usage(str(tmp_path))
    assert [r["task"] for r in records] == ["a", "b", None, "c"]
    first = capture.rollouts[0]
    for env_index, record in enumerate(records[:2]):
        usage_k, alpha_k, _, _ = expected_stats(
            first["alphas"][:, [env_index]], first["chosen"][:, [env_index]], first["info_costs"][:, [env_index]]
        )
        assert record["n_steps"] == N_STEPS
        np.testing.assert_allclose(record["usage"], usage_k)
        np.testing.assert_allclose(record["alpha"], alpha_k, rtol=1e-6)
    np.testing.assert_allclose(records[2]["usage"], expected_stats(first["alphas"], first["chosen"], first["info_costs"])[0])
    assert records[3]["timesteps"] == capture.rollouts[1]["timesteps"]
    with pytest.raises(ValueError, match="task: 3 labels given for 2 envs"):
        usage.task = ["a", "b", "c"]
        model.learn(N_ENVS * N_STEPS, callback=usage, reset_num_timesteps=False)


def test_flat_model_is_a_no_op(tmp_path):
    model = sb3.PPO("MlpPolicy", "CartPole-v1", n_steps=32, batch_size=32, n_epochs=1, seed=0)
    usage = PrimitiveUsageCallback(log_dir=str(tmp_path), task="x")
    model.learn(64, callback=usage)
    assert usage.records == []
    assert not os.path.exists(os.path.join(tmp_path, USAGE_FILE))


def test_no_log_dir_uses_logger_folder_or_nothing(tmp_path, make_usage_model):
    model = make_usage_model(seed=1)
    usage = PrimitiveUsageCallback()
    model.learn(N_ENVS * N_STEPS, callback=usage)  # logger without a folder: records kept in memory only
    assert len(usage.records) == 1 and usage.usage_path is None
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(N_ENVS * N_STEPS, callback=usage, reset_num_timesteps=False)
    assert len(load_usage(str(tmp_path))) == 1


def test_callback_after_eval(trained, tmp_path):
    model, *_ = trained
    usage = PrimitiveUsageCallback(log_dir=str(tmp_path), task="v1")
    eval_env = make_vec_env(ENV_ID, n_envs=1, seed=5, env_kwargs=dict(max_steps=30))
    evaluation = EvalCallback(eval_env, n_eval_episodes=2, eval_freq=N_STEPS, callback_after_eval=usage, verbose=0)
    model.learn(2 * N_ENVS * N_STEPS, callback=evaluation, reset_num_timesteps=False)
    records = load_usage(str(tmp_path))
    assert len(records) == 2 and all(r["phase"] == "eval" and r["task"] == "v1" for r in records)
    last = UsageEvaluation.load(str(tmp_path / EVAL_FILE))  # its own 2 episodes on the EvalCallback's env (<= 30 steps)
    assert len(last.episode_lengths) == 2 and records[-1]["n_steps"] == last.episode_lengths.sum() <= 60
    assert all(2 <= r["n_steps"] <= 60 for r in records)
    assert last.statistics() == {k: v for k, v in records[-1].items() if k not in ("phase", "timesteps", "task")}


def test_bad_task():
    with pytest.raises(TypeError, match="task must be"):
        PrimitiveUsageCallback(task=5)


def test_old_import_paths():
    """What callbacks.py defined before usage.py existed still imports from it, as the same objects."""
    from sb3_primitives.analysis.callbacks import evaluate_usage as old_evaluate_usage

    assert old_evaluate_usage is sb3_primitives.analysis.usage.evaluate_usage
    moved = ["EVAL_FILE", "USAGE_FILE", "UsageEvaluation", "append_usage", "load_usage", "record_usage", "usage_statistics"]
    for name in moved:
        assert name in sb3_primitives.analysis.callbacks.__all__
        assert getattr(sb3_primitives.analysis.callbacks, name) is getattr(sb3_primitives.analysis.usage, name), name
