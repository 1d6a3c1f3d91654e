#!/usr/bin/env bash
# A prototype measured in 0.8's session, not kept: the balance term's gradient taken at the ROLLOUT's usage instead of
# the minibatch's (losses.balance_loss returned ln K + sum_k mean_B(alpha_k) log u_k, with u the rollout buffer's mean
# alpha, detached; a temporary code change behind SB3P_BALANCE_REF=1). Motivation: the two-context task's minibatches
# hold env-chunks of one context each, so a minibatch balance pushes against a primitive that owns a context.
# Result (two-context, 50k frames, seeds 0-2; 0.6's "competition" preset on the same seeds: NMI 0.735 / 0.633 / 0.426,
# least used 0.50 / 0.45 / 0.11, return 373 / 495 / 212):
#   comp_ref_c1 (competition preset, rollout balance, coherence 1.0): NMI 0.647 / 0.673 / 0.448, least used 0.45 / 0.38
#     / 0.29, return 355 / 253 / 130: no collapse at coherence 1 (0.6 measured one primitive at 83-92% there), but no
#     better NMI, and less return;
#   comp_ref (competition preset, rollout balance, coherence 0.3): seed 0 NMI 0.139, return 69 (stopped).
SB3P_BALANCE_REF=1 python benchmarks/specialization.py --tasks twocontext --seeds 0 1 2 --out logs/ref.json --resume \
  --variants comp_ref_c1 comp_ref \
  --variant 'comp_ref={"preset": "competition", "policy_kwargs": {"n_primitives": 2}}' \
  --variant 'comp_ref_c1={"preset": "competition", "policy_kwargs": {"n_primitives": 2}, "coherence_coef": 1.0}'
