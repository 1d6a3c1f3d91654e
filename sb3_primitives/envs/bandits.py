"""2D moving bandits (paper appendix D; MLSH's ``MovementBandits``, Frans et al. 2018).

The agent starts at the centre of a square world and sees its own position and two random points; one of them,
hidden, is the correct one. The geometry follows MLSH's ``movement_bandits`` env (openai/mlsh, ``test_envs``):

- world ``[0, 400]^2`` (``world_size``; the other lengths scale with it), start ``(200, 200)``,
  points drawn uniformly in ``[26, 350]^2``,
- step size 20, position clipped to ``[27, 350]`` (MLSH's clip),
- reward 1 on every step whose position is strictly within distance 50 of the correct point, else 0,
- 50 steps (appendix D), never terminated early.

Observation: the 6 numbers ``(agent_x, agent_y, p0_x, p0_y, p1_x, p1_y)`` divided by the world size (so in [0, 1]),
``float32`` (MLSH feeds raw coordinates; scaling only helps the network). Actions: 0 stay, 1 +x, 2 -x, 3 +y, 4 -y
(MLSH's order). ``info["is_success"]`` on the last step: whether the agent was ever within the radius of the correct
point during the episode.

Tasks (MLSH's meta-learning setting, ``randomizeCorrect``): by default the correct point is drawn at every reset.
``task=j`` (or ``set_task(j)``) fixes it to point ``j`` for every coming episode while the positions are still drawn
per episode, as in MLSH, where a task keeps its ``realgoal`` over many episodes; ``set_task(None)`` returns to the
per-episode draw. ``num_tasks`` (= ``num_points``) and ``set_task`` form the task interface of
:mod:`sb3_primitives.mlsh.tasks`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_primitives.common.checks import check_choice, check_float, check_int, check_optional

# action -> (dx, dy) in units of step_size; MLSH order: 0 stay, 1 +x, 2 -x, 3 +y, 4 -y
_MOVES = ((0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))


class MovingBanditsEnv(gym.Env[np.ndarray, np.int64]):
    """
    2D moving bandits: walk to the correct one of two observed points (paper appendix D).

    :param max_steps: episode length (paper: 50); the episode is truncated, never terminated
    :param step_size: distance moved per action (MLSH: 20)
    :param goal_radius: reward 1 while the distance to the correct point is below this (MLSH: 50)
    :param world_size: side of the square world; also the observation scale (MLSH: 400)
    :param num_points: number of observed points (paper: 2); the observation has ``2 + 2 * num_points`` entries
    :param render_mode: ``None`` or ``"rgb_array"`` (a ``(100, 100, 3)`` picture; SB3's ``make_vec_env`` asks for it)
    :param task: None (the correct point is drawn at every reset) or the index of the correct point for every episode
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        max_steps: int = 50,
        step_size: float = 20.0,
        goal_radius: float = 50.0,
        world_size: float = 400.0,
        num_points: int = 2,
        render_mode: str | None = None,
        task: int | None = None,
    ) -> None:
        self.max_steps = check_int("max_steps", max_steps, minimum=1)
        self.num_points = check_int("num_points", num_points, minimum=1)
        self.step_size = check_float("step_size", step_size, minimum=0.0, min_inclusive=False)
        self.goal_radius = check_float("goal_radius", goal_radius, minimum=0.0, min_inclusive=False)
        self.world_size = check_float("world_size", world_size, minimum=0.0, min_inclusive=False)
        self.render_mode = check_optional(check_choice, "render_mode", render_mode, self.metadata["render_modes"])
        # MLSH (world 400): points randint(26, 350), agent clipped to [27, 350]; scaled with world_size
        scale = self.world_size / 400.0
        self.point_low, self.low, self.high = 26.0 * scale, 27.0 * scale, 350.0 * scale
        self.start = np.full(2, self.world_size / 2.0)

        self.observation_space = spaces.Box(0.0, 1.0, shape=(2 + 2 * self.num_points,), dtype=np.float32)
        self.action_space = spaces.Discrete(5)
        self._x, self._y = float(self.start[0]), float(self.start[1])
        self.points = np.zeros((self.num_points, 2))
        self._obs_template = np.zeros(2 + 2 * self.num_points, dtype=np.float32)
        self._goal = (0.0, 0.0)
        self.correct = 0
        self.step_count = 0
        self.reached = False
        self.task: int | None = None
        self.set_task(task)

    @property
    def num_tasks(self) -> int:
        """Number of tasks (one per point: which one is correct)."""
        return self.num_points

    def set_task(self, task: int | None) -> None:
        """
        Fix the correct point for the coming episodes (applies from the next reset).

        :param task: Index of the correct point in ``[0, num_points)``, or None to draw it at every reset
        """
        self.task = check_optional(check_int, "task", task, minimum=0, maximum=self.num_points - 1)

    @property
    def pos(self) -> np.ndarray:
        """The agent's position (world units)."""
        return np.array([self._x, self._y])

    @pos.setter
    def pos(self, value: np.ndarray) -> None:
        self._x, self._y = float(value[0]), float(value[1])

    def _obs(self) -> np.ndarray:
        # plain floats in step() (this env must not be the bottleneck: >= 20k steps/s)
        obs = self._obs_template.copy()
        obs[0] = self._x / self.world_size
        obs[1] = self._y / self.world_size
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.pos = self.start
        self.points = self.np_random.uniform(self.point_low, self.high, size=(self.num_points, 2))
        self.correct = int(self.np_random.integers(self.num_points)) if self.task is None else self.task
        self._goal = (float(self.points[self.correct, 0]), float(self.points[self.correct, 1]))
        self._obs_template = np.concatenate(([0.0, 0.0], self.points.ravel() / self.world_size)).astype(np.float32)
        self.step_count = 0
        self.reached = False
        return self._obs(), {"correct_point": self.correct}

    def step(self, action: int | np.integer) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = int(action)
        if not 0 <= action < 5:
            raise ValueError(f"action must be in [0, 5), got {action}")
        dx, dy = _MOVES[action]
        self._x = min(max(self._x + self.step_size * dx, self.low), self.high)
        self._y = min(max(self._y + self.step_size * dy, self.low), self.high)
        self.step_count += 1
        ex, ey = self._x - self._goal[0], self._y - self._goal[1]
        close = ex * ex + ey * ey < self.goal_radius * self.goal_radius
        self.reached = self.reached or close
        truncated = self.step_count >= self.max_steps
        info: dict[str, Any] = {}
        if truncated:
            info["is_success"] = self.reached
        return self._obs(), float(close), False, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        side = 100
        img = np.full((side, side, 3), 255, dtype=np.uint8)
        yy, xx = np.mgrid[0:side, 0:side]

        def disc(center: np.ndarray, radius: float, color: tuple[int, int, int]) -> None:
            cx, cy = center / self.world_size * side
            img[(xx - cx) ** 2 + (yy - cy) ** 2 <= (radius / self.world_size * side) ** 2] = color

        for i, point in enumerate(self.points):
            disc(point, self.goal_radius, (0, 180, 0) if i == self.correct else (180, 180, 180))
        disc(self.pos, self.step_size / 2, (200, 0, 0))
        return img
