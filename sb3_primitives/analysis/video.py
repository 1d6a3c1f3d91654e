"""Rollout recorder: a GIF / MP4 of episodes with the acting primitive and the selection weights alpha on every frame.

Each frame is the env's ``rgb_array`` render of the state in which the action was chosen (one frame per step),
scaled up (nearest neighbour) to at least ``min_height`` pixels, with a panel underneath: MiniGrid's mission (when the
env has one), the step, the acting primitive in its colour (the colours of
:func:`sb3_primitives.analysis.plots.primitive_colors`) and one bar per primitive for ``alpha_k``, the acting one
outlined. Drawn with PIL, written with imageio (GIF with Pillow, MP4 with imageio-ffmpeg).

MiniGrid: ``gym.make("Primitives-Pickup-v0", render_mode="rgb_array")``. MuJoCo (AntMaze) on a machine without a
display: set ``MUJOCO_GL=egl`` (or ``osmesa``) before MuJoCo is imported.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any, cast

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
from gymnasium import spaces
from PIL import Image, ImageDraw, ImageFont
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.analysis.plots import primitive_colors
from sb3_primitives.common.checks import OptionError, check_bool, check_int, check_optional

VIDEO_FORMATS = (".gif", ".mp4")
_PANEL_HEIGHT = 64


@dataclasses.dataclass
class RolloutRecording:
    """
    What :func:`record_rollout` recorded (N steps, K primitives).

    :param path: The file written
    :param chosen: Acting primitive per step ``(N,)`` (one frame each)
    :param alphas: Selection weights per step ``(N, K)``
    :param rewards: Reward per step ``(N,)``
    :param episode: Episode index per step ``(N,)``
    """

    path: str
    chosen: np.ndarray
    alphas: np.ndarray
    rewards: np.ndarray
    episode: np.ndarray

    @property
    def n_steps(self) -> int:
        return len(self.chosen)


def annotate_frame(
    frame: np.ndarray,
    alpha: np.ndarray,
    chosen: int,
    step: int | None = None,
    min_height: int = 256,
    max_height: int | None = None,
    caption: str | None = None,
) -> np.ndarray:
    """
    Scale a frame up and draw the acting primitive and alpha under it.

    :param frame: RGB frame ``(H, W, 3)`` uint8
    :param alpha: Selection weights ``(K,)``
    :param chosen: The acting primitive
    :param step: Step number to print (also keeps consecutive GIF frames distinct), or None
    :param min_height: Scale the frame up by an integer factor to at least this height
    :param max_height: Scale a taller frame down to this height (area averaging), or None; caps ``min_height``
    :param caption: A line of text under the frame (e.g. MiniGrid's mission), or None
    :return: The annotated frame, ``(H', W', 3)`` uint8 with both sides multiples of 16 (what video codecs want)
    """
    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[2] != 3:
        raise OptionError(f"frame must be an (H, W, 3) RGB array, got shape {frame.shape}")
    alpha = np.asarray(alpha, dtype=np.float64).reshape(-1)
    k = len(alpha)
    chosen = check_int("chosen", chosen, minimum=0, maximum=k - 1)  # a primitive index
    step = check_optional(check_int, "step", step, minimum=0)
    min_height = check_int("min_height", min_height, minimum=1)
    max_height = check_optional(check_int, "max_height", max_height, minimum=1)
    if frame.dtype != np.uint8:
        frame = np.clip(frame, 0, 255).astype(np.uint8)
    image = Image.fromarray(frame)
    if max_height is not None and frame.shape[0] > max_height:
        width = max(1, round(frame.shape[1] * max_height / frame.shape[0]))
        image = image.resize((width, max_height), Image.Resampling.BOX)
    else:
        scale = max(1, int(np.ceil(min_height / frame.shape[0])))
        if max_height is not None:
            scale = max(1, min(scale, max_height // frame.shape[0]))
        image = image.resize((frame.shape[1] * scale, frame.shape[0] * scale), Image.Resampling.NEAREST)
    width = max(image.width, 40 * k + 16)
    panel = _PANEL_HEIGHT + (14 if caption else 0)
    width, height = 16 * int(np.ceil(width / 16)), 16 * int(np.ceil((image.height + panel) / 16))
    canvas = Image.new("RGB", (width, height), (255, 255, 255))
    canvas.paste(image, ((width - image.width) // 2, 0))
    draw = ImageDraw.Draw(canvas)
    colors = [tuple(int(255 * c) for c in rgb) for rgb in primitive_colors(k)]
    font = ImageFont.load_default(size=14)
    top = image.height + 4
    if caption:
        draw.text((8, top), caption, fill=(60, 60, 60), font=ImageFont.load_default(size=11))
        top += 14
    label = f"primitive {chosen} acts" if step is None else f"t={step}  primitive {chosen} acts"
    draw.text((8, top), label, fill=colors[chosen], font=font)
    # alpha bars
    bar_top, bar_bottom = top + 20, height - 14
    slot = (width - 16) / k
    for i in range(k):
        x0 = 8 + i * slot + 0.15 * slot
        x1 = 8 + (i + 1) * slot - 0.15 * slot
        y0 = bar_bottom - alpha[i] * (bar_bottom - bar_top)
        draw.rectangle((x0, bar_top, x1, bar_bottom), outline=(200, 200, 200))
        draw.rectangle((x0, y0, x1, bar_bottom), fill=colors[i])
        if i == chosen:
            draw.rectangle((x0 - 2, bar_top - 2, x1 + 2, bar_bottom + 2), outline=(0, 0, 0), width=2)
        draw.text((x0, bar_bottom + 1), f"a{i} {alpha[i]:.2f}", fill=(0, 0, 0), font=ImageFont.load_default(size=10))
    return np.asarray(canvas)


def record_rollout(
    model: BaseAlgorithm,
    env: gym.Env,
    path: str,
    n_episodes: int = 1,
    max_steps: int = 1000,
    deterministic: bool = True,
    fps: int = 8,
    min_height: int = 256,
    max_height: int | None = None,
    seed: int | None = None,
) -> RolloutRecording:
    """
    Run episodes and write them as a GIF or MP4, one annotated frame per step.

    :param model: A ``sb3_primitives`` model
    :param env: A gymnasium env (not a VecEnv) with ``render_mode="rgb_array"``, whose observations the model takes
    :param path: Output file, ``.gif`` or ``.mp4``
    :param n_episodes: Number of episodes
    :param max_steps: At most this many steps in all (the recording stops there)
    :param deterministic: Noise-free encoder, the most informed primitive acts with its mode (``model.predict``)
    :param fps: Frames per second
    :param min_height: Frames are scaled up to at least this height
    :param max_height: Taller frames are scaled down to this height (e.g. MuJoCo's 480 px), or None
    :param seed: Seed of the first reset
    :return: The recording's per-step data
    """
    policy: Any = getattr(model, "policy", None)
    if not hasattr(policy, "predict_primitive"):
        raise TypeError(f"model must have an InfoBottleneckEnsemblePolicy, got {type(policy).__name__}")
    if isinstance(env, VecEnv) or not isinstance(env, gym.Env):
        raise TypeError(f"env must be a gymnasium.Env with render_mode='rgb_array' (not a VecEnv), got {type(env).__name__}")
    if env.render_mode != "rgb_array":
        raise ValueError(f"env must be made with render_mode='rgb_array', got render_mode={env.render_mode!r}")
    extension = os.path.splitext(os.fspath(path))[1].lower()
    if extension not in VIDEO_FORMATS:
        raise OptionError(f"path must end with one of {VIDEO_FORMATS}, got {path!r}")
    path = os.fspath(path)
    n_episodes = check_int("n_episodes", n_episodes, minimum=1)
    max_steps = check_int("max_steps", max_steps, minimum=1)
    fps = check_int("fps", fps, minimum=1)
    min_height = check_int("min_height", min_height, minimum=1)
    max_height = check_optional(check_int, "max_height", max_height, minimum=1)
    deterministic = check_bool("deterministic", deterministic)
    seed = check_optional(check_int, "seed", seed, minimum=0)

    policy.set_training_mode(False)
    frames: list[np.ndarray] = []
    chosen_list, alphas_list, rewards, episodes = [], [], [], []
    obs, _ = env.reset(seed=seed)
    episode = 0
    state, episode_start = None, True  # a recurrent policy's state, reset at each episode start
    while episode < n_episodes and len(frames) < max_steps:
        frame = cast(np.ndarray, env.render())  # render_mode="rgb_array" (checked above)
        action, chosen_arr, alphas, state = policy.predict_primitive(obs, deterministic, state, np.array([episode_start]))
        episode_start = False
        chosen, alpha = int(chosen_arr[0]), alphas[0]
        caption = getattr(env.unwrapped, "mission", None)  # MiniGrid's mission string
        caption = caption if isinstance(caption, str) else None
        frames.append(annotate_frame(frame, alpha, chosen, len(frames), min_height, max_height, caption))
        chosen_list.append(chosen)
        alphas_list.append(alpha)
        episodes.append(episode)
        action = action.reshape(env.action_space.shape)
        if isinstance(env.action_space, spaces.Discrete):
            action = int(action)
        obs, reward, terminated, truncated, _ = env.step(action)
        rewards.append(float(reward))
        if terminated or truncated:
            episode += 1
            if episode < n_episodes:
                obs, _ = env.reset()
                episode_start = True
    # all frames the same size (the render size may not change within an episode, but be safe)
    height, width = max(f.shape[0] for f in frames), max(f.shape[1] for f in frames)
    stacked = np.full((len(frames), height, width, 3), 255, dtype=np.uint8)
    for i, f in enumerate(frames):
        stacked[i, : f.shape[0], : f.shape[1]] = f
    folder = os.path.dirname(path)
    if folder:
        os.makedirs(folder, exist_ok=True)
    if extension == ".gif":
        iio.imwrite(path, stacked, extension=".gif", duration=1000 / fps, loop=0)
    else:
        iio.imwrite(path, stacked, extension=".mp4", plugin="FFMPEG", fps=fps)
    return RolloutRecording(
        path=path,
        chosen=np.array(chosen_list, dtype=np.int64),
        alphas=np.stack(alphas_list),
        rewards=np.array(rewards),
        episode=np.array(episodes, dtype=np.int64),
    )


__all__ = ["VIDEO_FORMATS", "RolloutRecording", "annotate_frame", "record_rollout"]
