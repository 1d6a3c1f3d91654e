"""Cross maze for the ant (paper appendix F; Haarnoja et al. 2018), built on gymnasium-robotics' ``AntMazeEnv`` (v5).

Layout (:data:`CROSS_MAZE`, gymnasium-robotics ``maze_map``; 1 wall, 0 free, "r" start, "g" goal; 4 m cells)::

    1 1 1 1 1 1 1 1 1
    1 1 1 1 g 1 1 1 1          3 goals:  ends of the up, left and right arms
    1 1 1 1 . 1 1 1 1          10 goals: every cell of those three arms (9) + the end of the down arm
    1 1 1 1 . 1 1 1 1
    1 g . . r . . g 1          the ant starts at the centre, 4 to 12 m from a goal
    1 1 1 1 . 1 1 1 1
    1 1 1 1 . 1 1 1 1
    1 1 1 1 . 1 1 1 1
    1 1 1 1 1 1 1 1 1

The paper does not give the geometry: arms of 3 cells and the goal sets above are our choice (the 10-goal set contains
the 3-goal set). The goal is drawn uniformly from the set at each reset (gymnasium-robotics' own sampling).

Observation: ``Box((27 + 2,), float64)``: the robot part (``qpos[2:]``, ``qvel``; same layout as
:class:`~sb3_primitives.envs.antarena.AntArenaEnv`) followed by the goal. By default the goal is given *relative to
the torso* (``goal - xy``): the robot part has no xy, so an absolute goal alone would not tell the agent where it is;
``goal_observation="absolute"`` gives the goal's maze coordinates instead.

gymnasium-robotics 1.4.2 facts and the choices made here:

- ``position_noise_range`` is documented as a kwarg but passing it crashes (it is forwarded to MuJoCo's env); it is
  set on the env after construction. Its default 0.25 (x 4 m cells = +-1 m on start and goal) is replaced by 0.0: the
  goals are exactly the 3 / 10 cell centres and the start is the centre (the ant's joints start without noise too).
- Success is ``distance <= 0.45`` there; here ``distance <= success_radius`` (default 1.0 m, about the ant's body
  size). ``continuing_task=True`` there (the episode never ends at the goal): here the episode terminates on success,
  ``info["is_success"]`` is set on every step.
- A flipped ant never ends the episode there (the inner Ant's termination is discarded); here
  ``terminate_when_unhealthy=True`` ends it when the torso leaves z in (0.2, 1.0), like Ant-v5 and the arena.
- Reward: ``"sparse"`` (1 on success, the paper's sparse setting) or ``"dense"`` (``exp(-distance)``).
- Time limit: 500 steps (the paper's default) through the registered ``max_episode_steps``.
- Rendering is opt-in (``render_mode``); headless, use ``MUJOCO_GL=egl`` (``osmesa`` needs libOSMesa).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium_robotics.envs.maze.ant_maze_v5 import AntMazeEnv

from sb3_primitives.common.checks import OptionError, check_bool, check_choice, check_float, check_int, check_optional

if TYPE_CHECKING:
    from gymnasium.envs.mujoco.ant_v5 import AntEnv

_R, _G = "r", "g"
#: the cross maze's gymnasium-robotics ``maze_map`` by number of goals (3, 10): 1 wall, 0 free, "r" the ant's start,
#: "g" a goal cell
CROSS_MAZE: dict[int, list[list[int | str]]] = {
    3: [
        [1, 1, 1, 1, 1, 1, 1, 1, 1],
        [1, 1, 1, 1, _G, 1, 1, 1, 1],
        [1, 1, 1, 1, 0, 1, 1, 1, 1],
        [1, 1, 1, 1, 0, 1, 1, 1, 1],
        [1, _G, 0, 0, _R, 0, 0, _G, 1],
        [1, 1, 1, 1, 0, 1, 1, 1, 1],
        [1, 1, 1, 1, 0, 1, 1, 1, 1],
        [1, 1, 1, 1, 0, 1, 1, 1, 1],
        [1, 1, 1, 1, 1, 1, 1, 1, 1],
    ],
    10: [
        [1, 1, 1, 1, 1, 1, 1, 1, 1],
        [1, 1, 1, 1, _G, 1, 1, 1, 1],
        [1, 1, 1, 1, _G, 1, 1, 1, 1],
        [1, 1, 1, 1, _G, 1, 1, 1, 1],
        [1, _G, _G, _G, _R, _G, _G, _G, 1],
        [1, 1, 1, 1, 0, 1, 1, 1, 1],
        [1, 1, 1, 1, 0, 1, 1, 1, 1],
        [1, 1, 1, 1, _G, 1, 1, 1, 1],
        [1, 1, 1, 1, 1, 1, 1, 1, 1],
    ],
}


class _CrossAntMaze(AntMazeEnv):
    """gymnasium-robotics' AntMaze with a configurable success radius (reward and termination)."""

    success_radius: float = 0.45

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> float:
        distance = np.linalg.norm(achieved_goal - desired_goal, axis=-1)
        if self.reward_type == "dense":
            return np.exp(-distance)
        return (distance <= self.success_radius).astype(np.float64)

    def compute_terminated(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> bool:
        return bool(np.linalg.norm(achieved_goal - desired_goal) <= self.success_radius)


class AntCrossMazeEnv(gym.Env[np.ndarray, np.ndarray]):
    """
    Ant cross maze with 3 or 10 goals and a flat observation (paper appendix F).

    A flat ``gym.Env`` around gymnasium-robotics' (Dict-observation, ``GoalEnv``) maze, so SB3's ``MlpPolicy`` works.

    :param num_goals: 3 or 10 (goal set, see :data:`CROSS_MAZE`)
    :param success_radius: the goal is reached when the torso's xy is within this distance (m)
    :param reward_type: "sparse" (1 on success) or "dense" (``exp(-distance)``)
    :param goal_observation: "relative" (goal - torso xy) or "absolute" (goal xy)
    :param position_noise_range: uniform noise on start and goal, in cells (gymnasium-robotics default 0.25)
    :param terminate_when_unhealthy: end the episode when the ant flips (torso z outside (0.2, 1.0))
    :param include_cfrc_ext_in_observation: append the 78 contact forces to the robot part (match the arena's setting)
    :param render_mode: None, "human", "rgb_array" or "depth_array"
    :param task: None (the goal is drawn at every reset) or the index of the goal in ``goals`` for every episode
        (the task interface of :mod:`sb3_primitives.mlsh.tasks`: ``num_tasks``, ``set_task``)
    :param kwargs: passed to the inner gymnasium ``AntEnv`` (e.g. ``ctrl_cost_weight``, ``healthy_z_range``)
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 20}

    def __init__(
        self,
        num_goals: int = 3,
        success_radius: float = 1.0,
        reward_type: str = "sparse",
        goal_observation: str = "relative",
        position_noise_range: float = 0.0,
        terminate_when_unhealthy: bool = True,
        include_cfrc_ext_in_observation: bool = False,
        render_mode: str | None = None,
        task: int | None = None,
        **kwargs: Any,
    ) -> None:
        num_goals = check_int("num_goals", num_goals)
        if num_goals not in CROSS_MAZE:
            raise OptionError(f"num_goals must be one of {sorted(CROSS_MAZE)}, got {num_goals!r}")
        success_radius = check_float("success_radius", success_radius, minimum=0.0, min_inclusive=False)  # m
        check_choice("reward_type", reward_type, ("sparse", "dense"))
        check_choice("goal_observation", goal_observation, ("relative", "absolute"))
        position_noise_range = check_float("position_noise_range", position_noise_range, 0.0, 0.5, max_inclusive=False)
        terminate_when_unhealthy = check_bool("terminate_when_unhealthy", terminate_when_unhealthy)
        include_cfrc_ext_in_observation = check_bool("include_cfrc_ext_in_observation", include_cfrc_ext_in_observation)
        check_optional(check_choice, "render_mode", render_mode, self.metadata["render_modes"])
        for fixed in ("maze_map", "continuing_task", "reset_target", "exclude_current_positions_from_observation"):
            if fixed in kwargs:
                raise OptionError(f"{fixed} is fixed by AntCrossMazeEnv and cannot be passed")

        self.maze_env = _CrossAntMaze(
            render_mode=render_mode,
            maze_map=CROSS_MAZE[num_goals],
            reward_type=reward_type,
            continuing_task=False,  # episodic: terminated on success
            reset_target=False,
            include_cfrc_ext_in_observation=include_cfrc_ext_in_observation,
            **kwargs,
        )
        self.maze_env.success_radius = float(success_radius)
        self.maze_env.position_noise_range = float(position_noise_range)  # crashes as a constructor kwarg in 1.4.2
        self.num_goals = num_goals
        self.success_radius = float(success_radius)
        self.goal_observation = goal_observation
        self.terminate_when_unhealthy = terminate_when_unhealthy
        self.render_mode = render_mode
        self.goals = np.array(self.maze_env.maze.unique_goal_locations, dtype=np.float64)
        self.robot_obs_dim = int(self.maze_env.observation_space["observation"].shape[0])
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(self.robot_obs_dim + 2,), dtype=np.float64)
        self.action_space = self.maze_env.action_space
        self.task: int | None = None
        self.set_task(task)

    @property
    def num_tasks(self) -> int:
        """Number of tasks (one per goal of the set)."""
        return len(self.goals)

    def set_task(self, task: int | None) -> None:
        """
        Fix the goal for the coming episodes (from the next reset); None: drawn at every reset.

        :param task: Index into ``goals``, or None
        """
        self.task = check_optional(check_int, "task", task, minimum=0, maximum=len(self.goals) - 1)

    @property
    def ant_env(self) -> AntEnv:
        """The inner gymnasium ``AntEnv`` (MuJoCo model/data, ``set_state``)."""
        return self.maze_env.ant_env

    @property
    def goal(self) -> np.ndarray:
        """The current goal (xy, m)."""
        return self.maze_env.goal.copy()

    def _flatten(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        goal = obs["desired_goal"] - obs["achieved_goal"] if self.goal_observation == "relative" else obs["desired_goal"]
        return np.concatenate((obs["observation"], goal))

    def robot_observation(self) -> np.ndarray:
        """The robot part of the observation for the current MuJoCo state (``qpos[2:]``, ``qvel``, and the contact forces
        when they are observed)."""
        return self.ant_env._get_obs()[2:]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if self.task is not None and (options is None or options.get("goal_cell") is None):
            cell = self.maze_env.maze.cell_xy_to_rowcol(self.goals[self.task])
            options = {**(options or {}), "goal_cell": np.asarray(cell, dtype=int)}
        obs, info = self.maze_env.reset(seed=seed, options=options)
        info["goal"] = self.goal
        return self._flatten(obs), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.maze_env.step(action)
        success = bool(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]) <= self.success_radius)
        info["is_success"] = success
        if self.terminate_when_unhealthy and not self.ant_env.is_healthy:
            terminated = True
        return self._flatten(obs), float(reward), bool(terminated or success), bool(truncated), info

    def render(self) -> Any:
        return self.maze_env.render()

    def close(self) -> None:
        self.maze_env.close()
