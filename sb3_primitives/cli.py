"""
The ``sb3-primitives`` command: ``train`` (``--resume`` to continue a saved model), ``eval`` (and ``plot``, from
:mod:`sb3_primitives.plots`).

Hyperparameters come from rl-zoo3-style yaml files (``sb3_primitives/hyperparams/<algo>.yml``, one entry per env id;
see ``hyperparams/README.md``), with ``key=value`` overrides on the command line::

    sb3-primitives train --algo primitives_ppo --env Primitives-FourRooms-v0 --log-dir logs/fr0 n_epochs=10
    sb3-primitives eval --env Primitives-FourRooms-v0 --model logs/fr0/model.zip --episodes 500 --json

Errors a user can fix are one line on stderr and exit code 2: a bad command line, an unknown env id, a missing or
malformed yaml file, a missing yaml entry, an unknown hyperparameter or one of the wrong type, a bad ``key=value``
override, a missing model file, a model zip that is not a zip or whose ``data`` / ``policy.pth`` is missing or
corrupted, a model saved by another algorithm or for other spaces, a ``vecnormalize.pkl`` that cannot be loaded.
An error raised while training (inside ``learn()``) is not one of them: it keeps its traceback.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import functools
import importlib
import importlib.util
import inspect
import json
import math
import os
import pickle
import re
import sys
import types
import typing
import warnings
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TypeVar

import yaml

from sb3_primitives.callbacks import PrimitiveUsageCallback
from sb3_primitives.checks import OptionError, check_bool, check_float, check_int, check_optional
from sb3_primitives.evaluation import evaluate_success
from sb3_primitives.plots import register_cli as register_plot_cli

if TYPE_CHECKING:
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

#: algorithm name (``--algo``) -> ``module:class``
ALGOS: dict[str, str] = {
    "primitives_ppo": "sb3_primitives.ppo:PrimitivesPPO",
    "primitives_a2c": "sb3_primitives.a2c:PrimitivesA2C",
    "ppo": "stable_baselines3:PPO",
    "a2c": "stable_baselines3:A2C",
}
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: rl-zoo3 keys that are not arguments of the algorithm
ZOO_KEYS = ("n_envs", "n_timesteps", "policy_kwargs", "env_wrapper", "env_kwargs")
#: rl-zoo3 keys only the rl-zoo3 launcher (``python -m sb3_primitives.zoo``) handles
ZOO_ONLY_KEYS = ("normalize", "frame_stack", "callback", "vec_env_wrapper", "monitor_kwargs", "replay_buffer_kwargs")
#: keys whose value may be a string to evaluate or parse (like rl-zoo3 does)
STRING_KEYS = ("policy", "policy_kwargs", "env_wrapper", "learning_rate", "clip_range", "clip_range_vf")
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
#: the normalization statistics of a ``VecNormalize`` (rl-zoo3 saves them beside the model, or in ``<env id>/``)
VECNORMALIZE_FILE = "vecnormalize.pkl"

T = TypeVar("T")


class CLIError(Exception):
    """An error the user can fix: printed as one line on stderr, exit code 2."""


class _ArgumentParser(argparse.ArgumentParser):
    """argparse's parser, its usage errors on one line (``prog: error: message``) with exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _short(error: BaseException, limit: int = 160) -> str:
    """:return: the first line of an exception's message, at most ``limit`` characters."""
    lines = str(error).strip().splitlines()
    text = lines[0] if lines else type(error).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _yaml_hint(value: Any) -> str:
    """:return: a hint when ``value`` is a number that yaml reads as a string (``1e-5``: yaml 1.1 wants ``1.0e-5``)."""
    if not isinstance(value, str):
        return ""
    try:
        float(value)
        as_yaml = yaml.safe_load(value)
    except (ValueError, yaml.YAMLError):
        return ""
    if not isinstance(as_yaml, str):  # e.g. a quoted '0.1': yaml reads it as a number when unquoted
        return ""
    return f" (yaml reads {value} as a string: write !!float {value}, or a dot and a signed exponent, e.g. 1.0e-5)"


