"""Shared helpers of the paper's example scripts (argument parsing, env construction, hyperparameters, reports)."""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import stable_baselines3 as sb3
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv

import sb3_primitives
from sb3_primitives.analysis.evaluation import SuccessResult, evaluate_success
from sb3_primitives.experiments import definitions as experiment_defs


def parser(description: str, timesteps: int, eval_episodes: int, seeds: Sequence[int] = (0,)) -> argparse.ArgumentParser:
    """
    :param description: The script's docstring
    :param timesteps: Default training budget (frames per training phase)
    :param eval_episodes: Default number of evaluation episodes
    :param seeds: Default seeds
    :return: A parser with ``--timesteps``, ``--seeds``, ``--n-envs``, ``--eval-episodes``, ``--smoke``, ``--json``
    """
    p = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--timesteps", type=int, default=timesteps, help=f"frames per training phase (default {timesteps})")
    p.add_argument("--seeds", type=int, nargs="+", default=list(seeds), help="seeds, one run each (default %(default)s)")
    p.add_argument("--n-envs", type=int, default=8, help="parallel training envs (default %(default)s)")
    p.add_argument("--eval-episodes", type=int, default=eval_episodes, help="episodes per evaluation (paper: 500)")
    p.add_argument("--smoke", action="store_true", help="a few hundred steps, a few episodes: checks that it runs")
    p.add_argument("--json", type=str, default=None, help="write the measured numbers to this JSON file")
    p.add_argument("--verbose", type=int, default=0, help="SB3 verbosity")
    return p


def parse(p: argparse.ArgumentParser, smoke_timesteps: int = 128, smoke_episodes: int = 2) -> argparse.Namespace:
    """Parse the arguments; ``--smoke`` overrides the budgets. Also sets one torch thread (2 shared CPU cores)."""
    args = p.parse_args()
    for name in ("timesteps", "n_envs", "eval_episodes"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    if args.smoke:
        global SMOKE_EPISODE_STEPS
        SMOKE_EPISODE_STEPS = 20
        args.timesteps, args.eval_episodes, args.n_envs = smoke_timesteps, smoke_episodes, min(args.n_envs, 2)
    th.set_num_threads(1)
    warnings.filterwarnings("ignore", message=".*reward functions were updated.*")  # gymnasium-robotics' Adroit notice
    return args


#: ``--smoke`` shortens every episode so that evaluations take seconds (set by :func:`parse`)
SMOKE_EPISODE_STEPS: int | None = None


def env_kwargs(env_id: str) -> dict[str, Any]:
    """The env's keyword arguments: none, or a short episode under ``--smoke``."""
    if SMOKE_EPISODE_STEPS is None:
        return {}
    if "Ant" in env_id:
        return dict(max_episode_steps=SMOKE_EPISODE_STEPS)  # gym.make's TimeLimit
    return dict(max_steps=SMOKE_EPISODE_STEPS)  # MiniGrid, Four-rooms and bandits take max_steps


def make_env(env_id: str, n_envs: int, seed: int) -> VecEnv:
    """``make_vec_env`` (with SB3's Monitor) of a registered id (``import sb3_primitives`` registers the paper's)."""
    assert sb3_primitives is not None
    return make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs(env_id))


def evaluate(model: BaseAlgorithm, env_id: str, n_episodes: int, seed: int, deterministic: bool = False) -> SuccessResult:
    """Success rate on ``env_id`` (a fresh, seeded env; :func:`sb3_primitives.analysis.evaluation.evaluate_success`)."""
    env = make_env(env_id, 1, seed + 10_000)
    try:
        return evaluate_success(model, env, n_episodes=n_episodes, deterministic=deterministic)
    finally:
        env.close()


def minigrid_policy_kwargs(n_primitives: int | None, smoke: bool) -> dict[str, Any]:
    """The MiniGrid model (appendix C; ``sb3_primitives.experiments.definitions``), narrower under ``--smoke``."""
    return experiment_defs.minigrid_policy_kwargs(n_primitives, size=16 if smoke else 64)


#: Appendix C (MiniGrid, also Four-rooms), from ``sb3_primitives.experiments.definitions`` (the harness's settings).
A2C_PAPER = experiment_defs.A2C_PAPER


def a2c(env: VecEnv, seed: int, policy_kwargs: dict[str, Any], primitives: bool, verbose: int = 0, **kwargs: Any) -> Any:
    """The paper's A2C: ``sb3_primitives.A2C`` (primitives) or stock ``stable_baselines3.A2C`` (flat baseline)."""
    policy = "MultiInputPolicy" if isinstance(env.observation_space, spaces.Dict) else "MlpPolicy"
    cls = sb3_primitives.A2C if primitives else sb3.A2C
    return cls(policy, env, seed=seed, policy_kwargs=policy_kwargs, verbose=verbose, **dict(A2C_PAPER, **kwargs))


def train_and_track(
    model: BaseAlgorithm,
    env_id: str,
    timesteps: int,
    n_points: int,
    eval_episodes: int,
    seed: int,
    deterministic: bool = False,
) -> list[tuple[int, SuccessResult]]:
    """
    Train ``model`` (already on ``env_id``'s training env) for ``timesteps`` frames in ``n_points`` chunks and evaluate
    after each: the learning curve. :return: ``[(frames so far, result), ...]``
    """
    curve = []
    start = model.num_timesteps
    for i in range(n_points):
        chunk = timesteps * (i + 1) // n_points - timesteps * i // n_points
        model.learn(chunk, reset_num_timesteps=False)
        curve.append((model.num_timesteps - start, evaluate(model, env_id, eval_episodes, seed, deterministic)))
    return curve


def fmt_curve(curve: list[tuple[int, SuccessResult]]) -> str:
    """``5000: 0.10, 10000: 0.25, ...``"""
    return ", ".join(f"{frames}: {result.success_rate:.2f}" for frames, result in curve)


class Timer:
    """Wall-clock timer: ``with Timer() as t: ...; t.seconds``."""

    def __enter__(self) -> Timer:
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.seconds = time.perf_counter() - self.start


def fmt(result: SuccessResult) -> str:
    """``success 0.42 [0.38, 0.46] (n=500), usage 0.51/0.49``"""
    text = f"success {result.success_rate:.3f} [{result.ci_low:.3f}, {result.ci_high:.3f}] (n={result.n_episodes})"
    if result.usage is not None:
        text += ", usage " + "/".join(f"{u:.2f}" for u in result.usage)
    return text


def mean_std(values: Sequence[float], digits: int = 3) -> str:
    """``0.420 ± 0.031 (3 seeds)``"""
    array = np.asarray(values, dtype=float)
    plural = "s" if len(array) != 1 else ""
    return f"{np.nanmean(array):.{digits}f} ± {np.nanstd(array):.{digits}f} ({len(array)} seed{plural})"


def write_json(path: str | os.PathLike | None, payload: dict[str, Any]) -> None:
    """Write ``payload`` (``SuccessResult`` values as dicts) to ``path`` if given."""
    if path is None:
        return

    def default(obj: Any) -> Any:
        if isinstance(obj, SuccessResult):
            return obj.to_dict()
        if isinstance(obj, (np.floating, np.integer)):
            return obj.item()
        if hasattr(obj, "to_dict"):
            return obj.to_dict()
        raise TypeError(f"cannot serialise {type(obj).__name__}")

    with open(path, "w") as file:
        json.dump(payload, file, indent=2, default=default)
    print(f"wrote {path}")
