# Flat baseline: stock stable_baselines3.A2C on the paper's tasks, same values as primitives_a2c.yml minus the
# primitives' own settings (n_primitives, latent_dim, beta_ind, beta_reg), in rl-zoo3's format. Runs through
# `sb3-primitives train --algo a2c` and through a plain `python -m rl_zoo3.train --algo a2c --gym-packages sb3_primitives
# -conf <this file>`. See primitives_a2c.yml for which values come from the paper (Goyal et al., ICLR 2020) and which
# are chosen here; the paper's GRU observation encoder is replaced by an MLP (net_arch), as for the primitives.
# policy_kwargs strings are `eval`ed by rl-zoo3 in rl_zoo3.exp_manager: package classes are written
# `__import__('sb3_primitives.envs').envs.<Class>` so that they resolve there.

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
  policy_kwargs: "dict(net_arch=[128], features_extractor_class=__import__('sb3_primitives.envs').envs.MiniGridFeaturesExtractor)"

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
  policy_kwargs: "dict(net_arch=[128])"

Primitives-FourRooms4Goals-v0: &fourrooms4
  <<: *fourrooms
  n_timesteps: !!float 2e6
  policy_kwargs: "dict(net_arch=[128])"

Primitives-FourRooms8Goals-v0: &fourrooms8
  <<: *fourrooms
  n_timesteps: !!float 3e6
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
  policy_kwargs: "dict(net_arch=[128])"

# --- AntMaze (appendix F), continuous actions. Phase 1: motion reward, open arena. Phase 2: the cross maze.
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
  policy_kwargs: "dict(net_arch=[128], log_std_init=-1.0)"

Primitives-AntCross3-v0:
  <<: *ant
  policy_kwargs: "dict(net_arch=[128], log_std_init=-1.0)"

Primitives-AntCross10-v0:
  <<: *ant
  n_timesteps: !!float 1e7
  policy_kwargs: "dict(net_arch=[128], log_std_init=-1.0)"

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
  policy_kwargs: "dict(net_arch=[64])"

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
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0)"
