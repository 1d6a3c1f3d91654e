"""Phase-1 AntMaze pretraining: the ant in an open arena with a "move in any direction" reward (paper appendix F).

gymnasium's ``Ant-v5`` (same ``ant.xml`` robot as gymnasium-robotics' AntMaze, no walls: a 40 m plane) with its
forward reward replaced by the torso's planar speed (Haarnoja et al. 2018 pretrain with a motion reward, direction
free)::

    reward = motion_reward_weight * ||(v_x, v_y)|| + healthy_reward - ctrl_cost - contact_cost

``healthy_reward`` (1), ``ctrl_cost_weight`` (0.5), ``contact_cost_weight`` (5e-4) and the healthy z range
(0.2, 1.0; the episode ends when the ant flips or jumps out of it) are Ant-v5's defaults.

The observation is ``qpos[2:]`` followed by ``qvel`` (27 numbers, the torso xy excluded, contact forces excluded by
default), exactly the layout of :class:`~sb3_primitives.envs.antmaze.AntCrossMazeEnv`'s robot part, so a policy
pretrained here transfers to the maze (whose observation appends 2 goal numbers).
There is no goal, so no ``info["is_success"]`` (the only id of the package without it, see
``sb3_primitives.envs.REPORTS_SUCCESS``): measure the return. Needs only ``mujoco`` (not gymnasium-robotics).
Rendering is opt-in (``render_mode``); headless, use ``MUJOCO_GL=egl`` (``osmesa`` needs libOSMesa, not installed here).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.envs.mujoco.ant_v5 import AntEnv

from sb3_primitives.common.checks import OptionError, check_bool, check_float


class AntArenaEnv(AntEnv):
    """
    Ant in an open arena rewarded for planar speed in any direction (AntMaze phase 1, paper appendix F).

    :param motion_reward_weight: weight of the torso's xy speed in the reward
    :param include_cfrc_ext_in_observation: append the 78 contact forces (must match the maze's setting to transfer)
    :param kwargs: passed to gymnasium's ``AntEnv`` (v5), e.g. ``ctrl_cost_weight``, ``reset_noise_scale``,
        ``terminate_when_unhealthy``, ``render_mode``; ``exclude_current_positions_from_observation`` is fixed to True
    """

    def __init__(
        self, motion_reward_weight: float = 1.0, include_cfrc_ext_in_observation: bool = False, **kwargs: Any
    ) -> None:
        self._motion_reward_weight = check_float("motion_reward_weight", motion_reward_weight)
        include_cfrc_ext_in_observation = check_bool("include_cfrc_ext_in_observation", include_cfrc_ext_in_observation)
        if "exclude_current_positions_from_observation" in kwargs:
            raise OptionError("exclude_current_positions_from_observation is fixed to True (the maze's robot layout)")
        super().__init__(
            include_cfrc_ext_in_observation=include_cfrc_ext_in_observation,
            exclude_current_positions_from_observation=True,
            **kwargs,
        )

    # override: MujocoEnv.step annotates np.float64 for the reward and every info value; this one returns Python
    # floats (what gym.Env.step's SupportsFloat allows), as before
    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:  # type: ignore[override]
        obs, _, terminated, truncated, info = super().step(action)
        motion = self._motion_reward_weight * float(np.hypot(info["x_velocity"], info["y_velocity"]))
        info["reward_motion"] = motion
        del info["reward_forward"]
        reward = motion + info["reward_survive"] + info["reward_ctrl"] + info["reward_contact"]
        return obs, float(reward), terminated, truncated, info
