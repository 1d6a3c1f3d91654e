# sb3_primitives.RecurrentPrimitivesPPO on the paper's tasks, in rl-zoo3's format.
#
# 2D moving bandits (appendix D): PPO, 10 epochs per update, Adam lr 3e-5 (beta 0.9, 0.999), batch size 64,
# gamma 0.99, entropy 0, value-loss coefficient 1.0, max grad norm 0.5; the 6-d observation goes into a GRU of 128
# per primitive (the observation-rnn). Not given: n_steps (SB3's 2048 is 40 episodes of 50 steps per env; 256 here),
# n_envs, n_timesteps, K (2: two points).
Primitives-MovingBandits-v0:
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 64
  n_epochs: 10
  learning_rate: !!float 3e-5
  gamma: 0.99
  ent_coef: 0.0
  vf_coef: 1.0
  max_grad_norm: 0.5
  beta_ind: 0.005
  beta_reg: 0.005
  policy_kwargs: "dict(n_primitives=2, latent_dim=16, rnn_hidden_size=128, net_arch=dict(pi=[], vf=[64]))"

# Four-rooms with 2 goals in opposite rooms, PPO instead of the paper's A2C (benchmarks/recurrent_memory.py)
Primitives-FourRoomsOpposite-v0:
  n_envs: 8
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  n_steps: 128
  batch_size: 256
  n_epochs: 4
  learning_rate: !!float 1e-3
  ent_coef: 0.01
  policy_kwargs: "dict(n_primitives=4, rnn_hidden_size=64, net_arch=[64])"
