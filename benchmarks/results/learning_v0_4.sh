#!/usr/bin/env bash
# The runs behind 0.4's defaults (the encoder's sigma clamped at sigma_0: encoder_log_std_max=None -> -3; the decoders'
# policy gradient on the total advantage: reward_split=False) and the README "Learning efficiency" table. 5 seeds each
# (bandits K=1: 10), 1 torch thread, two or three runs at a time on 2 cores. Stock SB3 runs are 0.3's
# (learning_v0_3_final*.json, learning_v0_3_k1_paper.json: the config hash covers no code, and stock SB3 did not change).
# Every variant spells 0.4's defaults explicitly where it uses them, so the runs made while 0.3's defaults were the
# code's mean the same: "cap3" = encoder_log_std_max -3, "ns" = reward_split false. Sections 1-4 and 6 ran before
# reward_share_scale existed (the reward-share term on raw rewards, = reward_share_scale "none"; with today's code add
# "reward_share_scale": "none" to each variant to rerun them): "cap3_ns" is 0.4's defaults but for that term. It makes
# no difference where the advantages are not normalised (SB3's A2C default: every A2C case) or the reward is constant
# (CartPole), so "cap3_ns" is 0.4's defaults there. Section 7 reruns the other cases with 0.4's defaults ("default").
cd "$(dirname "$0")/../.."  # the repository root
R=benchmarks/results
V_CAP3='cap3={"policy_kwargs": {"encoder_log_std_max": -3}}'
V_CAP3_RS01='cap3_rs01={"policy_kwargs": {"encoder_log_std_max": -3}, "reward_share_coef": 0.1}'
V_CAP3_RS0='cap3_rs0={"policy_kwargs": {"encoder_log_std_max": -3}, "reward_share_coef": 0}'
V_RS0='rs0={"reward_share_coef": 0}'   # with 0.3's code: clamp at 2, split
V_CAP3_NS='cap3_ns={"policy_kwargs": {"encoder_log_std_max": -3}, "reward_split": false}'   # = 0.4's defaults
V_CAP3_T01='cap3_t01={"policy_kwargs": {"encoder_log_std_max": -3, "temperature": 0.1}}'
V_NS='ns={"policy_kwargs": {"encoder_log_std_max": 2}, "reward_split": false}'
V_CAP3_NS_SUM='cap3_ns_sum={"policy_kwargs": {"encoder_log_std_max": -3, "information_cost": "sum"}, "reward_split": false}'
V_CAP3_NS_T01='cap3_ns_t01={"policy_kwargs": {"encoder_log_std_max": -3, "temperature": 0.1}, "reward_split": false}'
K1='k1_flat={"policy_kwargs": {"n_primitives": 1}, "beta_ind": 0, "beta_reg": 0, "reward_share_coef": 0}'

# 1. Identity cases, K=4, 1x: which of the two changes matters (learning_v0_4_sweep.json; cap3_ns_sum stopped
#    after 4 cases, clearly worse). "rs0", "cap3*", "cap3_t01" ran with reward_split=True (0.3's update).
python benchmarks/learning.py --cases 'identity_*' --variants stock cap3 cap3_rs01 cap3_rs0 rs0 cap3_ns cap3_t01 ns cap3_ns_sum \
  --x2 --seeds 0 1 2 3 4 --variant "$V_CAP3" --variant "$V_CAP3_RS01" --variant "$V_CAP3_RS0" --variant "$V_RS0" \
  --variant "$V_CAP3_NS" --variant "$V_CAP3_T01" --variant "$V_NS" --variant "$V_CAP3_NS_SUM" \
  --out $R/learning_v0_4_sweep.json --resume
python benchmarks/learning.py --cases 'identity_*' --variants cap3_ns --x2 cap3_ns --seeds 0 1 2 3 4 \
  --variant "$V_CAP3_NS" --out $R/learning_v0_4_sweep.json --resume   # 2x
# 1b. The split advantage estimated as alpha_k(s_t) * A_t (a temporary switch in losses.py, removed: not an option)
#    -> learning_v0_4_alpha_split.json, variant cap3_as (= cap3 with that estimate)
# 2. Pendulum, K=4, 1x (learning_v0_4_pendulum_sweep.json; cap3 / cap3_rs01 / cap3_rs0 / rs0 stopped after 2 seeds)
python benchmarks/learning.py --cases pendulum-ppo --variants stock cap3_rs0 cap3_rs01 cap3 rs0 cap3_ns --x2 cap3_ns \
  --seeds 0 1 2 3 4 --variant "$V_CAP3" --variant "$V_CAP3_RS01" --variant "$V_CAP3_RS0" --variant "$V_RS0" \
  --variant "$V_CAP3_NS" --out $R/learning_v0_4_pendulum_sweep.json --resume
