"""Figures of which primitive acts where and when (the paper's figures 2-6), written as PNGs with matplotlib (Agg).

=====================================  ==============================================================  ==============
function                               shows                                                           paper
=====================================  ==============================================================  ==============
:func:`plot_usage_over_training`       usage (or mean alpha) per primitive over training, stacked,     figs. 3, 4
                                       task boundaries of a continual run marked
:func:`plot_usage_per_task`            usage per primitive for each task, bars                         fig. 2 (top)
:func:`plot_spatial_usage`             grid map coloured by the primitive acting in each cell          "spatial
                                                                                                       decomposition"
:func:`plot_embedding`                 2-D embedding (PCA; t-SNE with scikit-learn) of states, goals   fig. 6
                                       and actions, coloured by the acting primitive
:func:`plot_learning_curves`           success rate (or return) vs frames, mean and 95% band over      figs. 2-5
                                       seeds, one curve per method
=====================================  ==============================================================  ==============

Inputs: the usage records of :class:`~sb3_primitives.callbacks.PrimitiveUsageCallback` (``primitive_usage.jsonl``),
the per-step record of :func:`~sb3_primitives.callbacks.evaluate_usage` (``usage_eval.npz``), and run folders.

Run-folder convention for learning curves: ``ROOT/<method>/<seed>/`` (e.g. ``runs/primitives/0``, ``runs/ppo/1``);
inside a seed folder (or below it) the curve is read from the first source found, in this order:

1. ``evaluations.npz`` (SB3's ``EvalCallback``): ``successes`` (success rate) or ``results`` (mean return),
2. ``progress.csv`` (SB3's logger): ``eval/success_rate``, ``rollout/success_rate`` / ``eval/mean_reward``,
   ``rollout/ep_rew_mean`` against ``time/total_timesteps``,
3. ``*monitor.csv`` (SB3's ``Monitor``; success needs ``info_keywords=("is_success",)``): per-episode values against
   cumulated episode lengths, smoothed by a moving average over ``window`` episodes.

Seeds are interpolated on a common grid of frames (the range all seeds cover); the band is the normal 95% interval of
the mean over seeds (``mean +- 1.96 std / sqrt(n)``).

Command line (``sb3-primitives plot LOG_DIR [--out DIR]``): writes every figure LOG_DIR has data for.
"""

from __future__ import annotations

import argparse
import csv
import glob
import json
import os
import sys
from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch
from stable_baselines3.common.monitor import get_monitor_files

from sb3_primitives.callbacks import EVAL_FILE, USAGE_FILE, UsageEvaluation, load_usage

USAGE_KEYS = ("usage", "alpha", "info_cost")
EMBEDDING_METHODS = ("pca", "tsne")
EMBEDDING_KINDS = ("states", "goals", "actions")
METRICS = ("success", "reward")
SOURCES = ("auto", "evaluations", "progress", "monitor")
Z_95 = 1.959963984540054

Records = Sequence[dict[str, Any]] | str


# --- helpers -------------------------------------------------------------------------------------------------------
def primitive_colors(n_primitives: int) -> list[tuple[float, float, float]]:
    """:return: one RGB colour per primitive (matplotlib's ``tab10``, ``tab20`` beyond 10), shared by all figures."""
    if isinstance(n_primitives, bool) or not isinstance(n_primitives, (int, np.integer)) or n_primitives < 1:
        raise ValueError(f"n_primitives must be an integer >= 1, got {n_primitives!r}")
    cmap = plt.get_cmap("tab10" if n_primitives <= 10 else "tab20")
    return [tuple(float(c) for c in cmap(i % cmap.N)[:3]) for i in range(n_primitives)]  # type: ignore[misc]


