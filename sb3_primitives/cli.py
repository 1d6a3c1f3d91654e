"""
The ``sb3-primitives`` command: ``train``, ``eval`` (and ``plot``, from :mod:`sb3_primitives.plots`).

Hyperparameters come from rl-zoo3-style yaml files (``sb3_primitives/hyperparams/<algo>.yml``, one entry per env id;
see ``hyperparams/README.md``), with ``key=value`` overrides on the command line::

    sb3-primitives train --algo primitives_ppo --env Primitives-FourRooms-v0 --log-dir logs/fr0 n_epochs=10
    sb3-primitives eval --env Primitives-FourRooms-v0 --model logs/fr0/model.zip --episodes 500 --json

Errors a user can fix (unknown env id, missing yaml entry, bad override, wrong model file) are one line on stderr
and exit code 2.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import importlib
import importlib.util
import inspect
import json
import os
import re
import sys
import warnings
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import yaml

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


class CLIError(Exception):
    """An error the user can fix: printed as one line on stderr, exit code 2."""


# --- algorithms, configs, overrides ---------------------------------------------------------------------------------
def get_algo_class(algo: str) -> type:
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


def load_hyperparams(algo: str, env_id: str, config: str | os.PathLike | None = None) -> dict[str, Any]:
    """
    Read the yaml entry of ``env_id`` (rl-zoo3 format: top-level keys are env ids).

    :param algo: Algorithm name (picks the packaged yaml when ``config`` is None)
    :param env_id: Gymnasium id
    :param config: A yaml file, or None for the packaged one
    :return: A copy of the entry
    """
    path = Path(config) if config is not None else default_config(algo)
    if not path.is_file():
        raise CLIError(f"config file {str(path)!r} not found")
    try:
        with open(path) as file:
            entries = yaml.safe_load(file)
    except yaml.YAMLError as error:
        raise CLIError(f"config file {str(path)!r} is not valid yaml: {str(error).splitlines()[0]}") from None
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
        except (ValueError, SyntaxError):
            if key not in STRING_KEYS:
                raise CLIError(
                    f"bad override {item!r}: the value must be a Python literal (a number, 'text', [..], {{..}}, True)"
                ) from None
            value = text
        overrides[key] = value
    return overrides


def _eval_string(key: str, text: str) -> Any:
    """Evaluate a policy_kwargs string like rl-zoo3 (in a namespace with ``nn`` and ``th``; builtins available)."""
    import torch as th
    from torch import nn

    namespace: dict[str, Any] = {"nn": nn, "th": th, "sb3_primitives": importlib.import_module("sb3_primitives")}
    try:
        return eval(text, namespace)
    except Exception as error:
        raise CLIError(f"cannot evaluate {key}={text!r}: {type(error).__name__}: {error}") from None


def _schedule(key: str, value: Any) -> Any:
    """rl-zoo3 schedules: ``lin_<x>`` decays linearly from x to 0 over training; a number is a constant."""
    from stable_baselines3.common.utils import LinearSchedule

    if isinstance(value, str):
        match = re.fullmatch(r"lin_([0-9.eE+-]+)", value.strip())
        if match is None:
            raise CLIError(f"bad {key} {value!r}: use a number or a linear schedule 'lin_<initial value>'")
        try:
            initial = float(match.group(1))
        except ValueError:
            raise CLIError(f"bad {key} {value!r}: use a number or a linear schedule 'lin_<initial value>'") from None
        return LinearSchedule(initial, 0.0, 1.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CLIError(f"bad {key} {value!r}: use a number or a linear schedule 'lin_<initial value>'")
    return float(value)


def prepare_hyperparams(algo: str, hyperparams: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """
    Turn a yaml entry into the algorithm's keyword arguments and the env settings (as rl-zoo3's ExperimentManager).

    :param algo: Algorithm name
    :param hyperparams: The entry (with overrides applied)
    :return: ``(algo_kwargs, env_settings)``; ``env_settings`` has ``n_envs``, ``n_timesteps``, ``env_kwargs``,
        ``wrapper_class``
    """
    cls = get_algo_class(algo)
    params = dict(hyperparams)
    for key in ZOO_ONLY_KEYS:
        if key in params:
            raise CLIError(f"hyperparameter {key!r} is handled by the rl-zoo3 launcher only (python -m sb3_primitives.zoo)")
    command_line = {"seed": "--seed", "device": "--device", "verbose": "--verbose", "tensorboard_log": "--log-dir"}
    for key, option in command_line.items():
        if key in params:
            raise CLIError(f"{key!r} is set on the command line: use {option}")
    accepted = set(inspect.signature(cls.__init__).parameters) - {"self", "env"}
    unknown = sorted(set(params) - accepted - set(ZOO_KEYS))
    if unknown:
        close = difflib.get_close_matches(unknown[0], sorted(accepted | set(ZOO_KEYS)), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise CLIError(f"unknown hyperparameter {unknown[0]!r} for {algo}{hint}")
    settings: dict[str, Any] = {
        "n_envs": params.pop("n_envs", 1),
        "n_timesteps": params.pop("n_timesteps", None),
        "env_kwargs": params.pop("env_kwargs", None) or {},
        "wrapper_class": None,
    }
    if not isinstance(settings["n_envs"], int) or isinstance(settings["n_envs"], bool) or settings["n_envs"] < 1:
        raise CLIError(f"bad n_envs {settings['n_envs']!r}: must be an integer >= 1")
    if not isinstance(settings["env_kwargs"], dict):
        raise CLIError(f"bad env_kwargs {settings['env_kwargs']!r}: must be a mapping")
    if "env_wrapper" in params:
        if importlib.util.find_spec("rl_zoo3") is None:
            raise CLIError("env_wrapper needs rl-zoo3 (pip install 'sb3-primitives[zoo]')")
        from rl_zoo3.utils import get_wrapper_class

        try:
            settings["wrapper_class"] = get_wrapper_class({"env_wrapper": params.pop("env_wrapper")})
        except (ImportError, AttributeError, ValueError) as error:
            raise CLIError(f"bad env_wrapper: {error}") from None
    if isinstance(params.get("policy_kwargs"), str):
        params["policy_kwargs"] = _eval_string("policy_kwargs", params["policy_kwargs"])
    if "policy_kwargs" in params and not isinstance(params["policy_kwargs"], dict):
        raise CLIError(f"bad policy_kwargs {params['policy_kwargs']!r}: must be a dict")
    for key in SCHEDULE_KEYS:
        if key in params:
            params[key] = _schedule(key, params[key])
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
    from stable_baselines3.common.env_util import make_vec_env

    try:
        return make_vec_env(
            env_id, n_envs=n_envs, seed=seed, env_kwargs=settings["env_kwargs"], wrapper_class=settings["wrapper_class"]
        )
    except ImportError as error:
        raise CLIError(f"env {env_id!r} needs a missing package: {error}") from None
    except TypeError as error:
        raise CLIError(f"bad env_kwargs for {env_id!r}: {error}") from None
    except ValueError as error:  # an env argument or a wrapper refused
        raise CLIError(f"cannot make {env_id!r} with these env_kwargs / env_wrapper: {error}") from None


# --- saved models ----------------------------------------------------------------------------------------------
def detect_algo(path: str | os.PathLike) -> str | None:
    """
    Tell which of :data:`ALGOS` saved a model zip, from its ``data`` (no torch load).

    :param path: The ``.zip``
    :return: The algorithm name, or None for another algorithm
    """
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, OSError):
        raise CLIError(f"{str(path)!r} is not a Stable-Baselines3 model zip") from None
    policy_module = data.get("policy_class", {}).get("__module__", "") if isinstance(data.get("policy_class"), dict) else ""
    primitives = "beta_ind" in data or str(policy_module).startswith("sb3_primitives")
    if "clip_range" in data and "n_epochs" in data:
        return "primitives_ppo" if primitives else "ppo"
    if "n_steps" in data and "gae_lambda" in data and "n_epochs" not in data:
        return "primitives_a2c" if primitives else "a2c"
    return None


def load_model(path: str | os.PathLike, algo: str | None, env=None, device: str = "auto", train: bool = False, **changes: Any):
    """
    Load a saved model, checking its algorithm and, with ``env``, its spaces (before loading the weights).

    :param path: The ``.zip``
    :param algo: The expected algorithm, or None to detect it
    :param env: The env it will run on (checked against the saved spaces)
    :param device: Torch device
    :param train: Attach ``env`` to the model to continue training (any number of envs)
    :param changes: Attributes to change on load (SB3's ``load(**kwargs)``, e.g. ``learning_rate``)
    :return: ``(model, algo)``
    """
    from stable_baselines3.common.save_util import json_to_data

    if not Path(path).is_file():
        raise CLIError(f"model file {str(path)!r} not found")
    detected = detect_algo(path)
    if detected is None:
        raise CLIError(f"{str(path)!r} was saved by an algorithm other than {', '.join(ALGOS)}")
    if algo is not None and algo != detected:
        raise CLIError(f"{str(path)!r} is a {detected} model, not --algo {algo}")
    if env is not None:
        with zipfile.ZipFile(path) as archive:
            data = json_to_data(archive.read("data").decode())
        for name in ("observation", "action"):
            saved, current = data.get(f"{name}_space"), getattr(env, f"{name}_space")
            if saved is not None and saved != current:
                raise CLIError(f"{name} space mismatch: {str(path)!r} was trained on {saved}, the env has {current}")
    cls = get_algo_class(detected)
    try:
        model = cls.load(path, env=env if train else None, device=device, print_system_info=False, **changes)
    except ValueError as error:  # e.g. policy_kwargs that differ from the stored ones
        raise CLIError(f"cannot load {str(path)!r} with {sorted(changes)}: {error}") from None
    return model, detected


def env_settings_beside(model_path: str | os.PathLike, env_id: str) -> dict[str, Any]:
    """:return: the env settings from the ``config.yml`` saved next to a model (or from a run folder above a checkpoint)."""
    folder = Path(model_path).resolve().parent
    for candidate in (folder / "config.yml", folder.parent / "config.yml"):
        if candidate.is_file():
            try:
                with open(candidate) as file:
                    saved = yaml.safe_load(file)
            except yaml.YAMLError:  # e.g. rl-zoo3's own config.yml (python tags): not ours
                continue
            entry = saved.get(env_id) if isinstance(saved, dict) else None
            if isinstance(entry, dict):
                settings = {"env_kwargs": entry.get("env_kwargs") or {}, "wrapper_class": None}
                if entry.get("env_wrapper") is not None:
                    from rl_zoo3.utils import get_wrapper_class

                    settings["wrapper_class"] = get_wrapper_class({"env_wrapper": entry["env_wrapper"]})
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


def _usage_callback(log_dir: Path) -> Any | None:
    """:return: ``sb3_primitives.callbacks.PrimitiveUsageCallback(log_dir=...)`` if that module exists, else None."""
    try:
        module = importlib.import_module("sb3_primitives.callbacks")
    except ModuleNotFoundError as error:
        if error.name == "sb3_primitives.callbacks":
            return None
        raise
    callback_class = getattr(module, "PrimitiveUsageCallback", None)
    return None if callback_class is None else callback_class(log_dir=str(log_dir))


def run_train(args: argparse.Namespace) -> int:
    """``sb3-primitives train``: train from the yaml entry, with checkpoints, evaluation and a final model."""
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.logger import configure

    _import_gym_packages(args.gym_packages)
    check_env_id(args.env)
    if args.num_threads > 0:
        import torch as th

        th.set_num_threads(args.num_threads)
    hyperparams = load_hyperparams(args.algo, args.env, args.config)
    overrides = parse_overrides(args.overrides)
    hyperparams.update(overrides)
    if args.n_envs is not None:
        hyperparams["n_envs"] = args.n_envs
    if args.timesteps is not None:
        hyperparams["n_timesteps"] = args.timesteps
    kwargs, settings = prepare_hyperparams(args.algo, hyperparams)
    n_timesteps = settings["n_timesteps"]
    if n_timesteps is None or int(n_timesteps) < 1:
        raise CLIError(f"no n_timesteps for {args.env!r}: set it in the yaml or pass --timesteps")
    n_timesteps, n_envs = int(n_timesteps), settings["n_envs"]
    log_dir = Path(args.log_dir or f"logs/{args.algo}/{args.env}_{args.seed}")
    log_dir.mkdir(parents=True, exist_ok=True)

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
            raise CLIError(f"invalid hyperparameters for {args.algo} on {args.env}: {error}") from None
    model.set_logger(configure(str(log_dir), _logger_formats()))

    # the config actually used: a yaml entry that `--config` reads back (plus where it came from)
    used = _plain(hyperparams)
    used["n_timesteps"] = n_timesteps
    source = f"config: {args.config or default_config(args.algo)}" + (f", resumed from {args.resume}" if args.resume else "")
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
    from sb3_primitives.evaluation import evaluate_success

    _import_gym_packages(args.gym_packages)
    check_env_id(args.env)
    if args.episodes < 1:
        raise CLIError(f"--episodes must be >= 1, got {args.episodes}")
    if args.n_envs < 1:
        raise CLIError(f"--n-envs must be >= 1, got {args.n_envs}")
    if args.num_threads > 0:
        import torch as th

        th.set_num_threads(args.num_threads)
    if not Path(args.model).is_file():
        raise CLIError(f"model file {args.model!r} not found")
    settings = env_settings_beside(args.model, args.env)
    env = make_env(args.env, args.n_envs, args.seed, settings)
    model, algo = load_model(args.model, args.algo, env=env, device=args.device)
    result = evaluate_success(model, env, n_episodes=args.episodes, deterministic=args.deterministic)
    env.close()
    print(f"{algo} on {args.env}, {'deterministic' if args.deterministic else 'stochastic'}, {args.n_envs} envs")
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
            raise CLIError(f"cannot import --gym-packages {module!r}: {error}") from None


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True, help="gymnasium env id (the paper's: Primitives-*)")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--device", default="auto", help="torch device")
    parser.add_argument("--num-threads", type=int, default=-1, help="torch threads (-1: torch's default)")
    parser.add_argument("--gym-packages", nargs="*", default=[], help="modules to import that register more env ids")


def build_parser() -> argparse.ArgumentParser:
    """:return: the ``sb3-primitives`` parser (sub-commands set ``func``)."""
    parser = argparse.ArgumentParser(
        prog="sb3-primitives",
        description="Train and evaluate competitive information-constrained primitives (Goyal et al., ICLR 2020) "
        "from rl-zoo3-style yaml files.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True)

    train = subparsers.add_parser("train", help="train from an rl-zoo3-style yaml entry")
    _common(train)
    train.add_argument("--algo", required=True, choices=list(ALGOS), help="algorithm")
    train.add_argument("--config", default=None, help="yaml file (default: the packaged hyperparams/<algo>.yml)")
    train.add_argument("--timesteps", type=int, default=None, help="override n_timesteps (with --resume: more steps)")
    train.add_argument("--n-envs", type=int, default=None, help="override n_envs")
    train.add_argument("--log-dir", default=None, help="output folder (default logs/<algo>/<env>_<seed>)")
    train.add_argument(
        "--resume",
        default=None,
        metavar="PATH",
        help="continue training a saved model / checkpoint (its own hyperparameters, changed by the key=value overrides)",
    )
    train.add_argument("--save-freq", type=int, default=None, help="checkpoint every N steps (default n_timesteps/5; 0: off)")
    train.add_argument("--eval-freq", type=int, default=None, help="evaluate every N steps (default n_timesteps/10; 0: off)")
    train.add_argument("--eval-episodes", type=int, default=20, help="episodes per evaluation")
    train.add_argument("--eval-envs", type=int, default=5, help="parallel envs for the evaluation")
    train.add_argument("--verbose", type=int, default=1, help="SB3 verbosity")
    train.add_argument("--no-progress-bar", dest="progress_bar", action="store_false", help="no progress bar")
    train.add_argument("overrides", nargs="*", metavar="key=value", help="hyperparameter overrides (Python literals)")
    train.set_defaults(func=run_train)

    evaluate = subparsers.add_parser("eval", help="success rate with a 95%% Wilson interval, episode stats, usage")
    _common(evaluate)
    evaluate.add_argument("--model", required=True, help="saved model (.zip)")
    evaluate.add_argument("--algo", default=None, choices=list(ALGOS), help="expected algorithm (default: detected)")
    evaluate.add_argument("--episodes", type=int, default=500, help="number of episodes (paper: 500)")
    evaluate.add_argument("--n-envs", type=int, default=10, help="parallel envs (paper: 10 processes)")
    mode = evaluate.add_mutually_exclusive_group()
    mode.add_argument("--deterministic", dest="deterministic", action="store_true", default=True, help="(default)")
    mode.add_argument("--stochastic", dest="deterministic", action="store_false", help="sample actions")
    evaluate.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    evaluate.set_defaults(func=run_eval)

    try:  # `plot` lives in sb3_primitives.plots (optional)
        plots = importlib.import_module("sb3_primitives.plots")
    except ModuleNotFoundError as error:
        if error.name != "sb3_primitives.plots":
            raise
    else:
        register: Callable[[Any], None] | None = getattr(plots, "register_cli", None)
        if register is not None:
            register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """
    Entry point of the ``sb3-primitives`` console script and of ``python -m sb3_primitives``.

    :param argv: Arguments (default ``sys.argv[1:]``)
    :return: Exit code (2 for a usage error)
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*is out of date.*")  # gymnasium: v0 ids beside v1 / v2
            return int(args.func(args) or 0)
    except CLIError as error:
        print(f"sb3-primitives {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
