"""sb3_primitives.analysis.usage (statistics, records, evaluate_usage) and sb3_primitives.envs.adapters (what it reads)."""

import gymnasium as gym
import numpy as np
import pytest
import stable_baselines3 as sb3
import torch as th
from stable_baselines3.common.env_util import make_vec_env

import sb3_primitives
from sb3_primitives.analysis.usage import (
    EVAL_FILE,
    UsageEvaluation,
    append_usage,
    evaluate_usage,
    load_evaluation,
    load_usage,
    task_boundaries,
    usage_over_training,
    usage_per_task,
    usage_statistics,
)
from sb3_primitives.envs.adapters import door_phase, goal, grid_position, grid_walls, task_phase

ENV_ID = "Primitives-FourRooms4Goals-v0"
K = 3
N_ENVS, N_STEPS = 2, 32


@pytest.fixture(scope="module")
def model(make_usage_model):
    """A briefly trained model (3 rollouts), the one test_callbacks.py builds."""
    th.set_num_threads(1)
    return make_usage_model().learn(3 * N_ENVS * N_STEPS)


def test_usage_statistics():
    alphas = np.array([[[0.5, 0.5], [1.0, 0.0]], [[0.25, 0.75], [0.5, 0.5]]])  # (T=2, E=2, K=2)
    chosen = np.array([[0, 0], [1, 0]])
    costs = np.arange(8.0).reshape(2, 2, 2)
    stats = usage_statistics(alphas, chosen, costs)
    assert stats["n_steps"] == 4 and stats["n_primitives"] == 2
    assert stats["usage"] == [0.75, 0.25]
    np.testing.assert_allclose(stats["alpha"], [0.5625, 0.4375])
    np.testing.assert_allclose(stats["info_cost"], [3.0, 4.0])
    entropy = (np.log(2) + 0 - (0.25 * np.log(0.25) + 0.75 * np.log(0.75)) + np.log(2)) / 4
    assert stats["alpha_entropy"] == pytest.approx(entropy)


def test_records_round_trip_and_summaries(tmp_path):
    """A continual run (a, then b) with one multi-task rollout (a per-task record and the aggregate, task None)."""

    def record(timesteps, task, usage, phase="train"):
        return dict(phase=phase, timesteps=timesteps, task=task, n_steps=10, n_primitives=2, usage=usage,
                    alpha=usage, info_cost=[0.0, 1.0], alpha_entropy=0.5)  # fmt: skip

    records = [
        record(10, "a", [1.0, 0.0]),
        record(20, "a", [0.5, 0.5]),
        record(30, "b", [0.0, 1.0]),
        record(30, None, [0.2, 0.8]),
        record(40, "b", [0.0, 1.0]),
        record(40, "b", [0.4, 0.6], phase="eval"),
    ]
    path = str(tmp_path / "log" / "primitive_usage.jsonl")
    for r in records:
        append_usage(path, r)
    assert load_usage(str(tmp_path / "log")) == records
    # halfway between labelled records; the multi-task step 30 counts by its aggregate, which has no label
    assert task_boundaries(path) == [(10.0, "a"), (30.0, "b")]
    frames, values = usage_over_training(records)
    np.testing.assert_array_equal(frames, [10, 20, 30, 40])
    np.testing.assert_array_equal(values, [[1.0, 0.0], [0.5, 0.5], [0.2, 0.8], [0.0, 1.0]])  # 30: the aggregate
    frames, values = usage_over_training(records, key="info_cost", task="b")
    np.testing.assert_array_equal(frames, [30, 40])
    np.testing.assert_array_equal(values, [[0.0, 1.0], [0.0, 1.0]])
    per_task = usage_per_task(records)
    assert list(per_task) == ["a", "b"]
    np.testing.assert_allclose(per_task["a"], [0.75, 0.25])
    np.testing.assert_allclose(usage_per_task(records, phase="eval")["b"], [0.4, 0.6])
    with pytest.raises(ValueError, match="no train record with task='c'"):
        usage_over_training(records, task="c")
    with pytest.raises(ValueError, match="key must be one of"):
        usage_per_task(records, key="usages")


