"""Measured and not kept (docs/DESIGN.md §1): the selection's terms clipped on their own at a fixed norm.

``SEL_CLIP=0.5 python benchmarks/results/specialization_v0_9_separate_clip.py ARGS``: ``benchmarks/specialization.py
ARGS`` with the update patched (before ``selection_grad_ratio`` existed; run with the 0.9 ``competition`` preset,
which had no cap then): SB3's terms' gradient clipped to ``max_grad_norm`` and the selection's terms' (information,
reward share, balance, coherence) to ``SEL_CLIP``, then summed. The runs (SEL_CLIP 0.5 and 0.05, seeds 0-4, the
two-context task, Four-rooms 2 goals, the bandits) are in ``specialization_v0_9_separate_clip.json``, variants
``sepclip0.5`` / ``sepclip0.05``; the patch as run backpropagated ``loss - selection + selection.detach()``, the same
gradient as ``loss_parts``' first part here.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import torch as th

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import specialization  # benchmarks/specialization.py

import sb3_primitives.common.on_policy as on_policy
from sb3_primitives.common.losses import loss_parts
from sb3_primitives.common.on_policy_algorithm import HookedOnPolicyAlgorithm

SEL_CLIP = float(os.environ.get("SEL_CLIP", "0.5"))
losses_of = on_policy.primitive_losses


def patched(policy: Any, rollout_data: Any, surrogate: Any, coefs: Any, clip_range_vf: Any = None) -> dict:
    out = losses_of(policy, rollout_data, surrogate, coefs, clip_range_vf)
    sb3_terms, selection = loss_parts(out, coefs)
    params = list(policy.parameters())
    policy._selection_grads = list(zip(params, th.autograd.grad(selection, params, retain_graph=True, allow_unused=True)))
    out["loss"] = sb3_terms + selection.detach()
    return out


def clip(self: Any) -> None:
    th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
    pairs = [(param, grad) for param, grad in getattr(self.policy, "_selection_grads", []) if grad is not None]
    if pairs:
        norm = th.sqrt(sum((grad**2).sum() for _, grad in pairs))
        scale = min(1.0, SEL_CLIP / (float(norm) + 1e-6))
        for param, grad in pairs:
            param.grad = grad * scale if param.grad is None else param.grad + grad * scale
        self.policy._selection_grads = []


if __name__ == "__main__":
    on_policy.primitive_losses = patched  # type: ignore[assignment]
    HookedOnPolicyAlgorithm._clip_grad_norm = clip  # type: ignore[method-assign]
    specialization.main(sys.argv[1:])
