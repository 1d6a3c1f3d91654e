#!/usr/bin/env bash
# K=4 parametrisation sweep on the identity cases (5 seeds); each variant keeps the paper's information terms.
cd "$(dirname "$0")/../.."  # the repository root
G='"encoder_init_gain": 1.0, "encoder_log_std_init": -2'
nice -n 10 python benchmarks/learning.py --cases 'identity_*' --seeds 0 1 2 3 4 \
  --variants stock default d_g1s2 d_g1s2_rs01 d_g1s2_rs0 d_g1s2_pp d_g1s2_b001 --x2 d_g1s2 d_g1s2_rs01 \
  --variant "d_g1s2={\"policy_kwargs\": {$G}}" \
  --variant "d_g1s2_rs01={\"policy_kwargs\": {$G}, \"reward_share_coef\": 0.1}" \
  --variant "d_g1s2_rs0={\"policy_kwargs\": {$G}, \"reward_share_coef\": 0.0}" \
  --variant "d_g1s2_pp={\"policy_kwargs\": {$G}, \"advantage_normalization\": \"per_primitive\"}" \
  --variant "d_g1s2_b001={\"policy_kwargs\": {$G}, \"beta_ind\": 0.001, \"beta_reg\": 0.001}" \
  --out benchmarks/results/learning_k4_identity_single_factors.json --resume
