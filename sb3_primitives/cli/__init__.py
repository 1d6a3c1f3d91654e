"""
The ``sb3-primitives`` command: ``train`` (a front over rl-zoo3's training, :mod:`sb3_primitives.zoo`), ``eval`` (the
paper's success rate, both acting modes, written beside the model), ``record`` / ``enjoy`` (a video with the acting
primitive and alpha on every frame, :mod:`sb3_primitives.analysis.video`, found and named as rl-zoo3's ``record_video``),
``plot`` (from :mod:`sb3_primitives.analysis.plots`) and ``reproduce`` (the paper's experiments,
:mod:`sb3_primitives.experiments`).

``train`` has one implementation, rl-zoo3's ``ExperimentManager`` (through
:class:`~sb3_primitives.zoo.PrimitivesExperimentManager`): the yaml (``sb3_primitives/hyperparams/<algo>.yml``, see
``hyperparams/README.md``), schedules, ``policy_kwargs`` strings, vec-env choice, ``normalize`` (VecNormalize), log
interval, numbered run folders (``<log folder>/<algo>/<env>_<N>``), save on Ctrl-C, Optuna. This module only checks
the command line and the yaml entry first (so that a mistake is one line, not a traceback) and translates its short
flags and ``key=value`` overrides into rl-zoo3's; every other rl-zoo3 ``train`` option is passed through::

    sb3-primitives train --algo primitives_ppo --env Primitives-FourRooms2Goals-v0 --log-dir logs n_epochs=10
    sb3-primitives eval --env Primitives-FourRooms2Goals-v0 --model logs/primitives_ppo/Primitives-FourRooms2Goals-v0_1 --json
    sb3-primitives record --env Primitives-FourRooms2Goals-v0 -f logs --algo primitives_ppo -n 300

Errors a user can fix are one line on stderr and exit code 2: a bad command line, an unknown env id or algorithm, a
missing or malformed yaml file, a missing yaml entry, an unknown hyperparameter or one of the wrong type, an unknown
``policy`` name or ``policy_kwargs`` key, a value the algorithm or its policy refuses (:func:`check_model_builds`: the
model of an on-policy algorithm is built once and dropped, before rl-zoo3 makes a run folder), a bad ``key=value``
override, a missing model file, a model zip that is not a zip or whose ``data`` / ``policy.pth`` is missing
or corrupted, a model saved by another algorithm or for other spaces, a ``vecnormalize.pkl`` that cannot be loaded.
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
import shutil
import sys
import types
import typing
import warnings
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TypeVar

import numpy as np
import yaml

from sb3_primitives.analysis.evaluation import evaluate_success
from sb3_primitives.analysis.plots import register_cli as register_plot_cli
from sb3_primitives.analysis.usage import EVAL_FILE
from sb3_primitives.common import files, progress
from sb3_primitives.common.checks import OptionError, check_bool, check_float, check_int, check_optional

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm

#: rl-zoo3 keys that are not arguments of the algorithm (rl-zoo3's ExperimentManager handles them)
ZOO_KEYS = (
    "n_envs",
    "n_timesteps",
    "policy_kwargs",
    "env_wrapper",
    "env_kwargs",
    "normalize",
    "frame_stack",
    "callback",
    "vec_env_wrapper",
    "monitor_kwargs",
    "noise_type",
    "noise_std",
)
#: keys whose value may be a string to evaluate or parse (like rl-zoo3 does)
STRING_KEYS = ("policy", "policy_kwargs", "env_wrapper", "learning_rate", "clip_range", "clip_range_vf")
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
#: the normalization statistics of a ``VecNormalize`` (rl-zoo3 saves them beside the model, or in ``<env id>/``)
VECNORMALIZE_FILE = "vecnormalize.pkl"
#: ``eval``'s default episodes per mode: both modes in about a minute on Pickup (44 s measured for a barely trained
#: model, whose deterministic episodes all run to the 500-step limit); the paper's number is ``--paper``
EVAL_EPISODES = 50
PAPER_EPISODES = 500
#: ``eval`` writes its results beside the model as ``<model stem>`` + this
EVAL_RESULT_SUFFIX = "_eval.json"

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
    Run one of the :mod:`sb3_primitives.common.checks` functions; a refused value becomes a :class:`CLIError`.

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
def _zoo() -> types.ModuleType:
    """:return: :mod:`sb3_primitives.zoo` (the algorithm registry and the training path); needs rl-zoo3."""
    try:
        return importlib.import_module("sb3_primitives.zoo")
    except ImportError as error:
        raise CLIError(f"this command needs rl-zoo3 (pip install 'sb3-primitives[zoo]'): {_short(error)}") from None


def algorithms() -> dict[str, type[BaseAlgorithm]]:
    """:return: every ``--algo``: :data:`sb3_primitives.zoo.ZOO_ALGOS` and rl-zoo3's algorithms (one registry)."""
    return _zoo().algorithms()


def get_algo_class(algo: str) -> type[BaseAlgorithm]:
    """
    :param algo: An algorithm name of :func:`algorithms`
    :return: The algorithm class
    """
    registry = algorithms()
    if algo not in registry:
        raise CLIError(f"unknown --algo {algo!r}; choose from {', '.join(registry)}")
    return registry[algo]


