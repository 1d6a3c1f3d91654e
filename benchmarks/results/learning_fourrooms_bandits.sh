#!/usr/bin/env bash
# Four-rooms-v0 and moving bandits: stock, the old defaults and candidate c3 (5 seeds; c3 also at 2x)
cd "$(dirname "$0")/../.."  # the repository root
C='"beta_ind": 0.001, "beta_reg": 0.001, "advantage_normalization": "per_primitive", "reward_share_coef": 0.1'
nice -n 10 python benchmarks/learning.py --cases fourrooms-ppo bandits-ppo --seeds 0 1 2 3 4 --variants stock default c3 --x2 c3 \
  --variant "c3={\"policy_kwargs\": {\"latent_dim\": 64, \"encoder_init_gain\": 1.414, \"encoder_log_std_init\": -3}, $C}" \
  --out benchmarks/results/learning_fourrooms_bandits.json --resume
