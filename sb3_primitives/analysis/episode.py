"""One evaluation episode step by step: each primitive's alpha and the acting primitive, with the sub-task phases of
MiniGrid tasks with a locked door (:func:`plot_episode_activation`, drawn by ``sb3-primitives plot`` as
``episode_activation.png``; also importable from :mod:`sb3_primitives.analysis.plots`)."""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch

from sb3_primitives.analysis import figures
from sb3_primitives.analysis.figures import primitive_colors
from sb3_primitives.analysis.usage import UsageEvaluation, load_evaluation
from sb3_primitives.common.checks import check_int
from sb3_primitives.envs.adapters import DOOR_PHASES

#: the phase row's greys, one per :data:`~sb3_primitives.envs.adapters.DOOR_PHASES` entry
_PHASE_GREYS = (0.85, 0.55, 0.25)


def episode_to_show(evaluation: UsageEvaluation) -> int:
    """
    :param evaluation: A :class:`~sb3_primitives.analysis.usage.UsageEvaluation`
    :return: The episode :func:`plot_episode_activation` draws by default: the first successful one; else the first
        that reaches the furthest sub-task phase (with ``task_phases``); else the first
    """
    successes = np.nan_to_num(np.asarray(evaluation.successes, dtype=float), nan=0.0)
    if (successes > 0).any():
        return int(np.flatnonzero(successes > 0)[0])
    if evaluation.task_phases is not None and len(evaluation.task_phases):
        furthest = evaluation.task_phases.max()
        return int(evaluation.episode[np.flatnonzero(evaluation.task_phases == furthest)[0]])
    return 0


def plot_episode_activation(
    evaluation: UsageEvaluation | str,
    path: str,
    episode: int | None = None,
    figsize: tuple[float, float] = (7.0, 3.2),
    dpi: int = 100,
) -> str:
    """
    One evaluation episode step by step: each primitive's alpha, stacked, and below it the primitive that acted; with
    sub-task phases (MiniGrid tasks with a locked door: key not carried, key carried, door open) a row of greys below
    gives the phase of each step and dashed lines its changes, so one sees whether the acting primitive changes with
    the sub-task (as the bottom row of the paper's motion-imitation snapshots shows the probability of selecting each
    primitive over a motion).

    :param evaluation: A :class:`~sb3_primitives.analysis.usage.UsageEvaluation`, or its ``.npz``
    :param path: PNG to write
    :param episode: Which episode (default: :func:`episode_to_show`)
    :param figsize: Figure size (inches)
    :param dpi: Dots per inch
    :return: ``path``
    """
    evaluation = load_evaluation(evaluation)
    n_episodes = len(evaluation.episode_returns)
    episode = episode_to_show(evaluation) if episode is None else check_int("episode", episode, minimum=0)
    if episode >= n_episodes:
        raise ValueError(f"episode must be below the number of episodes, {n_episodes}, got {episode}")
    steps = np.flatnonzero(evaluation.episode == episode)
    alphas, chosen = evaluation.alphas[steps], evaluation.chosen[steps]
    k, t = evaluation.n_primitives, np.arange(len(steps))
    colors = primitive_colors(k)
    n_rows = 1 + (evaluation.task_phases is not None)
    fig, (ax, strip) = plt.subplots(2, 1, figsize=figsize, sharex=True, gridspec_kw=dict(height_ratios=[4, n_rows]))
    # step t's alpha drawn over [t, t + 1): the last row once more closes the last step
    edges, heights = np.append(t, len(steps)), np.concatenate([alphas, alphas[-1:]]).T
    ax.stackplot(edges, heights, colors=colors, step="post", labels=[f"primitive {i}" for i in range(k)])
    ax.set_ylim(0, 1)
    ax.set_xlim(0, max(len(steps), 1))
    ax.set_ylabel("alpha")
    rows, names = [np.array(colors)[chosen]], ["acts"]
    handles: list[Any] = []
    if evaluation.task_phases is not None:  # a second row, one grey per phase (explained in the legend)
        phases = np.clip(evaluation.task_phases[steps], 0, len(_PHASE_GREYS) - 1)
        rows.append(np.repeat(np.array(_PHASE_GREYS)[phases, None], 3, axis=1))
        names.append("phase")
        handles = [Patch(color=(grey,) * 3, label=DOOR_PHASES[i]) for i, grey in enumerate(_PHASE_GREYS)]
        for change in np.flatnonzero(np.diff(phases)) + 1:
            ax.axvline(change, color="black", linewidth=0.8, linestyle="--")
    strip.imshow(np.stack(rows), aspect="auto", interpolation="nearest", extent=(0, len(steps), len(rows), 0))
    strip.set_yticks(np.arange(len(rows)) + 0.5, names)
    strip.set_xlabel("step of the episode")
    if handles:
        strip.legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="x-small")
    success = evaluation.successes[episode]
    outcome = "" if np.isnan(success) else (", success" if success > 0 else ", no success")
    ax.set_title(
        f"selection over evaluation episode {episode} of {n_episodes} "
        f"({len(steps)} steps, return {evaluation.episode_returns[episode]:.3g}{outcome})",
        fontsize="medium",
    )
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    fig.tight_layout()
    return figures.save_figure(fig, path, dpi)


__all__ = ["episode_to_show", "plot_episode_activation"]
