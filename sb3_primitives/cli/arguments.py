"""The command-line options several commands share (``--env``, ``--seed``, ...; ``eval`` and ``record``'s model options)."""

from __future__ import annotations

import argparse
from typing import Any

from sb3_primitives.cli.algos import zoo
from sb3_primitives.cli.envs import VECNORMALIZE_FILE, check_env_id, import_gym_packages
from sb3_primitives.cli.errors import at_least


def common_arguments(parser: argparse.ArgumentParser, num_threads: int = -1, threads_why: str = "") -> None:
    """
    Add ``--env``, ``--seed``, ``--device``, ``--num-threads`` and ``--gym-packages`` (read by :func:`setup`).

    :param parser: A command's parser
    :param num_threads: The default of ``--num-threads``
    :param threads_why: Why that default, for the help (``": ..."``)
    """
    parser.add_argument("--env", required=True, help="gymnasium env id (the paper's: Primitives-*)")
    parser.add_argument("--seed", type=at_least(0), default=0, help="random seed")
    parser.add_argument("--device", default="auto", help="torch device")
    parser.add_argument(
        "--num-threads",
        type=int,
        default=num_threads,
        help=f"torch threads (-1: torch's default; default {num_threads}{threads_why})",
    )
    parser.add_argument("--gym-packages", nargs="*", default=[], help="modules to import that register more env ids")


def add_model(parser: Any, required: bool) -> None:
    """Add ``--model`` (a model zip or a run folder) to ``parser`` or to a group of it."""
    kwargs: dict[str, Any] = {"required": True} if required else {"default": None}
    parser.add_argument("--model", **kwargs, help="saved model (.zip) or a run folder (<run>/<env>.zip)")


def add_algo(parser: argparse.ArgumentParser) -> None:
    """Add ``--algo`` of a saved model (default: detected)."""
    parser.add_argument("--algo", default=None, help="algorithm (default: from the run's args.yml or the model)")


def add_vecnormalize(parser: argparse.ArgumentParser, what: str = "VecNormalize statistics", more: str = "") -> None:
    """
    Add ``--vecnormalize PATH`` (default: the file beside the model, :func:`~sb3_primitives.cli.envs.vecnormalize_beside`).

    :param parser: A command's parser
    :param what: The start of the help
    :param more: The end of the help's parenthesis
    """
    parser.add_argument(
        "--vecnormalize",
        default=None,
        metavar="PATH",
        help=f"{what} (default: a {VECNORMALIZE_FILE} beside the model or in <env id>/ beside it{more})",
    )


def add_mode(parser: argparse.ArgumentParser, deterministic: str, stochastic: str) -> None:
    """
    Add ``--deterministic`` / ``--stochastic`` (``args.deterministic``; None: :func:`acting_mode` decides).

    :param parser: A command's parser
    :param deterministic: The help of ``--deterministic``
    :param stochastic: The help of ``--stochastic``
    """
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--deterministic", dest="deterministic", action="store_true", default=None, help=deterministic)
    mode.add_argument("--stochastic", dest="deterministic", action="store_false", help=stochastic)


def setup(args: argparse.Namespace) -> None:
    """Import ``--gym-packages``, check ``--env`` and set torch's threads (``--num-threads``)."""
    import_gym_packages(args.gym_packages)
    check_env_id(args.env)
    if args.num_threads > 0:
        import torch as th

        th.set_num_threads(args.num_threads)


def acting_mode(args: argparse.Namespace) -> bool:
    """:return: whether to act deterministically: ``--deterministic`` / ``--stochastic``, else the env's default (rl-zoo3)."""
    if args.deterministic is not None:
        return args.deterministic
    return zoo().deterministic_eval_default(args.env)


__all__ = ["acting_mode", "add_algo", "add_mode", "add_model", "add_vecnormalize", "common_arguments", "setup"]
