"""What every figure of :mod:`sb3_primitives.analysis.plots` shares: the non-interactive backend, the primitives'
colours, the atomic PNG writer and the episodes line of a title."""

from __future__ import annotations

import os
from functools import partial

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt

from sb3_primitives.analysis.usage import UsageEvaluation
from sb3_primitives.common.checks import check_int
from sb3_primitives.common.files import save_atomic

__all__ = ["episodes_text", "primitive_colors", "save_figure"]


def primitive_colors(n_primitives: int) -> list[tuple[float, float, float]]:
    """:return: one RGB colour per primitive (matplotlib's ``tab10``, ``tab20`` beyond 10), shared by all figures."""
    check_int("n_primitives", n_primitives, minimum=1)
    cmap = plt.get_cmap("tab10" if n_primitives <= 10 else "tab20")
    rgba = [cmap(i % cmap.N) for i in range(n_primitives)]
    return [(float(r), float(g), float(b)) for r, g, b, _ in rgba]




def save_figure(fig: plt.Figure, path: str, dpi: int) -> str:
    """Write ``fig`` to ``path`` (atomically; the PNG is ``figsize * dpi`` pixels) and close it. :return: ``path``"""
    folder = os.path.dirname(path)
    if folder:
        os.makedirs(folder, exist_ok=True)
    save_atomic(path, partial(fig.savefig, dpi=dpi))  # no bbox_inches="tight": the PNG is figsize * dpi pixels
    plt.close(fig)
    return path


def episodes_text(evaluation: UsageEvaluation) -> str:
    """:return: which episodes an evaluation holds, for a figure's title (``"5 evaluation episodes, 802 steps"``)."""
    n = len(evaluation.episode_returns)
    return f"{n} evaluation episode{'s' if n != 1 else ''}, {len(evaluation.chosen)} steps"