def test_evaluate_usage(model, tmp_path):
    env = make_vec_env(ENV_ID, n_envs=2, seed=3, env_kwargs=dict(max_steps=40))
    result = evaluate_usage(model, env, n_episodes=3)
    n = len(result.chosen)
    assert len(result.episode_lengths) == 3 and n == result.episode_lengths.sum()
    assert np.bincount(result.episode).tolist() == result.episode_lengths.tolist()
    assert result.observations.shape == (n, 104) and result.alphas.shape == (n, K) and result.positions.shape == (n, 2)
    # deterministic: the most informed primitive acts, and the actions are model.predict's
    np.testing.assert_array_equal(result.chosen, result.alphas.argmax(1))
    actions, _ = model.predict(result.observations, deterministic=True)
    np.testing.assert_array_equal(result.actions, actions)
    # positions are the one-hot cell of the observation; goals are goal cells; walls are the map's
    cells = env.get_attr("cells")[0]
    np.testing.assert_array_equal(result.positions, np.array(cells)[result.observations.argmax(1)])
    goals = {tuple(g) for g in env.get_attr("goals")[0]}
    assert {tuple(int(v) for v in g) for g in result.goals} <= goals
    assert result.walls.shape == (13, 13) and result.walls.sum() == 13 * 13 - 104
    assert not result.walls[tuple(np.array(cells).T)].any()
    assert np.isin(result.successes, [0.0, 1.0]).all()
    # statistics and the file round trip
    stats = result.statistics()
    np.testing.assert_allclose(stats["usage"], np.bincount(result.chosen, minlength=K) / n)
    result.save(str(tmp_path / EVAL_FILE))
    loaded = UsageEvaluation.load(str(tmp_path))
    np.testing.assert_array_equal(loaded.chosen, result.chosen)
    np.testing.assert_array_equal(loaded.positions, result.positions)
    assert load_evaluation(result) is result
    np.testing.assert_array_equal(load_evaluation(str(tmp_path / EVAL_FILE)).alphas, result.alphas)


def test_evaluate_usage_stochastic_and_gym_env(model):
    result = evaluate_usage(model, gym.make(ENV_ID, max_steps=30), n_episodes=2, deterministic=False)
    assert len(result.episode_lengths) == 2
    assert result.chosen.min() >= 0 and result.chosen.max() < K


def test_bad_input(model):
    with pytest.raises(ValueError, match="same steps"):
        usage_statistics(np.ones((4, 2)) / 2, np.zeros(3, dtype=int), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="chosen must hold integers"):
        usage_statistics(np.ones((4, 2)) / 2, np.full(4, 2), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="n_episodes must be"):
        evaluate_usage(model, make_vec_env(ENV_ID, n_envs=1), n_episodes=0)
    with pytest.raises(TypeError, match="InfoBottleneckEnsemblePolicy"):
        evaluate_usage(sb3.PPO("MlpPolicy", "CartPole-v1"), make_vec_env("CartPole-v1"), n_episodes=1)
    with pytest.raises(FileNotFoundError, match="no usage file"):
        load_usage("/nonexistent/folder")
    with pytest.raises(TypeError, match="evaluation must be a UsageEvaluation"):
        load_evaluation(5)


def test_adapters_four_rooms_and_no_grid():
    env = make_vec_env("Primitives-FourRooms8Goals-v0", n_envs=2, seed=0)
    obs = env.reset()
    cells = env.get_attr("cells")[0]
    for i in range(2):
        assert grid_position(env, i) == tuple(cells[env.get_attr("state", [i])[0]])
        assert tuple(goal(env, i, obs)) == tuple(env.reset_infos[i]["goal"])
    walls = grid_walls(env, 0)
    assert walls.shape == (13, 13) and walls.sum() == 13 * 13 - len(cells)
    flat = make_vec_env("CartPole-v1")
    obs = flat.reset()
    assert grid_position(flat, 0) is None and grid_walls(flat, 0) is None and goal(flat, 0, obs) is None


def test_adapters_minigrid():
    pytest.importorskip("minigrid")
    env = make_vec_env("Primitives-Pickup-v0", n_envs=1, seed=0)
    obs = env.reset()
    x, y = env.get_attr("agent_pos")[0]
    assert grid_position(env, 0) == (y, x)  # (row, col)
    walls = grid_walls(env, 0)
    assert walls.shape == (8, 8) and walls[0].all() and walls[:, 0].all() and not walls[y, x]
    np.testing.assert_array_equal(goal(env, 0, obs), obs["mission"][0])


