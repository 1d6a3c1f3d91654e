#!/usr/bin/env bash
# The runs behind 0.3's defaults (encoder_mean="trunk", encoder_log_std_init=-3, information_cost="mean") and the
# README "Learning efficiency" table; 5 seeds each (bandits K=1: 10), 1 torch thread, two runs at a time on 2 cores.
# Variants named t_* / k4_* / k1_* were run before information_cost existed (the KL was summed); the commands below
# spell them for 0.3's code. "default" in learning_v0_3_k4_sweep.json is 0.2's defaults, in learning_v0_3_final*.json
# 0.3's.
cd "$(dirname "$0")/../.."  # the repository root
R=benchmarks/results
K1='"n_primitives": 1, "encoder_mean": "trunk", "encoder_log_std_init": -3'
# 1. One primitive, information terms and reward share off, mean = the trunk's output (= 0.3's k1_flat)
python benchmarks/learning.py --cases 'identity_*' --variants stock k1_trunk k1_trunk_nonoise --x2 --seeds 0 1 2 3 4 \
  --variant "k1_trunk={\"policy_kwargs\": {$K1}, \"beta_ind\": 0, \"beta_reg\": 0, \"reward_share_coef\": 0}" \
  --variant "k1_trunk_nonoise={\"policy_kwargs\": {\"n_primitives\": 1, \"encoder_mean\": \"trunk\", \"encoder_log_std_init\": -10}, \"beta_ind\": 0, \"beta_reg\": 0, \"reward_share_coef\": 0}" \
  --out $R/learning_v0_3_k1_identity.json
python benchmarks/learning.py --cases fourrooms-ppo bandits-ppo --variants stock k1_trunk k1_trunk_nonoise --x2 \
  --seeds 0 1 2 3 4 5 6 7 8 9 --out $R/learning_v0_3_k1_paper.json --variant "k1_trunk=..." --variant "k1_trunk_nonoise=..."
python benchmarks/learning.py --cases cartpole-ppo pendulum-ppo cartpole-a2c --variants stock k1_trunk --x2 \
  --seeds 0 1 2 3 4 --out $R/learning_v0_3_k1_dynamics.json --variant "k1_trunk=..."
# 2. K=4 with the information terms: the mean as the trunk's output, sigma_0, beta, the KL's reduction
#    (k4_trunk_s3: summed KL, beta 0.005; t_pd: summed KL in the selection, beta / 64; t_tau64: = information_cost="mean")
python benchmarks/learning.py --cases 'identity_*' --variants stock default k4_trunk_s3 k4_trunk_s0 k4_trunk_s3_pp --x2 \
  --seeds 0 1 2 3 4 --out $R/learning_v0_3_k4_sweep.json \
  --variant 'k4_trunk_s3={"policy_kwargs": {"encoder_mean": "trunk", "encoder_log_std_init": -3, "information_cost": "sum"}}' \
  --variant 'k4_trunk_s0={"policy_kwargs": {"encoder_mean": "trunk", "encoder_log_std_init": 0, "information_cost": "sum"}}' \
  --variant 'k4_trunk_s3_pp={"policy_kwargs": {"encoder_mean": "trunk", "encoder_log_std_init": -3, "information_cost": "sum"}, "advantage_normalization": "per_primitive"}'
#    On the same cases (learning_v0_3_k4_sweep.json), each K=4 with mu = the trunk's output, sigma_0 = e^-3 and the
#    summed KL in the selection unless said otherwise:
#      t_off   beta_ind = beta_reg = 0, reward_share_coef 0      t_b0    beta 0 (reward share on)
#      t_rs0   reward_share_coef 0 (beta 0.005)                  t_b001  beta 0.001
#      t_pd    beta 0.005 / 64 (= beta on the KL per dimension, the selection on the summed KL)
#      t_s0_pd, t_s1_pd  t_pd with sigma_0 = 1, e^-1
#      t_tau64 t_pd with temperature 64 (= information_cost="mean": selection and beta on the KL per dimension)
#      c1_sel_sum_beta_per_dim  t_pd, also on Four-rooms and the bandits
# 3. 0.3's defaults ("default") and temperature 0.1 (run as t01, stored as "tau_0.1") against stock at 1x and 2x;
#    "v02" = 0.2's defaults; stock runs reused from 1. with --resume
T='t01={"policy_kwargs": {"temperature": 0.1}}'
python benchmarks/learning.py --cases 'identity_*' fourrooms-ppo bandits-ppo --variants stock t01 --x2 t01 --seeds 0 1 2 3 4 \
  --variant "$T" --out logs/t01_paper.json --resume
python benchmarks/learning.py --cases 'identity_*' fourrooms-ppo bandits-ppo --variants stock default --seeds 0 1 2 3 4 \
  --out logs/final_paper.json --resume   # 0.3's defaults, 1x and 2x
python benchmarks/learning.py --cases cartpole-a2c cartpole-ppo pendulum-ppo --variants stock t01 --x2 --seeds 0 1 2 3 4 \
  --variant "$T" --out logs/t01_dyn.json --resume   # --x2 without names: 1x only
python benchmarks/learning.py --cases cartpole-a2c cartpole-ppo pendulum-ppo --variants stock default v02 --x2 \
  --seeds 0 1 2 3 4 --variant 'v02={"policy_kwargs": {"encoder_mean": "linear", "latent_dim": 16, "encoder_log_std_init": 0, "information_cost": "sum"}}' \
  --out logs/default_dyn.json --resume   # 0.3's defaults at 1x (cartpole-ppo also 2x), 0.2's defaults
# Pendulum diagnostics (0.3's defaults but for the one change, 1-2 seeds): information terms off, K=2, selection="sample", reward_split=False
#   (p_off / p_k2 / p_sample / p_nosplit in learning_v0_3_final_dynamics.json)
# Merged into learning_v0_3_final.json (identity, Four-rooms, bandits) and learning_v0_3_final_dynamics.json
python benchmarks/learning.py --report --out $R/learning_v0_3_final.json > $R/learning_v0_3_final.txt
python benchmarks/learning.py --report --out $R/learning_v0_3_final_dynamics.json --cases 'cartpole-*' pendulum-ppo \
  > $R/learning_v0_3_final_dynamics.txt
# Temperature 0.25 / 0.1 on the A2C identity cases and the bandits: learning_v0_3_temperature.json