python benchmarks/learning.py --cases pendulum-ppo --variants cap3_ns_t01 --x2 --seeds 0 1 --variant "$V_CAP3_NS_T01" \
  --out $R/learning_v0_4_pendulum_sweep.json --resume
# 3. 0.4's defaults on the other cases (1x; 2x where 1x misses stock's median)
python benchmarks/learning.py --cases cartpole-ppo cartpole-a2c fourrooms-ppo --variants cap3_ns --x2 --seeds 0 1 2 3 4 \
  --variant "$V_CAP3_NS" --out $R/learning_v0_4_final.json --resume
python benchmarks/learning.py --cases bandits-ppo --variants cap3_ns --x2 cap3_ns --seeds 0 1 2 3 4 \
  --variant "$V_CAP3_NS" --out $R/learning_v0_4_final.json --resume
# 4. One primitive without information terms or reward share, 0.4's code (must show 1)
python benchmarks/learning.py --cases 'identity_*' fourrooms-ppo cartpole-ppo pendulum-ppo cartpole-a2c --variants k1_flat \
  --x2 --seeds 0 1 2 3 4 --variant "$K1" --out $R/learning_v0_4_final.json --resume
python benchmarks/learning.py --cases bandits-ppo --variants k1_flat --x2 --seeds 0 1 2 3 4 5 6 7 8 9 --variant "$K1" \
  --out $R/learning_v0_4_final.json --resume
# 5. The tables: see 7.
# 6. The mechanism (Pendulum, K=4, 40k frames, seed 0): encoder sigma, L_k, corr(A_k, A) per rollout
python benchmarks/encoder_diagnostics.py --case pendulum-ppo --out $R/encoder_diagnostics_pendulum_v0_4.json
python benchmarks/encoder_diagnostics.py --case pendulum-ppo --out $R/encoder_diagnostics_pendulum_v0_3.json \
  --variant '{"policy_kwargs": {"encoder_log_std_max": 2}, "reward_split": true, "reward_share_scale": "none"}'
python benchmarks/encoder_diagnostics.py --case pendulum-ppo --out $R/encoder_diagnostics_pendulum_v0_3_rs0.json \
  --variant '{"policy_kwargs": {"encoder_log_std_max": 2}, "reward_share_coef": 0, "reward_split": true, "reward_share_scale": "none"}'
python benchmarks/encoder_diagnostics.py --case pendulum-ppo --out $R/encoder_diagnostics_pendulum_clamp_split.json \
  --variant '{"reward_split": true, "reward_share_scale": "none"}'
# 7. 0.4's defaults (with reward_share_scale="advantage") where the advantages are normalised and the reward is not
#    constant: the PPO identity cases, Pendulum, Four-rooms, the bandits -> learning_v0_4_final.json, variant "default";
#    "cap3_ns_rs0" (reward share off) and "cap3_ns_sn" (= "default", run through a temporary switch) were the screens
python benchmarks/learning.py --cases 'identity_*-ppo' fourrooms-ppo bandits-ppo --variants default --x2 default \
  --seeds 0 1 2 3 4 --out $R/learning_v0_4_final.json --resume
python benchmarks/learning.py --cases pendulum-ppo --variants default --x2 default --seeds 0 1 2 3 4 \
  --out $R/learning_v0_4_final.json --resume
python benchmarks/learning.py --report --out $R/learning_v0_4_final.json --variant "$K1" --variant "$V_CAP3_NS" \
  --variants stock k1_flat cap3_ns default --x2 cap3_ns default > $R/learning_v0_4_final.txt
python benchmarks/learning.py --report --out $R/learning_v0_4_final.json --variant "$K1" --variants stock k1_flat \
  --cases bandits-ppo --seeds 0 1 2 3 4 5 6 7 8 9 >> $R/learning_v0_4_final.txt
# 8. Quick mode against 0.3's
python benchmarks/learning.py --quick --out $R/learning_quick_v0_4.json --compare $R/learning_quick_v0_3.json
