#!/usr/bin/env bash
# The runs behind 0.5's default reward_share_coef=0.1 (0.4: 1.0, eq. 5's weight) and the README "Learning efficiency"
# table. 5 seeds each (Pendulum 0.5 and stock: 10, the weight chosen on seeds 0-4 and checked on 5-9), 1 torch thread,
# two or three runs at a time on 2 cores. Stock SB3 and k1_flat runs (seeds 0-4) are 0.4's (learning_v0_4_final.json:
# the config hash covers no code, stock SB3 did not change, and k1_flat sets reward_share_coef=0 itself). Every variant
# spells its weight, so the runs mean the same before and after the default changed: "rs01" = 0.5's defaults,
# "rs1" = 0.4's; "v0_4" in learning_v0_5_share_sweep.json is 0.4's "default" runs (config {}, 0.4's code: weight 1.0).
# CartPole: a constant reward makes the term exactly 0, so 0.4's "cap3_ns" runs are 0.5's (PPO and A2C checked:
# identical parameters after 3k steps with weights 1.0, 0.1 and 0).
cd "$(dirname "$0")/../.."  # the repository root
R=benchmarks/results
L=logs/s6
V_RS03='rs03={"reward_share_coef": 0.3}'
V_RS01='rs01={"reward_share_coef": 0.1}'
V_RS0='rs0={"reward_share_coef": 0}'
V_RS1='rs1={"reward_share_coef": 1.0}'
V_B001='b001={"beta_ind": 0.001, "beta_reg": 0.001}'
K1='k1_flat={"policy_kwargs": {"n_primitives": 1}, "beta_ind": 0, "beta_reg": 0, "reward_share_coef": 0}'
V_CAP3_NS='cap3_ns={"policy_kwargs": {"encoder_log_std_max": -3}, "reward_split": false}'
mkdir -p $L
# 1. Pendulum, K=4, seeds 0-4: the reward-share weight (1.0 = 0.4's runs) and beta 0.001 (the paper grid's lowest)
for v in "$V_RS03" "$V_RS01" "$V_RS0" "$V_B001"; do
  n=${v%%=*}
  python benchmarks/learning.py --cases pendulum-ppo --variants "$n" --x2 --seeds 0 1 2 3 4 --variant "$v" \
    --out $L/pend_$n.json --resume
done
python benchmarks/learning.py --cases pendulum-ppo --variants rs03 --x2 rs03 --seeds 0 1 2 3 4 --variant "$V_RS03" --out $L/pend_rs03.json --resume
python benchmarks/learning.py --cases pendulum-ppo --variants rs01 --x2 rs01 --seeds 0 1 2 3 4 --variant "$V_RS01" --out $L/pend_rs01.json --resume
# 2. The other cases with weights 0.3 and 0.1 (1x and 2x)
python benchmarks/learning.py --cases 'identity_*' fourrooms-ppo bandits-ppo --variants rs03 --x2 rs03 --seeds 0 1 2 3 4 \
  --variant "$V_RS03" --out $L/other_rs03.json --resume
python benchmarks/learning.py --cases 'identity_*' --variants rs01 --x2 rs01 --seeds 0 1 2 3 4 --variant "$V_RS01" \
  --out $L/other_rs01_id.json --resume
python benchmarks/learning.py --cases fourrooms-ppo bandits-ppo --variants rs01 --x2 rs01 --seeds 0 1 2 3 4 \
  --variant "$V_RS01" --out $L/other_rs01_paper.json --resume
# 3. Held-out seeds 5-9 on Pendulum: stock, weight 1.0 (0.4) and 0.1 (0.5) at 1x, 0.1 at 2x (seed 9 ran in its own file)
python benchmarks/learning.py --cases pendulum-ppo --variants stock rs1 --x2 --seeds 5 6 7 8 9 --variant "$V_RS1" \
  --out $L/pend_heldout.json --resume
python benchmarks/learning.py --cases pendulum-ppo --variants rs01 --x2 rs01 --seeds 5 6 7 8 --variant "$V_RS01" \
  --out $L/pend_heldout_x2.json --resume
python benchmarks/learning.py --cases pendulum-ppo --variants rs01 --x2 rs01 --seeds 9 --variant "$V_RS01" \
  --out $L/pend_heldout_x2c.json --resume
# 4. Merged (a few lines of json: runs concatenated, metas listed) into learning_v0_5_final.json (stock, k1_flat and
#    CartPole's cap3_ns from learning_v0_4_final.json; rs01 from 1-3; Pendulum stock seeds 5-9) and
#    learning_v0_5_share_sweep.json (every Pendulum run above, 0.4's defaults as "v0_4", the other cases' rs03 / rs01)
# 5. The tables
python benchmarks/learning.py --report --out $R/learning_v0_5_final.json --variant "$K1" --variant "$V_CAP3_NS" \
  --variant "$V_RS01" --variants stock k1_flat cap3_ns rs01 --x2 rs01 > $R/learning_v0_5_final.txt
python benchmarks/learning.py --report --out $R/learning_v0_5_final.json --variant "$V_RS01" --variants stock rs01 \
  --x2 rs01 --cases pendulum-ppo --seeds 0 1 2 3 4 5 6 7 8 9 >> $R/learning_v0_5_final.txt
python benchmarks/learning.py --report --out $R/learning_v0_5_final.json --variant "$V_RS01" --variants stock rs01 \
  --x2 rs01 --cases pendulum-ppo --seeds 5 6 7 8 9 >> $R/learning_v0_5_final.txt
python benchmarks/learning.py --report --out $R/learning_v0_5_share_sweep.json --cases pendulum-ppo --variant "$V_RS01" \
  --variant "$V_RS1" --variant 'v0_4={}' --variant "$V_RS03" --variant "$V_RS0" --variant "$V_B001" \
  --variants stock v0_4 rs1 rs03 rs01 rs0 b001 --x2 v0_4 rs03 rs01 --seeds 0 1 2 3 4 5 6 7 8 9 > $R/learning_v0_5_share_sweep.txt
python benchmarks/learning.py --report --out $R/learning_v0_5_share_sweep.json --cases 'identity_*' fourrooms-ppo bandits-ppo \
  --variant "$V_RS01" --variant "$V_RS03" --variants stock rs03 rs01 --x2 rs03 rs01 >> $R/learning_v0_5_share_sweep.txt
# 6. Pendulum evaluated with each model's mode (predict(deterministic=True): the ensemble's argmax-alpha primitive's
#    decoder mode at z = mu) -> learning_v0_5_pendulum_deterministic.{json,txt}; training is the same as in 1-2
python benchmarks/learning.py --cases pendulum-ppo --variants stock rs01 --x2 rs01 --seeds 0 1 2 3 4 --deterministic \
  --variant "$V_RS01" --out $L/pend_det.json --resume
# 7. The Four-rooms continual curriculum (2 -> 4 -> 8 goals, thresholds 100 / 100 / 60 %, A2C, K=2 with the example's
#    latent_dim=16, 0.5's algorithm defaults) against flat A2C -> fourrooms_continual_v0_5.json
python examples/fourrooms_continual.py --timesteps 100000 --seeds 0 1 2 3 4 --eval-episodes 100 \
  --json $R/fourrooms_continual_v0_5.json
# 8. Quick mode against 0.4's (stdout without the per-run lines -> learning_quick_v0_5.txt)
python benchmarks/learning.py --quick --out $R/learning_quick_v0_5.json --compare $R/learning_quick_v0_4.json
