"""MiniGrid tasks of the paper (appendix C) and their observation processing.

Tasks, all built on minigrid 3.2.0's own envs:

- **Pickup** (A): :class:`PickupEnv`, minigrid's ``FetchEnv`` (8x8, 3 objects, missions such as "go fetch a yellow
  box") with boxes allowed besides keys and balls (``FetchEnv`` only generates keys and balls).
  Picking up a wrong object ends the episode with reward 0 (``FetchEnv``'s rule).
- **Unlock** (B): :class:`UnlockEnv` ("open the door"; two rooms, the key of the door's colour in the agent's room).
- **UnlockPickup** (C): :class:`UnlockPickupEnv` ("pick up the {color} box" behind the locked door).

Choices where the paper and minigrid differ (all options of :func:`make_minigrid_env`):

- Reward: 1 on success, 0 otherwise (appendix C). minigrid's ``1 - 0.9 * step_count / max_steps`` is kept behind
  ``decay_reward=True``.
- Time limit: 500 steps (appendix C) through minigrid's own ``max_steps`` (``gym.make(id, max_steps=...)``; a
  ``max_episode_steps`` ``TimeLimit`` would not be seen by minigrid's reward).
- View: the paper's 4x4 view is impossible in minigrid (``agent_view_size`` must be odd and >= 3): the default is
  5x5 (``view_size=5``); 7 is minigrid's default.
- Rooms: minigrid's Unlock/UnlockPickup rooms are ``room_size=6`` (4x4 interior); the paper says 8x8 rooms; we keep
  minigrid's registered layout.
- ``info["is_success"]`` is set on the last step of an episode (reward > 0), for SB3's success buffer.

Observation processing (applied in this order by :func:`make_minigrid_env`):

- :class:`MissionTokenWrapper`: the mission string becomes ``Box(0, len(vocab) - 1, (max_len,), int64)`` of word ids
  from ONE vocabulary, :data:`MISSION_VOCAB`, shared by all tasks; id 0 is padding; an unknown word raises.
  It is a ``Box`` and not a ``MultiDiscrete`` on purpose: SB3's ``preprocess_obs`` would one-hot a ``MultiDiscrete``,
  while a ``Box`` reaches the extractor as float ids (exact), which it casts back to ``long``.
- :class:`ChannelsFirstImageWrapper`: the ``(V, V, 3)`` uint8 image (object, colour, state codes, not pixels)
  becomes a ``(3, V, V)`` float32 ``Box``. Being float, SB3 does not treat it as an image: no ``VecTransposeImage``
  and no division by 255 (which would squash the small integer codes); the CNN sees the raw codes.
- ``direction`` stays ``Discrete(4)``: SB3's ``preprocess_obs`` one-hots it.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any, SupportsFloat, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.core import ActType, ObsType
from minigrid.core.constants import COLOR_NAMES, COLOR_TO_IDX, OBJECT_TO_IDX
from minigrid.core.grid import Grid
from minigrid.core.mission import MissionSpace
from minigrid.core.world_object import Ball, Box, Key, WorldObj
from minigrid.envs.fetch import FetchEnv
from minigrid.envs.unlock import UnlockEnv as _MiniGridUnlockEnv
from minigrid.envs.unlockpickup import UnlockPickupEnv as _MiniGridUnlockPickupEnv
from minigrid.minigrid_env import MiniGridEnv

from sb3_primitives.common.checks import OptionError, check_bool, check_choice, check_int

PAD_TOKEN = "<pad>"

#: ONE vocabulary for all tasks (appendix C: "a shared vocabulary"). Append only, never reorder: ids are part of
#: every trained model. Covers minigrid's Fetch / Unlock / UnlockPickup missions and the paper's phrasing
#: ("open the door and pick up the yellow box").
MISSION_VOCAB: tuple[str, ...] = (
    PAD_TOKEN,
    # FetchEnv syntax: "get a", "go get a", "fetch a", "go fetch a", "you must fetch a"
    "get",
    "a",
    "go",
    "fetch",
    "you",
    "must",
    # Unlock / UnlockPickup: "open the door", "pick up the {color} box"
    "open",
    "the",
    "door",
    "pick",
    "up",
    "and",
    # colours and object types
    *COLOR_NAMES,
    "key",
    "ball",
    "box",
)

TASKS = ("pickup", "unlock", "unlockpickup")
_WORD = re.compile(r"[a-z]+")


class _PaperRewardMixin(MiniGridEnv):
    """
    Reward 1 on success unless ``decay_reward`` (appendix C), and ``info["is_success"]`` at episode end (put before
    minigrid's env in the bases; it subclasses ``MiniGridEnv``, so that env follows it in the MRO).
    """

    decay_reward: bool = False

    def _reward(self) -> float:
        if self.decay_reward:
            return super()._reward()
        return 1.0

    # MiniGridEnv.step's annotation (gymnasium's ActType / ObsType type variables)
    def step(self, action: ActType) -> tuple[ObsType, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = super().step(action)
        if terminated or truncated:
            info["is_success"] = bool(terminated and float(reward) > 0)
        return obs, reward, terminated, truncated, info


def _check_common(view_size: int, max_steps: int, decay_reward: bool) -> None:
    if check_int("view_size", view_size, minimum=3) % 2 == 0:
        raise OptionError(
            f"view_size must be an odd integer >= 3 (minigrid's rule; the paper's 4 is not allowed), got {view_size!r}"
        )
    check_int("max_steps", max_steps, minimum=1)
    check_bool("decay_reward", decay_reward)


class PickupEnv(_PaperRewardMixin, FetchEnv):
    """
    Task A, "go fetch a yellow box": minigrid's ``FetchEnv`` with boxes allowed (appendix C).

    :param size: grid side, walls included (paper: 8)
    :param num_objs: number of objects placed (minigrid's Fetch-8x8: 3)
    :param obj_types: object types that may be generated and asked for, a subset of ("key", "ball", "box")
    :param max_steps: time limit (paper: 500)
    :param view_size: agent view side, odd (paper: 4, impossible in minigrid; default 5)
    :param decay_reward: use minigrid's time-decayed success reward instead of the paper's 1
    :param kwargs: passed to ``MiniGridEnv`` (e.g. ``render_mode``)
    """

    _OBJ_CLASSES: dict[str, type] = {"key": Key, "ball": Ball, "box": Box}

    def __init__(
        self,
        size: int = 8,
        num_objs: int = 3,
        obj_types: Sequence[str] = ("key", "ball", "box"),
        max_steps: int = 500,
        view_size: int = 5,
        decay_reward: bool = False,
        **kwargs: Any,
    ) -> None:
        _check_common(view_size, max_steps, decay_reward)
        size = check_int("size", size, minimum=4)
        num_objs = check_int("num_objs", num_objs, minimum=1, maximum=(size - 2) ** 2 - 1)  # free cells but the agent's
        if isinstance(obj_types, str) or len(obj_types) == 0 or len(set(obj_types)) != len(obj_types):
            raise OptionError(f"obj_types must be distinct names from {tuple(self._OBJ_CLASSES)}, got {obj_types!r}")
        obj_types = tuple(check_choice("obj_types", name, tuple(self._OBJ_CLASSES)) for name in obj_types)
        self.decay_reward = bool(decay_reward)
        super().__init__(size=size, numObjs=num_objs, max_steps=int(max_steps), agent_view_size=int(view_size), **kwargs)
        # FetchEnv.__init__ fixes obj_types to (key, ball) and builds its MissionSpace from it; widen both.
        self.obj_types = list(obj_types)
        mission_space = cast(MissionSpace, cast(spaces.Dict, self.observation_space)["mission"])
        assert mission_space.ordered_placeholders is not None  # FetchEnv gives [syntax, colours, types]
        mission_space.ordered_placeholders[2] = list(obj_types)

    def _gen_grid(self, width: int, height: int) -> None:
        # FetchEnv._gen_grid raises on any type other than key/ball: same generation, with the class looked up.
        self.grid = Grid(width, height)
        self.grid.wall_rect(0, 0, width, height)
        objs: list[WorldObj] = []
        while len(objs) < self.numObjs:
            obj = self._OBJ_CLASSES[self._rand_elem(self.obj_types)](self._rand_elem(COLOR_NAMES))
            self.place_obj(obj)
            objs.append(obj)
        self.place_agent()
        target = objs[self._rand_int(0, len(objs))]
        self.targetType, self.targetColor = target.type, target.color
        syntax = self._rand_elem(["get a", "go get a", "fetch a", "go fetch a", "you must fetch a"])
        self.mission = f"{syntax} {self.targetColor} {self.targetType}"


class UnlockEnv(_PaperRewardMixin, _MiniGridUnlockEnv):
    """
    Task B, "open the door": minigrid's ``UnlockEnv`` with the paper's reward and time limit (appendix C).

    :param max_steps: time limit (paper: 500)
    :param view_size: agent view side, odd (paper: 4, impossible in minigrid; default 5)
    :param decay_reward: use minigrid's time-decayed success reward instead of the paper's 1
    :param kwargs: passed to ``MiniGridEnv`` (e.g. ``render_mode``)
    """

    def __init__(self, max_steps: int = 500, view_size: int = 5, decay_reward: bool = False, **kwargs: Any) -> None:
        _check_common(view_size, max_steps, decay_reward)
        self.decay_reward = bool(decay_reward)
        super().__init__(max_steps=int(max_steps), agent_view_size=int(view_size), **kwargs)


class UnlockPickupEnv(_PaperRewardMixin, _MiniGridUnlockPickupEnv):
    """
    Task C, "pick up the {color} box" behind a locked door: minigrid's ``UnlockPickupEnv`` (appendix C).

    :param max_steps: time limit (paper: 500)
    :param view_size: agent view side, odd (paper: 4, impossible in minigrid; default 5)
    :param decay_reward: use minigrid's time-decayed success reward instead of the paper's 1
    :param kwargs: passed to ``MiniGridEnv`` (e.g. ``render_mode``)
    """

    def __init__(self, max_steps: int = 500, view_size: int = 5, decay_reward: bool = False, **kwargs: Any) -> None:
        _check_common(view_size, max_steps, decay_reward)
        self.decay_reward = bool(decay_reward)
        super().__init__(max_steps=int(max_steps), agent_view_size=int(view_size), **kwargs)


class MissionTokenWrapper(gym.ObservationWrapper):
    """
    Replace the mission string by a fixed-length array of word ids (appendix C), padded with id 0.

    Words are the lower-case runs of letters of the mission (punctuation is dropped). The vocabulary is shared by all
    tasks (:data:`MISSION_VOCAB`), so a model trained on one task reads the same ids on the others.

    :param env: a minigrid env whose observation is a Dict with a ``"mission"`` entry
    :param max_len: number of ids per mission; a longer mission raises ``ValueError``
    :param vocabulary: the word list, ``vocabulary[0]`` being the padding token; default :data:`MISSION_VOCAB`
    """

    vocabulary: tuple[str, ...] = MISSION_VOCAB

    def __init__(self, env: gym.Env, max_len: int = 10, vocabulary: Sequence[str] | None = None) -> None:
        super().__init__(env)
        if not isinstance(env.observation_space, spaces.Dict) or "mission" not in env.observation_space.spaces:
            raise TypeError(f"env must have a Dict observation space with a 'mission' key, got {env.observation_space}")
        max_len = check_int("max_len", max_len, minimum=1)
        if vocabulary is not None:
            vocabulary = tuple(vocabulary)
            if len(vocabulary) < 2 or vocabulary[0] != PAD_TOKEN or len(set(vocabulary)) != len(vocabulary):
                raise OptionError(f"vocabulary must be distinct words starting with {PAD_TOKEN!r}, got {vocabulary!r}")
            self.vocabulary = vocabulary
        self.word_to_id = {w: i for i, w in enumerate(self.vocabulary)}
        self.max_len = int(max_len)
        self.observation_space = spaces.Dict(
            {
                **{k: v for k, v in env.observation_space.spaces.items() if k != "mission"},
                "mission": spaces.Box(0, len(self.vocabulary) - 1, shape=(self.max_len,), dtype=np.int64),
            }
        )
        self._cache: dict[str, np.ndarray] = {}

    @property
    def vocab_size(self) -> int:
        """Number of ids, padding included."""
        return len(self.vocabulary)

    def encode(self, mission: str) -> np.ndarray:
        """
        Word ids of a mission string, padded with 0 to ``max_len``.

        :param mission: the mission string
        :return: int64 array of shape ``(max_len,)``
        """
        ids = self._cache.get(mission)
        if ids is None:
            words = _WORD.findall(mission.lower())
            if len(words) > self.max_len:
                raise ValueError(f"mission {mission!r} has {len(words)} words, more than max_len={self.max_len}")
            ids = np.zeros(self.max_len, dtype=np.int64)
            for i, word in enumerate(words):
                if word not in self.word_to_id:
                    raise ValueError(f"unknown word {word!r} in mission {mission!r}: not in the shared vocabulary")
                ids[i] = self.word_to_id[word]
            self._cache[mission] = ids
        return ids.copy()

    def decode(self, ids: np.ndarray) -> str:
        """
        Inverse of :meth:`encode` (padding dropped).

        :param ids: word ids
        :return: the words joined by spaces
        """
        return " ".join(self.vocabulary[int(i)] for i in np.asarray(ids).ravel() if int(i) != 0)

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        return {**observation, "mission": self.encode(observation["mission"])}


class ChannelsFirstImageWrapper(gym.ObservationWrapper):
    """
    Turn minigrid's ``(V, V, 3)`` uint8 symbolic image into a ``(3, V, V)`` float32 ``Box`` (raw codes).

    A float Box is not an image for SB3 (``is_image_space``), so SB3 neither transposes it nor divides it by 255.
    Bounds per channel: object index, colour index, state (door state, or direction for the agent cell).

    :param env: a minigrid env whose observation is a Dict with an ``"image"`` entry
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        if not isinstance(env.observation_space, spaces.Dict) or "image" not in env.observation_space.spaces:
            raise TypeError(f"env must have a Dict observation space with an 'image' key, got {env.observation_space}")
        image_shape = env.observation_space["image"].shape
        assert image_shape is not None
        h, w, c = image_shape
        if c != 3:
            raise ValueError(f"expected a (V, V, 3) minigrid image, got shape {(h, w, c)}")
        high = np.array([max(OBJECT_TO_IDX.values()), max(COLOR_TO_IDX.values()), 3], dtype=np.float32)
        high = np.broadcast_to(high[:, None, None], (3, h, w)).copy()
        self.observation_space = spaces.Dict(
            {
                **env.observation_space.spaces,
                "image": spaces.Box(np.zeros_like(high), high, dtype=np.float32),
            }
        )

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        return {**observation, "image": np.ascontiguousarray(observation["image"].transpose(2, 0, 1), dtype=np.float32)}


_TASK_CLASSES: dict[str, type] = {"pickup": PickupEnv, "unlock": UnlockEnv, "unlockpickup": UnlockPickupEnv}


def make_minigrid_env(task: str, max_mission_len: int = 10, **kwargs: Any) -> gym.Env:
    """
    Build a paper MiniGrid task with tokenised mission and channels-first float image (appendix C).

    This is the entry point of ``Primitives-Pickup-v0``, ``Primitives-Unlock-v0`` and ``Primitives-UnlockPickup-v0``.

    :param task: "pickup" (A), "unlock" (B) or "unlockpickup" (C); case-insensitive, "-"/"_" ignored
    :param max_mission_len: ids per mission (:class:`MissionTokenWrapper` ``max_len``)
    :param kwargs: passed to the task class (``max_steps``, ``view_size``, ``decay_reward``, ``render_mode``, ...)
    :return: the wrapped env
    """
    key = task.lower().replace("-", "").replace("_", "") if isinstance(task, str) else None
    if key not in _TASK_CLASSES:  # case and "-" / "_" ignored
        raise OptionError(f"task must be one of {TASKS}, got {task!r}")
    env = _TASK_CLASSES[key](**kwargs)
    return ChannelsFirstImageWrapper(MissionTokenWrapper(env, max_len=max_mission_len))
