"""Argument checks shared by the env constructors (clear ``ValueError`` / ``TypeError`` messages)."""

from __future__ import annotations

from typing import Any

import numpy as np


def is_int(value: Any) -> bool:
    """True for Python / NumPy integers, False for bools."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def is_number(value: Any) -> bool:
    """True for Python / NumPy reals, False for bools."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def check_positive_int(name: str, value: Any) -> int:
    """
    :param name: argument name, for the message
    :param value: the argument
    :return: ``int(value)``
    :raises ValueError: unless ``value`` is an int >= 1
    """
    if not is_int(value) or value < 1:
        raise ValueError(f"{name} must be a positive int, got {value!r}")
    return int(value)
