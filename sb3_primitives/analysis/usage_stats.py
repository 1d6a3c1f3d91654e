"""Usage statistics of a set of steps: per primitive usage, alpha and information cost; specialisation measures.

:func:`usage_statistics` (the same formulas as the algorithm's own ``primitives/*`` keys),
:func:`specialization_statistics` (spread, coherence, NMI with labels) and :func:`normalized_mutual_information`.
Re-exported by :mod:`sb3_primitives.analysis.usage`, which writes them to the logger and to the usage records.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def usage_statistics(alphas: np.ndarray, chosen: np.ndarray, info_costs: np.ndarray) -> dict[str, Any]:
    """
    Per-primitive usage statistics of a set of steps.

    :param alphas: Selection weights, ``(..., K)``
    :param chosen: Acting primitive of each step, ``(...)`` integers in ``[0, K)``
    :param info_costs: Information costs ``L_k``, ``(..., K)``
    :return: ``n_steps``, ``n_primitives``, ``usage`` (share of steps each primitive acted), ``alpha`` (mean alpha),
        ``info_cost`` (mean L_k) as lists of K floats, and ``alpha_entropy`` (mean H(alpha))
    """
    alphas = np.asarray(alphas, dtype=np.float64)
    if alphas.ndim < 1 or alphas.shape[-1] < 1:
        raise ValueError(f"alphas must have shape (..., K) with K >= 1, got {alphas.shape}")
    k = alphas.shape[-1]
    alphas = alphas.reshape(-1, k)
    chosen = np.asarray(chosen).reshape(-1)
    info_costs = np.asarray(info_costs, dtype=np.float64).reshape(-1, k)
    if chosen.shape[0] != alphas.shape[0] or info_costs.shape[0] != alphas.shape[0]:
        raise ValueError(
            f"alphas, chosen and info_costs must describe the same steps, got {alphas.shape[0]}, {chosen.shape[0]} "
            f"and {info_costs.shape[0]} steps"
        )
    if alphas.shape[0] == 0:
        raise ValueError("usage_statistics needs at least one step")
    if not (np.isfinite(alphas).all() and np.isfinite(info_costs).all()):  # never report NaN as a collapse
        raise ValueError("alphas and info_costs must be finite: the policy produced NaN / inf (see its parameters)")
    if not np.issubdtype(chosen.dtype, np.integer) or chosen.min() < 0 or chosen.max() >= k:
        raise ValueError(f"chosen must hold integers in [0, {k}), got values in [{chosen.min()}, {chosen.max()}]")
    usage = np.bincount(chosen, minlength=k) / alphas.shape[0]
    entropy = -(alphas * np.log(np.clip(alphas, 1e-12, None))).sum(-1).mean()
    return dict(
        n_steps=int(alphas.shape[0]),
        n_primitives=int(k),
        usage=[float(v) for v in usage],
        alpha=[float(v) for v in alphas.mean(0)],
        info_cost=[float(v) for v in info_costs.mean(0)],
        alpha_entropy=float(entropy),
    )


def normalized_mutual_information(x: np.ndarray, y: np.ndarray) -> float:
    """
    ``I(X; Y) / min(H(X), H(Y))`` of two discrete sequences, from their empirical joint distribution: 1 when one
    determines the other (a primitive per label, or a label per primitive), 0 when they are independent. 0 when either
    is constant (it then shares no information with anything).

    :param x: ``(n,)`` non-negative integers (the acting primitive)
    :param y: ``(n,)`` non-negative integers (the label)
    :return: the NMI in ``[0, 1]``
    """
    x, y = np.asarray(x).reshape(-1), np.asarray(y).reshape(-1)
    if x.shape != y.shape or x.size == 0:
        raise ValueError(f"x and y must be non-empty and of one length, got {x.shape} and {y.shape}")
    for name, v in (("x", x), ("y", y)):
        if not np.issubdtype(v.dtype, np.integer) or v.min() < 0:
            raise ValueError(f"{name} must hold non-negative integers, got dtype {v.dtype} and minimum {v.min()}")
    joint = np.zeros((x.max() + 1, y.max() + 1))
    np.add.at(joint, (x, y), 1.0)
    joint /= x.size
    px, py = joint.sum(1), joint.sum(0)

    def entropy(p: np.ndarray) -> float:
        p = p[p > 0]
        return float(-(p * np.log(p)).sum())

    hx, hy = entropy(px), entropy(py)
    if min(hx, hy) <= 1e-12:
        return 0.0
    nz = joint > 0
    mutual = float((joint[nz] * np.log(joint[nz] / np.outer(px, py)[nz])).sum())
    return float(np.clip(mutual / min(hx, hy), 0.0, 1.0))


def specialization_statistics(
    alphas: np.ndarray,
    chosen: np.ndarray,
    info_costs: np.ndarray,
    labels: np.ndarray | None = None,
    episode_starts: np.ndarray | None = None,
) -> dict[str, Any]:
    """
    How sharply and by what the primitives are selected, over a set of steps (``benchmarks/specialization.py``).

    :param alphas: Selection weights ``(n, K)``
    :param chosen: Acting primitive ``(n,)``
    :param info_costs: ``L_k`` ``(n, K)``
    :param labels: A label per step ``(n,)`` (non-negative integers: the context, the room, the sub-task), or None
    :param episode_starts: ``(n,)`` booleans, True on an episode's first step (the steps of one episode are
        consecutive); None: one episode
    :return: :func:`usage_statistics` plus ``max_alpha`` (mean of ``max_k alpha_k``), ``least_used`` (smallest
        usage share), ``info_cost_spread`` (mean per-step ``max_k L_k - min_k L_k``), ``coherence`` (share of steps,
        after an episode's first, whose acting primitive is the previous step's; None without such a step) and, with
        labels, ``nmi`` (:func:`normalized_mutual_information` of acting primitive and label)
    """
    stats = usage_statistics(alphas, chosen, info_costs)
    k = stats["n_primitives"]
    alphas = np.asarray(alphas, dtype=np.float64).reshape(-1, k)
    info_costs = np.asarray(info_costs, dtype=np.float64).reshape(-1, k)
    chosen = np.asarray(chosen).reshape(-1)
    n = chosen.shape[0]
    starts = np.zeros(n, dtype=bool) if episode_starts is None else np.asarray(episode_starts, dtype=bool).reshape(-1)
    if starts.shape[0] != n:
        raise ValueError(f"episode_starts must have one entry per step ({n}), got {starts.shape[0]}")
    starts[0] = True
    continuing = ~starts[1:]
    same = chosen[1:] == chosen[:-1]
    stats.update(
        max_alpha=float(alphas.max(-1).mean()),
        least_used=float(min(stats["usage"])),
        info_cost_spread=float((info_costs.max(-1) - info_costs.min(-1)).mean()),
        coherence=float(same[continuing].mean()) if continuing.any() else None,
    )
    if labels is not None:
        labels = np.asarray(labels).reshape(-1)
        if labels.shape[0] != n:
            raise ValueError(f"labels must have one entry per step ({n}), got {labels.shape[0]}")
        stats["nmi"] = normalized_mutual_information(chosen, labels)
    return stats


__all__ = ["normalized_mutual_information", "specialization_statistics", "usage_statistics"]
