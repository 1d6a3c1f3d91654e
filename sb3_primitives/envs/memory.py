"""A small task that needs memory: recall a cue after a delay (a T-maze without the maze).

Step 0 shows one of ``n_cues`` cues; the next ``delay`` steps show a blank; on the last step the agent must answer
with the cue's index (``Discrete(n_cues)``; answers on other steps are ignored). Reward 1 for the right answer, else 0;
``info["is_success"]`` on the last step. A memoryless policy sees the same blank observation on the answer step
whatever the cue, so it cannot do better than ``1 / n_cues``; a recurrent one can reach 1.

Observation ``Box(0, 1, (n_cues + 2,))``: the one-hot cue (zeros when blank), a "blank" flag and a "answer now" flag.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_primitives.common.checks import check_int


class CueMemoryEnv(gym.Env):
    """
    :param delay: Blank steps between the cue and the answer (>= 1; episode length ``delay + 1``)
    :param n_cues: Number of cues (and answers)
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, delay: int = 4, n_cues: int = 2) -> None:
        self.delay = check_int("delay", delay, minimum=1)
        self.n_cues = check_int("n_cues", n_cues, minimum=2)
        self.observation_space = spaces.Box(0.0, 1.0, (self.n_cues + 2,), dtype=np.float32)
        self.action_space = spaces.Discrete(self.n_cues)
        self._cue = 0
        self._t = 0

    def _obs(self) -> np.ndarray:
        obs = np.zeros(self.n_cues + 2, dtype=np.float32)
        if self._t == 0:
            obs[self._cue] = 1.0
        else:
            obs[self.n_cues] = 1.0
        if self._t == self.delay:
            obs[self.n_cues + 1] = 1.0
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._cue = int(self.np_random.integers(self.n_cues))
        self._t = 0
        return self._obs(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._t == self.delay:
            success = int(action) == self._cue
            return self._obs(), float(success), True, False, {"is_success": success}
        self._t += 1
        return self._obs(), 0.0, False, False, {}
