# sb3_primitives.A2C (PrimitivesA2C) on the paper's tasks, in rl-zoo3's format.
# Goyal et al., ICLR 2020, "Reinforcement Learning with Competitive Ensembles of Information-Constrained Primitives".
#
# Paper values (appendix B "Implementation Details" and the MiniGrid table, appendix C): A2C, RMSProp
# (SB3 A2C's default optimizer: use_rms_prop=True, rms_prop_eps=1e-5, alpha 0.99), lr 7e-4, 64 parallel envs
# ("batch size 64"), 5-step rollouts, gamma 0.99, GAE lambda 0.95, entropy 0.01, value-loss coefficient 0.5,
# max grad norm 0.5; beta_ind and beta_reg each selected from {0.001, 0.005, 0.009} by validation (the chosen value
# per task is not reported: 0.005, the middle of the grid, is used everywhere; tune with `-optimize`).
# The paper does not give: n_timesteps (chosen per task below), the number of primitives per task (4 unless
# said otherwise, as in its figures), the latent size, the selection mode (mixture). The latent z_k is the package's
# default: the trunk's last layer (128 units here, encoder_mean="trunk"), as in the README's benchmarks; 0.5 and earlier
# set latent_dim=16, which selects the linear mean layer (0.2's layout): add it to policy_kwargs for that.
#
# Encoder: the paper feeds observations through a GRU ("observation-rnn", 128 hidden units). SB3's on-policy
# algorithms have no recurrent rollouts, so each primitive gets an MLP trunk of 128 units instead (net_arch) -- the
# documented substitute (see docs/DESIGN.md). MiniGrid keeps the paper's CNN (16, 16, 32 channels, 2x2 kernels) and GRU
# mission encoder through sb3_primitives.envs.MiniGridFeaturesExtractor.
#
# policy_kwargs is a string that rl-zoo3 `eval`s inside rl_zoo3.exp_manager, where `nn` (torch.nn) is defined but
# `sb3_primitives` is not: package classes are written as `__import__('sb3_primitives.envs').envs.<Class>` so that the
# string resolves there, in `sb3-primitives train`, and in a plain `python -m rl_zoo3.train`.

# --- MiniGrid (appendix C), Dict observations {image, direction, mission} ---
Primitives-Pickup-v0: &minigrid
  n_envs: 64
  n_timesteps: !!float 2e6  # not given in the paper
  policy: 'MultiInputPolicy'
  n_steps: 5
  learning_rate: !!float 7e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  beta_ind: 0.005
  beta_reg: 0.005
  policy_kwargs: "dict(n_primitives=4, net_arch=[128], features_extractor_class=__import__('sb3_primitives.envs').envs.MiniGridFeaturesExtractor)"

Primitives-Unlock-v0:
  <<: *minigrid

Primitives-UnlockPickup-v0:
  <<: *minigrid
  n_timesteps: !!float 5e6  # the hardest task (C); not given in the paper

# --- Four-rooms (appendix E): 104-dim one-hot position, 4 actions, 300-step limit ---
# 2 / 4 / 8 hidden goals (nested sets). The paper's continual setup transfers 2 -> 4 -> 8 goals; these entries
# train each from scratch.
Primitives-FourRooms2Goals-v0: &fourrooms
  n_envs: 64
  n_timesteps: !!float 1e6  # not given in the paper
  policy: 'MlpPolicy'
  n_steps: 5
  learning_rate: !!float 7e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  beta_ind: 0.005
  beta_reg: 0.005
  policy_kwargs: "dict(n_primitives=2, net_arch=[128])"  # 2 primitives for 2 goals (paper, sec. 4.2)

Primitives-FourRooms4Goals-v0: &fourrooms4
  <<: *fourrooms
  n_timesteps: !!float 2e6
  policy_kwargs: "dict(n_primitives=4, net_arch=[128])"

Primitives-FourRooms8Goals-v0: &fourrooms8
  <<: *fourrooms
  n_timesteps: !!float 3e6
  policy_kwargs: "dict(n_primitives=8, net_arch=[128])"

Primitives-FourRoomsOpposite-v0:  # 2 goals in opposite rooms: a memoryless policy cannot solve it reliably
  <<: *fourrooms
  policy_kwargs: "dict(n_primitives=2, net_arch=[128])"

# deprecated ids (aliases of the 2 / 4 / 8-goal tasks, kept for one release)
Primitives-FourRooms-v0:
  <<: *fourrooms
Primitives-FourRooms-v1:
  <<: *fourrooms4
Primitives-FourRooms-v2:
  <<: *fourrooms8

# --- 2D moving bandits (appendix D). The paper trains these with PPO (primitives_ppo.yml); this entry keeps the
# common A2C values above for comparison.
Primitives-MovingBandits-v0:
  n_envs: 64
  n_timesteps: !!float 1e6  # not given in the paper
  policy: 'MlpPolicy'
  n_steps: 5
  learning_rate: !!float 7e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  beta_ind: 0.005
  beta_reg: 0.005
  policy_kwargs: "dict(n_primitives=2, net_arch=[128])"  # 2 primitives, one per point

# --- AntMaze (appendix F), continuous actions. Phase 1: 1 primitive, motion reward, open arena. Phase 2: 4 copies
# of the phase-1 primitive on the cross maze (the copy is done by the transfer tools; from scratch here).
# The paper gives no Ant-specific values: the common ones are kept, with a longer budget.
Primitives-AntArena-v0: &ant
  n_envs: 64
  n_timesteps: !!float 5e6  # not given in the paper
  policy: 'MlpPolicy'
  n_steps: 5
  learning_rate: !!float 7e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0  # not given for Ant; 0.01 on a Gaussian's entropy keeps the ant shaking
  vf_coef: 0.5
  max_grad_norm: 0.5
  beta_ind: 0.005
  beta_reg: 0.005
  policy_kwargs: "dict(n_primitives=1, net_arch=[128], log_std_init=-1.0)"

Primitives-AntCross3-v0:
  <<: *ant
  policy_kwargs: "dict(n_primitives=4, net_arch=[128], log_std_init=-1.0)"

Primitives-AntCross10-v0:
  <<: *ant
  n_timesteps: !!float 1e7
  policy_kwargs: "dict(n_primitives=4, net_arch=[128], log_std_init=-1.0)"

# --- quick checks on gymnasium's classic tasks (not in the paper) ---
CartPole-v1:
  n_envs: 8
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_steps: 5
  learning_rate: lin_7e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  beta_ind: 0.001
  beta_reg: 0.001
  policy_kwargs: "dict(n_primitives=2, net_arch=[64])"

Pendulum-v1:
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_steps: 8
  learning_rate: lin_7e-4
  gamma: 0.9
  gae_lambda: 0.9
  ent_coef: 0.0
  max_grad_norm: 0.5
  use_sde: False
  beta_ind: 0.001
  beta_reg: 0.001
  policy_kwargs: "dict(n_primitives=2, net_arch=[64, 64], log_std_init=-2.0)"
