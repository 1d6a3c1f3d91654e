"""One family of option checks for the whole package.

Every public option is checked here, with one rule set: a bool must be a bool (``'False'`` and ``1`` are refused),
numbers may be Python or NumPy scalars (``np.float32(0.5)`` is accepted) and must be finite, ranges are stated in the
message, sequences may be lists, tuples or 1-D integer arrays. A refused option raises :class:`OptionError`, which is
both a ``ValueError`` and a ``TypeError`` (so existing ``except`` clauses of either kind keep working); its message
names the argument, what is allowed and what was given.

The ``check_finite_*`` functions are the rollouts' and updates' checks, shared by every algorithm: a NaN / inf
observation, reward, action, loss term or parameter raises one ``ValueError`` that says what, where (rollout step,
env index) and why it cannot be trained on.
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


# --- non-finite data in a rollout or an update: one ValueError wording for every algorithm -------------------------------
_NAN_HINT = "wrap the env in VecCheckNan to find its cause"


def _bad_envs(array: np.ndarray) -> list[int]:
    """:return: the env indices (first axis) whose entries are not all finite."""
    return np.flatnonzero(~np.isfinite(array.reshape(array.shape[0], -1)).all(axis=1)).tolist() if array.ndim else [0]


def check_finite_observation(obs: Any, what: str, n_step: int, who: str = "the primitives") -> None:
    """
    Fail fast on a NaN / inf observation (float arrays only; a Dict is checked key by key).

    :param obs: The observations of every env (an array, or a dict of arrays)
    :param what: When they were returned (``"after a step"``)
    :param n_step: The rollout step
    :param who: What cannot train on them (in the message)
    :raises ValueError: naming the step and the env indices
    """
    arrays = obs.items() if isinstance(obs, dict) else [(None, obs)]
    for key, array in arrays:
        array = np.asarray(array)
        if np.issubdtype(array.dtype, np.floating) and not np.isfinite(array).all():
            name = f"observation {key!r}" if key is not None else "observation"
            raise ValueError(
                f"the environment returned a non-finite {name} (NaN / inf) {what} at rollout step {n_step}, env index "
                f"{_bad_envs(array)}: {who} cannot train on it ({_NAN_HINT})"
            )


def check_finite_step(obs: Any, rewards: Any, n_step: int, who: str = "the primitives") -> None:
    """
    What every algorithm checks after ``env.step``: the new observations, then the rewards.

    :param obs: The new observations
    :param rewards: The rewards of every env
    :param n_step: The rollout step
    :param who: What cannot train on them (in the message)
    :raises ValueError: on a NaN / inf, naming the step and the env indices
    """
    check_finite_observation(obs, "after a step", n_step, who)
    rewards = np.asarray(rewards, dtype=np.float64)
    if not np.isfinite(rewards).all():
        raise ValueError(
            f"the environment returned a non-finite reward {rewards.tolist()} at rollout step {n_step}, env index "
            f"{_bad_envs(rewards)}: {who} cannot train on it ({_NAN_HINT})"
        )


def check_finite_actions(actions: Any, n_step: int, who: str = "the primitives") -> None:
    """
    What every algorithm checks before ``env.step``: the actions its policy chose.

    :param actions: The actions of every env
    :param n_step: The rollout step
    :param who: Whose policy chose them (in the message)
    :raises ValueError: on a NaN / inf, naming the step and the env indices
    """
    actions = np.asarray(actions)
    if np.issubdtype(actions.dtype, np.floating) and not np.isfinite(actions).all():
        raise ValueError(
            f"the policy returned a non-finite action (NaN / inf) at rollout step {n_step}, env index "
            f"{_bad_envs(actions)}: {who} cannot act on it (its parameters or inputs are not finite)"
        )


def check_finite_losses(terms: dict[str, float], who: str = "") -> None:
    """
    What every algorithm checks before ``loss.backward()``: the terms of its loss.

    :param terms: The loss terms by name (Python floats)
    :param who: Prefix of the message (an algorithm's name), or ""
    :raises ValueError: when one is NaN / inf (the update would make every parameter NaN)
    """
    if not all(math.isfinite(value) for value in terms.values()):
        prefix = f"{who}: " if who else ""
        raise ValueError(f"{prefix}non-finite loss terms {terms}: the update would make every parameter NaN")


def check_finite_parameters(module: Any, who: str) -> None:
    """
    :param module: A ``torch.nn.Module`` (a policy)
    :param who: Its name (in the message)
    :raises ValueError: naming the first parameter that holds a NaN / inf
    """
    for name, parameter in module.named_parameters():
        if not bool(parameter.detach().isfinite().all()):
            raise ValueError(
                f"{who}: non-finite parameter {name!r} (NaN / inf): an earlier update diverged, or the parameters were "
                "set so; reload a checkpoint and lower the learning rate"
            )


__all__ = [
    "OptionError",
    "check_bool",
    "check_choice",
    "check_finite_actions",
    "check_finite_losses",
    "check_finite_observation",
    "check_finite_parameters",
    "check_finite_step",
    "check_float",
    "check_indices",
    "check_int",
    "check_int_list",
    "check_optional",
]
