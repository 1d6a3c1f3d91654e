"""The embedding figure: primitives' states, goals or actions in 2-D (PCA or t-SNE), coloured by the acting primitive
(``sb3-primitives plot``; re-exported by :mod:`sb3_primitives.analysis.plots`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch

from sb3_primitives.analysis import figures
from sb3_primitives.analysis.figures import episodes_text, primitive_colors
from sb3_primitives.analysis.usage import UsageEvaluation, load_evaluation
from sb3_primitives.common.checks import check_choice, check_int

EMBEDDING_METHODS = ("pca", "tsne")
EMBEDDING_KINDS = ("states", "goals", "actions")

__all__ = ["EMBEDDING_KINDS", "EMBEDDING_METHODS", "embed_2d", "plot_embedding"]


def _pca(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:return: the first two principal components of ``x`` ``(N, 2)`` and the share of the variance of each ``(2,)``."""
    centred = x - x.mean(0)
    u, s, _ = np.linalg.svd(centred, full_matrices=False)
    coords = u[:, :2] * s[:2]
    total = float((s**2).sum())
    ratios = (s[:2] ** 2) / total if total > 0 else np.zeros(min(2, len(s)))
    if coords.shape[1] < 2:
        coords = np.concatenate([coords, np.zeros((coords.shape[0], 2 - coords.shape[1]))], axis=1)
        ratios = np.concatenate([ratios, np.zeros(2 - len(ratios))])
    return coords, ratios


def embed_2d(x: np.ndarray, method: str = "pca", seed: int = 0) -> np.ndarray:
    """
    Embed points in 2-D.

    :param x: Points ``(N, D)``
    :param method: ``"pca"`` (numpy's SVD of the centred data) or ``"tsne"`` (needs scikit-learn)
    :param seed: Random seed of t-SNE
    :return: ``(N, 2)`` coordinates (a missing second component, D = 1 or constant data, is 0)
    """
    check_choice("method", method, EMBEDDING_METHODS)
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
    return _pca(x)[0]


#: the goals panel of :func:`plot_embedding` is bars of usage per goal when there are at most this many distinct goals
MAX_GOAL_BARS = 12


def _missions(goals: np.ndarray) -> list[str] | None:
    """:return: the goals as MiniGrid missions (word ids of the shared vocabulary, 0 the padding), or None if they are not."""
    if goals.shape[1] <= 3 or not np.allclose(goals, np.round(goals)) or (goals < 0).any():
        return None
    from sb3_primitives.envs.minigrid import MISSION_VOCAB  # minigrid is a dependency; imported only for these goals

    ids = np.round(goals).astype(np.int64)
    if ids.max() >= len(MISSION_VOCAB) or not ids.any(axis=1).all():
        return None
    return [" ".join(MISSION_VOCAB[i] for i in row if i != 0) for row in ids]


def _goal_label(goal: np.ndarray, index: int) -> str:
    """A goal's tick label: its value when short and integer (a Four-rooms cell ``(11, 7)``), else ``goal <index>``."""
    if goal.size <= 3 and np.allclose(goal, np.round(goal)):
        return "(" + ", ".join(str(int(v)) for v in np.round(goal)) + ")"
    return f"goal {index}"


