"""Run a benchmark with the surrogate's gradient through log alpha changed (docs/DESIGN.md §1, "The policy gradient
through the selection"; measured, not kept). Environment variable SURR_SEL: ``det``: log alpha detached in the
surrogate's log-prob (the selection learns from its own terms only); ``cap``: that gradient counted among the
selection's terms, i.e. under ``selection_grad_ratio`` (two forwards per minibatch: same values, the gradient split)::

    SURR_SEL=cap python benchmarks/results/surrogate_selection_v0_9.py benchmarks/learning.py --quick \
        --cases 'identity_*-a2c' --variants r1_cap --x2 r1_cap --variant 'r1_cap={"preset": "competition"}' --out ...
    SURR_SEL=det python benchmarks/results/surrogate_selection_v0_9.py benchmarks/specialization.py \
        --tasks twocontext fourrooms2 bandits --seeds 0 1 --variants det \
        --variant 'det={"preset": "competition", "policy_kwargs": {"n_primitives": 2}, "selection_grad_ratio": 0.25}'

Results: surrogate_selection_v0_9.{json,txt} (learning benchmark: the A2C identity cases, Pendulum) and
specialization_v0_9_surrogate.{json,txt}.
"""

import os
import runpy
import sys

from sb3_primitives.common import distributions, on_policy

MODE = os.environ["SURR_SEL"]
_orig_combine = distributions.PrimitiveMixtureDistribution.combine_log_prob
_state = {"detach": False}


def combine_log_prob(self, log_alpha, log_pi, chosen):
    return _orig_combine(self, log_alpha.detach() if _state["detach"] else log_alpha, log_pi, chosen)


distributions.PrimitiveMixtureDistribution.combine_log_prob = combine_log_prob
_orig_losses, _orig_parts = on_policy.primitive_losses, on_policy.loss_parts


def primitive_losses(policy, rollout_data, surrogate, coefs, clip_range_vf=None):
    if MODE == "det":
        _state["detach"] = True
        try:
            return _orig_losses(policy, rollout_data, surrogate, coefs, clip_range_vf)
        finally:
            _state["detach"] = False
    _state["detach"] = True
    try:
        detached = _orig_losses(policy, rollout_data, surrogate, coefs, clip_range_vf)
    finally:
        _state["detach"] = False
    full = _orig_losses(policy, rollout_data, surrogate, coefs, clip_range_vf)
    full["surrogate_selection"] = full["policy_loss"] - detached["policy_loss"]
    full["policy_loss"] = detached["policy_loss"]
    return full


def loss_parts(losses, coefs):
    sb3, selection = _orig_parts(losses, coefs)
    if "surrogate_selection" in losses:
        selection = selection + losses["surrogate_selection"]
    return sb3, selection


on_policy.primitive_losses, on_policy.loss_parts = primitive_losses, loss_parts
if __name__ == "__main__":
    script = sys.argv[1]
    sys.argv = [script, *sys.argv[2:]]
    runpy.run_path(script, run_name="__main__")
