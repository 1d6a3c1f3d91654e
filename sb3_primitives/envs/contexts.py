"""A two-context control task whose structure is known: one primitive per context solves it (not in the paper).

CartPole whose action meaning depends on an observed context: in context 0 the actions are CartPole's (0 push left,
1 push right), in context 1 they are swapped. The observation is CartPole's 4 numbers followed by the context's
one-hot (2 numbers). The context is drawn uniformly at every reset (a task distribution, as the paper's multi-task
training) and, with ``switch_every``, flips every ``switch_every`` steps within the episode. ``info["context"]`` is
the context the step's action was taken in: the label of the specialisation benchmark
(``benchmarks/specialization.py``). A policy that acts by the context is what one primitive per context gives; a
single network can also solve it, since the context is observed.

Registered as ``Primitives-TwoContext-v0`` (500 steps, CartPole-v1's limit).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from sb3_primitives.common.checks import check_int, check_optional


class TwoContextCartPoleEnv(gym.Env[np.ndarray, np.int64]):
    """
    CartPole with an observed context that swaps the two actions in context 1.

    :param switch_every: None (the context is fixed for the episode) or the number of steps after which it flips
    :param render_mode: ``None`` or CartPole's ``"rgb_array"``
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    n_contexts = 2

    def __init__(self, switch_every: int | None = None, render_mode: str | None = None) -> None:
        self.switch_every = check_optional(check_int, "switch_every", switch_every, minimum=1)
        self.cartpole = CartPoleEnv(render_mode=render_mode)
        self.render_mode = render_mode
        base = self.cartpole.observation_space
        assert isinstance(base, spaces.Box)
        low = np.concatenate([base.low, np.zeros(self.n_contexts, dtype=np.float32)])
        high = np.concatenate([base.high, np.ones(self.n_contexts, dtype=np.float32)])
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(2)
        self.context = 0
        self._t = 0

    def _obs(self, cartpole_obs: np.ndarray) -> np.ndarray:
        one_hot = np.zeros(self.n_contexts, dtype=np.float32)
        one_hot[self.context] = 1.0
        return np.concatenate([np.asarray(cartpole_obs, dtype=np.float32), one_hot])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        obs, info = self.cartpole.reset(seed=seed, options=options)
        self.context = int(self.np_random.integers(self.n_contexts))
        self._t = 0
        return self._obs(obs), dict(info, context=self.context)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = int(action)
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0 or 1, got {action!r}")
        context = self.context
        obs, reward, terminated, truncated, info = self.cartpole.step(1 - action if context == 1 else action)
        self._t += 1
        if self.switch_every is not None and self._t % self.switch_every == 0:
            self.context = 1 - self.context
        return self._obs(obs), float(reward), terminated, truncated, dict(info, context=context)

    def render(self) -> Any:
        return self.cartpole.render()

    def close(self) -> None:
        self.cartpole.close()