def _checked(check: Callable[..., T], name: str, value: Any, *args: Any, where: str = "", **kwargs: Any) -> T:
    """
    Run one of the :mod:`sb3_primitives.checks` functions; a refused value becomes a :class:`CLIError`.

    :param check: ``check_int``, ``check_float``, ...
    :param name: The option's name
    :param value: Its value
    :param args: More arguments of ``check``
    :param where: Where the value comes from, put before the message (e.g. ``"in 'my.yml', entry 'CartPole-v1': "``)
    :param kwargs: Keyword arguments of ``check``
    :return: What ``check`` returns
    """
    try:
        return check(name, value, *args, **kwargs)
    except OptionError as error:
        raise CLIError(f"{where}{error}{_yaml_hint(value)}") from None


def _at_least(minimum: int) -> Callable[[str], int]:
    """:return: an argparse ``type``: an integer >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            return check_int("the value", int(text), minimum=minimum)
        except (ValueError, OptionError):
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}") from None

    return parse


# --- algorithms, configs, overrides ---------------------------------------------------------------------------------
def get_algo_class(algo: str) -> type[OnPolicyAlgorithm]:
    """
    :param algo: One of :data:`ALGOS`
    :return: The algorithm class
    """
    if algo not in ALGOS:
        raise CLIError(f"unknown --algo {algo!r}; choose from {', '.join(ALGOS)}")
    module, name = ALGOS[algo].split(":")
    return getattr(importlib.import_module(module), name)


def default_config(algo: str) -> Path:
    """:return: the packaged yaml of ``algo`` (``sb3_primitives/hyperparams/<algo>.yml``)."""
    return HYPERPARAMS_DIR / f"{algo}.yml"


def _read_yaml(path: Path, what: str) -> Any:
    """:return: the yaml document in ``path``; a missing, unreadable or malformed file is a :class:`CLIError`."""
    if not path.is_file():
        raise CLIError(f"{what} {str(path)!r} not found")
    try:
        with open(path) as file:
            return yaml.safe_load(file)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        problem = getattr(error, "problem", None) or _short(error)
        raise CLIError(f"{what} {str(path)!r} is not valid yaml{at}: {problem}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise CLIError(f"cannot read {what} {str(path)!r}: {_short(error)}") from None


def load_hyperparams(algo: str, env_id: str, config: str | os.PathLike | None = None) -> dict[str, Any]:
    """
    Read the yaml entry of ``env_id`` (rl-zoo3 format: top-level keys are env ids).

    :param algo: Algorithm name (picks the packaged yaml when ``config`` is None)
    :param env_id: Gymnasium id
    :param config: A yaml file, or None for the packaged one
    :return: A copy of the entry
    """
    path = Path(config) if config is not None else default_config(algo)
    entries = _read_yaml(path, "config file")
    if not isinstance(entries, dict):
        raise CLIError(f"config file {str(path)!r} must map env ids to hyperparameters")
    if env_id not in entries:
        raise CLIError(
            f"no entry for env {env_id!r} (algo {algo}) in {str(path)!r}; it has: {', '.join(map(str, entries)) or 'none'}"
        )
    entry = entries[env_id]
    if not isinstance(entry, dict):
        raise CLIError(f"the entry for {env_id!r} in {str(path)!r} must be a mapping, got {type(entry).__name__}")
    return dict(entry)


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """
    Parse ``key=value`` overrides; values are Python literals (``0.1``, ``[64, 64]``, ``{'a': 1}``, ``True``).
    ``policy_kwargs``, ``policy``, ``env_wrapper`` and schedules may also be strings, evaluated like rl-zoo3 does
    (``policy_kwargs=dict(n_primitives=2)``, ``learning_rate=lin_3e-4``).

    :param items: The ``key=value`` strings
    :return: The overrides
    """
    overrides: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise CLIError(f"bad override {item!r}: expected key=value, e.g. learning_rate=3e-4")
        try:
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            if key not in STRING_KEYS:
                raise CLIError(
                    f"bad override {item!r}: the value must be a Python literal (a number, 'text', [..], {{..}}, True)"
                ) from None
            value = text
        overrides[key] = value
    return overrides


def _eval_string(key: str, text: str, where: str = "") -> Any:
    """Evaluate a policy_kwargs string like rl-zoo3 (in a namespace with ``nn`` and ``th``; builtins available)."""
    import torch as th
    from torch import nn

    namespace: dict[str, Any] = {"nn": nn, "th": th, "sb3_primitives": importlib.import_module("sb3_primitives")}
    try:
        return eval(text, namespace)
    except Exception as error:
        raise CLIError(f"{where}cannot evaluate {key}={text!r}: {type(error).__name__}: {_short(error)}") from None


def _schedule(key: str, value: Any, where: str = "") -> Any:
    """rl-zoo3 schedules: ``lin_<x>`` decays linearly from x to 0 over training; a number is a constant."""
    from stable_baselines3.common.utils import LinearSchedule

    bad = f"{where}bad {key} {value!r}: use a finite number or a linear schedule 'lin_<initial value>'{_yaml_hint(value)}"
    if isinstance(value, str):
        match = re.fullmatch(r"lin_([0-9.eE+-]+)", value.strip())
        try:
            initial = float(match.group(1)) if match is not None else math.nan
        except ValueError:
            initial = math.nan
        if not math.isfinite(initial):
            raise CLIError(bad)
        return LinearSchedule(initial, 0.0, 1.0)
    try:
        return check_float(key, value)
    except OptionError:
        raise CLIError(bad) from None


def _check_str(name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise OptionError(f"{name} must be a string, got {value!r}")
    return value


def _check_mapping(name: str, value: Any) -> dict:
    if not isinstance(value, dict):
        raise OptionError(f"{name} must be a mapping, got {value!r}")
    return value


#: the argument types the yaml values are checked against (from the algorithm's annotations)
_TYPE_CHECKS: dict[type, Callable[[str, Any], Any]] = {
    bool: check_bool,
    int: check_int,
    float: check_float,
    str: _check_str,
    dict: _check_mapping,
}


def _type_check(annotation: Any) -> tuple[Callable[[str, Any], Any], bool] | None:
    """
    :param annotation: An ``__init__`` parameter's annotation
    :return: ``(check, allows None)`` for ``X`` or ``X | None`` with X in :data:`_TYPE_CHECKS`, else None (not checked)
    """
    union = typing.get_origin(annotation) in (typing.Union, types.UnionType)
    members = typing.get_args(annotation) if union else (annotation,)
    kinds = [typing.get_origin(member) or member for member in members if member is not type(None)]
    if len(kinds) != 1 or kinds[0] not in _TYPE_CHECKS:
        return None
    return _TYPE_CHECKS[kinds[0]], len(kinds) < len(members)


def _wrapper_class(spec: Any, where: str) -> Any:
    """:return: rl-zoo3's ``get_wrapper_class`` of an ``env_wrapper`` entry (``where``: its source, for the message)."""
    if importlib.util.find_spec("rl_zoo3") is None:
        raise CLIError(f"{where}env_wrapper needs rl-zoo3 (pip install 'sb3-primitives[zoo]')")
    from rl_zoo3.utils import get_wrapper_class

    try:
        return get_wrapper_class({"env_wrapper": spec})
    except Exception as error:  # a module or class that does not exist, a malformed entry
        raise CLIError(f"{where}bad env_wrapper {spec!r}: {type(error).__name__}: {_short(error)}") from None


