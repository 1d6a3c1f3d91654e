"""One family of option checks for the whole package.

Every public option is checked here, with one rule set: a bool must be a bool (``'False'`` and ``1`` are refused),
numbers may be Python or NumPy scalars (``np.float32(0.5)`` is accepted) and must be finite, ranges are stated in the
message, sequences may be lists, tuples or 1-D integer arrays. A refused option raises :class:`OptionError`, which is
both a ``ValueError`` and a ``TypeError`` (so existing ``except`` clauses of either kind keep working); its message
names the argument, what is allowed and what was given.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np


class OptionError(ValueError, TypeError):
    """A refused option (``ValueError`` and ``TypeError``); the message names the argument and what is allowed."""


T = TypeVar("T")


def _range_text(minimum: float | None, maximum: float | None, min_inclusive: bool, max_inclusive: bool) -> str:
    parts = []
    if minimum is not None:
        parts.append(f"{'>=' if min_inclusive else '>'} {minimum:g}")
    if maximum is not None:
        parts.append(f"{'<=' if max_inclusive else '<'} {maximum:g}")
    return " and ".join(parts)


def check_bool(name: str, value: Any) -> bool:
    """
    :param name: The argument's name (for the message)
    :param value: ``True`` / ``False`` (or a NumPy bool)
    :return: ``bool(value)``
    """
    if not isinstance(value, (bool, np.bool_)):
        raise OptionError(f"{name} must be a bool (True or False), got {value!r}")
    return bool(value)


def check_int(name: str, value: Any, minimum: int | None = None, maximum: int | None = None) -> int:
    """
    :param name: The argument's name
    :param value: A Python or NumPy integer (not a bool)
    :param minimum: Smallest allowed value (inclusive), or None
    :param maximum: Largest allowed value (inclusive), or None
    :return: ``int(value)``
    """
    allowed = _range_text(minimum, maximum, True, True)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise OptionError(f"{name} must be an integer{' ' + allowed if allowed else ''}, got {value!r}")
    if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        raise OptionError(f"{name} must be an integer {allowed}, got {value!r}")
    return int(value)


def check_float(
    name: str,
    value: Any,
    minimum: float | None = None,
    maximum: float | None = None,
    min_inclusive: bool = True,
    max_inclusive: bool = True,
) -> float:
    """
    :param name: The argument's name
    :param value: A finite Python or NumPy number (not a bool)
    :param minimum: Lower bound, or None
    :param maximum: Upper bound, or None
    :param min_inclusive: Whether ``minimum`` itself is allowed
    :param max_inclusive: Whether ``maximum`` itself is allowed
    :return: ``float(value)``
    """
    allowed = _range_text(minimum, maximum, min_inclusive, max_inclusive)
    what = f"a finite number{' ' + allowed if allowed else ''}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise OptionError(f"{name} must be {what}, got {value!r}")
    result = float(value)
    if not math.isfinite(result):
        raise OptionError(f"{name} must be {what}, got {value!r}")
    if minimum is not None and (result < minimum or (not min_inclusive and result == minimum)):
        raise OptionError(f"{name} must be {what}, got {value!r}")
    if maximum is not None and (result > maximum or (not max_inclusive and result == maximum)):
        raise OptionError(f"{name} must be {what}, got {value!r}")
    return result


def check_choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """
    :param name: The argument's name
    :param value: One of ``choices``
    :param choices: The allowed strings
    :return: ``value``
    """
    if not isinstance(value, str) or value not in choices:
        raise OptionError(f"{name} must be one of {tuple(choices)}, got {value!r}")
    return value


def check_int_list(name: str, value: Any, minimum: int | None = None, allow_none: bool = False) -> list[int]:
    """
    :param name: The argument's name
    :param value: A list, tuple or 1-D integer array of integers (not bools)
    :param minimum: Smallest allowed entry, or None
    :param allow_none: Whether None stands for the empty list
    :return: The entries as a list of ints
    """
    if value is None and allow_none:
        return []
    bound = f" >= {minimum}" if minimum is not None else ""
    if isinstance(value, np.ndarray):
        if value.ndim != 1 or not np.issubdtype(value.dtype, np.integer):
            raise OptionError(f"{name} must be a list of integers{bound}, got an array of {value.dtype} {value.shape}")
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise OptionError(f"{name} must be a list of integers{bound}, got {value!r}")
    for entry in value:
        if isinstance(entry, (bool, np.bool_)) or not isinstance(entry, (int, np.integer)):
            raise OptionError(f"{name} must be a list of integers{bound}, got the entry {entry!r} in {value!r}")
        if minimum is not None and entry < minimum:
            raise OptionError(f"{name} must be a list of integers{bound}, got the entry {entry!r} in {value!r}")
    return [int(entry) for entry in value]


def check_indices(name: str, value: Any, n: int, allow_repeats: bool = False) -> list[int]:
    """
    Primitive indices: one integer, or a list / tuple / 1-D integer array of them, each in ``[0, n)``.

    :param name: The argument's name
    :param value: The indices
    :param n: Number of primitives
    :param allow_repeats: Whether an index may appear more than once
    :return: The indices as a list of ints
    """
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        value = [value]
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = [value.item()]
    indices = check_int_list(name, value)
    for index in indices:
        if not 0 <= index < n:
            raise OptionError(f"{name}: primitive index {index} is out of range, allowed 0..{n - 1}")
    if not allow_repeats and len(set(indices)) != len(indices):
        raise OptionError(f"{name} must not repeat a primitive, got {indices}")
    return indices


def check_optional(check: Callable[..., T], name: str, value: Any, *args: Any, **kwargs: Any) -> T | None:
    """
    None, or a value that ``check`` accepts: ``check_optional(check_int, "seed", seed, minimum=0)``.

    :param check: One of the ``check_*`` functions
    :param name: The argument's name
    :param value: The value (None passes)
    :param args: More arguments of ``check``
    :param kwargs: Keyword arguments of ``check``
    :return: None, or what ``check`` returns
    """
    if value is None:
        return None
    try:
        return check(name, value, *args, **kwargs)
    except OptionError as error:
        prefix = f"{name} must be "
        message = str(error)
        raise OptionError(message.replace(prefix, prefix + "None or ", 1) if message.startswith(prefix) else message) from None


__all__ = [
    "OptionError",
    "check_bool",
    "check_choice",
    "check_float",
    "check_indices",
    "check_int",
    "check_int_list",
    "check_optional",
]
