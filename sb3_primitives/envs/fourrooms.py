"""Four-rooms gridworld (paper appendix E; Sutton, Precup & Singh 1999).

The classic 13x13 map (walls included) used by option-critic and MLSH: an 11x11 interior split into four rooms joined
by four hallways, 104 free cells.

- Observation: one-hot of the agent's cell id, ``Box(0, 1, (104,), float32)``. The goal is not observed (appendix E).
- Actions: 0 up, 1 down, 2 left, 3 right. The chosen action is executed with probability 2/3, otherwise one of the
  other three, uniformly (1/9 each), drawn from ``self.np_random``. A move into a wall leaves the agent in place.
- Goal: drawn uniformly at reset from a fixed set of 2 / 4 / 8 cells (``Primitives-FourRooms2Goals-v0`` /
  ``-FourRooms4Goals-v0`` / ``-FourRooms8Goals-v0``; the old ids ``Primitives-FourRooms-v0`` / ``-v1`` / ``-v2`` are
  deprecated aliases). The paper does not list the cells. We use the two bottom corners of the bottom-right room
  (2 goals), all four corners of that room (4), and those plus the far corner of each other room and the room's
  centre (8): each set contains the previous one, and the 2-goal task is learnable by a memoryless (feed-forward)
  policy. ``Primitives-FourRoomsOpposite-v0`` puts its 2 goals in opposite rooms (the far corners of the top-left
  and bottom-right rooms, ``goal_set="opposite"``): the goal is not observed, so a memoryless policy has to pick one
  room; a flat SB3 PPO plateaus near 58% success there. It is the task for recurrent policies.
- Start: uniform over the free cells other than the goal.
- Reward 1 on reaching the goal (``terminated``), 0 otherwise; the 300-step limit (appendix E) is handled here, not by
  a ``TimeLimit`` wrapper, so that ``info["is_success"]`` can be set on the timeout step too.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_primitives.common.checks import OptionError, check_choice, check_float, check_int, check_int_list, check_optional

FOUR_ROOMS_LAYOUT = """\
wwwwwwwwwwwww
w     w     w
w     w     w
w           w
w     w     w
w     w     w
ww wwww     w
w     www www
w     w     w
w     w     w
w           w
w     w     w
wwwwwwwwwwwww"""

# (row, col) in the 13x13 map. Each set extends the previous one (continual-learning curriculum, appendix E).
FOUR_ROOMS_GOALS: dict[int, tuple[tuple[int, int], ...]] = {
    2: ((11, 7), (11, 11)),  # bottom corners of the bottom-right room
    4: ((11, 7), (11, 11), (8, 7), (8, 11)),  # all four corners of that room
    8: ((11, 7), (11, 11), (8, 7), (8, 11), (1, 1), (1, 11), (11, 1), (9, 9)),  # + far corners of the others, centre
}
#: named goal sets besides the nested ones: 2 goals in opposite rooms (top-left and bottom-right far corners), a task
#: that needs memory (the goal is not observed; one room is 11+ steps from the other)
FOUR_ROOMS_GOAL_SETS: dict[str, tuple[tuple[int, int], ...]] = {"opposite": ((1, 1), (11, 11))}

# up, down, left, right as (d_row, d_col)
_MOVES = np.array([(-1, 0), (1, 0), (0, -1), (0, 1)], dtype=np.int64)


def _parse_layout(layout: str) -> np.ndarray:
    rows = layout.splitlines()
    if len({len(r) for r in rows}) != 1:
        raise ValueError("layout: all rows must have the same length")
    if not set("".join(rows)) <= {"w", " "}:
        raise ValueError("layout: only 'w' (wall) and ' ' (free) are allowed")
    return np.array([[c == "w" for c in r] for r in rows], dtype=bool)


def make_deprecated_four_rooms(new_id: str, **kwargs: Any) -> FourRoomsEnv:
    """
    Entry point of the deprecated ids ``Primitives-FourRooms-v0`` / ``-v1`` / ``-v2`` (kept for one release).

    :param new_id: The id to use instead (named in the warning)
    :param kwargs: ``FourRoomsEnv`` arguments
    :return: The env
    """
    warnings.warn(
        f"this Four-rooms id is deprecated and will be removed in the next release: use {new_id!r} (the same task)",
        FutureWarning,  # shown by default: the user, not only the developer, has to change the id
        stacklevel=2,
    )
    return FourRoomsEnv(**kwargs)


class FourRoomsEnv(gym.Env[np.ndarray, np.int64]):
    """
    Four-rooms navigation to a hidden goal drawn from a fixed set (paper appendix E).

    :param num_goals: size of the nested goal set: 2, 4 or 8; ignored when ``goal_set`` or ``goals`` is given
    :param goals: explicit goal cells as (row, col) pairs in the 13x13 map (overrides ``num_goals`` and ``goal_set``)
    :param goal_set: a named goal set of :data:`FOUR_ROOMS_GOAL_SETS` (``"opposite"``), or None
    :param max_steps: time limit; the episode is truncated after this many steps (paper: 300)
    :param success_prob: probability that the chosen action is executed (paper: 2/3); otherwise one of the
        other three actions is executed uniformly
    :param render_mode: ``None``, ``"ansi"`` (text picture) or ``"rgb_array"`` (``(13 * 8, 13 * 8, 3)`` uint8; SB3's
        ``make_vec_env`` asks for it)
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        num_goals: int = 2,
        goals: Sequence[Sequence[int]] | None = None,
        max_steps: int = 300,
        success_prob: float = 2.0 / 3.0,
        render_mode: str | None = None,
        goal_set: str | None = None,
    ) -> None:
        self._walls = _parse_layout(FOUR_ROOMS_LAYOUT)
        free = np.argwhere(~self._walls)
        self.cells = [tuple(int(v) for v in rc) for rc in free]  # state id -> (row, col), row-major
        self.cell_to_state = {rc: i for i, rc in enumerate(self.cells)}
        self.n_states = len(self.cells)

        if goals is None and goal_set is not None:
            goals = FOUR_ROOMS_GOAL_SETS[check_choice("goal_set", goal_set, tuple(FOUR_ROOMS_GOAL_SETS))]
        if goals is None:
            num_goals = check_int("num_goals", num_goals)
            if num_goals not in FOUR_ROOMS_GOALS:
                raise OptionError(
                    f"num_goals must be one of {sorted(FOUR_ROOMS_GOALS)} (or pass goals=...), got {num_goals!r}"
                )
            goals = FOUR_ROOMS_GOALS[num_goals]
        if isinstance(goals, str) or len(goals) == 0:
            raise OptionError(f"goals must be a non-empty list of (row, col) cells, got {goals!r}")
        goals = tuple(tuple(check_int_list("goals", g)) for g in goals)
        for g in goals:
            if len(g) != 2 or g not in self.cell_to_state:
                raise OptionError(f"goals: {g!r} is not a free (row, col) cell of the four-rooms map")
        if len(set(goals)) != len(goals):
            raise OptionError(f"goals must be distinct, got {goals!r}")

        self.goals = goals
        self.goal_states = np.array([self.cell_to_state[g] for g in goals], dtype=np.int64)
        self.max_steps = check_int("max_steps", max_steps, minimum=1)
        self.success_prob = check_float("success_prob", success_prob, minimum=0.0, maximum=1.0)
        self.render_mode = check_optional(check_choice, "render_mode", render_mode, self.metadata["render_modes"])

        # Transition table: next_state[s, a] (moving into a wall keeps the state).
        self._next = np.empty((self.n_states, 4), dtype=np.int64)
        for s, (r, c) in enumerate(self.cells):
            for a, (dr, dc) in enumerate(_MOVES):
                nxt = (r + int(dr), c + int(dc))
                self._next[s, a] = self.cell_to_state.get(nxt, s)
        self._eye = np.eye(self.n_states, dtype=np.float32)

        self.observation_space = spaces.Box(0.0, 1.0, shape=(self.n_states,), dtype=np.float32)
        self.action_space = spaces.Discrete(4)
        self.state = 0
        self.goal_state = int(self.goal_states[0])
        self.step_count = 0

    def _obs(self) -> np.ndarray:
        return self._eye[self.state].copy()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.goal_state = int(self.goal_states[self.np_random.integers(len(self.goal_states))])
        # uniform over the other 103 cells
        start = int(self.np_random.integers(self.n_states - 1))
        self.state = start + (start >= self.goal_state)
        self.step_count = 0
        return self._obs(), {"goal": self.cells[self.goal_state]}

    def step(self, action: int | np.integer) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = int(action)
        if not 0 <= action < 4:
            raise ValueError(f"action must be in [0, 4), got {action}")
        # paper, 'Additional results: Four-rooms': executed w.p. 2/3, else one of the 3 others uniformly
        if self.np_random.random() >= self.success_prob:
            action = (action + 1 + int(self.np_random.integers(3))) % 4
        self.state = int(self._next[self.state, action])
        self.step_count += 1
        terminated = self.state == self.goal_state
        truncated = not terminated and self.step_count >= self.max_steps
        info: dict[str, Any] = {}
        if terminated or truncated:
            info["is_success"] = terminated
        return self._obs(), float(terminated), terminated, truncated, info

    def render(self) -> str | np.ndarray | None:
        if self.render_mode == "ansi":
            chars = np.where(self._walls, "w", " ").astype("<U1")
            chars[self.cells[self.goal_state]] = "G"
            chars[self.cells[self.state]] = "A"
            return "\n".join("".join(row) for row in chars)
        if self.render_mode == "rgb_array":
            img = np.where(self._walls[..., None], np.uint8(80), np.uint8(255)).repeat(3, axis=-1)
            img[self.cells[self.goal_state]] = (0, 200, 0)
            img[self.cells[self.state]] = (200, 0, 0)
            return img.repeat(8, axis=0).repeat(8, axis=1)
        return None
