"""Aggregate statistics over runs (Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice").

Written with NumPy: rliable 1.2 installs but does not import beside pandas 3 (its dependency ``arch`` < 8 fails at
import), so its definitions are followed here:

- scores are a ``(n_runs, n_tasks)`` matrix per method (the tasks of one experiment: its score keys);
- IQM is the mean of the middle half of all ``n_runs * n_tasks`` scores, trimming ``floor(0.25 n)`` from each end
  (``scipy.stats.trim_mean(x, 0.25, axis=None)``, rliable's ``aggregate_iqm``);
- stratified bootstrap: each resample draws, per task, ``n_runs`` runs with replacement from that task's runs;
  the interval is the 2.5 / 97.5 percentiles of the statistic over the resamples (rliable's default "percentile");
- probability of improvement ``P(X > Y)``: per task the Mann-Whitney statistic ``P(x > y) + P(x = y) / 2`` over all
  pairs of runs, averaged over tasks; its interval resamples X's and Y's runs independently, per task.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from sb3_primitives.common.checks import OptionError, check_float, check_int


def _matrix(scores: ArrayLike, name: str = "scores") -> np.ndarray:
    array = np.asarray(scores, dtype=float)
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2 or array.shape[0] < 1 or array.shape[1] < 1:
        raise OptionError(f"{name} must be a (n_runs, n_tasks) array with at least one run, got shape {np.shape(scores)}")
    if not np.all(np.isfinite(array)):
        raise OptionError(f"{name} must be finite, got {array.tolist()}")
    return array


def iqm(scores: ArrayLike) -> float:
    """:return: Interquartile mean of all scores (``floor(n / 4)`` trimmed from each end)"""
    values = np.sort(_matrix(scores).reshape(-1))
    cut = int(0.25 * values.size)
    return float(np.mean(values[cut : values.size - cut]))


def median(scores: ArrayLike) -> float:
    """:return: Median of all scores"""
    return float(np.median(_matrix(scores)))


def mean(scores: ArrayLike) -> float:
    """:return: Mean of all scores"""
    return float(np.mean(_matrix(scores)))


def _resample(scores: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    n_runs, n_tasks = scores.shape
    rows = rng.integers(0, n_runs, size=(n_runs, n_tasks))  # per task (column) its own draw: stratified
    return np.take_along_axis(scores, rows, axis=0)


def bootstrap_ci(
    scores: ArrayLike,
    statistic: Callable[[np.ndarray], float] = iqm,
    reps: int = 2000,
    seed: int = 0,
    confidence: float = 0.95,
) -> tuple[float, float]:
    """
    :param scores: ``(n_runs, n_tasks)``
    :param statistic: A function of a score matrix (:func:`iqm`, :func:`median`, :func:`mean`)
    :param reps: Bootstrap resamples
    :param seed: Seed of the resampling
    :param confidence: Coverage of the interval
    :return: The stratified-bootstrap percentile interval of ``statistic``
    """
    scores = _matrix(scores)
    reps = check_int("reps", reps, minimum=1)
    confidence = check_float("confidence", confidence, minimum=0.0, maximum=1.0, min_inclusive=False, max_inclusive=False)
    rng = np.random.default_rng(seed)
    values = np.array([statistic(_resample(scores, rng)) for _ in range(reps)])
    tail = 100 * (1 - confidence) / 2
    return float(np.percentile(values, tail)), float(np.percentile(values, 100 - tail))


def probability_of_improvement(x: ArrayLike, y: ArrayLike) -> float:
    """:return: ``P(X > Y) + P(X = Y) / 2`` per task over all run pairs, averaged over the tasks"""
    x, y = _matrix(x, "x"), _matrix(y, "y")
    if x.shape[1] != y.shape[1]:
        raise OptionError(f"x and y must have the same tasks (columns), got {x.shape[1]} and {y.shape[1]}")
    greater = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    equal = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float(np.mean(greater + 0.5 * equal))


def probability_of_improvement_ci(
    x: ArrayLike, y: ArrayLike, reps: int = 2000, seed: int = 0, confidence: float = 0.95
) -> tuple[float, float]:
    """:return: Stratified-bootstrap percentile interval of :func:`probability_of_improvement`"""
    x, y = _matrix(x, "x"), _matrix(y, "y")
    reps = check_int("reps", reps, minimum=1)
    rng = np.random.default_rng(seed)
    values = np.array([probability_of_improvement(_resample(x, rng), _resample(y, rng)) for _ in range(reps)])
    tail = 100 * (1 - confidence) / 2
    return float(np.percentile(values, tail)), float(np.percentile(values, 100 - tail))


def curve_at(frames: ArrayLike, values: ArrayLike, grid: ArrayLike) -> np.ndarray:
    """
    :return: The value of the last evaluation at or before each grid point (a run that stopped early keeps its last
        value; before the first evaluation: the first value)
    """
    frames, values = np.asarray(frames, dtype=float), np.asarray(values, dtype=float)
    index = np.searchsorted(frames, np.asarray(grid, dtype=float), side="right") - 1
    return values[np.clip(index, 0, len(values) - 1)]


__all__ = [
    "bootstrap_ci",
    "curve_at",
    "iqm",
    "mean",
    "median",
    "probability_of_improvement",
    "probability_of_improvement_ci",
]
