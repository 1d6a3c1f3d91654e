# sb3_primitives.mlsh.MLSHPPO (Meta-Learning Shared Hierarchies, Frans et al., ICLR 2018) in rl-zoo3's format.
# The paper's other hierarchical baseline (Goyal et al. 2020, AntMaze table; the moving bandits come from MLSH).
#
# MLSH-specific keys: macro_duration (N, steps between master choices), warmup_time / train_time (rollouts per task:
# master only, then master + sub-policies), master_learning_rate, master_batch_size, master_random_prob (a random
# sub-policy at a decision, MLSH: 0.1). One task lasts (warmup_time + train_time) * n_steps * n_envs steps, so
# n_timesteps = tasks x that. The envs below have a task interface (num_tasks, set_task): each task fixes the
# correct point / the goal; MLSHPPO draws it uniformly (sb3_primitives.mlsh.tasks.UniformTasks).
#
# From openai/mlsh (master.py, learner.py, main.py): K = 2 sub-policies and N = 10 for the bandits, K = 2 / N = 1000
# for AntBandits, 2 hidden layers of 32 tanh units (master and sub-policies), PPO clip 0.2, 10 epochs, entropy 0,
# master Adam lr 1e-2 with minibatch 64, GAE gamma 0.99 / lambda 0.98 at both levels. MLSH's sub-policy lr 3e-5 is
# for its 1e9-step, 120-worker runs; the budgets here use 1e-3 (bandits, measured in benchmarks/mlsh_bandits.py)
# and 3e-4 (Ant). MLSH's warm-up / joint lengths for the bandits are not given in its code (main.py's example line:
# 60 / 1 with 1000-step rollouts); 3 / 3 rollouts of 800 steps are chosen here for the small budget.
# Not from MLSH: n_envs (its MPI workers), the budgets, the Ant network sizes, N = 50 and the rollout lengths for AntMaze.

Primitives-MovingBandits-v0:
  n_envs: 16
  n_timesteps: !!float 3.84e5  # 80 tasks x (3 + 3) rollouts x 50 steps x 16 envs (benchmarks/mlsh_bandits.py)
  policy: 'MlpPolicy'
  n_steps: 50  # one episode per env per rollout
  batch_size: 200
  master_batch_size: 64
  n_epochs: 10
  learning_rate: !!float 1e-3
  master_learning_rate: !!float 1e-2
  clip_range: 0.2
  gamma: 0.99
  gae_lambda: 0.98
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  macro_duration: 10
  warmup_time: 3
  train_time: 3
  master_random_prob: 0.1
  policy_kwargs: "dict(n_subpolicies=2, net_arch=[64, 64], master_net_arch=[32, 32])"

# --- AntMaze cross maze (appendix F): task = which goal; not tuned ---
Primitives-AntCross3-v0: &antcross
  n_envs: 8
  n_timesteps: !!float 2e7  # 50 tasks x (20 + 30) rollouts x 1000 steps x 8 envs
  policy: 'MlpPolicy'
  n_steps: 1000  # two 500-step episodes per env per rollout
  batch_size: 256
  master_batch_size: 64
  n_epochs: 10
  learning_rate: !!float 3e-4
  master_learning_rate: !!float 1e-2
  clip_range: 0.2
  gamma: 0.99
  gae_lambda: 0.98
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  macro_duration: 50
  warmup_time: 20  # MLSH's AntBandits README line: warm-up 20, train 30
  train_time: 30
  master_random_prob: 0.1
  policy_kwargs: "dict(n_subpolicies=4, net_arch=[64, 64], master_net_arch=[64, 64], log_std_init=-1.0)"

Primitives-AntCross10-v0:
  <<: *antcross
