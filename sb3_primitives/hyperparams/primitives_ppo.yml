# sb3_primitives.PPO (PrimitivesPPO) on the paper's tasks, in rl-zoo3's format.
# Goyal et al., ICLR 2020, "Reinforcement Learning with Competitive Ensembles of Information-Constrained Primitives".
#
# The paper uses PPO only for the 2D moving bandits (appendix D table): 10 epochs per update, Adam (SB3's default,
# betas 0.9 / 0.999), lr 3e-5, batch size 64, gamma 0.99, entropy 0, value-loss coefficient 1.0, max grad norm 0.5,
# with 64 parallel envs and 5-step rollouts (appendix B). beta_ind and beta_reg each from {0.001, 0.005, 0.009}
# (the chosen value is not reported: 0.005 everywhere; tune with `-optimize`).
# For the other tasks the paper trains with A2C (primitives_a2c.yml); the PPO values below are not from the paper:
# they are ordinary SB3 / rl-zoo3 PPO settings that learn these tasks, with the paper's gamma, GAE lambda, entropy
# and information costs.
#
# Encoder: the paper's GRU observation encoder (128 hidden units) is replaced by a per-primitive MLP trunk of 128
# units (net_arch) -- SB3's on-policy rollouts are not recurrent; the documented substitute (see docs/DESIGN.md).
# MiniGrid uses sb3_primitives.envs.MiniGridFeaturesExtractor (the paper's CNN + GRU mission encoder).
# The latent z_k is the package's default: the trunk's last layer (encoder_mean="trunk"), as in the README's
# benchmarks; 0.5 and earlier set latent_dim=16, which selects the linear mean layer (0.2's layout).
#
# policy_kwargs is `eval`ed by rl-zoo3 inside rl_zoo3.exp_manager (`nn` is defined there, `sb3_primitives` is not):
# package classes are written `__import__('sb3_primitives.envs').envs.<Class>` so the string resolves anywhere.

# --- MiniGrid (appendix C): not from the paper (it uses A2C there) ---
Primitives-Pickup-v0: &minigrid
  n_envs: 16
  n_timesteps: !!float 2e6
  policy: 'MultiInputPolicy'
  n_steps: 128
  batch_size: 256
  n_epochs: 4
  learning_rate: lin_3e-4
  clip_range: 0.2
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
  n_timesteps: !!float 5e6

# --- Four-rooms (appendix E): not from the paper (A2C there) ---
Primitives-FourRooms2Goals-v0: &fourrooms
  n_envs: 8
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  n_steps: 128
  batch_size: 256
  n_epochs: 4
  learning_rate: !!float 1e-3
  clip_range: 0.2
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
  n_timesteps: !!float 6e5
  policy_kwargs: "dict(n_primitives=4, net_arch=[128])"

Primitives-FourRooms8Goals-v0: &fourrooms8
  <<: *fourrooms
  n_timesteps: !!float 1e6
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

# --- 2D moving bandits (appendix D): the paper's PPO values ---
Primitives-MovingBandits-v0:
  n_envs: 64
  n_timesteps: !!float 2e6  # not given in the paper
  policy: 'MlpPolicy'
  n_steps: 5
  batch_size: 64
  n_epochs: 10
  learning_rate: !!float 3e-5
  clip_range: 0.2  # not given in the paper (PPO's default)
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  vf_coef: 1.0
  max_grad_norm: 0.5
  beta_ind: 0.005
  beta_reg: 0.005
  policy_kwargs: "dict(n_primitives=2, net_arch=[128])"  # 2 primitives, one per point

# --- AntMaze (appendix F): not from the paper. Phase 1 (arena) with 1 primitive, phase 2 (cross maze) with 4 ---
Primitives-AntArena-v0: &ant
  n_envs: 8
  n_timesteps: !!float 3e6
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  clip_range: 0.2
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  beta_ind: 0.005
  beta_reg: 0.005
  policy_kwargs: "dict(n_primitives=1, net_arch=[256, 256], activation_fn=nn.ReLU, log_std_init=-1.0)"

Primitives-AntCross3-v0:
  <<: *ant
  policy_kwargs: "dict(n_primitives=4, net_arch=[256, 256], activation_fn=nn.ReLU, log_std_init=-1.0)"

Primitives-AntCross10-v0:
  <<: *ant
  n_timesteps: !!float 5e6
  policy_kwargs: "dict(n_primitives=4, net_arch=[256, 256], activation_fn=nn.ReLU, log_std_init=-1.0)"

# --- quick checks on gymnasium's classic tasks (not in the paper) ---
CartPole-v1:
  n_envs: 8
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_steps: 32
  batch_size: 256
  n_epochs: 20
  learning_rate: lin_1e-3
  clip_range: lin_0.2
  gamma: 0.98
  gae_lambda: 0.8
  ent_coef: 0.0
  beta_ind: 0.001
  beta_reg: 0.001
  policy_kwargs: "dict(n_primitives=2, net_arch=[64])"

Pendulum-v1:
  n_envs: 4
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_steps: 1024
  batch_size: 64
  n_epochs: 10
  learning_rate: !!float 1e-3
  clip_range: 0.2
  gamma: 0.9
  gae_lambda: 0.95
  ent_coef: 0.0
  beta_ind: 0.001
  beta_reg: 0.001
  policy_kwargs: "dict(n_primitives=2, net_arch=[64, 64], log_std_init=-1.0)"
