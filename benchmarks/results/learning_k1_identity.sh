#!/usr/bin/env bash
# K=1, no information terms, no reward share ("flat SB3 plus a bottleneck"): encoder initialisations on the identity
# cases (5 seeds), stock SB3 beside them
cd "$(dirname "$0")/../.."  # the repository root
F='"beta_ind": 0, "beta_reg": 0, "reward_share_coef": 0'
nice -n 10 python benchmarks/learning.py --cases 'identity_*' --seeds 0 1 2 3 4 \
  --variants stock k1_flat k1_g1_s2 k1_g1_s4 k1_g14_s3 k1_d64_g14_s3 k1_d64_g1_s0 --x2 \
  --variant "k1_g1_s2={\"policy_kwargs\": {\"n_primitives\": 1, \"encoder_init_gain\": 1.0, \"encoder_log_std_init\": -2}, $F}" \
  --variant "k1_g1_s4={\"policy_kwargs\": {\"n_primitives\": 1, \"encoder_init_gain\": 1.0, \"encoder_log_std_init\": -4}, $F}" \
  --variant "k1_g14_s3={\"policy_kwargs\": {\"n_primitives\": 1, \"encoder_init_gain\": 1.414, \"encoder_log_std_init\": -3}, $F}" \
  --variant "k1_d64_g14_s3={\"policy_kwargs\": {\"n_primitives\": 1, \"latent_dim\": 64, \"encoder_init_gain\": 1.414, \"encoder_log_std_init\": -3}, $F}" \
  --variant "k1_d64_g1_s0={\"policy_kwargs\": {\"n_primitives\": 1, \"latent_dim\": 64, \"encoder_init_gain\": 1.0, \"encoder_log_std_init\": 0}, $F}" \
  --out benchmarks/results/learning_k1_identity.json --resume
