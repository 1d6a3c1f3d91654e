# sb3_primitives.RecurrentPrimitivesA2C on the paper's tasks, in rl-zoo3's format: the paper's own architecture,
# with the observation-rnn (a GRU of 128 per primitive, appendix C-E) that the feed-forward primitives_a2c.yml
# replaces by an MLP trunk.
#
# Training values (appendix B and the MiniGrid table, appendix C): A2C, RMSProp (SB3 A2C's default optimizer), lr 7e-4,
# 64 parallel envs x 5-step rollouts, gamma 0.99, GAE lambda 0.95, entropy 0.01, value-loss coefficient 0.5, max grad
# norm 0.5; beta_ind and beta_reg from {0.001, 0.005, 0.009} (not reported per task: 0.005 here).
# Architecture (appendix C): CNN (16, 16, 32, 2x2) -> observation GRU (128), mission embedding + GRU (128) beside it
# (MiniGridFeaturesExtractor routes only the image and direction through the cell); the VIB encoder reads the
# concatenation (net_arch pi=[]); z of size 64; the value net is two layers on [z, encoder output] = 64 + 256 = 320
# inputs (value_input='features_and_latent', net_arch vf=[64]). Not given in the paper: n_timesteps, K (4), the
# selection mode (mixture).
#
# policy_kwargs strings are eval'ed by rl-zoo3 where `sb3_primitives` is not imported (see primitives_a2c.yml).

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
  policy_kwargs: "dict(n_primitives=4, latent_dim=64, rnn_hidden_size=128, net_arch=dict(pi=[], vf=[64]), value_input='features_and_latent', features_extractor_class=__import__('sb3_primitives.envs').envs.MiniGridFeaturesExtractor)"

Primitives-Unlock-v0:
  <<: *minigrid

Primitives-UnlockPickup-v0:
  <<: *minigrid
  n_timesteps: !!float 5e6

# --- Four-rooms (appendix E): the 104-dim one-hot position goes straight into the GRU (128) ---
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
  policy_kwargs: "dict(n_primitives=2, latent_dim=16, rnn_hidden_size=128, net_arch=dict(pi=[], vf=[64]))"

Primitives-FourRooms4Goals-v0:
  <<: *fourrooms
  n_timesteps: !!float 2e6
  policy_kwargs: "dict(n_primitives=4, latent_dim=16, rnn_hidden_size=128, net_arch=dict(pi=[], vf=[64]))"

Primitives-FourRooms8Goals-v0:
  <<: *fourrooms
  n_timesteps: !!float 3e6
  policy_kwargs: "dict(n_primitives=8, latent_dim=16, rnn_hidden_size=128, net_arch=dict(pi=[], vf=[64]))"

Primitives-FourRoomsOpposite-v0:  # 2 goals in opposite rooms: the task that needs the memory
  <<: *fourrooms
