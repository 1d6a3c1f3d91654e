"""The ``--algo`` names: this package's (``sb3_primitives.registry.ALGORITHMS``, the one registry) and rl-zoo3's."""

from __future__ import annotations

import importlib
import types
from typing import TYPE_CHECKING

from sb3_primitives.cli.errors import CLIError, short
from sb3_primitives.registry import ALGORITHMS

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm


def zoo() -> types.ModuleType:
    """:return: :mod:`sb3_primitives.zoo` (rl-zoo3's algorithms and the training path); needs rl-zoo3."""
    try:
        return importlib.import_module("sb3_primitives.zoo")
    except ImportError as error:
        raise CLIError(f"this command needs rl-zoo3 (pip install 'sb3-primitives[zoo]'): {short(error)}") from None


def algorithms() -> dict[str, type[BaseAlgorithm]]:
    """:return: every ``--algo``: ``sb3_primitives.registry.ALGORITHMS`` and rl-zoo3's algorithms (rl-zoo3's table)."""
    return zoo().algorithms()


def get_algo_class(algo: str) -> type[BaseAlgorithm]:
    """
    :param algo: An algorithm name of :func:`algorithms`
    :return: The algorithm class (this package's from the registry, without rl-zoo3)
    """
    if algo in ALGORITHMS:
        return ALGORITHMS[algo]
    registry = algorithms()
    if algo not in registry:
        raise CLIError(f"unknown --algo {algo!r}; choose from {', '.join(registry)}")
    return registry[algo]


__all__ = ["algorithms", "get_algo_class", "zoo"]
