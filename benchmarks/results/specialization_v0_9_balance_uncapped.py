"""Measured and not kept (docs/DESIGN.md §1): ``selection_grad_ratio`` with the balance term outside the cap.

``python benchmarks/results/specialization_v0_9_balance_uncapped.py ARGS``: ``benchmarks/specialization.py ARGS``
with ``losses.loss_parts`` patched so that the balance term goes with SB3's terms (not scaled by the cap) and only the
information, reward-share and coherence terms are capped. The runs (the 0.9 ``competition`` preset, K=2, seeds 0-9,
the two-context task, Four-rooms 2 goals, the bandits) are in ``specialization_v0_9_balance_uncapped.json``, variant
``comp_r1_balfree``.
"""

from __future__ import annotations

import os
import sys
from typing import Any

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import specialization  # benchmarks/specialization.py

import sb3_primitives.common.on_policy as on_policy


def parts(losses: dict[str, Any], coefs: Any) -> tuple[Any, Any]:
    sb3 = losses["policy_loss"] + coefs.ent_coef * losses["entropy_loss"] + coefs.vf_coef * losses["value_loss"]
    sb3 = sb3 + coefs.balance_coef * losses["balance_loss"]
    selection = (
        coefs.beta_ind * losses["info_ind"]
        + coefs.beta_reg * losses["l_reg"]
        + coefs.reward_share_coef * losses["reward_share_loss"]
        + coefs.coherence_coef * losses["coherence_loss"]
    )
    return sb3, selection


if __name__ == "__main__":
    on_policy.loss_parts = parts  # type: ignore[assignment]
    specialization.main(sys.argv[1:])
