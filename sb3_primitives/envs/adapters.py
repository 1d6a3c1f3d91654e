"""What a VecEnv of the grid tasks tells about the agent beyond its observation: its cell, the walls, the goal, the
sub-task it is in.

Used by :func:`sb3_primitives.analysis.usage.evaluate_usage` (where each primitive acts). MiniGrid envs expose ``agent_pos``
(x, y) and ``grid``; Four-rooms exposes ``cells`` (the free cells, ``(row, col)``) and ``state`` (an index into them).
Every function returns None for an env that exposes neither.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv


def _get_attr(env: VecEnv, name: str, index: int) -> Any:
    """An attribute of one env of ``env``, or None when it has none (asked first: a missing attribute would kill a
    ``SubprocVecEnv`` worker)."""
    if not env.has_attr(name):
        return None
    return env.get_attr(name, indices=[index])[0]


def grid_position(env: VecEnv, index: int) -> tuple[int, int] | None:
    """
    The agent's grid cell as (row, col): MiniGrid's ``agent_pos`` is (x, y); Four-rooms has ``cells[state]``.

    :param env: The VecEnv
    :param index: Which of its envs
    :return: ``(row, col)``, or None when the env has no grid
    """
    agent_pos = _get_attr(env, "agent_pos", index)
    if agent_pos is not None:
        return int(agent_pos[1]), int(agent_pos[0])
    cells, state = _get_attr(env, "cells", index), _get_attr(env, "state", index)
    if cells is not None and isinstance(state, (int, np.integer)):
        row, col = cells[int(state)]
        return int(row), int(col)
    return None


def grid_walls(env: VecEnv, index: int) -> np.ndarray | None:
    """
    Wall mask: MiniGrid's grid encoding, or Four-rooms' free cells (the rest of their bounding box).

    :param env: The VecEnv
    :param index: Which of its envs
    :return: Boolean ``(rows, cols)`` mask, True on walls, or None when the env has no grid
    """
    grid = _get_attr(env, "grid", index)
    if grid is not None and hasattr(grid, "encode"):
        # minigrid is optional: only a MiniGrid env (which has imported it already) gets here
        from minigrid.core.constants import OBJECT_TO_IDX

        return (grid.encode()[:, :, 0] == OBJECT_TO_IDX["wall"]).T  # encode() is (width, height, 3)
    cells = _get_attr(env, "cells", index)
    if cells is not None and len(cells) > 0:
        cells = np.asarray(cells)
        walls = np.ones((cells[:, 0].max() + 2, cells[:, 1].max() + 2), dtype=bool)
        walls[cells[:, 0], cells[:, 1]] = False
        return walls
    return None


def goal(env: VecEnv, index: int, obs: Any) -> np.ndarray | None:
    """
    The goal of an env's current episode: ``info["goal"]`` of its last reset, else MiniGrid's mission tokens.

    :param env: The VecEnv
    :param index: Which of its envs
    :param obs: The VecEnv's current observation batch (a Dict observation may hold ``"mission"``)
    :return: The goal as a flat float32 vector, or None when the env tells none
    """
    reset_infos = getattr(env, "reset_infos", None)
    if reset_infos and reset_infos[index].get("goal") is not None:
        return np.asarray(reset_infos[index]["goal"], dtype=np.float32).reshape(-1)
    if isinstance(obs, dict) and "mission" in obs:
        return np.asarray(obs["mission"][index], dtype=np.float32).reshape(-1)
    return None


#: :func:`door_phase`'s values
DOOR_PHASES = ("key not carried, door locked", "key carried, door locked", "door open")


def door_phase(grid: Any, carrying: Any) -> int | None:
    """
    The sub-task phase of a MiniGrid task with a locked door (Unlock, UnlockPickup): 0 the key not carried and the
    door locked, 1 the key carried and the door locked, 2 the door open (:data:`DOOR_PHASES`).

    :param grid: The env's ``grid`` (a MiniGrid ``Grid``)
    :param carrying: The env's ``carrying`` (the object held, or None)
    :return: The phase, or None when the grid has no door
    """
    door = next((obj for obj in getattr(grid, "grid", ()) if obj is not None and obj.type == "door"), None)
    if door is None:
        return None
    if door.is_open:
        return 2
    return 1 if carrying is not None and carrying.type == "key" else 0


def task_phase(env: VecEnv, index: int) -> int | None:
    """
    :param env: The VecEnv
    :param index: Which of its envs
    :return: :func:`door_phase` of a MiniGrid env with a door, else None
    """
    grid = _get_attr(env, "grid", index)
    if grid is None or not hasattr(grid, "encode"):
        return None
    return door_phase(grid, _get_attr(env, "carrying", index))


__all__ = ["DOOR_PHASES", "door_phase", "goal", "grid_position", "grid_walls", "task_phase"]
