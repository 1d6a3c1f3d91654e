"""
The envs of the commands: env ids (``--gym-packages``), SB3's ``make_vec_env`` with a run's settings (its
``env_kwargs``, ``env_wrapper`` and ``frame_stack``, read from rl-zoo3's ``config.yml`` beside a model) and its
``VecNormalize`` statistics.
"""

from __future__ import annotations

import difflib
import importlib
import os
import pickle
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from sb3_primitives.cli.errors import CLIError, checked, short
from sb3_primitives.cli.hyperparams import env_wrapper_class
from sb3_primitives.cli.models import ZooYamlLoader, zoo_file
from sb3_primitives.common.checks import check_int

#: the normalization statistics of a ``VecNormalize`` (rl-zoo3 saves them beside the model, or in ``<env id>/``)
VECNORMALIZE_FILE = "vecnormalize.pkl"


def import_gym_packages(modules: Sequence[str]) -> None:
    """Import the modules of ``--gym-packages`` (they register more env ids)."""
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError as error:
            raise CLIError(f"cannot import --gym-packages {module!r}: {short(error)}") from None


def check_env_id(env_id: str) -> None:
    """Raise a :class:`CLIError` naming the closest registered id if ``env_id`` is not registered."""
    import gymnasium as gym

    importlib.import_module("sb3_primitives")  # registers the paper's ids
    if env_id not in gym.registry:
        close = difflib.get_close_matches(env_id, list(gym.registry), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise CLIError(f"unknown env id {env_id!r}{hint} (ids from other packages: --gym-packages MODULE)")


def make_env(env_id: str, n_envs: int, seed: int | None, settings: dict[str, Any]):
    """:return: a ``DummyVecEnv`` of ``n_envs`` Monitor-wrapped envs (SB3's ``make_vec_env``)."""
    import gymnasium as gym
    from stable_baselines3.common.env_util import make_vec_env

    try:
        return make_vec_env(
            env_id, n_envs=n_envs, seed=seed, env_kwargs=settings["env_kwargs"], wrapper_class=settings["wrapper_class"]
        )
    except ImportError as error:
        raise CLIError(f"env {env_id!r} needs a missing package: {short(error)}") from None
    except TypeError as error:  # an unknown env argument, or one of the wrong type
        raise CLIError(f"bad env_kwargs for {env_id!r}: {short(error)}") from None
    except (ValueError, AssertionError, gym.error.Error) as error:  # an env argument or a wrapper refused
        raise CLIError(f"cannot make {env_id!r} with these env_kwargs / env_wrapper: {short(error)}") from None


def vecnormalize_beside(model_path: str | os.PathLike, env_id: str) -> Path | None:
    """:return: the ``vecnormalize.pkl`` beside a model or in ``<env_id>/`` beside it (rl-zoo3's layout), or None."""
    folder = Path(model_path).resolve().parent
    for candidate in (folder / VECNORMALIZE_FILE, folder / env_id / VECNORMALIZE_FILE):
        if candidate.is_file():
            return candidate
    return None


def load_vecnormalize(path: str | os.PathLike, venv: Any) -> Any:
    """
    :param path: A ``vecnormalize.pkl`` (SB3's ``VecNormalize.save``)
    :param venv: The env to normalize
    :return: ``VecNormalize`` around ``venv`` for evaluation (statistics frozen, rewards not normalized)
    """
    from stable_baselines3.common.vec_env import VecNormalize

    name = repr(str(path))
    if not Path(path).is_file():
        raise CLIError(f"vecnormalize file {name} not found")
    # VecNormalize.load, in two steps to tell what went wrong
    try:
        with open(path, "rb") as file:
            env = pickle.load(file)
    except Exception as error:  # unpickling damaged bytes can raise nearly anything
        raise CLIError(f"cannot load the vecnormalize file {name}: {type(error).__name__}: {short(error)}") from None
    if not isinstance(env, VecNormalize):
        raise CLIError(f"the vecnormalize file {name} holds a {type(env).__name__}, not a VecNormalize")
    try:
        env.set_venv(venv)
    except (ValueError, AssertionError, AttributeError, KeyError) as error:  # statistics of other spaces
        raise CLIError(f"the vecnormalize file {name} does not fit the env: {type(error).__name__}: {short(error)}") from None
    env.training = False
    env.norm_reward = False
    return env


def env_settings_beside(model_path: str | os.PathLike, env_id: str) -> dict[str, Any]:
    """
    :return: the env settings (``env_kwargs``, ``wrapper_class``, ``frame_stack``) of the run that saved a model:
        rl-zoo3's ``<run>/<env id>/config.yml`` (also for a checkpoint or ``best_model.zip`` in ``<run>/``), or a
        ``config.yml`` in the model's folder or the one above it (an entry per env id)
    """
    folder = Path(model_path).resolve().parent
    entry: Any = zoo_file(model_path, env_id, "config.yml")
    where = f"in the config.yml of {str(model_path)!r}: "
    if entry is None:
        for candidate in (folder / "config.yml", folder.parent / "config.yml"):
            if candidate.is_file():
                try:
                    with open(candidate) as file:
                        saved = yaml.load(file, Loader=ZooYamlLoader)
                except (yaml.YAMLError, OSError, UnicodeDecodeError, TypeError, ValueError):
                    continue
                entry = saved.get(env_id) if isinstance(saved, dict) else None
                if isinstance(entry, dict):
                    where = f"in {str(candidate)!r}, entry {env_id!r}: "
                    break
    settings: dict[str, Any] = {"env_kwargs": {}, "wrapper_class": None, "frame_stack": None}
    if isinstance(entry, dict):
        env_kwargs = entry.get("env_kwargs") or {}
        if not isinstance(env_kwargs, dict):
            raise CLIError(f"{where}bad env_kwargs {env_kwargs!r}: must be a mapping")
        settings["env_kwargs"] = env_kwargs
        if entry.get("env_wrapper") is not None:
            settings["wrapper_class"] = env_wrapper_class(entry["env_wrapper"], where)
        if entry.get("frame_stack"):
            settings["frame_stack"] = checked(check_int, "frame_stack", entry["frame_stack"], minimum=1, where=where)
    return settings


__all__ = [
    "VECNORMALIZE_FILE",
    "check_env_id",
    "env_settings_beside",
    "import_gym_packages",
    "load_vecnormalize",
    "make_env",
    "vecnormalize_beside",
]
