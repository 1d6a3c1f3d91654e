"""Figures of which primitive acts where and when (the paper's figures 2-6), written as PNGs with matplotlib (Agg).

=======================================  ==============================================================  ==============
function                                 shows                                                           paper
=======================================  ==============================================================  ==============
:func:`plot_usage_over_training`         usage (or mean alpha) per primitive over training, stacked,     figs. 3, 4
                                         task boundaries of a continual run marked
:func:`plot_usage_per_task`              usage per primitive for each task, bars                         fig. 2 (top)
:func:`plot_information_over_training`   information cost L_k per primitive and H(alpha) over training   eqs. 1, 2
:func:`plot_spatial_usage`               grid map coloured by the primitive acting in each cell          "spatial
                                                                                                         decomposition"
:func:`plot_episode_activation`          alpha per primitive and the acting primitive over one           imitation
                                         evaluation episode, its sub-task phases marked (MiniGrid with   snapshots,
                                         a locked door)                                                  bottom row
:func:`plot_embedding`                   2-D embedding (PCA; t-SNE with scikit-learn) of states, goals   fig. 6
                                         and actions, coloured by the acting primitive
:func:`plot_learning_curves`             success rate (or return) vs frames, mean and 95% band over      figs. 2-5
                                         seeds (none with one seed), one curve per method
=======================================  ==============================================================  ==============

This module only draws. Its inputs are read and summarised elsewhere: the usage records of
:class:`~sb3_primitives.analysis.callbacks.PrimitiveUsageCallback` (``primitive_usage.jsonl``) and the per-step record of
:func:`~sb3_primitives.analysis.usage.evaluate_usage` (``usage_eval.npz``) by :mod:`sb3_primitives.analysis.usage`; the run
folders of the learning curves (``ROOT/<method>/<seed>/``, the sources and their order) by
:mod:`sb3_primitives.analysis.logs`. Those modules' ``learning_curves``, ``load_curve``, ``read_monitor``,
``read_progress``, ``spatial_usage``, ``task_boundaries`` and ``usage_per_task`` can also be imported from here (their
import path before 0.2).

:func:`plot_log_dir` (the command line's ``sb3-primitives plot LOG_DIR [--out DIR]``, :mod:`sb3_primitives.cli.plot`)
writes every figure LOG_DIR has data for, from any run folder (``sb3-primitives train`` / ``python -m sb3_primitives.zoo
train``: ``<log folder>/<algo>/<env>_<N>/``; a plain rl-zoo3 or SB3 run folder gives the learning curve), and says for
each figure it cannot draw why and how to get it. The learning curve shows the success rate when the runs report it
and the episode return otherwise (``--metric`` forces one); the curves are read by :mod:`sb3_primitives.analysis.logs`
and smoothed with SB3's ``results_plotter.window_func``.
"""

from __future__ import annotations

import os
import sys
import textwrap
from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")


import matplotlib.pyplot as plt
import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LinearSegmentedColormap, Normalize
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from sb3_primitives.analysis import figures
from sb3_primitives.analysis.embedding import EMBEDDING_KINDS, EMBEDDING_METHODS, embed_2d, plot_embedding
from sb3_primitives.analysis.episode import episode_to_show, plot_episode_activation
from sb3_primitives.analysis.figures import episodes_text, primitive_colors
from sb3_primitives.analysis.logs import (
    METRICS,
    has_curve,
    is_runs_root,
    learning_curves,
    load_curve,
    read_monitor,
    read_progress,
)
from sb3_primitives.analysis.usage import (
    EVAL_FILE,
    PHASES,
    USAGE_FILE,
    USAGE_KEYS,
    Records,
    UsageEvaluation,
    load_evaluation,
    load_usage,
    spatial_usage,
    task_boundaries,
    usage_over_training,
    usage_per_task,
)
from sb3_primitives.common.checks import check_choice

