# sb3_primitives.option_critic.OptionCriticPPO (PPOC: Option-Critic with PPO updates, Klissarov et al. 2017) on the
# paper's tasks, in rl-zoo3's format. Option-Critic is the baseline of the paper's AntMaze table (sec. 4.4).
#
# None of these values is from the paper (it reports no Option-Critic hyperparameters). They are the PPO values of
# ppo.yml (the flat baseline: same rollouts, epochs, batch, lr, gamma, GAE lambda, entropy) plus Option-Critic's own:
# termination_reg (xi) 0.01 (Bacon et al. 2017, sec. 4, Four-rooms and Atari), deliberation_cost 0 (Harb et al. 2018
# is off by default), option_value "sampled" and option_advantage "critic" (the PPOC code), a softmax policy over
# options, and as many options as the primitives model has primitives on the same task.
# Four-rooms (2 goals): the settings benchmarks/option_critic.py runs (see benchmarks/results/option_critic_fourrooms.txt).
#
# policy_kwargs is `eval`ed by rl-zoo3 inside rl_zoo3.exp_manager (`nn` is defined there, `sb3_primitives` is not):
# package classes are written `__import__('sb3_primitives.envs').envs.<Class>` so the string resolves anywhere.

# --- MiniGrid (appendix C) ---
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
  termination_reg: 0.01
  deliberation_cost: 0.0
  policy_kwargs: "dict(n_options=4, net_arch=[128], features_extractor_class=__import__('sb3_primitives.envs').envs.MiniGridFeaturesExtractor)"

Primitives-Unlock-v0:
  <<: *minigrid

Primitives-UnlockPickup-v0:
  <<: *minigrid
  n_timesteps: !!float 5e6

# --- Four-rooms (appendix E) ---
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
  termination_reg: 0.01
  deliberation_cost: 0.0
  policy_kwargs: "dict(n_options=4, net_arch=[64, 64])"  # Bacon et al. use 4 options on Four-rooms

Primitives-FourRooms4Goals-v0: &fourrooms4
  <<: *fourrooms
  n_timesteps: !!float 6e5

Primitives-FourRooms8Goals-v0: &fourrooms8
  <<: *fourrooms
  n_timesteps: !!float 1e6
  policy_kwargs: "dict(n_options=8, net_arch=[64, 64])"

Primitives-FourRoomsOpposite-v0:  # 2 goals in opposite rooms: a memoryless policy cannot solve it reliably
  <<: *fourrooms

# deprecated ids (aliases of the 2 / 4 / 8-goal tasks, kept for one release)
Primitives-FourRooms-v0:
  <<: *fourrooms
Primitives-FourRooms-v1:
  <<: *fourrooms4
Primitives-FourRooms-v2:
  <<: *fourrooms8

# --- 2D moving bandits (appendix D): the paper's PPO values (those of primitives_ppo.yml) ---
Primitives-MovingBandits-v0:
  n_envs: 64
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  n_steps: 5
  batch_size: 64
  n_epochs: 10
  learning_rate: !!float 3e-5
  clip_range: 0.2
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  vf_coef: 1.0
  max_grad_norm: 0.5
  termination_reg: 0.01
  deliberation_cost: 0.0
  policy_kwargs: "dict(n_options=2, net_arch=[128])"  # one option per point

# --- AntMaze (appendix F): the paper's Option-Critic baseline (18% / 7% success on the 3- / 10-goal cross maze) ---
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
  termination_reg: 0.01
  deliberation_cost: 0.0
  policy_kwargs: "dict(n_options=1, net_arch=[256, 256], activation_fn=nn.ReLU, log_std_init=-1.0)"

Primitives-AntCross3-v0:
  <<: *ant
  policy_kwargs: "dict(n_options=4, net_arch=[256, 256], activation_fn=nn.ReLU, log_std_init=-1.0)"

Primitives-AntCross10-v0:
  <<: *ant
  n_timesteps: !!float 5e6
  policy_kwargs: "dict(n_options=4, net_arch=[256, 256], activation_fn=nn.ReLU, log_std_init=-1.0)"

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
  termination_reg: 0.01
  policy_kwargs: "dict(n_options=2, net_arch=[64])"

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
  termination_reg: 0.01
  policy_kwargs: "dict(n_options=2, net_arch=[64, 64], log_std_init=-1.0)"