def _check_choice(name: str, value: Any, allowed: Sequence[str]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {tuple(allowed)}, got {value!r}")


def _save(fig: plt.Figure, path: str, dpi: int) -> str:
    folder = os.path.dirname(path)
    if folder:
        os.makedirs(folder, exist_ok=True)
    fig.savefig(path, dpi=dpi)  # no bbox_inches="tight": the PNG is figsize * dpi pixels
    plt.close(fig)
    return path


def _records(records: Records, phase: str) -> list[dict[str, Any]]:
    _check_choice("phase", phase, ("train", "eval"))
    if isinstance(records, (str, os.PathLike)):
        records = load_usage(os.fspath(records))
    selected = [r for r in records if r.get("phase", "train") == phase]
    if not selected:
        raise ValueError(
            f"records: no record with phase={phase!r} (phases present: {sorted({r.get('phase') for r in records})})"
        )
    return selected


def _evaluation(evaluation: UsageEvaluation | str) -> UsageEvaluation:
    if isinstance(evaluation, (str, os.PathLike)):
        return UsageEvaluation.load(os.fspath(evaluation))
    if not isinstance(evaluation, UsageEvaluation):
        raise TypeError(f"evaluation must be a UsageEvaluation or a path to its .npz, got {type(evaluation).__name__}")
    return evaluation


def _timeline(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per time step: a multi-task rollout writes one record per task and an aggregate (task None)."""
    by_time: dict[int, list[dict[str, Any]]] = {}
    for r in records:
        by_time.setdefault(r["timesteps"], []).append(r)
    out = []
    for group in by_time.values():
        aggregate = [r for r in group if r.get("task") is None]
        out.append(aggregate[-1] if aggregate and len(group) > 1 else group[-1])
    return sorted(out, key=lambda r: r["timesteps"])


def _matrix(records: list[dict[str, Any]], key: str) -> np.ndarray:
    """``(n_records, K)`` values of ``key``; records with fewer primitives are padded with 0."""
    k = max(r["n_primitives"] for r in records)
    values = np.zeros((len(records), k))
    for i, r in enumerate(records):
        values[i, : len(r[key])] = r[key]
    return values


# --- usage over training and per task --------------------------------------------------------------------------
def plot_usage_over_training(
    records: Records,
    path: str,
    key: str = "usage",
    phase: str = "train",
    task: str | None = None,
    figsize: tuple[float, float] = (6.0, 3.5),
    dpi: int = 100,
) -> str:
    """
    Stacked area of each primitive's share over training, with the task boundaries of a continual run (figs. 3, 4).

    :param records: Usage records, or the path of ``primitive_usage.jsonl`` (or its folder)
    :param path: PNG to write
    :param key: ``"usage"`` (share of steps acted) or ``"alpha"`` (mean selection weight); ``"info_cost"`` (mean
        L_k) is drawn as lines
    :param phase: ``"train"`` or ``"eval"`` records
    :param task: Only this task's records (default: all, one per rollout)
    :param figsize: Figure size (inches)
    :param dpi: Dots per inch
    :return: ``path``
    """
    _check_choice("key", key, USAGE_KEYS)
    if isinstance(records, (str, os.PathLike)):
        records = load_usage(os.fspath(records))
    boundaries = task_boundaries(records)
    selected = _records(records, phase)
    if task is not None:
        selected = [r for r in selected if r.get("task") == task]
        if not selected:
            raise ValueError(f"task: no {phase} record with task={task!r}")
    selected = _timeline(selected)
    steps = np.array([r["timesteps"] for r in selected], dtype=np.float64)
    values = _matrix(selected, key)
    colors = primitive_colors(values.shape[1])
    labels = [f"primitive {i}" for i in range(values.shape[1])]
    fig, ax = plt.subplots(figsize=figsize)
    if key == "info_cost":
        for i in range(values.shape[1]):
            ax.plot(steps, values[:, i], color=colors[i], label=labels[i])
        ax.set_ylabel("mean information cost $L_k$")
    else:
        ax.stackplot(steps, values.T, colors=colors, labels=labels, alpha=0.9)
        ax.set_ylim(0, 1)
        ax.set_ylabel("share of steps acted" if key == "usage" else r"mean $\alpha_k$")
    x_min, x_max = steps[0], steps[-1] if len(steps) > 1 else steps[0] + 1
    for n, (x, label) in enumerate(boundaries):
        next_x = boundaries[n + 1][0] if n + 1 < len(boundaries) else np.inf
        if next_x <= x_min or x >= x_max:
            continue  # the segment is outside the plotted range
        if n > 0 and x > x_min:
            ax.axvline(x, color="black", linestyle="--", linewidth=1.2)
        ax.annotate(
            label, (max(x, x_min), 1.0), xycoords=("data", "axes fraction"), xytext=(3, -12), textcoords="offset points"
        )
    ax.set_xlim(x_min, x_max)
    ax.set_xlabel("frames")
    ax.set_title(f"primitive {key.replace('_', ' ')} over training ({phase})")
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    fig.tight_layout()
    return _save(fig, path, dpi)


def task_boundaries(records: Records) -> list[tuple[float, str]]:
    """
    Where the task label of a continual run changes, from all its records (training and evaluation).

    :param records: Usage records or the path of ``primitive_usage.jsonl``
    :return: ``(frame, task)`` for each segment of one task, in order: the first starts at the first record, the
        others halfway between the last record of the previous task and the first of the new one. Empty when no
        record has a task label
    """
    if isinstance(records, (str, os.PathLike)):
        records = load_usage(os.fspath(records))
    timeline = [r for r in _timeline(list(records)) if r.get("task") is not None]
    out: list[tuple[float, str]] = []
    for previous, record in zip([None, *timeline[:-1]], timeline):
        if previous is None:
            out.append((float(record["timesteps"]), str(record["task"])))
        elif record["task"] != previous["task"]:
            out.append((0.5 * (previous["timesteps"] + record["timesteps"]), str(record["task"])))
    return out


def usage_per_task(
    records: Records, key: str = "usage", phase: str = "train", last: int | None = None
) -> dict[str, np.ndarray]:
    """
    Mean of ``key`` per task, weighted by the records' step counts.

    :param records: Usage records or the path of ``primitive_usage.jsonl``
    :param key: ``"usage"``, ``"alpha"`` or ``"info_cost"``
    :param phase: ``"train"`` or ``"eval"``
    :param last: Only the last ``last`` records of each task (e.g. the end of its training), or None for all
    :return: task label (``"all"`` when unlabelled) -> ``(K,)`` values, in order of first appearance
    """
    _check_choice("key", key, USAGE_KEYS)
    if last is not None and (isinstance(last, bool) or not isinstance(last, (int, np.integer)) or last < 1):
        raise ValueError(f"last must be None or an integer >= 1, got {last!r}")
    selected = _records(records, phase)
    labelled = [r for r in selected if r.get("task") is not None]
    selected = labelled or selected
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in selected:
        groups.setdefault(str(r.get("task") or "all"), []).append(r)
    out = {}
    for label, group in groups.items():
        group = group[-last:] if last is not None else group
        weights = np.array([r["n_steps"] for r in group], dtype=np.float64)
        out[label] = (_matrix(group, key) * weights[:, None]).sum(0) / weights.sum()
    return out


def plot_usage_per_task(
    records: Records,
    path: str,
    key: str = "usage",
    phase: str = "train",
    last: int | None = None,
    figsize: tuple[float, float] = (6.0, 3.5),
    dpi: int = 100,
) -> str:
    """
    Bars of each primitive's usage for each task (fig. 2, top row).

    :param records: Usage records or the path of ``primitive_usage.jsonl``
    :param path: PNG to write
    :param key: ``"usage"``, ``"alpha"`` or ``"info_cost"``
    :param phase: ``"train"`` or ``"eval"``
    :param last: Only the last ``last`` records of each task, or None for all
    :param figsize: Figure size (inches)
    :param dpi: Dots per inch
    :return: ``path``
    """
    per_task = usage_per_task(records, key, phase, last)
    k = max(len(v) for v in per_task.values())
    colors = primitive_colors(k)
    width = 0.8 / k
    fig, ax = plt.subplots(figsize=figsize)
    x = np.arange(len(per_task))
    for i in range(k):
        heights = [v[i] if i < len(v) else 0.0 for v in per_task.values()]
        ax.bar(x - 0.4 + (i + 0.5) * width, heights, width, color=colors[i], label=f"primitive {i}")
    ax.set_xticks(x, list(per_task))
    ax.set_xlabel("task")
    ax.set_ylabel({"usage": "share of steps acted", "alpha": r"mean $\alpha_k$", "info_cost": "mean $L_k$"}[key])
    if key != "info_cost":
        ax.set_ylim(0, 1)
    ax.set_title(f"primitive {key.replace('_', ' ')} per task ({phase})")
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    fig.tight_layout()
    return _save(fig, path, dpi)


# --- where each primitive acts --------------------------------------------------------------------------------
def spatial_usage(evaluation: UsageEvaluation | str) -> tuple[np.ndarray, np.ndarray]:
    """
    Count, for every grid cell, how often each primitive acted there.

    :param evaluation: A :class:`~sb3_primitives.callbacks.UsageEvaluation` with positions, or its ``.npz``
    :return: ``counts`` ``(rows, cols, K)`` and the wall mask ``(rows, cols)`` (all False when unknown)
    """
    evaluation = _evaluation(evaluation)
    if evaluation.positions is None:
        raise ValueError("evaluation has no grid positions: the env exposes neither agent_pos (MiniGrid) nor cells/state")
    positions = np.asarray(evaluation.positions, dtype=np.int64)
    shape = tuple(positions.max(0) + 1)
    walls = evaluation.walls
    if walls is not None:
        shape = (max(shape[0], walls.shape[0]), max(shape[1], walls.shape[1]))
    counts = np.zeros((*shape, evaluation.n_primitives))
    np.add.at(counts, (positions[:, 0], positions[:, 1], evaluation.chosen), 1)
    mask = np.zeros(shape, dtype=bool)
    if walls is not None:
        mask[: walls.shape[0], : walls.shape[1]] = walls
    return counts, mask


def plot_spatial_usage(
    evaluation: UsageEvaluation | str,
    path: str,
    figsize: tuple[float, float] | None = None,
    dpi: int = 100,
) -> str:
    """
    Map of the grid, each visited cell coloured by the primitive that acted most often there, faded by that
    primitive's share of the cell's steps; walls dark grey, unvisited cells white (the "spatial decomposition").

    :param evaluation: A :class:`~sb3_primitives.callbacks.UsageEvaluation` with positions (MiniGrid, Four-rooms)
    :param path: PNG to write
    :param figsize: Figure size (inches); default: 3.5 inches high, as wide as the grid needs plus the legend
    :param dpi: Dots per inch
    :return: ``path``
    """
    counts, walls = spatial_usage(evaluation)
    k = counts.shape[-1]
    colors = np.array(primitive_colors(k))
    visits = counts.sum(-1)
    majority = counts.argmax(-1)
    share = np.divide(counts.max(-1), visits, out=np.zeros_like(visits), where=visits > 0)
    # fade towards white by the majority's share: 1/K (a tie of all) -> pale, 1 -> full colour
    strength = np.clip((share - 1.0 / k) / (1.0 - 1.0 / k), 0, 1) * 0.6 + 0.4 if k > 1 else np.ones_like(share)
    image = np.ones((*visits.shape, 3))
    visited = visits > 0
    image[visited] = 1.0 - strength[visited, None] * (1.0 - colors[majority[visited]])
    image[walls] = 0.25
    if figsize is None:
        figsize = (round(1.6 + 3.0 * visits.shape[1] / visits.shape[0], 1), 3.5)
    fig, ax = plt.subplots(figsize=figsize)
    ax.imshow(image, interpolation="nearest")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title("acting primitive per cell")
    handles = [Patch(color=colors[i], label=f"primitive {i}") for i in range(k)]
    ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    fig.tight_layout()
    return _save(fig, path, dpi)


def embed_2d(x: np.ndarray, method: str = "pca", seed: int = 0) -> np.ndarray:
    """
    Embed points in 2-D.

    :param x: Points ``(N, D)``
    :param method: ``"pca"`` (numpy's SVD of the centred data) or ``"tsne"`` (needs scikit-learn)
    :param seed: Random seed of t-SNE
    :return: ``(N, 2)`` coordinates (a missing second component, D = 1 or constant data, is 0)
    """
    _check_choice("method", method, EMBEDDING_METHODS)
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"x must have shape (N, D) with N >= 2, got {x.shape}")
    if method == "tsne":
        try:
            from sklearn.manifold import TSNE
        except ImportError as error:
            raise ImportError("method='tsne' needs scikit-learn (pip install scikit-learn); method='pca' does not") from error
        perplexity = float(min(30.0, max(1.0, (x.shape[0] - 1) / 3)))
        return TSNE(n_components=2, perplexity=perplexity, random_state=seed, init="pca").fit_transform(x)
    centred = x - x.mean(0)
    u, s, _ = np.linalg.svd(centred, full_matrices=False)
    coords = u[:, :2] * s[:2]
    if coords.shape[1] < 2:
        coords = np.concatenate([coords, np.zeros((coords.shape[0], 2 - coords.shape[1]))], axis=1)
    return coords


def plot_embedding(
    evaluation: UsageEvaluation | str,
    path: str,
    kinds: Sequence[str] = EMBEDDING_KINDS,
    method: str = "pca",
    max_points: int = 2000,
    seed: int = 0,
    figsize: tuple[float, float] | None = None,
    dpi: int = 100,
) -> str:
    """
    2-D embeddings of the states, goals and actions of evaluation steps, coloured by the acting primitive (fig. 6).

    Actions: the actions themselves for continuous action spaces; for discrete ones the acting primitive's action
    probabilities (a discrete action alone embeds to a handful of points). Kinds the record lacks (no goals) are
    skipped.

    :param evaluation: A :class:`~sb3_primitives.callbacks.UsageEvaluation` or its ``.npz``
    :param path: PNG to write
    :param kinds: Any of ``"states"``, ``"goals"``, ``"actions"``, one panel each
    :param method: ``"pca"`` or ``"tsne"`` (scikit-learn)
    :param max_points: Subsample to at most this many steps (uniformly at random)
    :param seed: Random seed of the subsampling and of t-SNE
    :param figsize: Figure size (inches); default ``(3.2 * panels + 1.4, 3.2)``
    :param dpi: Dots per inch
    :return: ``path``
    """
    evaluation = _evaluation(evaluation)
    _check_choice("method", method, EMBEDDING_METHODS)
    if isinstance(kinds, str) or not kinds or any(k not in EMBEDDING_KINDS for k in kinds):
        raise ValueError(f"kinds must be a non-empty sequence of {EMBEDDING_KINDS}, got {kinds!r}")
    if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or max_points < 2:
        raise ValueError(f"max_points must be an integer >= 2, got {max_points!r}")
    discrete = evaluation.actions.ndim == 1 or np.issubdtype(evaluation.actions.dtype, np.integer)
    data = dict(
        states=evaluation.observations,
        goals=evaluation.goals,
        actions=evaluation.action_params if discrete else evaluation.actions.reshape(len(evaluation.actions), -1),
    )
    panels = [k for k in kinds if data[k] is not None]
    if not panels:
        raise ValueError(f"evaluation has none of {tuple(kinds)}")
    n = len(evaluation.chosen)
    if n < 2:
        raise ValueError(f"evaluation must have at least 2 steps, got {n}")
    rng = np.random.default_rng(seed)
    index = rng.permutation(n)[:max_points]  # random order: no primitive is systematically drawn on top
    colors = np.array(primitive_colors(evaluation.n_primitives))
    if figsize is None:
        figsize = (3.2 * len(panels) + 1.4, 3.2)
    fig, axes = plt.subplots(1, len(panels), figsize=figsize, squeeze=False)
    for ax, kind in zip(axes[0], panels, strict=True):
        coords = embed_2d(np.asarray(data[kind])[index].reshape(len(index), -1), method, seed)
        ax.scatter(coords[:, 0], coords[:, 1], c=colors[evaluation.chosen[index]], s=8, alpha=0.6, linewidths=0)
        ax.set_title(f"{kind} ({method.upper()})" if method == "pca" else f"{kind} (t-SNE)")
        ax.set_xticks([])
        ax.set_yticks([])
    handles = [Patch(color=colors[i], label=f"primitive {i}") for i in range(evaluation.n_primitives)]
    axes[0][-1].legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    fig.tight_layout()
    return _save(fig, path, dpi)


# --- learning curves ------------------------------------------------------------------------------------------------
def _find(folder: str, pattern: str) -> list[str]:
    return sorted(glob.glob(os.path.join(glob.escape(folder), "**", pattern), recursive=True))


def _float(value: str | None) -> float:
    try:
        return float(value) if value not in (None, "") else np.nan
    except ValueError:  # "True" / "False" (is_success written by Monitor)
        return {"true": 1.0, "false": 0.0}.get(str(value).lower(), np.nan)


def read_progress(path: str) -> dict[str, np.ndarray]:
    """
    Read SB3's ``progress.csv`` (written by its logger's CSV format; empty cells are NaN).

    :param path: The file
    :return: column -> values
    """
    with open(path, newline="", encoding="utf-8") as file:
        rows = list(csv.DictReader(file))
    columns = rows[0].keys() if rows else []
    return {c: np.array([_float(r.get(c)) for r in rows]) for c in columns}


def read_monitor(folder: str) -> dict[str, np.ndarray]:
    """
    Read and merge the ``*monitor.csv`` files of SB3's ``Monitor`` in a folder (one per env), in the order the
    episodes ended.

    :param folder: The folder
    :return: column -> per-episode values (``r``, ``l``, ``t`` and the ``info_keywords``, e.g. ``is_success``)
    """
    rows: list[dict[str, float]] = []
    for name in get_monitor_files(folder):
        with open(name, newline="", encoding="utf-8") as file:
            header = json.loads(file.readline()[1:])
            for row in csv.DictReader(file):
                values = {k: _float(v) for k, v in row.items()}
                values["t"] += float(header.get("t_start", 0.0))
                rows.append(values)
    rows.sort(key=lambda r: r["t"])
    columns = rows[0].keys() if rows else ["r", "l", "t"]
    return {c: np.array([r.get(c, np.nan) for r in rows]) for c in columns}


def load_curve(run_dir: str, metric: str = "success", source: str = "auto", window: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """
    Read one run's learning curve (see the module docstring for the sources and their order).

    :param run_dir: A seed folder
    :param metric: ``"success"`` (success rate) or ``"reward"`` (episode return)
    :param source: ``"auto"`` (first found), ``"evaluations"``, ``"progress"`` or ``"monitor"``
    :param window: Moving-average window (episodes) of monitor curves
    :return: frames and values, both ``(n,)``
    """
    _check_choice("metric", metric, METRICS)
    _check_choice("source", source, SOURCES)
    if not os.path.isdir(run_dir):
        raise FileNotFoundError(f"run_dir: {run_dir!r} is not a folder")
    if source in ("auto", "evaluations"):
        for file in _find(run_dir, "evaluations.npz"):
            with np.load(file) as data:
                key = "successes" if metric == "success" else "results"
                if key in data.files and len(data[key]) > 0 and np.size(data[key][0]) > 0:
                    return data["timesteps"].astype(np.float64), data[key].reshape(len(data[key]), -1).mean(1)
    if source in ("auto", "progress"):
        columns = (
            ("eval/success_rate", "rollout/success_rate")
            if metric == "success"
            else ("eval/mean_reward", "rollout/ep_rew_mean")
        )
        for file in _find(run_dir, "progress.csv"):
            progress = read_progress(file)
            for column in columns:
                if column in progress and "time/total_timesteps" in progress:
                    x, y = progress["time/total_timesteps"], progress[column]
                    valid = ~(np.isnan(x) | np.isnan(y))
                    if valid.any():
                        return x[valid], y[valid]
    if source in ("auto", "monitor") and _find(run_dir, "*monitor.csv"):
        folder = sorted({os.path.dirname(f) for f in _find(run_dir, "*monitor.csv")})[0]
        monitor = read_monitor(folder)
        column = "is_success" if metric == "success" else "r"
        if column not in monitor:
            raise ValueError(f"{folder}: monitor.csv has no is_success column (Monitor(info_keywords=('is_success',)))")
        x, y = np.cumsum(monitor["l"]), monitor[column]
        if len(x) >= window > 1:  # moving average over the last `window` episodes
            x, y = x[window - 1 :], np.convolve(y, np.ones(window) / window, mode="valid")
        return x, y
    raise FileNotFoundError(f"run_dir: no {metric} curve in {run_dir!r} (source={source!r})")


def learning_curves(
    root: str,
    metric: str = "success",
    source: str = "auto",
    methods: Sequence[str] | None = None,
    n_points: int = 100,
    window: int = 20,
) -> dict[str, dict[str, np.ndarray]]:
    """
    Mean and 95% band over seeds of every method under ``root`` (``ROOT/<method>/<seed>/``); a single run's folder
    (one that holds a curve source itself) gives one method of one seed.

    :param root: The root folder
    :param metric: ``"success"`` or ``"reward"``
    :param source: See :func:`load_curve`
    :param methods: Methods to read (default: every sub-folder with at least one readable seed)
    :param n_points: Size of the common grid of frames
    :param window: Moving-average window of monitor curves
    :return: method -> ``frames``, ``mean``, ``low``, ``high`` (``(n_points,)``) and ``n_seeds``
    """
    if not os.path.isdir(root):
        raise FileNotFoundError(f"root: {root!r} is not a folder")
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 2:
        raise ValueError(f"n_points must be an integer >= 2, got {n_points!r}")
    groups: dict[str, list[str]] = {}
    if methods is None and not _is_runs_root(root) and _has_curve(root):
        groups[os.path.basename(os.path.normpath(root))] = [root]  # a single run: one method, one seed
    else:
        names = sorted(d for d in os.listdir(root) if os.path.isdir(os.path.join(root, d))) if methods is None else methods
        for method in names:
            folder = os.path.join(root, method)
            if not os.path.isdir(folder):
                raise FileNotFoundError(f"methods: {method!r} is not a folder of {root!r}")
            groups[method] = [
                os.path.join(folder, d) for d in sorted(os.listdir(folder)) if os.path.isdir(os.path.join(folder, d))
            ]
    out = {}
    for method, run_dirs in groups.items():
        curves = []
        for run_dir in run_dirs:
            try:
                curves.append(load_curve(run_dir, metric, source, window))
            except (FileNotFoundError, ValueError):
                if methods is not None:
                    raise
        curves = [(x, y) for x, y in curves if len(x) > 0]
        if not curves:
            continue
        start, stop = max(x[0] for x, _ in curves), min(x[-1] for x, _ in curves)
        frames = np.linspace(start, stop, n_points) if stop > start else np.array([start, start])
        values = np.stack([np.interp(frames, x, y) for x, y in curves])
        mean = values.mean(0)
        half = Z_95 * values.std(0, ddof=1) / np.sqrt(len(curves)) if len(curves) > 1 else np.zeros_like(mean)
        out[method] = dict(frames=frames, mean=mean, low=mean - half, high=mean + half, n_seeds=np.array(len(curves)))
    if not out:
        raise FileNotFoundError(f"root: no method folder with a readable {metric} curve in {root!r} (ROOT/<method>/<seed>/)")
    return out


def plot_learning_curves(
    root: str,
    path: str,
    metric: str = "success",
    source: str = "auto",
    methods: Sequence[str] | None = None,
    n_points: int = 100,
    window: int = 20,
    figsize: tuple[float, float] = (5.5, 3.5),
    dpi: int = 100,
) -> str:
    """
    Learning curves of several methods, mean over seeds with a 95% band (figs. 2-5).

    :param root: Folder laid out as ``ROOT/<method>/<seed>/`` (see the module docstring)
    :param path: PNG to write
    :param metric: ``"success"`` or ``"reward"``
    :param source: ``"auto"``, ``"evaluations"``, ``"progress"`` or ``"monitor"``
    :param methods: Methods to draw (default: all)
    :param n_points: Size of the common grid of frames
    :param window: Moving-average window of monitor curves
    :param figsize: Figure size (inches)
    :param dpi: Dots per inch
    :return: ``path``
    """
    curves = learning_curves(root, metric, source, methods, n_points, window)
    fig, ax = plt.subplots(figsize=figsize)
    cmap = plt.get_cmap("tab10")
    for i, (method, c) in enumerate(curves.items()):
        color = cmap(i % 10)
        ax.plot(c["frames"], c["mean"], color=color, label=f"{method} ({int(c['n_seeds'])} seeds)")
        ax.fill_between(c["frames"], c["low"], c["high"], color=color, alpha=0.25, linewidth=0)
    ax.set_xlabel("frames")
    ax.set_ylabel("success rate" if metric == "success" else "episode return")
    if metric == "success":
        ax.set_ylim(-0.02, 1.02)
    ax.set_title("learning curves (mean, 95% band over seeds)")
    ax.legend(fontsize="small")
    fig.tight_layout()
    return _save(fig, path, dpi)


# --- everything a log folder has data for, and the command line ---------------------------------------------------
CURVE_FILES = ("evaluations.npz", "progress.csv", "*monitor.csv")


def _has_curve(folder: str) -> bool:
    return any(_find(folder, pattern) for pattern in CURVE_FILES)


def _is_runs_root(root: str) -> bool:
    """Whether ``root`` is laid out as ``ROOT/<method>/<seed>/`` with a curve source in some seed folder."""
    for method in os.listdir(root):
        folder = os.path.join(root, method)
        if os.path.isdir(folder):
            for seed in os.listdir(folder):
                sub = os.path.join(folder, seed)
                if os.path.isdir(sub) and _has_curve(sub):
                    return True
    return False


def plot_log_dir(
    log_dir: str,
    out_dir: str | None = None,
    metric: str = "success",
    method: str = "pca",
    dpi: int = 100,
) -> list[str]:
    """
    Write every figure ``log_dir`` has data for: usage over training and per task (``primitive_usage.jsonl``), the
    spatial map and the embedding (``usage_eval.npz``), learning curves (``ROOT/<method>/<seed>/`` layout, or the
    folder's own ``evaluations.npz`` / ``progress.csv`` / ``monitor.csv``: a ``sb3-primitives train`` run folder).

    :param log_dir: The folder
    :param out_dir: Where the PNGs go (default: ``log_dir``)
    :param metric: Learning-curve metric, ``"success"`` or ``"reward"``
    :param method: Embedding method, ``"pca"`` or ``"tsne"``
    :param dpi: Dots per inch
    :return: The PNGs written
    """
    if not os.path.isdir(log_dir):
        raise FileNotFoundError(f"log_dir: {log_dir!r} is not a folder")
    out_dir = log_dir if out_dir is None else out_dir
    written = []
    usage_file = os.path.join(log_dir, USAGE_FILE)
    if os.path.isfile(usage_file):
        records = load_usage(usage_file)
        for phase in ("train", "eval"):
            if any(r.get("phase", "train") == phase for r in records):
                suffix = "" if phase == "train" else "_eval"
                written.append(
                    plot_usage_over_training(
                        records, os.path.join(out_dir, f"usage_over_training{suffix}.png"), phase=phase, dpi=dpi
                    )
                )
                written.append(
                    plot_usage_per_task(records, os.path.join(out_dir, f"usage_per_task{suffix}.png"), phase=phase, dpi=dpi)
                )
    eval_file = os.path.join(log_dir, EVAL_FILE)
    if os.path.isfile(eval_file):
        evaluation = UsageEvaluation.load(eval_file)
        if evaluation.positions is not None:
            written.append(plot_spatial_usage(evaluation, os.path.join(out_dir, "spatial_usage.png"), dpi=dpi))
        written.append(plot_embedding(evaluation, os.path.join(out_dir, "embedding.png"), method=method, dpi=dpi))
    if _is_runs_root(log_dir) or _has_curve(log_dir):
        try:
            written.append(plot_learning_curves(log_dir, os.path.join(out_dir, "learning_curves.png"), metric=metric, dpi=dpi))
        except (FileNotFoundError, ValueError) as error:  # e.g. no success information: the other figures stand
            print(f"no learning curve: {error}", file=sys.stderr)
    return written


def _plot_command(args: argparse.Namespace) -> int:
    try:
        written = plot_log_dir(args.log_dir, args.out, metric=args.metric, method=args.embedding, dpi=args.dpi)
    except (FileNotFoundError, ValueError, ImportError) as error:
        print(f"sb3-primitives plot: error: {error}")
        return 2
    if not written:
        print(
            f"sb3-primitives plot: nothing to plot in {args.log_dir!r} (expected {USAGE_FILE}, {EVAL_FILE} or "
            "a <method>/<seed>/ layout with evaluations.npz, progress.csv or monitor.csv)"
        )
        return 1
    for path in written:
        print(path)
    return 0


def register_cli(subparsers: Any) -> None:
    """
    Add ``plot`` to the ``sb3-primitives`` command line: ``sb3-primitives plot LOG_DIR [--out DIR]``.

    :param subparsers: What ``argparse.ArgumentParser.add_subparsers`` returned
    """
    parser = subparsers.add_parser(
        "plot",
        help="write the primitive-usage figures and learning curves of a log folder as PNGs",
        description=plot_log_dir.__doc__.split(":param")[0].strip() if plot_log_dir.__doc__ else None,
    )
    parser.add_argument("log_dir", help="a run's log folder, or a ROOT/<method>/<seed>/ folder of runs")
    parser.add_argument("--out", default=None, help="folder of the PNGs (default: LOG_DIR)")
    parser.add_argument("--metric", choices=METRICS, default="success", help="learning-curve metric (default: success)")
    parser.add_argument("--embedding", choices=EMBEDDING_METHODS, default="pca", help="embedding method (default: pca)")
    parser.add_argument("--dpi", type=int, default=100, help="dots per inch (default: 100)")
    parser.set_defaults(func=_plot_command)


__all__ = [
    "embed_2d",
    "learning_curves",
    "load_curve",
    "plot_embedding",
    "plot_learning_curves",
    "plot_log_dir",
    "plot_spatial_usage",
    "plot_usage_over_training",
    "plot_usage_per_task",
    "primitive_colors",
    "read_monitor",
    "read_progress",
    "register_cli",
    "spatial_usage",
    "task_boundaries",
    "usage_per_task",
]
