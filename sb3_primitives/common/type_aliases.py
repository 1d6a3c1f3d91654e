"""The named tuples of what the ensemble policy computes per step (as SB3's ``common/type_aliases.py``)."""

from typing import NamedTuple

import torch as th

from sb3_primitives.common.ensemble import RecurrentState


class PrimitiveAction(NamedTuple):
    """What the ensemble did on a batch: the one way it acts (``InfoBottleneckEnsemblePolicy.act``)."""

    actions: th.Tensor  # (B, *action_shape), not clipped
    chosen: th.Tensor  # (B,) the primitive that acted
    log_prob: th.Tensor  # (B,) log-prob of the action as the update sees it (joint with the choice in sample mode)
    alpha: th.Tensor  # (B, K) selection weights
    info_costs: th.Tensor  # (B, K) L_k
    action_params: th.Tensor  # (B, K, P) decoder outputs (logits, or Gaussian means)
    noise: th.Tensor | None  # (B, K, d) encoder noise eps; None when deterministic (z = mu)
    values: th.Tensor | None  # (B, K) V_k, when asked for
    states: RecurrentState | None = None  # recurrent policies: the cells' states after this step


class RolloutExtras(NamedTuple):
    """What the primitives algorithms store per step beyond SB3's (actions, values, log_probs)."""

    noise: th.Tensor  # (B, K, d) encoder noise eps
    alpha: th.Tensor  # (B, K)
    chosen: th.Tensor  # (B,) the primitive that acted
    values: th.Tensor  # (B, K) V_k
    info_costs: th.Tensor  # (B, K) L_k
    states: RecurrentState | None = None  # recurrent policies: the cells' states after this step


__all__ = ["PrimitiveAction", "RolloutExtras"]
