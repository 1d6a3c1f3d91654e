"""The paper's tasks as gymnasium ids (registered on import) and the MiniGrid observation processing.

Importing this package is cheap and never needs minigrid, torch, mujoco or gymnasium-robotics: the ids are registered
with string entry points and the heavier classes are imported on first attribute access. See ``README.md`` here.

===================================  ====================================================  ============
id                                   env                                                   paper
===================================  ====================================================  ============
``Primitives-Pickup-v0``             MiniGrid Pickup (A), Dict obs, tokenised mission      appendix C
``Primitives-Unlock-v0``             MiniGrid Unlock (B)                                   appendix C
``Primitives-UnlockPickup-v0``       MiniGrid UnlockPickup (C)                             appendix C
``Primitives-FourRooms2Goals-v0``    Four-rooms, 2 hidden goals (bottom-right room)        appendix E
``Primitives-FourRooms4Goals-v0``    Four-rooms, 4 hidden goals (same room, nested)        appendix E
``Primitives-FourRooms8Goals-v0``    Four-rooms, 8 hidden goals (all rooms, nested)        appendix E
``Primitives-FourRoomsOpposite-v0``  Four-rooms, 2 goals in opposite rooms: needs memory   not in paper
``Primitives-MovingBandits-v0``      2D moving bandits                                     appendix D
``Primitives-TwoContext-v0``         CartPole, actions swapped in an observed context      not in paper
``Primitives-AntArena-v0``           ant, open arena, motion reward (phase 1), no success  appendix F
``Primitives-AntCross3-v0``          ant cross maze, 3 goals                               appendix F
``Primitives-AntCross10-v0``         ant cross maze, 10 goals                              appendix F
===================================  ====================================================  ============

``Primitives-FourRooms-v0`` / ``-v1`` / ``-v2`` are deprecated aliases of the 2 / 4 / 8-goal ids (kept for one
release; making them warns with a ``FutureWarning`` naming the new id). :data:`REPORTS_SUCCESS` lists the ids whose
episodes end with ``info["is_success"]`` (every id but ``Primitives-AntArena-v0``, a motion task without a goal).
``Primitives-TwoContext-v0`` (:data:`BENCHMARK_IDS`) is a task of ``benchmarks/specialization.py``, not the paper's:
it is not in :data:`ENV_IDS` and is measured by its return.
"""

from __future__ import annotations

import importlib
from typing import Any

from gymnasium.envs.registration import register, registry

from sb3_primitives.envs.bandits import MovingBanditsEnv
from sb3_primitives.envs.fourrooms import FOUR_ROOMS_GOAL_SETS, FOUR_ROOMS_GOALS, FOUR_ROOMS_LAYOUT, FourRoomsEnv

_PKG = "sb3_primitives.envs"

# name -> module, imported on first access (PEP 562)
_LAZY = {
    "MISSION_VOCAB": "minigrid",
    "MissionTokenWrapper": "minigrid",
    "ChannelsFirstImageWrapper": "minigrid",
    "PickupEnv": "minigrid",
    "UnlockEnv": "minigrid",
    "UnlockPickupEnv": "minigrid",
    "make_minigrid_env": "minigrid",
    "MiniGridFeaturesExtractor": "extractors",
    "LinearGRU": "extractors",
    "AntArenaEnv": "antarena",
    "AntCrossMazeEnv": "antmaze",
    "CROSS_MAZE": "antmaze",
    "TwoContextCartPoleEnv": "contexts",
}

