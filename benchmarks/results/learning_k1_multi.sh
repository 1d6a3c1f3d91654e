# One primitive, information terms and reward share off, on the MultiDiscrete / MultiBinary identity cases (5 seeds):
# the default encoder initialisation (k1_flat), gain sqrt(2) with sigma_0 = e^-3 (k1_init), the same with sigma_0 = e^-10
# (k1_nonoise: a deterministic bottleneck), and k1_init with latent_dim 64. Results: learning_k1_multi.{json,txt}
nice -n 5 python benchmarks/learning.py --cases 'identity_multi*' --variants stock k1_flat k1_init k1_nonoise k1_init_d64 --x2 \
  --seeds 0 1 2 3 4 --out logs/k1_multi.json \
  --variant 'k1_init={"policy_kwargs": {"n_primitives": 1, "encoder_init_gain": 1.414, "encoder_log_std_init": -3}, "beta_ind": 0, "beta_reg": 0, "reward_share_coef": 0}' \
  --variant 'k1_nonoise={"policy_kwargs": {"n_primitives": 1, "encoder_init_gain": 1.414, "encoder_log_std_init": -10}, "beta_ind": 0, "beta_reg": 0, "reward_share_coef": 0}' \
  --variant 'k1_init_d64={"policy_kwargs": {"n_primitives": 1, "latent_dim": 64, "encoder_init_gain": 1.414, "encoder_log_std_init": -3}, "beta_ind": 0, "beta_reg": 0, "reward_share_coef": 0}'
