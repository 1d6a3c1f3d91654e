"""AntMaze (paper appendix F): cross-maze goal sets, flat observation, success, and the phase-1 arena's layout."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")
pytest.importorskip("mujoco")

from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import sb3_primitives.envs as E
from sb3_primitives.envs import AntArenaEnv, AntCrossMazeEnv

CENTRE = np.zeros(2)


@pytest.mark.parametrize("env_id", E.ANT_IDS)
def test_ant_checkers(env_id):
    env = gym.make(env_id)
    # the "human" render mode needs a display; rgb_array is tested separately (subprocess, MUJOCO_GL=egl)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(gym.make(env_id))
    assert env.spec.max_episode_steps == 500


@pytest.mark.parametrize("env_id", E.ANT_IDS)
def test_ant_seeded_reset_reproducible(env_id):
    def rollout(seed):
        env = gym.make(env_id)
        env.action_space.seed(seed)
        trace = [env.reset(seed=seed)[0]]
        trace += [env.step(env.action_space.sample())[0] for _ in range(5)]
        return np.array(trace)

    np.testing.assert_array_equal(rollout(0), rollout(0))


@pytest.mark.parametrize(("env_id", "n_goals"), [("Primitives-AntCross3-v0", 3), ("Primitives-AntCross10-v0", 10)])
def test_cross_maze_goal_sets(env_id, n_goals):
    env = gym.make(env_id).unwrapped
    goals = set()
    for seed in range(15 * n_goals):
        obs, info = env.reset(seed=seed)
        goal = tuple(np.round(info["goal"], 6))
        goals.add(goal)
        np.testing.assert_allclose(env.ant_env.data.qpos[:2], CENTRE, atol=1e-9)  # start at the centre
        np.testing.assert_allclose(obs[-2:], np.array(goal) - CENTRE)  # relative goal appended
        assert obs.shape == (27 + 2,)
    assert len(goals) == n_goals
    assert goals == {tuple(g) for g in np.round(env.goals, 6)}
    distances = sorted(np.linalg.norm(g) for g in goals)
    if n_goals == 3:
        assert distances == pytest.approx([12.0] * 3)  # arm ends, 3 cells of 4 m
    else:
        assert set(np.round(distances, 6)) == {4.0, 8.0, 12.0}
    assert goals >= {tuple(np.round(g, 6)) for g in AntCrossMazeEnv(num_goals=3).goals}  # 10-goal set extends 3


def test_cross_maze_success_and_flip_terminate():
    env = AntCrossMazeEnv(num_goals=3)
    env.reset(seed=0)
    ant = env.ant_env
    qpos, qvel = ant.init_qpos.copy(), np.zeros(ant.model.nv)
    qpos[:2] = env.goal + np.array([0.3, 0.0])  # inside the 1 m success radius
    ant.set_state(qpos, qvel)
    obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert reward == 1.0 and terminated and not truncated and info["is_success"]
    np.testing.assert_allclose(obs[-2:], env.goal - ant.data.qpos[:2])

    env.reset(seed=0)
    obs, reward, terminated, _, info = env.step(np.zeros(env.action_space.shape))
    assert reward == 0.0 and not terminated and not info["is_success"]

    qpos = ant.init_qpos.copy()
    qpos[2] = 2.0  # torso out of the healthy z range (0.2, 1.0): unhealthy
    ant.set_state(qpos, qvel)
    _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
    assert terminated and not info["is_success"]
    env_keep = AntCrossMazeEnv(num_goals=3, terminate_when_unhealthy=False)
    env_keep.reset(seed=0)
    env_keep.ant_env.set_state(qpos, qvel)
    assert not env_keep.step(np.zeros(env.action_space.shape))[2]


def test_cross_maze_options():
    env = AntCrossMazeEnv(num_goals=10, goal_observation="absolute", success_radius=0.45, reward_type="dense")
    obs, info = env.reset(seed=1)
    np.testing.assert_allclose(obs[-2:], info["goal"])
    _, reward, *_ = env.step(np.zeros(env.action_space.shape))
    assert reward == pytest.approx(np.exp(-np.linalg.norm(env.goal - env.ant_env.data.qpos[:2])))
    noisy = AntCrossMazeEnv(num_goals=3, position_noise_range=0.25)  # gymnasium-robotics' default: +-1 m
    goals = {tuple(noisy.reset(seed=s)[1]["goal"]) for s in range(10)}
    assert len(goals) == 10


def test_arena_robot_observation_matches_maze():
    arena, maze = AntArenaEnv(), AntCrossMazeEnv(num_goals=3)
    arena.reset(seed=0)
    maze.reset(seed=0)
    assert arena.observation_space.shape == (27,) and maze.robot_obs_dim == 27
    rng = np.random.default_rng(0)
    qpos = maze.ant_env.init_qpos.copy()
    qpos[:2] = [0.3, -0.2]  # near the centre, far from any wall
    qpos[7:] += rng.uniform(-0.3, 0.3, size=8)
    qvel = rng.normal(0, 0.5, size=maze.ant_env.model.nv)
    arena.set_state(qpos, qvel)
    maze.ant_env.set_state(qpos, qvel)
    np.testing.assert_array_equal(arena._get_obs(), maze.robot_observation())
    # same dynamics: one step from the same state with the same action gives the same robot part
    action = rng.uniform(-1, 1, size=8)
    arena_obs, *_ = arena.step(action)
    maze_obs, *_ = maze.step(action)
    np.testing.assert_allclose(arena_obs, maze_obs[:27], atol=1e-8)
    assert maze_obs.shape == (29,)


def test_arena_motion_reward_any_direction():
    env = AntArenaEnv(reset_noise_scale=0.0)
    for velocity in ([2.0, 0.0], [0.0, -2.0], [-1.2, 1.6]):
        env.reset(seed=0)
        qvel = np.zeros(env.model.nv)
        qvel[:2] = velocity
        env.set_state(env.init_qpos.copy(), qvel)
        _, reward, _, _, info = env.step(np.zeros(8))
        speed = np.hypot(info["x_velocity"], info["y_velocity"])
        assert speed > 1.0  # it keeps moving for one step
        assert info["reward_motion"] == pytest.approx(speed)
        expected = speed + info["reward_survive"] + info["reward_ctrl"] + info["reward_contact"]
        assert reward == pytest.approx(expected)
        assert "reward_forward" not in info


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"num_goals": 4}, ValueError, "num_goals"),
        ({"success_radius": 0}, ValueError, "success_radius"),
        ({"reward_type": "shaped"}, ValueError, "reward_type"),
        ({"goal_observation": "polar"}, ValueError, "goal_observation"),
        ({"position_noise_range": 1.0}, ValueError, "position_noise_range"),
        ({"terminate_when_unhealthy": 1}, TypeError, "terminate_when_unhealthy"),
        ({"render_mode": "ansi"}, ValueError, "render_mode"),
        ({"maze_map": [[1]]}, ValueError, "maze_map"),
    ],
)
def test_cross_maze_invalid_arguments(kwargs, error, match):
    with pytest.raises(error, match=match):
        AntCrossMazeEnv(**kwargs)


def test_arena_invalid_arguments():
    with pytest.raises(TypeError, match="motion_reward_weight"):
        AntArenaEnv(motion_reward_weight="fast")
    with pytest.raises(ValueError, match="exclude_current_positions_from_observation"):
        AntArenaEnv(exclude_current_positions_from_observation=False)


def test_headless_rgb_array_render_egl():
    code = (
        "import gymnasium as gym, sb3_primitives.envs\n"
        "env = gym.make('Primitives-AntCross3-v0', render_mode='rgb_array', width=48, height=48)\n"
        "env.reset(seed=0)\n"
        "frame = env.render()\n"
        "print(frame.shape, frame.dtype, frame.std() > 0)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, "MUJOCO_GL": "egl"}, timeout=120
    )
    if result.returncode != 0 and "egl" in result.stderr.lower():
        pytest.skip(f"no EGL here: {result.stderr[-300:]}")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "(48, 48, 3) uint8 True" in result.stdout