def default_config(algo: str) -> Path:
    """:return: the packaged yaml of ``algo`` (``sb3_primitives/hyperparams/<algo>.yml``)."""
    return Path(__file__).resolve().parents[1] / "hyperparams" / f"{algo}.yml"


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
    Check a yaml entry the way the algorithm will read it: ``sb3-primitives train`` runs this before handing the entry
    to rl-zoo3 (which builds the model), so that a mistake is one line naming the file, the entry and the key.
    Returns the algorithm's keyword arguments and the env settings (for tests and for building a model by hand).
    Values whose argument is annotated ``bool``, ``int``, ``float``, ``str`` or ``dict`` (or one of them ``| None``)
    are checked against it (with :mod:`sb3_primitives.common.checks`).

    :param algo: Algorithm name
    :param hyperparams: The entry (with overrides applied)
    :param sources: Where each key comes from, for the messages (e.g. ``{"n_steps": "in 'my.yml', entry 'X'"}``)
    :return: ``(algo_kwargs, env_settings)``; ``env_settings`` has ``n_envs``, ``n_timesteps``, ``env_kwargs``,
        ``wrapper_class`` and rl-zoo3's other keys found in the entry (``normalize``, ``frame_stack``, ...)
    """
    cls = get_algo_class(algo)
    params = dict(hyperparams)
    sources = sources or {}

    def where(key: str) -> str:
        return f"{sources[key]}: " if key in sources else ""

    command_line = {"seed": "--seed", "device": "--device", "verbose": "--verbose", "tensorboard_log": "-tb"}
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
    for key in ZOO_KEYS:  # rl-zoo3's own keys (normalize, frame_stack, callback, ...): rl-zoo3 reads them
        if key in params and key != "policy_kwargs":
            settings[key] = params.pop(key)
    if "policy" in params and not isinstance(params["policy"], str):
        raise CLIError(f"{where('policy')}bad policy {params['policy']!r}: must be a policy name, e.g. MlpPolicy")
    policy_class = _policy_class(algo, cls, params.get("policy", "MlpPolicy"), where("policy"))
    if isinstance(params.get("policy_kwargs"), str):
        params["policy_kwargs"] = _eval_string("policy_kwargs", params["policy_kwargs"], where("policy_kwargs"))
    if "policy_kwargs" in params and not isinstance(params["policy_kwargs"], dict):
        raise CLIError(f"{where('policy_kwargs')}bad policy_kwargs {params['policy_kwargs']!r}: must be a dict")
    _check_policy_kwargs(policy_class, params.get("policy_kwargs") or {}, where("policy_kwargs"))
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


def _policy_class(algo: str, cls: type[BaseAlgorithm], policy: str, where: str = "") -> type:
    """:return: the policy class ``policy`` names in ``cls`` (SB3's ``policy_aliases``); else a :class:`CLIError`."""
    aliases = getattr(cls, "policy_aliases", {})
    if policy not in aliases:
        close = difflib.get_close_matches(policy, list(aliases), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise CLIError(f"{where}unknown policy {policy!r} for {algo}{hint}; choose from {', '.join(aliases) or 'none'}")
    return aliases[policy]


#: policy arguments the algorithm passes itself (not ``policy_kwargs`` entries)
_POLICY_ARGS_OF_THE_ALGORITHM = ("self", "observation_space", "action_space", "lr_schedule", "master_lr_schedule")


def policy_arguments(policy_class: type) -> set[str] | None:
    """
    :param policy_class: A policy class
    :return: The names its ``__init__`` accepts as keywords, following ``**kwargs`` up the MRO (the arguments the
        algorithm passes itself left out), or None when a ``**kwargs`` goes to no ``__init__`` this can read
    """
    names: set[str] = set()
    for klass in policy_class.__mro__:
        if "__init__" not in vars(klass):
            continue
        if klass is object:
            return None
        parameters = inspect.signature(vars(klass)["__init__"]).parameters.values()
        names.update(p.name for p in parameters if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))
        if not any(p.kind is p.VAR_KEYWORD for p in parameters):
            return names - set(_POLICY_ARGS_OF_THE_ALGORITHM)
    return None


def _check_policy_kwargs(policy_class: type, policy_kwargs: dict[str, Any], where: str = "") -> None:
    """An unknown ``policy_kwargs`` key is a :class:`CLIError` naming it and the closest key (or all of them)."""
    accepted = policy_arguments(policy_class)
    if accepted is None:
        return
    unknown = sorted((key for key in policy_kwargs if key not in accepted), key=str)
    if unknown:
        close = difflib.get_close_matches(str(unknown[0]), sorted(accepted), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else f"; it takes: {', '.join(sorted(accepted))}"
        raise CLIError(f"{where}unknown policy_kwargs key {unknown[0]!r} for {policy_class.__name__}{hint}")


def check_model_builds(
    algo: str, algo_kwargs: dict[str, Any], env: Any, settings: dict[str, Any], sources: dict[str, str] | None = None
) -> None:
    """
    Build the model of an on-policy algorithm on ``env`` (its policy included) and drop it, so that a value the
    algorithm or its policy refuses (``policy_kwargs=dict(n_primitives=0)``) is one line before rl-zoo3 makes its
    envs and the run folder. Off-policy algorithms (their replay buffer) and a ``vec_env_wrapper`` (spaces this
    cannot tell) are left to rl-zoo3.

    :param algo: Algorithm name
    :param algo_kwargs: The algorithm's keyword arguments (:func:`prepare_hyperparams`)
    :param env: A VecEnv of the task (with the entry's env_kwargs and env_wrapper)
    :param settings: The env settings (:func:`prepare_hyperparams`): ``frame_stack`` is applied as rl-zoo3 does
    :param sources: Where each key comes from (for the message)
    """
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

    cls = get_algo_class(algo)
    if not issubclass(cls, OnPolicyAlgorithm) or settings.get("vec_env_wrapper"):
        return
    if settings.get("frame_stack"):
        from stable_baselines3.common.vec_env import VecFrameStack

        env = VecFrameStack(env, settings["frame_stack"])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # said again when rl-zoo3 builds the model
            cls(env=env, device="cpu", verbose=0, **algo_kwargs)
    except (ValueError, TypeError, AssertionError, KeyError) as error:  # OptionError is a ValueError
        message = _short(error, limit=240)
        sources = sources or {}
        named = [key for key in sorted(algo_kwargs.get("policy_kwargs") or {}, key=str) if re.search(rf"\b{key}\b", message)]
        key = "policy_kwargs" if named else next((k for k in algo_kwargs if re.search(rf"\b{k}\b", message)), None)
        where = f"{sources[key]}: " if key in sources else ""
        what = "bad policy_kwargs: " if named else "" if isinstance(error, OptionError) else f"{algo} refuses these values: "
        kind = "" if isinstance(error, OptionError) else f"{type(error).__name__}: "
        raise CLIError(f"{where}{what}{kind}{message}") from None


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


#: the algorithms :func:`_algo_of` tells apart from a model's data alone
_DETECTABLE = ("primitives_ppo", "primitives_a2c", "ppo", "a2c")


def _algo_of(data: dict[str, Any]) -> str | None:
    """:return: which of ``_DETECTABLE`` wrote a model's ``data`` (JSON), or None (another algorithm)."""
    policy_class = data.get("policy_class")
    policy_module = policy_class.get("__module__", "") if isinstance(policy_class, dict) else ""
    primitives = "beta_ind" in data or str(policy_module).startswith("sb3_primitives")
    if "clip_range" in data and "n_epochs" in data:
        return "primitives_ppo" if primitives else "ppo"
    if "n_steps" in data and "gae_lambda" in data and "n_epochs" not in data:
        return "primitives_a2c" if primitives else "a2c"
    return None


class _ZooYamlLoader(yaml.SafeLoader):
    """yaml's safe loader that also reads the ``OrderedDict`` tags of rl-zoo3's ``config.yml`` / ``args.yml`` (as dicts)."""


_ZooYamlLoader.add_constructor(
    "tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
    lambda loader, node: dict(loader.construct_sequence(node.value[0] if node.value else node, deep=True)),
)


def _zoo_file(model_path: str | os.PathLike, env_id: str, name: str) -> dict[str, Any] | None:
    """:return: rl-zoo3's ``<run>/<env id>/<name>`` (``config.yml``, ``args.yml``) of a model in ``<run>/``, or None."""
    folder = Path(model_path).resolve().parent
    for candidate in (folder / env_id / name, folder.parent / env_id / name):
        if candidate.is_file():
            try:
                with open(candidate) as file:
                    loaded = yaml.load(file, Loader=_ZooYamlLoader)
            except (yaml.YAMLError, OSError, UnicodeDecodeError, TypeError, ValueError):
                return None
            return loaded if isinstance(loaded, dict) else None
    return None


def detect_algo(path: str | os.PathLike, env_id: str | None = None) -> str | None:
    """
    Tell which algorithm saved a model zip: from rl-zoo3's ``args.yml`` of its run (``<run>/<env id>/args.yml``), else
    from its ``data`` (for ``_DETECTABLE``; the zip is checked, see :func:`load_model`).

    :param path: The ``.zip``
    :param env_id: The env id (names rl-zoo3's sub-folder)
    :return: The algorithm name, or None when it cannot be told
    """
    raw = _read_model_zip(path)
    args = _zoo_file(path, env_id, "args.yml") if env_id is not None else None
    if args is not None and isinstance(args.get("algo"), str):
        return args["algo"]
    return _algo_of(raw)


def resolve_model_path(model: str | os.PathLike, env_id: str) -> Path:
    """
    :param model: A model ``.zip`` or a run folder (rl-zoo3's ``<run>/<env id>.zip``; else ``model.zip``)
    :param env_id: The env id
    :return: The ``.zip``
    """
    path = Path(model)
    if path.is_dir():
        for candidate in (path / f"{env_id}.zip", path / "model.zip"):
            if candidate.is_file():
                return candidate
        raise CLIError(f"no model in the folder {str(path)!r}: expected {env_id}.zip (rl-zoo3's final model) or model.zip")
    if not path.is_file():
        raise CLIError(f"model file {str(model)!r} not found")
    return path


def load_model(
    path: str | Path,
    algo: str | None,
    env=None,
    device: str = "auto",
    train: bool = False,
    env_id: str | None = None,
    **changes: Any,
):
    """
    Load a saved model, checking the zip, its algorithm and, with ``env``, its spaces (before loading the weights).
    Every problem with the file is a :class:`CLIError`.

    :param path: The ``.zip``
    :param algo: The expected algorithm, or None to detect it (:func:`detect_algo`)
    :param env: The env it will run on (checked against the saved spaces)
    :param device: Torch device
    :param train: Attach ``env`` to the model to continue training (any number of envs)
    :param env_id: The env id (to find rl-zoo3's ``args.yml`` of the run)
    :param changes: Attributes to change on load (SB3's ``load(**kwargs)``, e.g. ``learning_rate``)
    :return: ``(model, algo)``
    """
    from stable_baselines3.common.save_util import json_to_data

    name = repr(str(path))
    raw = _read_model_zip(path)
    detected = detect_algo(path, env_id)
    if algo is None and detected is None:
        raise CLIError(f"cannot tell which algorithm saved {name}: pass --algo (one of {', '.join(algorithms())})")
    if algo is not None and detected is not None and algo != detected and {algo, detected} <= set(_DETECTABLE):
        raise CLIError(f"{name} is a {detected} model, not --algo {algo}")
    detected = algo or detected
    assert detected is not None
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
    """
    :return: the env settings (``env_kwargs``, ``wrapper_class``, ``frame_stack``) of the run that saved a model:
        rl-zoo3's ``<run>/<env id>/config.yml`` (also for a checkpoint or ``best_model.zip`` in ``<run>/``), or a
        ``config.yml`` in the model's folder or the one above it (an entry per env id)
    """
    folder = Path(model_path).resolve().parent
    entry: Any = _zoo_file(model_path, env_id, "config.yml")
    where = f"in the config.yml of {str(model_path)!r}: "
    if entry is None:
        for candidate in (folder / "config.yml", folder.parent / "config.yml"):
            if candidate.is_file():
                try:
                    with open(candidate) as file:
                        saved = yaml.load(file, Loader=_ZooYamlLoader)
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
            settings["wrapper_class"] = _wrapper_class(entry["env_wrapper"], where)
        if entry.get("frame_stack"):
            settings["frame_stack"] = _checked(check_int, "frame_stack", entry["frame_stack"], minimum=1, where=where)
    return settings


# --- train -----------------------------------------------------------------------------------------------------
#: this command's short flags -> rl-zoo3's ``train`` flags (the same options, one implementation)
TRAIN_ALIASES: dict[str, str] = {
    "--timesteps": "--n-timesteps",
    "--log-dir": "--log-folder",
    "--config": "--conf-file",
    "--resume": "--trained-agent",
    "--eval-envs": "--n-eval-envs",
    "--progress-bar": "--progress",
}
_OVERRIDE = re.compile(r"[A-Za-z_]\w*=")
_NUMBER = re.compile(r"-[0-9.eE+-]+")


def _zoo_params(items: dict[str, Any]) -> list[str]:
    """:return: rl-zoo3's ``-params key:value`` tokens (rl-zoo3 ``eval``s each value: written as Python literals)."""
    return [f"{key}:{value!r}" for key, value in items.items()]


def zoo_train_argv(args: argparse.Namespace, passthrough: Sequence[str]) -> list[str]:
    """
    :param args: The parsed ``sb3-primitives train`` command line
    :param passthrough: The rl-zoo3 options given as they are
    :return: The command line of ``python -m sb3_primitives.zoo train`` that does the same
    """
    argv = ["train", "--algo", args.algo, "--env", args.env, "--device", args.device, "--num-threads", str(args.num_threads)]
    if args.seed is not None:
        argv += ["--seed", str(args.seed)]
    if args.gym_packages:
        argv += ["--gym-packages", *args.gym_packages]
    for flag, zoo_flag in TRAIN_ALIASES.items():
        value = getattr(args, flag[2:].replace("-", "_"))
        if isinstance(value, bool):
            argv += [zoo_flag] if value else []
        elif value is not None:
            argv += [zoo_flag, str(value)]
    if args.config is None and args.algo in _zoo().ZOO_ALGOS:
        pass  # the zoo launcher adds the packaged yaml (and says so)
    elif args.config is None and default_config(args.algo).is_file():
        argv += ["--conf-file", str(default_config(args.algo))]  # the flat baselines' packaged yaml
    params = dict(parse_overrides(args.overrides))
    if args.n_envs is not None:
        params["n_envs"] = args.n_envs
    tokens = [*(args.hyperparams or []), *_zoo_params(params)]
    if tokens:
        argv += ["--hyperparams", *tokens]
    if args.eval_mode is not None:
        argv.append(f"--{args.eval_mode}-eval")
    return [*argv, *passthrough]


#: rl-zoo3 ``train`` options that take several values / none (to tell a stray word from an option's value)
_ZOO_MULTI = ("--env-kwargs", "--eval-env-kwargs", "-tags", "--wandb-tags")
_ZOO_FLAGS = ("-optimize", "--optimize-hyperparameters", "--no-optim-plots", "-P", "--progress", "-uuid", "--uuid",
              "--track", "--save-replay-buffer")  # fmt: skip


def _check_passthrough(tokens: Sequence[str]) -> None:
    """A word that is no option's value is a malformed ``key=value`` override: one line, before rl-zoo3 parses."""
    state = "none"
    for token in tokens:
        if token.startswith("-") and not _NUMBER.fullmatch(token):
            state = "multi" if token in _ZOO_MULTI else "none" if token in _ZOO_FLAGS or "=" in token else "one"
        elif state == "one":
            state = "none"
        elif state != "multi":
            raise CLIError(f"bad override {token!r}: expected key=value, e.g. learning_rate=3e-4")


def _check_train(args: argparse.Namespace, passthrough: Sequence[str] = ()) -> None:
    """Check the command line and the yaml entry before rl-zoo3 reads them (one-line errors; nothing is built)."""
    zoo = _zoo()
    _check_passthrough(passthrough)
    _import_gym_packages(args.gym_packages)
    check_env_id(args.env)
    get_algo_class(args.algo)
    if args.resume is not None:  # the zip, its algorithm (rl-zoo3 asserts a `.zip` that exists, then loads it)
        raw = _read_model_zip(args.resume)
        if not str(args.resume).endswith(".zip"):
            raise CLIError(f"--resume {args.resume!r}: the model file must end in .zip (rl-zoo3's rule)")
        detected = detect_algo(args.resume, args.env) or _algo_of(raw)
        name = repr(str(args.resume))
        if detected is not None and detected != args.algo and {detected, args.algo} <= set(_DETECTABLE):
            raise CLIError(f"{name} is a {detected} model, not --algo {args.algo}")
        if detected is None and args.algo in _DETECTABLE:
            raise CLIError(f"{name} was saved by an algorithm other than {args.algo}")
    config = Path(args.config) if args.config is not None else default_config(args.algo)
    if args.config is None and not config.is_file():
        return  # an rl-zoo3 algorithm with rl-zoo3's own yaml: rl-zoo3 reads and checks it
    hyperparams = load_hyperparams(args.algo, args.env, config)
    overrides = parse_overrides(args.overrides)
    sources = dict.fromkeys(hyperparams, f"in {str(config)!r}, entry {args.env!r}")
    sources.update({key: f"in the override {key}={value!r}" for key, value in overrides.items()})
    if "policy_kwargs" in overrides and "policy_kwargs" in hyperparams:  # an override updates the yaml's dict
        overrides["policy_kwargs"] = zoo._merge_policy_kwargs(hyperparams["policy_kwargs"], overrides["policy_kwargs"])
    hyperparams.update(overrides)
    if args.n_envs is not None:
        hyperparams["n_envs"], sources["n_envs"] = args.n_envs, "--n-envs"
    if args.timesteps is not None:
        hyperparams["n_timesteps"], sources["n_timesteps"] = args.timesteps, "--timesteps"
    algo_kwargs, settings = prepare_hyperparams(args.algo, hyperparams, sources)
    if settings["n_timesteps"] is None:
        raise CLIError(f"no n_timesteps for {args.env!r}: set it in the yaml or pass --timesteps")
    # two envs at most: the model does not depend on their number (env_kwargs / env_wrapper refused: one line)
    env = make_env(args.env, min(settings["n_envs"], 2), 0, settings)
    try:
        if args.resume is not None:  # every check of the file, and its spaces against the env
            load_model(args.resume, args.algo, env=env, device="cpu", env_id=args.env)
        else:
            check_model_builds(args.algo, algo_kwargs, env, settings, sources)
    finally:
        env.close()
    try:
        Path(args.log_dir or "logs").mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CLIError(f"cannot create the log folder {str(args.log_dir)!r}: {_short(error)}") from None


def _trained_nothing(folder: Path) -> bool:
    """:return: whether a run folder holds no model (``*.zip``) and no logged iteration (``progress.csv`` rows)."""
    if any(folder.rglob("*.zip")):
        return False
    progress = folder / "progress.csv"
    try:
        return not progress.is_file() or len(progress.read_text().splitlines()) <= 1
    except OSError:
        return False


def _remove_failed_runs(algo_folder: Path, before: set[Path] | None) -> None:
    """
    Remove the run folders a failed ``train`` made in ``algo_folder`` (``<log-dir>/<algo>``) that hold nothing
    trained (:func:`_trained_nothing`: only monitor files and rl-zoo3's configs), so that the next run takes their
    number; ``algo_folder`` too if this run made it (``before`` None) and it is left empty. A run that saved a model
    or logged iterations is kept.
    """
    if not algo_folder.is_dir():
        return
    for folder in sorted(set(algo_folder.iterdir()) - (before or set())):
        if folder.is_dir() and _trained_nothing(folder):
            shutil.rmtree(folder, ignore_errors=True)
            print(f"sb3-primitives train: removed the run folder {folder} (the run failed before training)", file=sys.stderr)
    if before is None and not any(algo_folder.iterdir()):
        algo_folder.rmdir()


def run_train(args: argparse.Namespace, passthrough: Sequence[str] = ()) -> int:
    """
    ``sb3-primitives train``: check, then rl-zoo3's training (:func:`sb3_primitives.zoo.main`). When the training
    fails, its run folder is removed if nothing was trained in it (``_remove_failed_runs``) and the error is
    raised again with its traceback.
    """
    log_dir = Path(args.log_dir or "logs")
    made_log_dir = not log_dir.exists()
    _check_train(args, passthrough)  # makes log_dir, last
    argv = zoo_train_argv(args, passthrough)
    if args.verbose >= 1:
        print("python -m sb3_primitives.zoo " + " ".join(argv))
    algo_folder = log_dir / args.algo
    before = set(algo_folder.iterdir()) if algo_folder.is_dir() else None
    try:
        _zoo().main([*argv, "--verbose", str(args.verbose)])  # an error while training keeps its traceback
    except BaseException:
        _remove_failed_runs(algo_folder, before)
        if made_log_dir and log_dir.is_dir() and not any(log_dir.iterdir()):
            log_dir.rmdir()
        raise
    return 0


# --- eval ------------------------------------------------------------------------------------------------------
def _eval_env(args: argparse.Namespace, model_path: Path, seed: int) -> Any:
    """:return: the evaluation VecEnv of a model: its run's env settings, and its VecNormalize statistics if any."""
    settings = env_settings_beside(model_path, args.env)
    env = make_env(args.env, args.n_envs, seed, settings)
    if settings.get("frame_stack"):
        from stable_baselines3.common.vec_env import VecFrameStack

        env = VecFrameStack(env, settings["frame_stack"])
    stats = Path(args.vecnormalize) if args.vecnormalize is not None else vecnormalize_beside(model_path, args.env)
    if stats is not None:
        env = load_vecnormalize(stats, env)
    return env, stats


def run_eval(args: argparse.Namespace) -> int:
    """``sb3-primitives eval``: the paper's success rate (N episodes over parallel envs) in both acting modes."""
    _import_gym_packages(args.gym_packages)
    check_env_id(args.env)
    if args.num_threads > 0:
        import torch as th

        th.set_num_threads(args.num_threads)
    model_path = resolve_model_path(args.model, args.env)  # said before the envs are made
    deterministic = args.deterministic
    if deterministic is None:
        deterministic = _zoo().deterministic_eval_default(args.env)
    modes = [deterministic] if args.one_mode else [deterministic, not deterministic]
    env, stats = _eval_env(args, model_path, args.seed)
    model, algo = load_model(model_path, args.algo, env=env, device=args.device, env_id=args.env)
    show = progress.wants_progress(args.progress_bar, args.verbose)
    if args.progress_bar and not progress.has_tqdm():
        raise CLIError("--progress-bar needs tqdm: pip install 'sb3-primitives[extra]' (or tqdm)")
    results = {}
    for mode in modes:
        if mode != modes[0]:
            env.close()
            env, _ = _eval_env(args, model_path, args.seed)
        name = "deterministic" if mode else "stochastic"
        results[mode] = evaluate_success(model, env, args.episodes, mode, progress_bar=show, desc=name)
    env.close()
    normalized = f", normalized with {stats}" if stats is not None else ""
    print(f"{algo} on {args.env}, {args.n_envs} envs, model {model_path}{normalized}")
    for mode, result in results.items():
        main_mode = " (the reported mode)" if mode == deterministic and len(results) > 1 else ""
        print(f"-- {'deterministic' if mode else 'stochastic'}{main_mode}")
        print(result.summary())
    usage_file = model_path.parent / EVAL_FILE
    if any(result.usage is not None for result in results.values()) and usage_file.is_file():
        with np.load(usage_file) as saved:  # `plot` draws the usage of the run's last evaluation, not of these episodes
            n_saved = len(saved["episode_returns"]) if "episode_returns" in saved.files else "its"
        print(
            f"(the usage figures of `sb3-primitives plot` count the {n_saved} episodes of the run's last evaluation "
            f"during training, {usage_file}, not these)"
        )
    out = {"env": args.env, "model": str(model_path), "algo": algo, "deterministic": deterministic}
    out.update(seed=args.seed, n_envs=args.n_envs, vecnormalize=None if stats is None else str(stats))
    out.update(results[deterministic].to_dict())
    out["modes"] = {"deterministic" if mode else "stochastic": result.to_dict() for mode, result in results.items()}
    if args.save:
        path = model_path.with_name(model_path.stem + EVAL_RESULT_SUFFIX)
        try:
            write_json_atomic(path, out)
            print(f"results: {path}")
        except OSError as error:  # a read-only run folder: the results are on stdout all the same
            print(f"sb3-primitives eval: warning: cannot write {path}: {_short(error)}", file=sys.stderr)
    if args.json:
        print(json.dumps(out))
    return 0


def write_json_atomic(path: str | os.PathLike, payload: Any) -> None:
    """
    Write ``payload`` as JSON to ``path`` atomically: into a temporary file in the same folder, then ``os.replace``
    (a reader never sees half a file; an interrupted write leaves the old one).

    :param path: The file
    :param payload: A JSON-serialisable object
    """
    files.write_json_atomic(path, payload, indent=1)


# --- record (enjoy) ---------------------------------------------------------------------------------------------
_CHECKPOINT = re.compile(r"rl_model_([0-9]+)_steps\.zip")


def zoo_run_folder(folder: str | os.PathLike, algo: str, env_id: str, exp_id: int = 0) -> Path:
    """
    rl-zoo3's run folder ``<folder>/<algo>/<env id>_<exp_id>`` (``exp_id`` 0: the latest, rl-zoo3's
    ``get_latest_run_id``), as rl-zoo3's ``enjoy`` / ``record_video`` find it.

    :param folder: The log folder (``-f``)
    :param algo: The algorithm
    :param env_id: The env id
    :param exp_id: The run number, 0 for the latest
    :return: The run folder
    """
    algo_folder = Path(folder) / algo
    if exp_id == 0:
        numbers = [
            int(m.group(1))
            for p in algo_folder.glob(f"{env_id}_*")
            if (m := re.fullmatch(rf"{re.escape(env_id)}_([0-9]+)", p.name))
        ]
        if not numbers:
            raise CLIError(f"no run of {algo} on {env_id} in {str(algo_folder)!r} (expected {env_id}_<N>/ folders)")
        exp_id = max(numbers)
    run = algo_folder / f"{env_id}_{exp_id}"
    if not run.is_dir():
        raise CLIError(f"no run folder {str(run)!r}")
    return run


def _record_model(args: argparse.Namespace) -> tuple[Path, str]:
    """:return: the model ``record`` loads and the prefix of its video's name (rl-zoo3's: final-model, best-model, ...)."""
    if (args.model is None) == (args.folder is None):
        raise CLIError("give --model (a model .zip or a run folder) or -f LOG_FOLDER with --algo (rl-zoo3's way)")
    if args.model is not None and Path(args.model).is_file():
        if args.load_best or args.load_checkpoint is not None or args.load_last_checkpoint:
            raise CLIError("--load-best / --load-checkpoint / --load-last-checkpoint choose a model in a run folder: "
                           "--model names a .zip already")  # fmt: skip
        path = Path(args.model)
    else:
        if args.model is not None:
            run = Path(args.model)
            if not run.is_dir():
                raise CLIError(f"model file {args.model!r} not found")
        else:
            if args.algo is None:
                raise CLIError("-f LOG_FOLDER needs --algo (the runs are in <log folder>/<algo>/<env>_<N>)")
            run = zoo_run_folder(args.folder, args.algo, args.env, args.exp_id)
        if args.load_best:
            path = run / "best_model.zip"
        elif args.load_checkpoint is not None:
            path = run / f"rl_model_{args.load_checkpoint}_steps.zip"
        elif args.load_last_checkpoint:
            found = sorted(
                (int(m.group(1)), p) for p in run.glob("rl_model_*_steps.zip") if (m := _CHECKPOINT.fullmatch(p.name))
            )
            if not found:
                raise CLIError(f"no checkpoint (rl_model_<N>_steps.zip) in {str(run)!r}")
            path = found[-1][1]
        else:
            path = resolve_model_path(run, args.env)
        if not path.is_file():
            raise CLIError(f"model file {str(path)!r} not found")
    checkpoint = _CHECKPOINT.fullmatch(path.name)
    if path.name == "best_model.zip":
        prefix = "best-model"
    elif checkpoint is not None:
        prefix = f"checkpoint-{checkpoint.group(1)}"
    elif path.name in (f"{args.env}.zip", "model.zip"):
        prefix = "final-model"
    else:
        prefix = path.stem
    return path, prefix


def _record_env(args: argparse.Namespace, model_path: Path) -> tuple[Any, Path | None]:
    """:return: the env to record (``render_mode="rgb_array"``, the run's env settings) and the VecNormalize file used."""
    import gymnasium as gym

    settings = env_settings_beside(model_path, args.env)
    if settings.get("frame_stack"):
        raise CLIError("record does not handle frame_stack runs (a stack of frames per step): use eval for their success")
    try:
        env = gym.make(args.env, render_mode="rgb_array", **settings["env_kwargs"])
    except TypeError as error:
        raise CLIError(f"bad env_kwargs for {args.env!r}: {_short(error)}") from None
    except (ValueError, AssertionError, gym.error.Error) as error:
        raise CLIError(f"cannot make {args.env!r} with render_mode='rgb_array': {_short(error)}") from None
    if "rgb_array" not in (env.metadata.get("render_modes") or []):
        raise CLIError(f"{args.env!r} cannot render frames (its render_modes: {env.metadata.get('render_modes')})")
    if settings["wrapper_class"] is not None:
        env = settings["wrapper_class"](env)
    stats = Path(args.vecnormalize) if args.vecnormalize is not None else vecnormalize_beside(model_path, args.env)
    if stats is not None:
        from stable_baselines3.common.vec_env import DummyVecEnv

        normalize = load_vecnormalize(stats, DummyVecEnv([lambda: env]))
        env = gym.wrappers.TransformObservation(env, normalize.normalize_obs, env.observation_space)
    return env, stats


def run_record(args: argparse.Namespace) -> int:
    """
    ``sb3-primitives record`` (alias ``enjoy``): a video of a run's model, the acting primitive and alpha on every
    frame (:func:`sb3_primitives.analysis.video.record_rollout`), found and named as rl-zoo3's ``record_video`` does.
    """
    _import_gym_packages(args.gym_packages)
    check_env_id(args.env)
    if args.num_threads > 0:
        import torch as th

        th.set_num_threads(args.num_threads)
    model_path, prefix = _record_model(args)
    extension = f".{args.format}"
    if extension == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise CLIError("an mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg), or use --format gif")
    try:
        video = importlib.import_module("sb3_primitives.analysis.video")
    except ImportError as error:
        raise CLIError(f"record needs imageio and Pillow (pip install 'sb3-primitives[extra]'): {_short(error)}") from None
    env, stats = _record_env(args, model_path)
    try:
        model, algo = load_model(model_path, args.algo, env=env, device=args.device, env_id=args.env)
        if not hasattr(getattr(model, "policy", None), "predict_primitive"):
            raise CLIError(f"{algo} has no primitives to show: record draws the acting primitive and alpha on each frame "
                           "(a flat model's video: rl-zoo3's record_video)")  # fmt: skip
        deterministic = args.deterministic
        if deterministic is None:
            deterministic = _zoo().deterministic_eval_default(args.env)
        folder = Path(args.output_folder) if args.output_folder is not None else model_path.parent / "videos"
        path = folder / f"{prefix}-{algo}-{args.env}{extension}"
        recording = video.record_rollout(
            model,
            env,
            str(path),
            n_episodes=args.episodes if args.episodes is not None else args.n_timesteps,
            max_steps=args.n_timesteps,
            deterministic=deterministic,
            fps=args.fps,
            seed=args.seed,
        )
    finally:
        env.close()
    frames = f"{recording.n_steps} frames"
    if recording.n_steps >= args.n_timesteps:
        frames += f" (-n {args.n_timesteps} reached)"
    n_episodes = len(np.unique(recording.episode))
    usage = np.bincount(recording.chosen, minlength=recording.alphas.shape[1]) / recording.n_steps
    normalized = f", normalized with {stats}" if stats is not None else ""
    print(f"{algo} on {args.env}, model {model_path}{normalized}, {'deterministic' if deterministic else 'stochastic'}")
    print(f"wrote {path}: {frames}, {n_episodes} episode{'s' if n_episodes != 1 else ''}")
    print("acting primitive's share of the frames: " + ", ".join(f"{k}: {u:.3f}" for k, u in enumerate(usage)))
    return 0


# --- parser ----------------------------------------------------------------------------------------------------
def _import_gym_packages(modules: Sequence[str]) -> None:
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError as error:
            raise CLIError(f"cannot import --gym-packages {module!r}: {_short(error)}") from None


def _common(parser: argparse.ArgumentParser, num_threads: int = -1, threads_why: str = "") -> None:
    parser.add_argument("--env", required=True, help="gymnasium env id (the paper's: Primitives-*)")
    parser.add_argument("--seed", type=_at_least(0), default=0, help="random seed")
    parser.add_argument("--device", default="auto", help="torch device")
    parser.add_argument(
        "--num-threads",
        type=int,
        default=num_threads,
        help=f"torch threads (-1: torch's default; default {num_threads}{threads_why})",
    )
    parser.add_argument("--gym-packages", nargs="*", default=[], help="modules to import that register more env ids")


def build_parser() -> argparse.ArgumentParser:
    """:return: the ``sb3-primitives`` parser (sub-commands set ``func``); its usage errors are one line."""
    parser = _ArgumentParser(
        prog="sb3-primitives",
        description="Train and evaluate competitive information-constrained primitives (Goyal et al., ICLR 2020) "
        "from rl-zoo3-style yaml files.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True)  # sub-parsers are _ArgumentParser too

    train = subparsers.add_parser(
        "train",
        help="train with rl-zoo3 (python -m sb3_primitives.zoo train) from the packaged yaml",
        description="rl-zoo3's training (ExperimentManager) with this package's algorithms registered. Every option "
        "of rl-zoo3's train is accepted as it is (e.g. --vec-env subproc, --log-interval 10, -optimize, --save-freq, "
        "--eval-freq, --eval-episodes, -tb); the flags below are short aliases. Runs go to "
        "<log-dir>/<algo>/<env>_<N> (N: the next free number).",
        epilog="KEY=VALUE (any number, anywhere on the line): hyperparameter overrides of the yaml entry, as Python "
        "literals (= -params KEY:VALUE), e.g. n_steps=64 beta_ind=0.009 learning_rate=lin_3e-4 "
        '"policy_kwargs=dict(n_primitives=2)" (updates the yaml\'s policy_kwargs, keeping its other keys). They are '
        "checked with the yaml entry before anything is built: a mistake is one line on stderr and exit code 2.",
    )
    _common(train)
    train.add_argument("--algo", required=True, help="algorithm: this package's (primitives_ppo, ...) or rl-zoo3's")
    train.add_argument("--config", default=None, help="yaml file (= -conf; default: the packaged hyperparams/<algo>.yml)")
    train.add_argument(
        "--timesteps", "-n", type=_at_least(1), default=None, help="override n_timesteps (= rl-zoo3's -n / --n-timesteps)"
    )
    train.add_argument("--n-envs", type=_at_least(1), default=None, help="override n_envs (= -params n_envs:N)")
    train.add_argument("--log-dir", default=None, help="root of the run folders (= -f; default logs)")
    train.add_argument("--resume", default=None, metavar="PATH", help="continue training a saved model .zip (= -i)")
    train.add_argument("--eval-envs", type=_at_least(1), default=None, help="evaluation envs (= --n-eval-envs)")
    train.add_argument("--progress-bar", action="store_true", default=False, help="progress bar (= -P)")
    train.add_argument("--verbose", type=_at_least(0), default=1, help="0: no logger table, no evaluation lines")
    train.add_argument("-params", "--hyperparams", nargs="+", default=None, help="rl-zoo3's key:value overrides")
    mode = train.add_mutually_exclusive_group()
    mode.add_argument(
        "--stochastic-eval", dest="eval_mode", action="store_const", const="stochastic", default=None,
        help="evaluation callback samples actions (default for the paper's tasks)",
    )  # fmt: skip
    mode.add_argument(
        "--deterministic-eval", dest="eval_mode", action="store_const", const="deterministic",
        help="evaluation callback acts deterministically",
    )  # fmt: skip
    train.set_defaults(func=run_train, overrides=[], seed=None)  # no --seed: rl-zoo3's random seed (printed, in args.yml)
    # the overrides are taken out before argparse parses (they may stand anywhere): named in the usage by hand
    train.usage = train.format_usage().removeprefix("usage: ").strip().removeprefix(train.prog).strip()
    train.usage = f"%(prog)s {train.usage} [KEY=VALUE ...] [rl-zoo3 train options]"

    evaluate = subparsers.add_parser(
        "eval", help="success rate with a 95%% Wilson interval, episode stats, usage; stochastic and deterministic"
    )
    _common(evaluate, num_threads=1, threads_why=": a batch of a few observations gains nothing from more, and torch's "
            "threads slow it down many times on a busy machine")  # fmt: skip
    evaluate.add_argument("--model", required=True, help="saved model (.zip) or a run folder (<run>/<env>.zip)")
    evaluate.add_argument("--algo", default=None, help="algorithm (default: from the run's args.yml or the model)")
    episodes = evaluate.add_mutually_exclusive_group()
    episodes.add_argument(
        "--episodes", type=_at_least(1), default=EVAL_EPISODES,
        help=f"number of episodes per mode (default {EVAL_EPISODES}: about a minute on Pickup for both modes, a Wilson "
        f"interval of about +/- 0.14; --paper: {PAPER_EPISODES})",
    )  # fmt: skip
    episodes.add_argument(
        "--paper", dest="episodes", action="store_const", const=PAPER_EPISODES,
        help=f"the paper's {PAPER_EPISODES} episodes (about ten times as long as the default)",
    )  # fmt: skip
    evaluate.add_argument("--n-envs", type=_at_least(1), default=10, help="parallel envs (paper: 10 processes)")
    evaluate.add_argument(
        "--vecnormalize",
        default=None,
        metavar="PATH",
        help=f"VecNormalize statistics to evaluate with (default: a {VECNORMALIZE_FILE} beside the model or in "
        "<env id>/ beside it, rl-zoo3's layout, if there is one)",
    )
    mode = evaluate.add_mutually_exclusive_group()
    mode.add_argument(
        "--deterministic", dest="deterministic", action="store_true", default=None,
        help="report the deterministic mode (default for tasks not of the paper, as rl-zoo3)",
    )  # fmt: skip
    mode.add_argument(
        "--stochastic", dest="deterministic", action="store_false",
        help="report the stochastic mode: the policy acting as in training (default for the paper's tasks)",
    )  # fmt: skip
    evaluate.add_argument("--one-mode", action="store_true", help="evaluate only the reported mode (default: both)")
    evaluate.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    evaluate.add_argument(
        "--no-save", dest="save", action="store_false",
        help="do not write the results (the --json object) to <model>_eval.json beside the model (default: written)",
    )  # fmt: skip
    evaluate.add_argument(
        "--progress-bar", action=argparse.BooleanOptionalAction, default=None,
        help="a bar of the finished episodes on stderr (default: when stderr is a terminal and --verbose >= 1)",
    )  # fmt: skip
    evaluate.add_argument("--verbose", type=_at_least(0), default=1, help="0: no progress bar")
    evaluate.set_defaults(func=run_eval)

    record = subparsers.add_parser(
        "record",
        aliases=["enjoy"],
        help="a video (mp4 / gif) of a run's model, the acting primitive and alpha on every frame",
        description="Run a model in its env and write a video, one frame per step with the acting primitive and the "
        "selection weights alpha under it (sb3_primitives.analysis.video.record_rollout). As rl-zoo3's record_video: the "
        "model "
        "is the run's final one (or --load-best, --load-checkpoint N, --load-last-checkpoint), found with --model "
        "(a run folder or a .zip) or -f LOG_FOLDER --algo ALGO [--exp-id N] (0: the latest run); -n frames at most; "
        "the video goes to <run>/videos/<final-model|best-model|checkpoint-N>-<algo>-<env>.mp4 (-o: another folder). "
        "The env is made with the run's env_kwargs / env_wrapper and its VecNormalize statistics.",
    )
    _common(record, num_threads=1, threads_why=": one observation per step")
    source = record.add_mutually_exclusive_group()
    source.add_argument("--model", default=None, help="saved model (.zip) or a run folder (<run>/<env>.zip)")
    source.add_argument("-f", "--folder", default=None, help="rl-zoo3's log folder (with --algo and --exp-id)")
    record.add_argument("--algo", default=None, help="algorithm (default: from the run's args.yml or the model)")
    record.add_argument("--exp-id", type=_at_least(0), default=0, help="run number with -f (default 0: the latest)")
    which = record.add_mutually_exclusive_group()
    which.add_argument("--load-best", action="store_true", help="the run's best_model.zip (EvalCallback's)")
    which.add_argument("--load-checkpoint", type=_at_least(0), default=None, metavar="N", help="rl_model_<N>_steps.zip")
    which.add_argument("--load-last-checkpoint", action="store_true", help="the run's last rl_model_<N>_steps.zip")
    record.add_argument("-n", "--n-timesteps", type=_at_least(1), default=1000, help="frames at most (default 1000)")
    record.add_argument("--episodes", type=_at_least(1), default=None, help="stop after this many episodes "
                        "(default: as many as -n frames hold)")  # fmt: skip
    record.add_argument("-o", "--output-folder", default=None, help="folder of the video (default: <model folder>/videos)")
    record.add_argument("--format", choices=("mp4", "gif"), default="mp4", help="mp4 (needs imageio-ffmpeg) or gif")
    record.add_argument("--fps", type=_at_least(1), default=8, help="frames per second (default 8)")
    record.add_argument(
        "--vecnormalize", default=None, metavar="PATH",
        help=f"VecNormalize statistics (default: a {VECNORMALIZE_FILE} beside the model or in <env id>/ beside it)",
    )  # fmt: skip
    mode = record.add_mutually_exclusive_group()
    mode.add_argument(
        "--deterministic", dest="deterministic", action="store_true", default=None,
        help="act deterministically (default for tasks not of the paper, as rl-zoo3)",
    )  # fmt: skip
    mode.add_argument(
        "--stochastic", dest="deterministic", action="store_false",
        help="act as in training (default for the paper's tasks)",
    )  # fmt: skip
    record.set_defaults(func=run_record)

    register_plot_cli(subparsers)  # `plot` (sb3_primitives.analysis.plots)
    from sb3_primitives.experiments.cli import register_reproduce_cli  # `reproduce` (sb3_primitives.experiments)

    register_reproduce_cli(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """
    Entry point of the ``sb3-primitives`` console script and of ``python -m sb3_primitives``.

    :param argv: Arguments (default ``sys.argv[1:]``)
    :return: Exit code (2 for an error the user can fix, said in one line on stderr)
    """
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    overrides: list[str] = []
    if argv[:1] == ["train"]:  # key=value overrides may stand anywhere among rl-zoo3's options
        overrides = [arg for arg in argv[1:] if _OVERRIDE.match(arg)]
        argv = [argv[0], *(arg for arg in argv[1:] if not _OVERRIDE.match(arg))]
    try:
        args, passthrough = parser.parse_known_args(argv)
        if passthrough and args.command != "train":
            parser.parse_args(argv)  # the usage error of an unknown argument
    except SystemExit as exit_:  # --help (0) or a usage error (2, already printed on one line)
        return exit_.code if isinstance(exit_.code, int) else 2
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*is out of date.*")  # gymnasium, on the deprecated Four-rooms ids
            if args.command == "train":
                args.overrides = overrides
                return int(args.func(args, passthrough) or 0)
            return int(args.func(args) or 0)
    except CLIError as error:
        print(f"sb3-primitives {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
