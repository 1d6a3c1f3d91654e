"""
The yaml entries of ``train`` (rl-zoo3's format: top-level keys are env ids) and their ``key=value`` overrides,
checked the way the algorithm will read them, so that a mistake is one line naming the file, the entry and the key.
"""

from __future__ import annotations

import ast
import difflib
import functools
import importlib
import importlib.util
import inspect
import math
import os
import re
import types
import typing
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from sb3_primitives.cli.algos import get_algo_class
from sb3_primitives.cli.errors import CLIError, checked, short, yaml_hint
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


def default_config(algo: str) -> Path:
    """:return: the packaged yaml of ``algo`` (``sb3_primitives/hyperparams/<algo>.yml``)."""
    return Path(__file__).resolve().parents[1] / "hyperparams" / f"{algo}.yml"


def read_yaml(path: Path, what: str) -> Any:
    """:return: the yaml document in ``path``; a missing, unreadable or malformed file is a :class:`CLIError`."""
    if not path.is_file():
        raise CLIError(f"{what} {str(path)!r} not found")
    try:
        with open(path) as file:
            return yaml.safe_load(file)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        problem = getattr(error, "problem", None) or short(error)
        raise CLIError(f"{what} {str(path)!r} is not valid yaml{at}: {problem}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise CLIError(f"cannot read {what} {str(path)!r}: {short(error)}") from None


def load_hyperparams(algo: str, env_id: str, config: str | os.PathLike | None = None) -> dict[str, Any]:
    """
    Read the yaml entry of ``env_id`` (rl-zoo3 format: top-level keys are env ids).

    :param algo: Algorithm name (picks the packaged yaml when ``config`` is None)
    :param env_id: Gymnasium id
    :param config: A yaml file, or None for the packaged one
    :return: A copy of the entry
    """
    path = Path(config) if config is not None else default_config(algo)
    entries = read_yaml(path, "config file")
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
        raise CLIError(f"{where}cannot evaluate {key}={text!r}: {type(error).__name__}: {short(error)}") from None


def _schedule(key: str, value: Any, where: str = "") -> Any:
    """rl-zoo3 schedules: ``lin_<x>`` decays linearly from x to 0 over training; a number is a constant."""
    from stable_baselines3.common.utils import LinearSchedule

    bad = f"{where}bad {key} {value!r}: use a finite number or a linear schedule 'lin_<initial value>'{yaml_hint(value)}"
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


def env_wrapper_class(spec: Any, where: str) -> Any:
    """:return: rl-zoo3's ``get_wrapper_class`` of an ``env_wrapper`` entry (``where``: its source, for the message)."""
    if importlib.util.find_spec("rl_zoo3") is None:
        raise CLIError(f"{where}env_wrapper needs rl-zoo3 (pip install 'sb3-primitives[zoo]')")
    from rl_zoo3.utils import get_wrapper_class

    try:
        return get_wrapper_class({"env_wrapper": spec})
    except Exception as error:  # a module or class that does not exist, a malformed entry
        raise CLIError(f"{where}bad env_wrapper {spec!r}: {type(error).__name__}: {short(error)}") from None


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
        "n_envs": checked(check_int, "n_envs", params.pop("n_envs", 1), minimum=1, where=where("n_envs")),
        "n_timesteps": params.pop("n_timesteps", None),
        "env_kwargs": params.pop("env_kwargs", None) or {},
        "wrapper_class": None,
    }
    n_timesteps = settings["n_timesteps"]
    if isinstance(n_timesteps, float) and n_timesteps.is_integer():  # rl-zoo3's `n_timesteps: !!float 1e6`
        n_timesteps = int(n_timesteps)
    if n_timesteps is not None:
        settings["n_timesteps"] = checked(check_int, "n_timesteps", n_timesteps, minimum=1, where=where("n_timesteps"))
    if not isinstance(settings["env_kwargs"], dict):
        raise CLIError(f"{where('env_kwargs')}bad env_kwargs {settings['env_kwargs']!r}: must be a mapping")
    if "env_wrapper" in params:
        settings["wrapper_class"] = env_wrapper_class(params.pop("env_wrapper"), where("env_wrapper"))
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
                params[key] = checked(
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
        message = short(error, limit=240)
        sources = sources or {}
        named = [key for key in sorted(algo_kwargs.get("policy_kwargs") or {}, key=str) if re.search(rf"\b{key}\b", message)]
        key = "policy_kwargs" if named else next((k for k in algo_kwargs if re.search(rf"\b{k}\b", message)), None)
        where = f"{sources[key]}: " if key in sources else ""
        what = "bad policy_kwargs: " if named else "" if isinstance(error, OptionError) else f"{algo} refuses these values: "
        kind = "" if isinstance(error, OptionError) else f"{type(error).__name__}: "
        raise CLIError(f"{where}{what}{kind}{message}") from None


__all__ = [
    "SCHEDULE_KEYS",
    "STRING_KEYS",
    "ZOO_KEYS",
    "check_model_builds",
    "default_config",
    "env_wrapper_class",
    "load_hyperparams",
    "parse_overrides",
    "policy_arguments",
    "prepare_hyperparams",
    "read_yaml",
]