def prepare_hyperparams(
    algo: str, hyperparams: dict[str, Any], sources: dict[str, str] | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """
    Turn a yaml entry into the algorithm's keyword arguments and the env settings (as rl-zoo3's ExperimentManager).
    Values whose argument is annotated ``bool``, ``int``, ``float``, ``str`` or ``dict`` (or one of them ``| None``)
    are checked against it (with :mod:`sb3_primitives.checks`).

    :param algo: Algorithm name
    :param hyperparams: The entry (with overrides applied)
    :param sources: Where each key comes from, for the messages (e.g. ``{"n_steps": "in 'my.yml', entry 'X'"}``)
    :return: ``(algo_kwargs, env_settings)``; ``env_settings`` has ``n_envs``, ``n_timesteps``, ``env_kwargs``,
        ``wrapper_class``
    """
    cls = get_algo_class(algo)
    params = dict(hyperparams)
    sources = sources or {}

    def where(key: str) -> str:
        return f"{sources[key]}: " if key in sources else ""

    for key in ZOO_ONLY_KEYS:
        if key in params:
            raise CLIError(
                f"{where(key)}hyperparameter {key!r} is handled by the rl-zoo3 launcher only (python -m sb3_primitives.zoo)"
            )
    command_line = {"seed": "--seed", "device": "--device", "verbose": "--verbose", "tensorboard_log": "--log-dir"}
    for key, option in command_line.items():
        if key in params:
            raise CLIError(f"{where(key)}{key!r} is set on the command line: use {option}")
    parameters = inspect.signature(cls.__init__).parameters
    accepted = set(parameters) - {"self", "env"}
    unknown = sorted(set(params) - accepted - set(ZOO_KEYS), key=str)
    if unknown:
        close = difflib.get_close_matches(str(unknown[0]), sorted(accepted | set(ZOO_KEYS)), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise CLIError(f"{where(unknown[0])}unknown hyperparameter {unknown[0]!r} for {algo}{hint}")
    settings: dict[str, Any] = {
        "n_envs": _checked(check_int, "n_envs", params.pop("n_envs", 1), minimum=1, where=where("n_envs")),
        "n_timesteps": params.pop("n_timesteps", None),
        "env_kwargs": params.pop("env_kwargs", None) or {},
        "wrapper_class": None,
    }
    n_timesteps = settings["n_timesteps"]
    if isinstance(n_timesteps, float) and n_timesteps.is_integer():  # rl-zoo3's `n_timesteps: !!float 1e6`
        n_timesteps = int(n_timesteps)
    if n_timesteps is not None:
        settings["n_timesteps"] = _checked(check_int, "n_timesteps", n_timesteps, minimum=1, where=where("n_timesteps"))
    if not isinstance(settings["env_kwargs"], dict):
        raise CLIError(f"{where('env_kwargs')}bad env_kwargs {settings['env_kwargs']!r}: must be a mapping")
    if "env_wrapper" in params:
        settings["wrapper_class"] = _wrapper_class(params.pop("env_wrapper"), where("env_wrapper"))
    if "policy" in params and not isinstance(params["policy"], str):
        raise CLIError(f"{where('policy')}bad policy {params['policy']!r}: must be a policy name, e.g. MlpPolicy")
    if isinstance(params.get("policy_kwargs"), str):
        params["policy_kwargs"] = _eval_string("policy_kwargs", params["policy_kwargs"], where("policy_kwargs"))
    if "policy_kwargs" in params and not isinstance(params["policy_kwargs"], dict):
        raise CLIError(f"{where('policy_kwargs')}bad policy_kwargs {params['policy_kwargs']!r}: must be a dict")
    for key, value in params.items():
        if key in SCHEDULE_KEYS:
            params[key] = _schedule(key, value, where(key))
        elif key not in ("policy", "policy_kwargs"):
            found = _type_check(parameters[key].annotation)
            if found is not None:
                check, optional = found
                params[key] = _checked(
                    functools.partial(check_optional, check) if optional else check, key, value, where=where(key)
                )
    params.setdefault("policy", "MlpPolicy")
    return params, settings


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
        raise CLIError(f"env {env_id!r} needs a missing package: {_short(error)}") from None
    except TypeError as error:  # an unknown env argument, or one of the wrong type
        raise CLIError(f"bad env_kwargs for {env_id!r}: {_short(error)}") from None
    except (ValueError, AssertionError, gym.error.Error) as error:  # an env argument or a wrapper refused
        raise CLIError(f"cannot make {env_id!r} with these env_kwargs / env_wrapper: {_short(error)}") from None


# --- saved models ----------------------------------------------------------------------------------------------
def _read_model_zip(path: str | os.PathLike) -> dict[str, Any]:
    """
    Check a model zip before SB3 loads it: a zip with intact members, a JSON ``data`` mapping, a ``policy.pth``, and
    ``.pth`` files that ``torch.load`` reads (as SB3 does: ``weights_only=True``).

    :param path: The ``.zip``
    :return: ``data`` as JSON (not deserialized)
    """
    import torch as th

    name = repr(str(path))
    if not Path(path).is_file():
        raise CLIError(f"model file {name} not found")
    try:
        with zipfile.ZipFile(path) as archive:
            damaged = archive.testzip()
            if damaged is not None:
                raise CLIError(f"model file {name} is corrupted: its {damaged!r} fails the CRC check")
            members = set(archive.namelist())
            if "data" not in members:
                raise CLIError(f"{name} is not a Stable-Baselines3 model zip: it has no 'data'")
            try:
                data = json.loads(archive.read("data"))
            except (json.JSONDecodeError, UnicodeDecodeError) as error:
                raise CLIError(f"model file {name} is corrupted: its 'data' is not JSON ({_short(error)})") from None
            if not isinstance(data, dict):
                raise CLIError(f"model file {name} is corrupted: its 'data' is not a JSON object")
            if "policy.pth" not in members:
                raise CLIError(f"model file {name} has no 'policy.pth' (the policy's weights)")
            for member in sorted(member for member in members if member.endswith(".pth")):
                try:
                    with archive.open(member) as file:
                        th.load(file, map_location="cpu", weights_only=True)
                except Exception as error:  # torch raises RuntimeError, pickle.UnpicklingError, EOFError, ...
                    raise CLIError(
                        f"model file {name} is corrupted: torch cannot load its {member!r} ({type(error).__name__})"
                    ) from None
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError) as error:
        raise CLIError(f"{name} is not a Stable-Baselines3 model zip ({_short(error)})") from None
    except OSError as error:
        raise CLIError(f"cannot read model file {name}: {_short(error)}") from None
    return data


def _algo_of(data: dict[str, Any]) -> str | None:
    """:return: which of :data:`ALGOS` wrote a model's ``data`` (JSON), or None."""
    policy_class = data.get("policy_class")
    policy_module = policy_class.get("__module__", "") if isinstance(policy_class, dict) else ""
    primitives = "beta_ind" in data or str(policy_module).startswith("sb3_primitives")
    if "clip_range" in data and "n_epochs" in data:
        return "primitives_ppo" if primitives else "ppo"
    if "n_steps" in data and "gae_lambda" in data and "n_epochs" not in data:
        return "primitives_a2c" if primitives else "a2c"
    return None


def detect_algo(path: str | os.PathLike) -> str | None:
    """
    Tell which of :data:`ALGOS` saved a model zip, from its ``data`` (the zip is checked, see :func:`load_model`).

    :param path: The ``.zip``
    :return: The algorithm name, or None for another algorithm
    """
    return _algo_of(_read_model_zip(path))


def load_model(path: str | Path, algo: str | None, env=None, device: str = "auto", train: bool = False, **changes: Any):
    """
    Load a saved model, checking the zip, its algorithm and, with ``env``, its spaces (before loading the weights).
    Every problem with the file is a :class:`CLIError`.

    :param path: The ``.zip``
    :param algo: The expected algorithm, or None to detect it
    :param env: The env it will run on (checked against the saved spaces)
    :param device: Torch device
    :param train: Attach ``env`` to the model to continue training (any number of envs)
    :param changes: Attributes to change on load (SB3's ``load(**kwargs)``, e.g. ``learning_rate``)
    :return: ``(model, algo)``
    """
    from stable_baselines3.common.save_util import json_to_data

    name = repr(str(path))
    raw = _read_model_zip(path)
    detected = _algo_of(raw)
    if detected is None:
        raise CLIError(f"{name} was saved by an algorithm other than {', '.join(ALGOS)}")
    if algo is not None and algo != detected:
        raise CLIError(f"{name} is a {detected} model, not --algo {algo}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SB3 warns (several lines) for each object it cannot deserialize: see below
        try:
            data = json_to_data(json.dumps(raw))
        except ImportError as error:  # a class from a module that is not installed
            raise CLIError(f"{name} needs a module that is not installed: {_short(error)}") from None
        except Exception as error:  # cloudpickle of damaged bytes
            raise CLIError(
                f"model file {name} is corrupted: the objects in its 'data' cannot be read ({type(error).__name__})"
            ) from None
    lost = [key for key in ("policy_class", "observation_space", "action_space") if key in raw and key not in data]
    if lost:
        raise CLIError(f"cannot rebuild the {' and '.join(lost)} saved in {name} (saved with other package versions?)")
    if env is not None:
        for space in ("observation", "action"):
            saved, current = data.get(f"{space}_space"), getattr(env, f"{space}_space")
            if saved is not None and saved != current:
                raise CLIError(f"{space} space mismatch: {name} was trained on {saved}, the env has {current}")
    cls = get_algo_class(detected)
    try:
        model = cls.load(path, env=env if train else None, device=device, print_system_info=False, **changes)
    except (
        ValueError,  # e.g. policy_kwargs that differ from the stored ones, weights of other shapes
        TypeError,
        KeyError,
        AttributeError,
        RuntimeError,
        EOFError,
        ImportError,
        OSError,
        AssertionError,
        pickle.UnpicklingError,
        zipfile.BadZipFile,
    ) as error:
        with_changes = f" with {sorted(changes)}" if changes else ""
        raise CLIError(f"cannot load {name}{with_changes}: {type(error).__name__}: {_short(error)}") from None
    return model, detected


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
        raise CLIError(f"cannot load the vecnormalize file {name}: {type(error).__name__}: {_short(error)}") from None
    if not isinstance(env, VecNormalize):
        raise CLIError(f"the vecnormalize file {name} holds a {type(env).__name__}, not a VecNormalize")
    try:
        env.set_venv(venv)
    except (ValueError, AssertionError, AttributeError, KeyError) as error:  # statistics of other spaces
        raise CLIError(f"the vecnormalize file {name} does not fit the env: {type(error).__name__}: {_short(error)}") from None
    env.training = False
    env.norm_reward = False
    return env


def env_settings_beside(model_path: str | os.PathLike, env_id: str) -> dict[str, Any]:
    """:return: the env settings from the ``config.yml`` saved next to a model (or from a run folder above a checkpoint)."""
    folder = Path(model_path).resolve().parent
    for candidate in (folder / "config.yml", folder.parent / "config.yml"):
        if candidate.is_file():
            try:
                with open(candidate) as file:
                    saved = yaml.safe_load(file)
            except (yaml.YAMLError, OSError, UnicodeDecodeError):  # e.g. rl-zoo3's own config.yml (python tags): not ours
                continue
            entry = saved.get(env_id) if isinstance(saved, dict) else None
            if isinstance(entry, dict):
                where = f"in {str(candidate)!r}, entry {env_id!r}: "
                env_kwargs = entry.get("env_kwargs") or {}
                if not isinstance(env_kwargs, dict):
                    raise CLIError(f"{where}bad env_kwargs {env_kwargs!r}: must be a mapping")
                settings = {"env_kwargs": env_kwargs, "wrapper_class": None}
                if entry.get("env_wrapper") is not None:
                    settings["wrapper_class"] = _wrapper_class(entry["env_wrapper"], where)
                return settings
    return {"env_kwargs": {}, "wrapper_class": None}


def _plain(value: Any) -> Any:
    """:return: ``value`` with tuples as lists and anything yaml cannot write as its repr (for config.yml)."""
    if isinstance(value, dict):
        return {str(key): _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)


# --- train -----------------------------------------------------------------------------------------------------
def _logger_formats() -> list[str]:
    formats = ["stdout", "csv"]
    if importlib.util.find_spec("tensorboard") is not None:
        formats.append("tensorboard")
    else:
        print("tensorboard is not installed: logging to csv and stdout only (pip install tensorboard)", file=sys.stderr)
    return formats


def _usage_callback(log_dir: Path) -> PrimitiveUsageCallback:
    """:return: ``PrimitiveUsageCallback(log_dir=...)``: per-rollout usage into the logger and ``primitive_usage.jsonl``."""
    return PrimitiveUsageCallback(log_dir=str(log_dir))


def run_train(args: argparse.Namespace) -> int:
    """``sb3-primitives train``: train from the yaml entry, with checkpoints, evaluation and a final model."""
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.logger import configure

    _import_gym_packages(args.gym_packages)
    check_env_id(args.env)
    if args.num_threads > 0:
        import torch as th

        th.set_num_threads(args.num_threads)
    config = Path(args.config) if args.config is not None else default_config(args.algo)
    hyperparams = load_hyperparams(args.algo, args.env, config)
    overrides = parse_overrides(args.overrides)
    # where each value comes from, for the messages
    sources = dict.fromkeys(hyperparams, f"in {str(config)!r}, entry {args.env!r}")
    sources.update({key: f"in the override {key}={value!r}" for key, value in overrides.items()})
    hyperparams.update(overrides)
    if args.n_envs is not None:
        hyperparams["n_envs"], sources["n_envs"] = args.n_envs, "--n-envs"
    if args.timesteps is not None:
        hyperparams["n_timesteps"], sources["n_timesteps"] = args.timesteps, "--timesteps"
    kwargs, settings = prepare_hyperparams(args.algo, hyperparams, sources)
    if settings["n_timesteps"] is None:
        raise CLIError(f"no n_timesteps for {args.env!r}: set it in the yaml or pass --timesteps")
    n_timesteps, n_envs = settings["n_timesteps"], settings["n_envs"]
    log_dir = Path(args.log_dir or f"logs/{args.algo}/{args.env}_{args.seed}")
    try:
        log_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CLIError(f"cannot create the log folder {str(log_dir)!r}: {_short(error)}") from None

    env = make_env(args.env, n_envs, args.seed, settings)
    cls = get_algo_class(args.algo)
    if args.resume is not None:
        # the saved model keeps its hyperparameters; only the ones overridden on the command line change
        changes = {key: kwargs[key] for key in overrides if key in kwargs and key != "policy"}
        model, _ = load_model(args.resume, args.algo, env=env, device=args.device, train=True, **changes)
    else:
        try:
            model = cls(env=env, seed=args.seed, verbose=args.verbose, device=args.device, **kwargs)
        except (ValueError, TypeError, AssertionError) as error:
            raise CLIError(f"invalid hyperparameters for {args.algo} on {args.env}: {_short(error)}") from None
    model.set_logger(configure(str(log_dir), _logger_formats()))

    # the config actually used: a yaml entry that `--config` reads back (plus where it came from)
    used = _plain(hyperparams)
    used["n_timesteps"] = n_timesteps
    source = f"config: {config}" + (f", resumed from {args.resume}" if args.resume else "")
    with open(log_dir / "config.yml", "w") as file:
        file.write(f"# sb3-primitives train --algo {args.algo} --env {args.env} --seed {args.seed} ({source})\n")
        yaml.safe_dump({args.env: used}, file, sort_keys=True)

    save_freq = args.save_freq if args.save_freq is not None else max(n_timesteps // 5, 1)
    eval_freq = args.eval_freq if args.eval_freq is not None else max(n_timesteps // 10, 1)
    callbacks: list[Any] = []
    if save_freq > 0:
        callbacks.append(
            CheckpointCallback(max(save_freq // n_envs, 1), str(log_dir / "checkpoints"), name_prefix=args.algo, verbose=1)
        )
    eval_env = make_env(args.env, args.eval_envs, args.seed + 10_000, settings) if eval_freq > 0 else None
    if eval_env is not None:
        callbacks.append(
            EvalCallback(
                eval_env,
                n_eval_episodes=args.eval_episodes,
                eval_freq=max(eval_freq // n_envs, 1),
                log_path=str(log_dir / "eval"),
                best_model_save_path=str(log_dir / "best_model"),
                deterministic=True,
                verbose=1,
            )
        )
    if args.algo.startswith("primitives_"):
        usage = _usage_callback(log_dir)
        if usage is not None:
            callbacks.append(usage)
    progress_bar = args.progress_bar
    if progress_bar and (importlib.util.find_spec("tqdm") is None or importlib.util.find_spec("rich") is None):
        print("tqdm / rich are not installed: no progress bar (pip install tqdm rich)", file=sys.stderr)
        progress_bar = False
    # not wrapped: an error while training is not a config error and keeps its traceback
    model.learn(
        total_timesteps=n_timesteps,
        callback=callbacks,
        progress_bar=progress_bar,
        reset_num_timesteps=args.resume is None,
        tb_log_name=args.algo,
    )
    model_path = log_dir / "model.zip"
    model.save(model_path)
    print(f"saved {model_path} ({model.num_timesteps} timesteps) and {log_dir / 'config.yml'}")
    env.close()
    if eval_env is not None:
        eval_env.close()
    return 0


# --- eval ------------------------------------------------------------------------------------------------------
def run_eval(args: argparse.Namespace) -> int:
    """``sb3-primitives eval``: the paper's success rate (N episodes over parallel envs), with a Wilson interval."""
    _import_gym_packages(args.gym_packages)
    check_env_id(args.env)
    if args.num_threads > 0:
        import torch as th

        th.set_num_threads(args.num_threads)
    if not Path(args.model).is_file():  # said before the envs are made; load_model checks the rest of the file
        raise CLIError(f"model file {args.model!r} not found")
    settings = env_settings_beside(args.model, args.env)
    env = make_env(args.env, args.n_envs, args.seed, settings)
    stats = Path(args.vecnormalize) if args.vecnormalize is not None else vecnormalize_beside(args.model, args.env)
    if stats is not None:
        env = load_vecnormalize(stats, env)
    model, algo = load_model(args.model, args.algo, env=env, device=args.device)
    result = evaluate_success(model, env, n_episodes=args.episodes, deterministic=args.deterministic)
    env.close()
    normalized = f", normalized with {stats}" if stats is not None else ""
    print(f"{algo} on {args.env}, {'deterministic' if args.deterministic else 'stochastic'}, {args.n_envs} envs{normalized}")
    print(result.summary())
    if args.json:
        out = {"env": args.env, "model": str(args.model), "algo": algo, "deterministic": args.deterministic}
        print(json.dumps({**out, **result.to_dict()}))
    return 0


# --- parser ----------------------------------------------------------------------------------------------------
def _import_gym_packages(modules: Sequence[str]) -> None:
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError as error:
            raise CLIError(f"cannot import --gym-packages {module!r}: {_short(error)}") from None


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True, help="gymnasium env id (the paper's: Primitives-*)")
    parser.add_argument("--seed", type=_at_least(0), default=0, help="random seed")
    parser.add_argument("--device", default="auto", help="torch device")
    parser.add_argument("--num-threads", type=int, default=-1, help="torch threads (-1: torch's default)")
    parser.add_argument("--gym-packages", nargs="*", default=[], help="modules to import that register more env ids")


def build_parser() -> argparse.ArgumentParser:
    """:return: the ``sb3-primitives`` parser (sub-commands set ``func``); its usage errors are one line."""
    parser = _ArgumentParser(
        prog="sb3-primitives",
        description="Train and evaluate competitive information-constrained primitives (Goyal et al., ICLR 2020) "
        "from rl-zoo3-style yaml files.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True)  # sub-parsers are _ArgumentParser too

    train = subparsers.add_parser("train", help="train from an rl-zoo3-style yaml entry")
    _common(train)
    train.add_argument("--algo", required=True, choices=list(ALGOS), help="algorithm")
    train.add_argument("--config", default=None, help="yaml file (default: the packaged hyperparams/<algo>.yml)")
    train.add_argument("--timesteps", type=_at_least(1), default=None, help="override n_timesteps (with --resume: more steps)")
    train.add_argument("--n-envs", type=_at_least(1), default=None, help="override n_envs")
    train.add_argument("--log-dir", default=None, help="output folder (default logs/<algo>/<env>_<seed>)")
    train.add_argument(
        "--resume",
        default=None,
        metavar="PATH",
        help="continue training a saved model / checkpoint (its own hyperparameters, changed by the key=value overrides)",
    )
    train.add_argument(
        "--save-freq", type=_at_least(0), default=None, help="checkpoint every N steps (default n_timesteps/5; 0: off)"
    )
    train.add_argument(
        "--eval-freq", type=_at_least(0), default=None, help="evaluate every N steps (default n_timesteps/10; 0: off)"
    )
    train.add_argument("--eval-episodes", type=_at_least(1), default=20, help="episodes per evaluation")
    train.add_argument("--eval-envs", type=_at_least(1), default=5, help="parallel envs for the evaluation")
    train.add_argument("--verbose", type=_at_least(0), default=1, help="SB3 verbosity")
    train.add_argument("--no-progress-bar", dest="progress_bar", action="store_false", help="no progress bar")
    train.add_argument("overrides", nargs="*", metavar="key=value", help="hyperparameter overrides (Python literals)")
    train.set_defaults(func=run_train)

    evaluate = subparsers.add_parser("eval", help="success rate with a 95%% Wilson interval, episode stats, usage")
    _common(evaluate)
    evaluate.add_argument("--model", required=True, help="saved model (.zip)")
    evaluate.add_argument("--algo", default=None, choices=list(ALGOS), help="expected algorithm (default: detected)")
    evaluate.add_argument("--episodes", type=_at_least(1), default=500, help="number of episodes (paper: 500)")
    evaluate.add_argument("--n-envs", type=_at_least(1), default=10, help="parallel envs (paper: 10 processes)")
    evaluate.add_argument(
        "--vecnormalize",
        default=None,
        metavar="PATH",
        help=f"VecNormalize statistics to evaluate with (default: a {VECNORMALIZE_FILE} beside the model or in "
        "<env id>/ beside it, rl-zoo3's layout, if there is one)",
    )
    mode = evaluate.add_mutually_exclusive_group()
    mode.add_argument("--deterministic", dest="deterministic", action="store_true", default=True, help="(default)")
    mode.add_argument("--stochastic", dest="deterministic", action="store_false", help="sample actions")
    evaluate.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    evaluate.set_defaults(func=run_eval)

    register_plot_cli(subparsers)  # `plot` (sb3_primitives.plots)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """
    Entry point of the ``sb3-primitives`` console script and of ``python -m sb3_primitives``.

    :param argv: Arguments (default ``sys.argv[1:]``)
    :return: Exit code (2 for an error the user can fix, said in one line on stderr)
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:  # --help (0) or a usage error (2, already printed on one line)
        return exit_.code if isinstance(exit_.code, int) else 2
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*is out of date.*")  # gymnasium: v0 ids beside v1 / v2
            return int(args.func(args) or 0)
    except CLIError as error:
        print(f"sb3-primitives {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
