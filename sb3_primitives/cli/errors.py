"""
The errors of ``sb3-primitives``, in one place: :class:`CLIError` (an error the user can fix: one line on stderr,
exit code 2), the parser class whose usage errors are one line too, and the helpers that phrase the messages.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any, NoReturn, TypeVar

import yaml

from sb3_primitives.common.checks import OptionError, check_int

T = TypeVar("T")


class CLIError(Exception):
    """An error the user can fix: printed as one line on stderr, exit code 2."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser, its usage errors on one line (``prog: error: message``) with exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def say(command: str, message: str) -> None:
    """Print ``sb3-primitives <command>: <message>`` on stderr (errors and warnings are said this way)."""
    print(f"sb3-primitives {command}: {message}", file=sys.stderr)


def warn(command: str, message: str) -> None:
    """Print ``sb3-primitives <command>: warning: <message>`` on stderr."""
    say(command, f"warning: {message}")


def short(error: BaseException, limit: int = 160) -> str:
    """:return: the first line of an exception's message, at most ``limit`` characters."""
    lines = str(error).strip().splitlines()
    text = lines[0] if lines else type(error).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def yaml_hint(value: Any) -> str:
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


def checked(check: Callable[..., T], name: str, value: Any, *args: Any, where: str = "", **kwargs: Any) -> T:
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
        raise CLIError(f"{where}{error}{yaml_hint(value)}") from None


def at_least(minimum: int) -> Callable[[str], int]:
    """:return: an argparse ``type``: an integer >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            return check_int("the value", int(text), minimum=minimum)
        except (ValueError, OptionError):
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}") from None

    return parse


__all__ = ["ArgumentParser", "CLIError", "at_least", "checked", "say", "short", "warn", "yaml_hint"]
