#!/usr/bin/env bash
# K=4 combined candidates on the identity cases (5 seeds)
cd "$(dirname "$0")/../.."  # the repository root
C='"beta_ind": 0.001, "beta_reg": 0.001, "advantage_normalization": "per_primitive", "reward_share_coef": 0.1'
nice -n 10 python benchmarks/learning.py --cases 'identity_*' --seeds 0 1 2 3 4 --variants c1 c2 c3 --x2 \
  --variant "c1={\"policy_kwargs\": {\"encoder_init_gain\": 1.0, \"encoder_log_std_init\": -2}, $C}" \
  --variant "c2={\"policy_kwargs\": {\"encoder_init_gain\": 1.414, \"encoder_log_std_init\": -3}, $C}" \
  --variant "c3={\"policy_kwargs\": {\"latent_dim\": 64, \"encoder_init_gain\": 1.414, \"encoder_log_std_init\": -3}, $C}" \
  --out benchmarks/results/learning_k4_identity_combined.json --resume
