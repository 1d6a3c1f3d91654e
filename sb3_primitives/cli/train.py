"""
``sb3-primitives train``: rl-zoo3's training (``ExperimentManager``, through
:class:`~sb3_primitives.zoo.PrimitivesExperimentManager`). This module checks the command line and the yaml entry
first (so that a mistake is one line, not a traceback) and translates its short flags and ``key=value`` overrides
into rl-zoo3's; every other rl-zoo3 ``train`` option is passed through.
"""

from __future__ import annotations

import argparse
import re
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sb3_primitives.cli.algos import get_algo_class, zoo
from sb3_primitives.cli.arguments import common_arguments
from sb3_primitives.cli.envs import check_env_id, import_gym_packages, make_env
from sb3_primitives.cli.errors import CLIError, at_least, say, short
from sb3_primitives.cli.hyperparams import (
    check_model_builds,
    default_config,
    load_hyperparams,
    parse_overrides,
    prepare_hyperparams,
)
from sb3_primitives.cli.models import DETECTABLE, algo_of, detect_algo, load_model, read_model_zip
from sb3_primitives.registry import ALGORITHMS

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
    if args.config is None and args.algo in ALGORITHMS:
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
    launcher = zoo()
    _check_passthrough(passthrough)
    import_gym_packages(args.gym_packages)
    check_env_id(args.env)
    get_algo_class(args.algo)
    if args.resume is not None:  # the zip, its algorithm (rl-zoo3 asserts a `.zip` that exists, then loads it)
        raw = read_model_zip(args.resume)
        if not str(args.resume).endswith(".zip"):
            raise CLIError(f"--resume {args.resume!r}: the model file must end in .zip (rl-zoo3's rule)")
        detected = detect_algo(args.resume, args.env) or algo_of(raw)
        name = repr(str(args.resume))
        if detected is not None and detected != args.algo and {detected, args.algo} <= set(DETECTABLE):
            raise CLIError(f"{name} is a {detected} model, not --algo {args.algo}")
        if detected is None and args.algo in DETECTABLE:
            raise CLIError(f"{name} was saved by an algorithm other than {args.algo}")
    config = Path(args.config) if args.config is not None else default_config(args.algo)
    if args.config is None and not config.is_file():
        return  # an rl-zoo3 algorithm with rl-zoo3's own yaml: rl-zoo3 reads and checks it
    hyperparams = load_hyperparams(args.algo, args.env, config)
    overrides = parse_overrides(args.overrides)
    sources = dict.fromkeys(hyperparams, f"in {str(config)!r}, entry {args.env!r}")
    sources.update({key: f"in the override {key}={value!r}" for key, value in overrides.items()})
    if "policy_kwargs" in overrides and "policy_kwargs" in hyperparams:  # an override updates the yaml's dict
        overrides["policy_kwargs"] = launcher._merge_policy_kwargs(hyperparams["policy_kwargs"], overrides["policy_kwargs"])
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
        raise CLIError(f"cannot create the log folder {str(args.log_dir)!r}: {short(error)}") from None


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
            say("train", f"removed the run folder {folder} (the run failed before training)")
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
        zoo().main([*argv, "--verbose", str(args.verbose)])  # an error while training keeps its traceback
    except BaseException:
        _remove_failed_runs(algo_folder, before)
        if made_log_dir and log_dir.is_dir() and not any(log_dir.iterdir()):
            log_dir.rmdir()
        raise
    return 0


def split_overrides(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """
    :param argv: The arguments after ``train``
    :return: ``(the other arguments, the key=value overrides)``: the overrides may stand anywhere among rl-zoo3's options
    """
    return [arg for arg in argv if not _OVERRIDE.match(arg)], [arg for arg in argv if _OVERRIDE.match(arg)]


def register(subparsers: Any) -> None:
    """Add ``train`` to the ``sb3-primitives`` parser (``subparsers``: what ``add_subparsers`` returned)."""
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
    common_arguments(train)
    train.add_argument("--algo", required=True, help="algorithm: this package's (primitives_ppo, ...) or rl-zoo3's")
    train.add_argument("--config", default=None, help="yaml file (= -conf; default: the packaged hyperparams/<algo>.yml)")
    train.add_argument(
        "--timesteps", "-n", type=at_least(1), default=None, help="override n_timesteps (= rl-zoo3's -n / --n-timesteps)"
    )
    train.add_argument("--n-envs", type=at_least(1), default=None, help="override n_envs (= -params n_envs:N)")
    train.add_argument("--log-dir", default=None, help="root of the run folders (= -f; default logs)")
    train.add_argument("--resume", default=None, metavar="PATH", help="continue training a saved model .zip (= -i)")
    train.add_argument("--eval-envs", type=at_least(1), default=None, help="evaluation envs (= --n-eval-envs)")
    train.add_argument("--progress-bar", action="store_true", default=False, help="progress bar (= -P)")
    train.add_argument("--verbose", type=at_least(0), default=1, help="0: no logger table, no evaluation lines")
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


__all__ = ["TRAIN_ALIASES", "register", "run_train", "split_overrides", "zoo_train_argv"]