#: which steps the usage records of each phase count, for the titles
_PHASE_TEXT = {"train": "training rollouts", "eval": "evaluation episodes"}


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
    check_choice("key", key, USAGE_KEYS)
    if isinstance(records, (str, os.PathLike)):
        records = load_usage(os.fspath(records))
    boundaries = task_boundaries(records)
    steps, values = usage_over_training(records, key, phase, task)
    colors = primitive_colors(values.shape[1])
    labels = [f"primitive {i}" for i in range(values.shape[1])]
    fig, ax = plt.subplots(figsize=figsize)
    if len(steps) == 1:  # e.g. a run shorter than the evaluation frequency: only the final evaluation
        return _one_record(fig, ax, steps[0], values[0], key, phase, colors, labels, path, dpi)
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
    ax.set_title(f"primitive {key.replace('_', ' ')} over training ({_PHASE_TEXT.get(phase, phase)})", fontsize="medium")
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    fig.tight_layout()
    return figures.save_figure(fig, path, dpi)


def _one_record(
    fig: plt.Figure,
    ax: Any,
    step: float,
    values: np.ndarray,
    key: str,
    phase: str,
    colors: list,
    labels: list[str],
    path: str,
    dpi: int,
) -> str:
    """:func:`plot_usage_over_training` with one record: a stacked bar (lines need two), the title saying so."""
    if key == "info_cost":
        ax.bar(labels, values, color=colors)
        ax.set_ylabel("mean information cost $L_k$")
    else:
        bottom = 0.0
        for value, color, label in zip(values, colors, labels, strict=True):
            ax.bar([f"{step:.0f} frames"], [value], bottom=bottom, color=color, label=label, alpha=0.9)
            bottom += float(value)
        ax.set_ylim(0, 1)
        ax.set_ylabel("share of steps acted" if key == "usage" else r"mean $\alpha_k$")
        ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    what = f"primitive {key.replace('_', ' ')} ({_PHASE_TEXT.get(phase, phase)})"
    ax.set_title(f"{what}: one record, at {step:.0f} frames", fontsize="medium")
    fig.tight_layout()
    return figures.save_figure(fig, path, dpi)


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
    ax.set_title(f"primitive {key.replace('_', ' ')} per task ({_PHASE_TEXT.get(phase, phase)})", fontsize="medium")
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    fig.tight_layout()
    return figures.save_figure(fig, path, dpi)


