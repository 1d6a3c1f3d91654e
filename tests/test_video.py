"""The rollout recorder writes one annotated frame per step (read back with imageio)."""

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

import sb3_primitives
from sb3_primitives.analysis.plots import primitive_colors
from sb3_primitives.analysis.video import annotate_frame, record_rollout

ENV_ID = "Primitives-Pickup-v0"
K = 3


@pytest.fixture(scope="module")
def model():
    th.set_num_threads(1)
    env = make_vec_env(ENV_ID, n_envs=2, seed=0, env_kwargs=dict(max_steps=20))
    model = sb3_primitives.PPO(
        "MultiInputPolicy",
        env,
        n_steps=32,
        batch_size=64,
        n_epochs=1,
        policy_kwargs=dict(n_primitives=K, latent_dim=4, net_arch=[16]),
        seed=0,
    )
    return model.learn(64)


def test_gif_has_one_frame_per_step(model, tmp_path):
    env = gym.make(ENV_ID, render_mode="rgb_array", max_steps=6)
    recording = record_rollout(model, env, str(tmp_path / "run.gif"), n_episodes=2, max_steps=100, seed=0)
    frames = iio.imread(tmp_path / "run.gif", index=None)
    # two episodes of at most 6 steps (wrong pickups end an episode early): one frame per step
    assert recording.n_steps == frames.shape[0] == len(recording.rewards) and 2 <= recording.n_steps <= 12
    assert set(recording.episode.tolist()) == {0, 1}
    # deterministic: the most informed primitive acts
    np.testing.assert_array_equal(recording.chosen, recording.alphas.argmax(1))
    # scaled up from minigrid's 8 x 32 px render, with the panel underneath, sides multiples of 16
    assert frames.shape[1] >= 256 + 48 and frames.shape[1] % 16 == 0 and frames.shape[2] % 16 == 0


def test_max_steps_and_mp4(model, tmp_path):
    env = gym.make(ENV_ID, render_mode="rgb_array", max_steps=50)
    recording = record_rollout(model, env, str(tmp_path / "run.mp4"), max_steps=5, fps=5, deterministic=False, seed=1)
    assert recording.n_steps == 5
    frames = iio.imread(tmp_path / "run.mp4", plugin="FFMPEG", index=None)
    assert frames.shape[0] == 5


def test_annotate_frame_draws_the_acting_primitive():
    frame = np.zeros((10, 12, 3), dtype=np.uint8)
    out = annotate_frame(frame, np.array([0.1, 0.7, 0.2]), chosen=1, step=3, min_height=40)
    assert out.shape[0] % 16 == 0 and out.shape[1] % 16 == 0 and out.dtype == np.uint8
    assert (out[:40, : out.shape[1]] == 0).any()  # the (black) frame, scaled x4, is pasted on top
    panel = out[40:].reshape(-1, 3)
    color = np.array(primitive_colors(3)[1]) * 255
    assert (np.abs(panel - color).max(1) < 2).any()  # the acting primitive's colour is in the panel
    small = annotate_frame(np.zeros((480, 480, 3), dtype=np.uint8), np.ones(3) / 3, 0, max_height=120)
    assert small.shape[0] < 240
    with pytest.raises(ValueError, match=r"chosen must be an integer >= 0 and <= 2, got 3"):
        annotate_frame(frame, np.ones(3) / 3, chosen=3)
    with pytest.raises(ValueError, match="frame must be"):
        annotate_frame(np.zeros((4, 4)), np.ones(3) / 3, chosen=0)


def test_bad_input(model, tmp_path):
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        record_rollout(model, gym.make(ENV_ID), str(tmp_path / "x.gif"))
    with pytest.raises(ValueError, match="path must end with"):
        record_rollout(model, gym.make(ENV_ID, render_mode="rgb_array"), str(tmp_path / "x.avi"))
    with pytest.raises(TypeError, match="not a VecEnv"):
        record_rollout(model, make_vec_env(ENV_ID, n_envs=1), str(tmp_path / "x.gif"))
