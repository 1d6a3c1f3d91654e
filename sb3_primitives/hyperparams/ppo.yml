# Flat baseline: stock stable_baselines3.PPO on the paper's tasks, same values as primitives_ppo.yml minus the
# primitives' own settings (n_primitives, latent_dim, beta_ind, beta_reg), in rl-zoo3's format. Runs through
# `sb3-primitives train --algo ppo` and through a plain `python -m rl_zoo3.train --algo ppo --gym-packages sb3_primitives
# -conf <this file>`. See primitives_ppo.yml for which values come from the paper (Goyal et al., ICLR 2020) and which
# are chosen here; the paper's GRU observation encoder is replaced by an MLP (net_arch), as for the primitives.
# policy_kwargs strings are `eval`ed by rl-zoo3 in rl_zoo3.exp_manager: package classes are written
# `__import__('sb3_primitives.envs').envs.<Class>` so that they resolve there.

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
  policy_kwargs: "dict(net_arch=[128], features_extractor_class=__import__('sb3_primitives.envs').envs.MiniGridFeaturesExtractor)"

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
  policy_kwargs: "dict(net_arch=[128])"

Primitives-FourRooms4Goals-v0: &fourrooms4
  <<: *fourrooms
  n_timesteps: !!float 6e5
  policy_kwargs: "dict(net_arch=[128])"

Primitives-FourRooms8Goals-v0: &fourrooms8
  <<: *fourrooms
  n_timesteps: !!float 1e6
  policy_kwargs: "dict(net_arch=[128])"

Primitives-FourRoomsOpposite-v0:  # 2 goals in opposite rooms: a memoryless policy cannot solve it reliably
  <<: *fourrooms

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
  policy_kwargs: "dict(net_arch=[128])"

# --- AntMaze (appendix F): not from the paper. Phase 1 (arena), phase 2 (cross maze) ---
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
  policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.ReLU, log_std_init=-1.0)"

Primitives-AntCross3-v0:
  <<: *ant
  policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.ReLU, log_std_init=-1.0)"

Primitives-AntCross10-v0:
  <<: *ant
  n_timesteps: !!float 5e6
  policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.ReLU, log_std_init=-1.0)"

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
  policy_kwargs: "dict(net_arch=[64])"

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
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"