def information_over_training(source: Records | str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    :param source: Usage records / ``primitive_usage.jsonl`` (its ``phase="train"`` records, all tasks), or a
        ``progress.csv`` with the algorithm's ``primitives/info_cost_<k>`` and ``primitives/alpha_entropy``
    :return: frames ``(n,)``, mean information cost per primitive ``(n, K)``, mean ``H(alpha)`` ``(n,)``
    """
    if isinstance(source, (str, os.PathLike)) and os.fspath(source).endswith(".csv"):
        progress = read_progress(os.fspath(source))
        k = 0
        while f"primitives/info_cost_{k}" in progress:
            k += 1
        if k == 0 or "primitives/alpha_entropy" not in progress:
            raise ValueError(f"{os.fspath(source)!r} has no primitives/info_cost_<k> / primitives/alpha_entropy columns")
        costs = np.stack([progress[f"primitives/info_cost_{i}"] for i in range(k)], axis=1)
        entropy, frames = progress["primitives/alpha_entropy"], progress["time/total_timesteps"]
        valid = ~np.isnan(entropy)
        return frames[valid], costs[valid], entropy[valid]
    records = load_usage(os.fspath(source)) if isinstance(source, (str, os.PathLike)) else source
    records = [r for r in records if r.get("phase", "train") == "train" and r.get("task") is None] or [
        r for r in records if r.get("phase", "train") == "train"
    ]
    if not records:
        raise ValueError("no training records (phase='train') to draw the information cost from")
    frames = np.array([float(r["timesteps"]) for r in records])
    return frames, np.array([r["info_cost"] for r in records], dtype=float), np.array([r["alpha_entropy"] for r in records])


def plot_information_over_training(
    source: Records | str,
    path: str,
    figsize: tuple[float, float] = (9.0, 3.5),
    dpi: int = 100,
) -> str:
    """
    The information cost ``L_k = KL(p_enc(z_k | s) || N(0, I))`` of each primitive (eq. 1) and the entropy of the
    selection ``H(alpha)`` (eq. 2; ``log K``: uniform, 0: one primitive always selected) over training.

    :param source: See :func:`information_over_training`
    :param path: PNG to write
    :param figsize: Figure size (inches)
    :param dpi: Dots per inch
    :return: ``path``
    """
    frames, costs, entropy = information_over_training(source)
    k = costs.shape[1]
    colors = primitive_colors(k)
    fig, (ax_cost, ax_entropy) = plt.subplots(1, 2, figsize=figsize)
    for i in range(k):
        ax_cost.plot(frames, costs[:, i], color=colors[i], label=f"primitive {i}")
    ax_cost.set_xlabel("frames")
    ax_cost.set_ylabel("mean information cost $L_k$ (nats)")
    ax_cost.set_title("information cost per primitive")
    ax_cost.ticklabel_format(axis="y", useOffset=False)  # an offset label ("+2.501") would sit on the title
    ax_cost.legend(fontsize="small")
    ax_entropy.plot(frames, entropy, color="black")
    ax_entropy.axhline(np.log(k), color="grey", linestyle="--", linewidth=1, label=r"$\log K$ (uniform $\alpha$)")
    ax_entropy.set_ylim(-0.02 * max(np.log(k), 1e-3), np.log(k) * 1.05 + 1e-3)
    ax_entropy.set_xlabel("frames")
    ax_entropy.set_ylabel(r"mean $H(\alpha)$ (nats)")
    ax_entropy.set_title("entropy of the selection")
    ax_entropy.legend(fontsize="small")
    fig.tight_layout()
    return figures.save_figure(fig, path, dpi)


# --- where each primitive acts --------------------------------------------------------------------------------
#: the spatial map's floor: the lightest a visited cell gets (a tie of all primitives), as a fraction of full colour
_MIN_STRENGTH = 0.4
_WALL_GREY = 0.25


def grid_goals(evaluation: UsageEvaluation, shape: tuple[int, int]) -> np.ndarray | None:
    """
    :param evaluation: A :class:`~sb3_primitives.analysis.usage.UsageEvaluation`
    :param shape: The grid's ``(rows, cols)``
    :return: The distinct goal cells ``(G, 2)`` as ``(row, col)`` when the goals are grid cells (Four-rooms'
        ``info["goal"]``), else None (no goals, or goals of another kind: MiniGrid's mission tokens)
    """
    goals = evaluation.goals
    if goals is None or goals.ndim != 2 or goals.shape[1] != 2 or len(goals) == 0:
        return None
    if not np.allclose(goals, np.round(goals)):
        return None
    cells = np.unique(np.round(goals).astype(np.int64), axis=0)
    if (cells < 0).any() or (cells[:, 0] >= shape[0]).any() or (cells[:, 1] >= shape[1]).any():
        return None
    return cells


def plot_spatial_usage(
    evaluation: UsageEvaluation | str,
    path: str,
    figsize: tuple[float, float] | None = None,
    dpi: int = 100,
) -> str:
    """
    Map of the grid, each visited cell coloured by the primitive that acted most often there, faded towards white by
    that primitive's share of the cell's steps (full colour: it acted at every step there; palest: a tie of all K, a
    share of 1/K), as the colour bar says; walls dark grey, unvisited cells white, goal cells (Four-rooms) marked
    with a star (the "spatial decomposition"). The title says which episodes it counts.

    :param evaluation: A :class:`~sb3_primitives.analysis.usage.UsageEvaluation` with positions (MiniGrid, Four-rooms)
    :param path: PNG to write
    :param figsize: Figure size (inches); default: 4 inches high, as wide as the grid needs plus the legend
    :param dpi: Dots per inch
    :return: ``path``
    """
    evaluation = load_evaluation(evaluation)
    counts, walls = spatial_usage(evaluation)
    k = counts.shape[-1]
    colors = np.array(primitive_colors(k))
    visits = counts.sum(-1)
    majority = counts.argmax(-1)
    share = np.divide(counts.max(-1), visits, out=np.zeros_like(visits), where=visits > 0)
    # fade towards white by the majority's share: 1/K (a tie of all) -> pale, 1 -> full colour
    if k > 1:
        strength = np.clip((share - 1.0 / k) / (1.0 - 1.0 / k), 0, 1) * (1 - _MIN_STRENGTH) + _MIN_STRENGTH
    else:
        strength = np.ones_like(share)
    image = np.ones((*visits.shape, 3))
    visited = visits > 0
    image[visited] = 1.0 - strength[visited, None] * (1.0 - colors[majority[visited]])
    image[walls] = _WALL_GREY
    if figsize is None:
        figsize = (round(1.8 + 3.0 * visits.shape[1] / visits.shape[0], 1), 4.0)
    fig, ax = plt.subplots(figsize=figsize)
    ax.imshow(image, interpolation="nearest")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(f"acting primitive per cell\n({episodes_text(evaluation)})", fontsize="medium")
    handles: list[Any] = [Patch(color=colors[i], label=f"primitive {i}") for i in range(k)]
    handles += [
        Patch(facecolor=(_WALL_GREY,) * 3, label="wall"),
        Patch(facecolor="white", edgecolor="lightgrey", label="not visited"),
    ]
    goals = grid_goals(evaluation, visits.shape)
    if goals is not None:
        ax.scatter(goals[:, 1], goals[:, 0], marker="*", s=90, c="gold", edgecolors="black", linewidths=0.8, zorder=3)
        handles.append(
            Line2D(
                [], [], marker="*", linestyle="", markersize=10, markerfacecolor="gold", markeredgecolor="black", label="goal"
            )
        )
    if k > 1:  # what pale means: the majority primitive's share of the cell's steps, in grey
        low = 1.0 - _MIN_STRENGTH * (1.0 - 0.3)
        cmap = LinearSegmentedColormap.from_list("share", [(low,) * 3, (0.3,) * 3])
        bar = fig.colorbar(
            ScalarMappable(Normalize(1.0 / k, 1.0), cmap), ax=ax, orientation="horizontal", fraction=0.05, pad=0.03, aspect=30
        )
        bar.set_ticks([1.0 / k, 1.0], labels=[f"1/{k} (a tie)", "1"])
        bar.set_label("shade: the acting primitive's share of the cell's steps", fontsize="small")
        bar.ax.tick_params(labelsize="small")
    ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    fig.tight_layout()
    return figures.save_figure(fig, path, dpi)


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
    Learning curves of several methods: the mean over seeds, with a 95% band where a method has two seeds or more
    (figs. 2-5). The title says which episodes the curves count (evaluation episodes, or the training rollouts
    themselves when the runs have no evaluation: ``rollout/success_rate``, monitor files), a note under the axes
    names the source (:func:`~sb3_primitives.analysis.logs.curve_source`).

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
    banded = False
    for i, (method, c) in enumerate(curves.items()):
        color = cmap(i % 10)
        n_seeds = int(c["n_seeds"])
        label = f"{method} ({n_seeds} seed{'s' if n_seeds > 1 else ''})"
        ax.plot(c["frames"], c["mean"], color=color, label=label)
        if n_seeds >= 2:  # one seed has no band (its mean is the run itself)
            ax.fill_between(c["frames"], c["low"], c["high"], color=color, alpha=0.25, linewidth=0)
            banded = True
    ax.set_xlabel("frames")
    ax.set_ylabel("success rate" if metric == "success" else "episode return")
    if metric == "success":
        ax.set_ylim(-0.02, 1.02)
    episodes = " and ".join(dict.fromkeys(part for c in curves.values() for part in str(c["episodes"]).split(" and ")))
    what = "success rate" if metric == "success" else "episode return"
    single = any(int(c["n_seeds"]) == 1 for c in curves.values())
    if banded:
        statistic = "mean over seeds, 95% band" + (" where 2 seeds or more" if single else "")
    else:
        statistic = "one seed, no band" if len(curves) == 1 else "one seed each, no band"
    ax.set_title(f"{what} of {episodes}\n({statistic})", fontsize="medium")
    ax.legend(fontsize="small")
    notes = ["source: " + "; ".join(dict.fromkeys(str(c["source"]) for c in curves.values()))]
    if "training" in episodes:
        notes.append("training rollouts: the first points average the few episodes finished by then (the shortest)")
    note = "\n".join(textwrap.fill(n, width=int(figsize[0] * 17)) for n in notes)
    text = fig.text(0.01, 0.01, note, fontsize=6, color="dimgrey", va="bottom", ha="left")
    fig.tight_layout()
    bottom = text.get_window_extent(renderer=fig.canvas.get_renderer()).height / fig.bbox.height  # type: ignore[attr-defined]
    fig.tight_layout(rect=(0, bottom + 0.01, 1, 1))
    return figures.save_figure(fig, path, dpi)


# --- everything a log folder has data for ------------------------------------------------------------------------
#: how to get each figure's data, for the messages of :func:`plot_log_dir`
_HOW = {
    USAGE_FILE: f"train with `sb3-primitives train` (or `python -m sb3_primitives.zoo train`), or add "
    f"sb3_primitives.analysis.callbacks.PrimitiveUsageCallback(log_dir=...) to learn(): it writes {USAGE_FILE}",
    EVAL_FILE: f"`sb3-primitives train` writes {EVAL_FILE} after training (and at each evaluation); from Python: "
    "evaluate_usage(model, env).save(...), or PrimitiveUsageCallback as EvalCallback's callback_after_eval",
    "curve": "train with an EvalCallback (evaluations.npz), SB3's logger (progress.csv) or Monitor (*.monitor.csv); "
    "`sb3-primitives train` writes all three",
}


def _say(message: str) -> None:
    print(f"sb3-primitives plot: {message}", file=sys.stderr)


def plot_log_dir(
    log_dir: str,
    out_dir: str | None = None,
    metric: str = "auto",
    method: str = "pca",
    dpi: int = 100,
    verbose: bool = True,
) -> list[str]:
    """
    Write every figure ``log_dir`` has data for: usage over training and per task, and the information cost and
    H(alpha) over training (``primitive_usage.jsonl``, else the algorithm's keys in ``progress.csv``); usage during
    evaluation, the spatial map, the embedding and one evaluation episode's selection step by step (``phase="eval"``
    records, ``usage_eval.npz``); learning curves (a
    run folder of ``sb3-primitives train``, rl-zoo3 or SB3, or a ``ROOT/<method>/<seed>/`` layout; see
    :mod:`sb3_primitives.analysis.logs`). Each figure that cannot be drawn is said on stderr, with how to get its data.

    :param log_dir: The folder
    :param out_dir: Where the PNGs go (default: ``log_dir``)
    :param metric: Learning-curve metric: ``"auto"`` (success when the runs report it, else the return),
        ``"success"`` or ``"reward"``
    :param method: Embedding method, ``"pca"`` or ``"tsne"``
    :param dpi: Dots per inch
    :param verbose: Say on stderr what is drawn from what, and what cannot be drawn
    :return: The PNGs written
    """
    check_choice("metric", metric, ("auto", *METRICS))
    if not os.path.isdir(log_dir):
        raise FileNotFoundError(f"log_dir: {log_dir!r} is not a folder")
    say = _say if verbose else (lambda message: None)
    out_dir = log_dir if out_dir is None else out_dir
    written = []
    usage_file = os.path.join(log_dir, USAGE_FILE)
    progress_file = os.path.join(log_dir, "progress.csv")
    records = load_usage(usage_file) if os.path.isfile(usage_file) else []
    if records:
        for phase in PHASES:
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
            elif phase == "eval":
                say(f"no usage during evaluation: {USAGE_FILE} has no phase='eval' record ({_HOW[EVAL_FILE]})")
    else:
        say(f"no usage over training / per task: no {USAGE_FILE} in {log_dir!r} ({_HOW[USAGE_FILE]})")
    information_source: Records | str | None = records if any(r.get("phase", "train") == "train" for r in records) else None
    if information_source is None and os.path.isfile(progress_file):
        information_source = progress_file
    try:
        if information_source is None:
            raise ValueError(f"no {USAGE_FILE} or progress.csv in {log_dir!r} ({_HOW[USAGE_FILE]})")
        written.append(
            plot_information_over_training(information_source, os.path.join(out_dir, "information_over_training.png"), dpi=dpi)
        )
    except ValueError as error:  # a flat model's progress.csv has no primitives/* columns
        say(f"no information cost / H(alpha) figure: {error}")
    eval_file = os.path.join(log_dir, EVAL_FILE)
    if os.path.isfile(eval_file):
        evaluation = UsageEvaluation.load(eval_file)
        if evaluation.positions is not None:
            written.append(plot_spatial_usage(evaluation, os.path.join(out_dir, "spatial_usage.png"), dpi=dpi))
        else:
            say(f"no spatial map: {EVAL_FILE} has no agent positions (the env is not a grid: MiniGrid, Four-rooms)")
        written.append(plot_embedding(evaluation, os.path.join(out_dir, "embedding.png"), method=method, dpi=dpi))
        written.append(plot_episode_activation(evaluation, os.path.join(out_dir, "episode_activation.png"), dpi=dpi))
    else:
        say(f"no spatial map / embedding / episode activation: no {EVAL_FILE} in {log_dir!r} ({_HOW[EVAL_FILE]})")
    if is_runs_root(log_dir) or has_curve(log_dir):
        written.extend(_learning_curve(log_dir, os.path.join(out_dir, "learning_curves.png"), metric, dpi, say))
    else:
        say(f"no learning curve: no evaluations.npz, progress.csv or *.monitor.csv in {log_dir!r} ({_HOW['curve']})")
    return written


def _learning_curve(log_dir: str, path: str, metric: str, dpi: int, say: Any) -> list[str]:
    """The learning-curve figure of :func:`plot_log_dir` (``metric="auto"``: success, else the return)."""
    errors = []
    for candidate in ("success", "reward") if metric == "auto" else (metric,):
        try:
            written = plot_learning_curves(log_dir, path, metric=candidate, dpi=dpi)
        except (FileNotFoundError, ValueError) as error:
            errors.append(f"{candidate}: {error}")
            continue
        if metric == "auto" and candidate == "reward":
            say("learning curve: episode return (the runs report no success rate; --metric success to insist)")
        return [written]
    hint = " (try --metric reward)" if metric == "success" else ""
    say(f"no learning curve{hint}: " + "; ".join(errors))
    return []


# the drawing functions, and the data functions of sb3_primitives.analysis.logs / .usage that were defined here
__all__ = [
    "EMBEDDING_KINDS",
    "EMBEDDING_METHODS",
    "embed_2d",
    "episode_to_show",
    "information_over_training",
    "learning_curves",
    "load_curve",
    "plot_embedding",
    "plot_episode_activation",
    "plot_information_over_training",
    "plot_learning_curves",
    "plot_log_dir",
    "plot_spatial_usage",
    "plot_usage_over_training",
    "plot_usage_per_task",
    "primitive_colors",
    "read_monitor",
    "read_progress",
    "spatial_usage",
    "task_boundaries",
    "usage_per_task",
]
