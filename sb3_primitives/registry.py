"""The package's one algorithm registry: name (``--algo``, rl-zoo3's key, the harness's method) -> class.

The rl-zoo3 launcher (:mod:`sb3_primitives.zoo`), ``sb3-primitives`` (:mod:`sb3_primitives.cli`), the reproduction
harness (:mod:`sb3_primitives.experiments`) and ``benchmarks/`` read it. A new algorithm needs an entry in
:data:`ALGORITHMS` and a ``hyperparams/<name>.yml``.
"""

from __future__ import annotations

import stable_baselines3 as sb3
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_primitives.a2c import PrimitivesA2C
from sb3_primitives.mlsh import MLSHPPO
from sb3_primitives.option_critic import OptionCriticPPO
from sb3_primitives.ppo import PrimitivesPPO
from sb3_primitives.recurrent import RecurrentPrimitivesA2C, RecurrentPrimitivesPPO

#: this package's algorithms
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {
    "primitives_ppo": PrimitivesPPO,
    "primitives_a2c": PrimitivesA2C,
    "recurrent_primitives_ppo": RecurrentPrimitivesPPO,
    "recurrent_primitives_a2c": RecurrentPrimitivesA2C,
    "option_critic_ppo": OptionCriticPPO,
    "mlsh_ppo": MLSHPPO,
}
#: the stock SB3 algorithms the baselines use (rl-zoo3's names)
STOCK_ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"ppo": sb3.PPO, "a2c": sb3.A2C}
#: a method family of the harness and its base algorithm (``"ppo"`` / ``"a2c"``) -> a name of the registry
_FAMILY_NAMES = {
    "primitives": "primitives_{algo}",
    "recurrent": "recurrent_primitives_{algo}",
    "option_critic": "option_critic_ppo",
    "mlsh": "mlsh_ppo",
}


def get_algorithm(name: str) -> type[BaseAlgorithm]:
    """
    :param name: A key of :data:`ALGORITHMS` or :data:`STOCK_ALGORITHMS`
    :return: its class
    """
    classes = {**ALGORITHMS, **STOCK_ALGORITHMS}
    if name not in classes:
        raise ValueError(f"algo must be one of {sorted(classes)}, got {name!r}")
    return classes[name]


def algorithm_name(family: str, algo: str) -> str:
    """
    :param family: ``"primitives"``, ``"recurrent"``, ``"option_critic"``, ``"mlsh"``, or any other (a flat baseline)
    :param algo: The base algorithm, ``"ppo"`` or ``"a2c"``
    :return: the registry's name of that family's algorithm (the base algorithm itself for a flat baseline)
    """
    if algo not in STOCK_ALGORITHMS:
        raise ValueError(f"algo must be one of {sorted(STOCK_ALGORITHMS)}, got {algo!r}")
    return _FAMILY_NAMES.get(family, "{algo}").format(algo=algo)


__all__ = ["ALGORITHMS", "STOCK_ALGORITHMS", "algorithm_name", "get_algorithm"]