def _goals_bars(ax: Any, goals: np.ndarray, chosen: np.ndarray, colors: np.ndarray) -> None:
    """
    The goals panel with few distinct goals: per goal, the share of its steps each primitive acted (stacked); a bar
    per cell (Four-rooms), or a horizontal bar per mission (MiniGrid, its words as the label).
    """
    distinct, inverse = np.unique(goals.reshape(len(goals), -1), axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    k = len(colors)
    shares = np.stack([np.bincount(chosen[inverse == g], minlength=k) / (inverse == g).sum() for g in range(len(distinct))])
    x = np.arange(len(distinct))
    bottom = np.zeros(len(distinct))
    missions = _missions(distinct)
    for i in range(k):
        if missions is None:
            ax.bar(x, shares[:, i], bottom=bottom, color=colors[i], width=0.7)
        else:
            ax.barh(x, shares[:, i], left=bottom, color=colors[i], height=0.7)
        bottom += shares[:, i]
    if missions is None:
        labels = [_goal_label(g, j) for j, g in enumerate(distinct)]
        ax.set_xticks(x, labels, fontsize="small", rotation=45 if len(x) > 4 else 0)
        ax.set_ylim(0, 1)
        ax.set_xlabel("goal (row, col)" if distinct.shape[1] == 2 else "goal")
        ax.set_ylabel("share of the goal's steps")
        ax.set_title(f"acting primitive per goal ({len(distinct)} goals)", fontsize="medium")
    else:
        ax.set_yticks(x, missions, fontsize="x-small")
        ax.invert_yaxis()
        ax.set_xlim(0, 1)
        ax.set_xlabel("share of the mission's steps", fontsize="small")
        ax.set_title(f"acting primitive per mission ({len(distinct)})", fontsize="medium")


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
    probabilities (a discrete action alone embeds to a handful of points). Goals: with at most
    :data:`MAX_GOAL_BARS` distinct goals (Four-rooms' 2 to 8 cells, a few MiniGrid missions) an embedding would be
    that many dots, so the panel shows instead, per goal, the share of its steps each primitive acted (MiniGrid's
    missions by their words); with more an embedding like the others. Kinds the record lacks (no goals) are skipped.
    The axes say the share of the variance each principal component holds (PCA); the title says which episodes the
    figure uses.

    :param evaluation: A :class:`~sb3_primitives.analysis.usage.UsageEvaluation` or its ``.npz``
    :param path: PNG to write
    :param kinds: Any of ``"states"``, ``"goals"``, ``"actions"``, one panel each
    :param method: ``"pca"`` or ``"tsne"`` (scikit-learn)
    :param max_points: Subsample to at most this many steps (uniformly at random; the goal bars count every step)
    :param seed: Random seed of the subsampling and of t-SNE
    :param figsize: Figure size (inches); default ``(3.2 * panels + 1.4, 3.4)``
    :param dpi: Dots per inch
    :return: ``path``
    """
    evaluation = load_evaluation(evaluation)
    check_choice("method", method, EMBEDDING_METHODS)
    if isinstance(kinds, str) or not kinds or any(k not in EMBEDDING_KINDS for k in kinds):
        raise ValueError(f"kinds must be a non-empty sequence of {EMBEDDING_KINDS}, got {kinds!r}")
    check_int("max_points", max_points, minimum=2)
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
        figsize = (3.2 * len(panels) + 1.4, 3.4)
    fig, axes = plt.subplots(1, len(panels), figsize=figsize, squeeze=False)
    for ax, kind in zip(axes[0], panels, strict=True):
        values = np.asarray(data[kind])
        if kind == "goals" and len(np.unique(values.reshape(n, -1), axis=0)) <= MAX_GOAL_BARS:
            _goals_bars(ax, values, evaluation.chosen, colors)
            continue
        points = values[index].reshape(len(index), -1).astype(np.float64)
        if method == "pca":
            coords, ratios = _pca(points)
            ax.set_xlabel(f"PC 1 ({ratios[0]:.0%} of the variance)", fontsize="small")
            ax.set_ylabel(f"PC 2 ({ratios[1]:.0%})", fontsize="small")
        else:
            coords = embed_2d(points, method, seed)
            ax.set_xlabel("t-SNE 1", fontsize="small")
            ax.set_ylabel("t-SNE 2", fontsize="small")
        ax.scatter(coords[:, 0], coords[:, 1], c=colors[evaluation.chosen[index]], s=8, alpha=0.6, linewidths=0)
        ax.set_title(f"{kind} ({'PCA' if method == 'pca' else 't-SNE'})", fontsize="medium")
        ax.set_xticks([])
        ax.set_yticks([])
    handles = [Patch(color=colors[i], label=f"primitive {i}") for i in range(evaluation.n_primitives)]
    axes[0][-1].legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    fig.suptitle(f"coloured by the acting primitive: {episodes_text(evaluation)}", fontsize="medium")
    fig.tight_layout()
    return figures.save_figure(fig, path, dpi)


# --- learning curves ------------------------------------------------------------------------------------------------