def test_adapters_door_phase(tmp_path):
    """UnlockPickup's sub-task phase (key not carried / carried, door open), recorded per step by evaluate_usage."""
    pytest.importorskip("minigrid")
    from minigrid.core.world_object import Key

    env = make_vec_env("Primitives-UnlockPickup-v0", n_envs=1, seed=0)
    env.reset()
    base = env.envs[0].unwrapped
    assert task_phase(env, 0) == 0
    base.carrying = Key("red")
    assert task_phase(env, 0) == 1 == door_phase(base.grid, base.carrying)
    door = next(obj for obj in base.grid.grid if obj is not None and obj.type == "door")
    door.is_locked, door.is_open = False, True
    assert task_phase(env, 0) == 2
    pickup = make_vec_env("Primitives-Pickup-v0", n_envs=1, seed=0)
    pickup.reset()
    assert task_phase(pickup, 0) is None and task_phase(make_vec_env("CartPole-v1"), 0) is None
    model = sb3_primitives.PPO("MultiInputPolicy", make_vec_env("Primitives-UnlockPickup-v0", n_envs=2, seed=0), n_steps=8,
                               batch_size=16, policy_kwargs=dict(n_primitives=2, net_arch=[8]), seed=0)  # fmt: skip
    evaluation = evaluate_usage(model, make_vec_env("Primitives-UnlockPickup-v0", n_envs=2, seed=1), n_episodes=2)
    assert evaluation.task_phases.shape == evaluation.chosen.shape
    assert set(np.unique(evaluation.task_phases)) <= {0, 1, 2}
    assert (evaluation.task_phases[np.r_[0, np.flatnonzero(np.diff(evaluation.episode)) + 1]] == 0).all()  # starts
    evaluation.save(str(tmp_path / "eval.npz"))
    np.testing.assert_array_equal(UsageEvaluation.load(str(tmp_path / "eval.npz")).task_phases, evaluation.task_phases)


def test_normalized_mutual_information():
    from sb3_primitives.analysis.usage import normalized_mutual_information

    labels = np.array([0, 0, 1, 1, 0, 1, 1, 0])
    assert normalized_mutual_information(labels, labels) == pytest.approx(1.0)
    assert normalized_mutual_information(1 - labels, labels) == pytest.approx(1.0)  # the indices are arbitrary
    # Independent: every (x, y) pair equally often
    assert normalized_mutual_information(np.array([0, 0, 1, 1]), np.array([0, 1, 0, 1])) == pytest.approx(0.0)
    # A constant primitive shares nothing with the label (0, not 0 / 0)
    assert normalized_mutual_information(np.zeros(8, dtype=int), labels) == 0.0
    # A primitive per pair of rooms: it determines the coarse label, the min-entropy normalisation gives 1
    rooms = np.array([0, 1, 2, 3, 0, 1, 2, 3])
    assert normalized_mutual_information(rooms // 2, rooms) == pytest.approx(1.0)
    # By hand: x = y on 3 of 4 steps, p(x, y) = [[3/8, 1/8], [1/8, 3/8]]: I = ln 2 - H(1/4) nats, H(x) = ln 2
    x, y = np.array([0, 0, 0, 0, 1, 1, 1, 1]), np.array([0, 0, 0, 1, 1, 1, 1, 0])
    h = -(0.25 * np.log(0.25) + 0.75 * np.log(0.75))
    assert normalized_mutual_information(x, y) == pytest.approx((np.log(2) - h) / np.log(2))
    with pytest.raises(ValueError, match="non-negative integers"):
        normalized_mutual_information(np.array([0.5, 1.0]), np.array([0, 1]))
    with pytest.raises(ValueError, match="one length"):
        normalized_mutual_information(np.array([0, 1]), np.array([0, 1, 1]))


def test_specialization_statistics():
    from sb3_primitives.analysis.usage import specialization_statistics

    alphas = np.array([[0.9, 0.1], [0.8, 0.2], [0.3, 0.7], [0.1, 0.9], [0.6, 0.4], [0.2, 0.8]])
    chosen = np.array([0, 0, 1, 1, 0, 1])
    costs = np.array([[3.0, 1.0], [2.0, 2.5], [1.0, 1.0], [0.0, 2.0], [1.0, 1.5], [2.0, 0.0]])
    labels = np.array([0, 0, 1, 1, 0, 1])
    starts = np.array([True, False, False, True, False, False])  # two episodes of 3 steps
    stats = specialization_statistics(alphas, chosen, costs, labels, starts)
    assert stats["max_alpha"] == pytest.approx(np.mean([0.9, 0.8, 0.7, 0.9, 0.6, 0.8]))
    assert stats["least_used"] == pytest.approx(0.5)
    assert stats["info_cost_spread"] == pytest.approx(np.mean([2.0, 0.5, 0.0, 2.0, 0.5, 2.0]))
    # Steps 1, 2 (episode 1) and 4, 5 (episode 2): the same primitive as the previous step at step 1 only
    assert stats["coherence"] == pytest.approx(0.25)
    assert stats["nmi"] == pytest.approx(1.0)
    assert stats["usage"] == pytest.approx([0.5, 0.5])
    # One episode: the step across the boundary counts (steps 1 and 3 repeat)
    assert specialization_statistics(alphas, chosen, costs)["coherence"] == pytest.approx(2 / 5)
    assert "nmi" not in specialization_statistics(alphas, chosen, costs)
    with pytest.raises(ValueError, match="labels must have one entry per step"):
        specialization_statistics(alphas, chosen, costs, labels[:3])
