"""What one run is: an (experiment, method, seed) with its protocol (:class:`RunSpec`), and the seeds derived from it.

Re-exported by :mod:`sb3_primitives.experiments.runner`, which runs them.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sb3_primitives.common.checks import OptionError, check_int
from sb3_primitives.experiments.definitions import METHODS, Experiment, Protocol, check_methods, get_experiment


def derived_seed(*parts: int) -> int:
    """:return: A seed in ``[0, 2**31)`` from integers (``numpy.random.SeedSequence``: distinct tuples, distinct seeds)"""
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0] % (2**31))


@dataclass(frozen=True)
class RunSpec:
    """
    One run.

    :param experiment: The experiment's definition
    :param method: A name of :data:`~sb3_primitives.experiments.definitions.METHODS`
    :param seed: The seed
    :param protocol: Budget and evaluation protocol
    """

    experiment: Experiment
    method: str
    seed: int
    protocol: Protocol

    def __post_init__(self) -> None:
        check_methods(self.experiment, [self.method])
        check_int("seed", self.seed, minimum=0)

    def folder(self, out: str | os.PathLike) -> Path:
        return Path(out) / self.experiment.name / self.method / f"seed_{self.seed}"

    def config(self) -> dict[str, Any]:
        """:return: What the run's results depend on (``config.json``)"""
        return json.loads(
            json.dumps(
                dict(
                    experiment=self.experiment.to_dict(),
                    method=asdict(METHODS[self.method]),
                    seed=self.seed,
                    protocol=asdict(self.protocol),
                ),
                default=str,
            )
        )


def make_specs(
    experiment: str | Experiment, methods: Sequence[str] | None, seeds: Sequence[int], protocol: Protocol
) -> list[RunSpec]:
    """:return: One :class:`RunSpec` per (method, seed); methods default to the experiment's ``default_methods``"""
    exp = get_experiment(experiment) if isinstance(experiment, str) else experiment
    methods = check_methods(exp, list(exp.default_methods) if methods is None else list(methods))
    if isinstance(seeds, (str, int)) or not len(seeds):
        raise OptionError(f"seeds must be a non-empty list of integers >= 0, got {seeds!r}")
    seeds = [check_int("seeds", s, minimum=0) for s in seeds]
    if len(set(seeds)) != len(seeds):
        raise OptionError(f"seeds must not repeat, got {list(seeds)}")
    return [RunSpec(exp, method, seed, protocol) for method in methods for seed in seeds]


__all__ = ["RunSpec", "derived_seed", "make_specs"]