#: the paper's task ids (and the memory task), registered when the package is imported
ENV_IDS: tuple[str, ...] = (
    "Primitives-Pickup-v0",
    "Primitives-Unlock-v0",
    "Primitives-UnlockPickup-v0",
    "Primitives-FourRooms2Goals-v0",
    "Primitives-FourRooms4Goals-v0",
    "Primitives-FourRooms8Goals-v0",
    "Primitives-FourRoomsOpposite-v0",
    "Primitives-MovingBandits-v0",
    "Primitives-AntArena-v0",
    "Primitives-AntCross3-v0",
    "Primitives-AntCross10-v0",
)
MINIGRID_IDS = ENV_IDS[:3]
#: the nested Four-rooms tasks (2, 4, 8 goals: the paper's continual curriculum) and the memory task
FOUR_ROOMS_IDS = ENV_IDS[3:7]
ANT_IDS = ENV_IDS[8:]
#: tasks of the specialisation benchmark that are not the paper's (not in ENV_IDS: no yaml entry, no paper evaluation)
BENCHMARK_IDS: tuple[str, ...] = ("Primitives-TwoContext-v0",)
#: deprecated id -> its new id (kept for one release)
DEPRECATED_IDS: dict[str, str] = {
    "Primitives-FourRooms-v0": "Primitives-FourRooms2Goals-v0",
    "Primitives-FourRooms-v1": "Primitives-FourRooms4Goals-v0",
    "Primitives-FourRooms-v2": "Primitives-FourRooms8Goals-v0",
}
#: ids whose episodes end with info["is_success"] (AntArena rewards motion and has no goal)
REPORTS_SUCCESS: frozenset[str] = frozenset(ENV_IDS) - {"Primitives-AntArena-v0"} | frozenset(DEPRECATED_IDS)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(f"{_PKG}.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _register(env_id: str, entry_point: str, **kwargs: Any) -> None:
    if env_id not in registry:
        register(id=env_id, entry_point=entry_point, **kwargs)


def register_envs() -> None:
    """Register every id (idempotent; done on import)."""
    # MiniGrid: the 500-step limit is minigrid's max_steps (not a TimeLimit), appendix C
    for env_id, task in zip(MINIGRID_IDS, ("pickup", "unlock", "unlockpickup"), strict=True):
        _register(env_id, f"{_PKG}.minigrid:make_minigrid_env", kwargs={"task": task})
    # Four-rooms: the 300-step limit is inside the env (so is_success is set on timeouts), appendix E
    for env_id, num_goals in zip(FOUR_ROOMS_IDS[:3], (2, 4, 8), strict=True):
        _register(env_id, f"{_PKG}.fourrooms:FourRoomsEnv", kwargs={"num_goals": num_goals})
    _register("Primitives-FourRoomsOpposite-v0", f"{_PKG}.fourrooms:FourRoomsEnv", kwargs={"goal_set": "opposite"})
    for old_id, new_id in DEPRECATED_IDS.items():
        kwargs = dict(registry[new_id].kwargs, new_id=new_id)
        _register(old_id, f"{_PKG}.fourrooms:make_deprecated_four_rooms", kwargs=kwargs)
    _register("Primitives-MovingBandits-v0", f"{_PKG}.bandits:MovingBanditsEnv")
    # a task with a known structure (one primitive per context), for benchmarks/specialization.py
    _register("Primitives-TwoContext-v0", f"{_PKG}.contexts:TwoContextCartPoleEnv", max_episode_steps=500)
    # AntMaze: 500 steps, the paper's default time limit; classes import mujoco / gymnasium-robotics lazily
    _register("Primitives-AntArena-v0", f"{_PKG}.antarena:AntArenaEnv", max_episode_steps=500)
    _register("Primitives-AntCross3-v0", f"{_PKG}.antmaze:AntCrossMazeEnv", max_episode_steps=500, kwargs={"num_goals": 3})
    _register("Primitives-AntCross10-v0", f"{_PKG}.antmaze:AntCrossMazeEnv", max_episode_steps=500, kwargs={"num_goals": 10})


register_envs()

__all__ = [
    "ANT_IDS",
    "BENCHMARK_IDS",
    "DEPRECATED_IDS",
    "ENV_IDS",
    "FOUR_ROOMS_IDS",
    "FOUR_ROOMS_GOALS",
    "FOUR_ROOMS_GOAL_SETS",
    "FOUR_ROOMS_LAYOUT",
    "MINIGRID_IDS",
    "REPORTS_SUCCESS",
    "MovingBanditsEnv",
    "FourRoomsEnv",
    "register_envs",
    *_LAZY,
]
