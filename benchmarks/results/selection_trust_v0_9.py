"""Run a benchmark with a trust region on the selection (docs/DESIGN.md §1, "A trust region on the selection"; measured
with this patch, not built): ``STAB * mean_s KL(alpha_rollout(s) || alpha(s))`` among the selection's terms (under
``selection_grad_ratio``), so that the partition moves slowly between rollouts (PPO's epochs; A2C's one step starts
at the rollout's alpha, where the term and its gradient are 0). It rides on the coherence term (the samples'
``previous_alphas`` carry both alphas), so it needs ``coherence_coef`` = 0.3, the ``"competition"`` preset's::

    STAB=0.1 python benchmarks/results/selection_trust_v0_9.py benchmarks/specialization.py \
        --tasks twocontext fourrooms2 bandits --seeds 0 1 2 3 4 5 6 --variants stab01 \
        --variant 'stab01={"preset": "competition", "policy_kwargs": {"n_primitives": 2}, "selection_grad_ratio": 0.25}'

Results: specialization_v0_9_selection_trust.{json,txt}, learning_v0_9_pendulum_selection_trust.{json,txt}.
"""

import os
import runpy
import sys

import torch as th

from sb3_primitives.common import buffers, losses

STAB = float(os.environ["STAB"])
_orig_with = buffers._PrimitiveFieldsMixin._with_primitive_fields
_orig_coh = losses.coherence_loss


def _with_primitive_fields(self, base, batch_inds):
    samples = _orig_with(self, base, batch_inds)
    old = self.to_torch(self.alphas[batch_inds])
    return samples._replace(previous_alphas=th.cat([samples.previous_alphas, old], -1))


def coherence_loss(log_alpha, previous_alpha):
    k = log_alpha.shape[-1]
    coherence = _orig_coh(log_alpha, previous_alpha[:, :k])
    old = previous_alpha[:, k:]
    stability = (old * (th.log(old.clamp_min(1e-12)) - log_alpha)).sum(-1).mean()
    return coherence + STAB / COH * stability


buffers._PrimitiveFieldsMixin._with_primitive_fields = _with_primitive_fields
losses.coherence_loss = coherence_loss
COH = 0.3
if __name__ == "__main__":
    script = sys.argv[1]
    sys.argv = [script, *sys.argv[2:]]
    runpy.run_path(script, run_name="__main__")
