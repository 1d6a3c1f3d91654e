"""The ``sb3-primitives`` parser (each sub-command's module adds it with ``register(subparsers)``) and :func:`main`."""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence

from sb3_primitives.cli import evaluate, plot, record, reproduce, train
from sb3_primitives.cli.errors import ArgumentParser, CLIError, say

#: the sub-commands, in the order of ``--help``
COMMANDS = (train, evaluate, record, plot, reproduce)


def build_parser() -> argparse.ArgumentParser:
    """:return: the ``sb3-primitives`` parser (sub-commands set ``func``); its usage errors are one line."""
    parser = ArgumentParser(
        prog="sb3-primitives",
        description="Train and evaluate competitive information-constrained primitives (Goyal et al., ICLR 2020) "
        "from rl-zoo3-style yaml files.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True)  # sub-parsers are ArgumentParser too
    for command in COMMANDS:
        command.register(subparsers)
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
        rest, overrides = train.split_overrides(argv[1:])
        argv = [argv[0], *rest]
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
        say(args.command, f"error: {error}")
        return 2


__all__ = ["COMMANDS", "build_parser", "main"]
