# Diagnostic for the A2C gap of one primitive (no information terms): a 64-wide, rotation-initialised (gain 1),
# practically noise-free bottleneck, at the case's lr (k1_rot) and at half of it (k1_rot_lr: NOT the same
# hyperparameters as stock; it tests whether the extra layer raises the policy head's effective step under RMSprop).
nice -n 5 python benchmarks/learning.py --cases 'identity_multi*-a2c' --variants stock k1_rot k1_rot_lr --x2 --seeds 0 1 2 3 4 --out logs/k1_rot.json \
 --variant 'k1_rot={"policy_kwargs": {"n_primitives": 1, "latent_dim": 64, "encoder_init_gain": 1.0, "encoder_log_std_init": -10}, "beta_ind": 0, "beta_reg": 0, "reward_share_coef": 0}' \
 --variant 'k1_rot_lr={"policy_kwargs": {"n_primitives": 1, "latent_dim": 64, "encoder_init_gain": 1.0, "encoder_log_std_init": -10}, "beta_ind": 0, "beta_reg": 0, "reward_share_coef": 0, "learning_rate": 0.001}'
