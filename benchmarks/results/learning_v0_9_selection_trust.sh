# The trust region on the selection (selection_trust_coef=0.1) with the "competition" preset at selection_grad_ratio=0.25,
# the learning benchmark's full mode at 2x, the PPO cases (A2C has no such term); stock's and c025's runs copied from
# learning_v0_9_r025.json (same configuration hashes: --resume skips them). Pendulum: learning_v0_9_pendulum_selection_trust*.
V='c025_t01={"preset": "competition", "selection_grad_ratio": 0.25, "selection_trust_coef": 0.1}'
python benchmarks/learning.py --out learning_v0_9_selection_trust.json --resume --variants c025_t01 --x2 c025_t01 --x2-only \
  --variant "$V" --cases 'identity_*-ppo' fourrooms-ppo bandits-ppo cartpole-ppo
# Specialisation on held-out seeds (specialization_v0_9_selection_trust_heldout.*)
R='"preset": "competition", "policy_kwargs": {"n_primitives": 2}, "selection_grad_ratio": 0.25'
python benchmarks/specialization.py --tasks twocontext fourrooms2 bandits --seeds 7 8 9 10 11 --variants r025 r025_trust01 \
  --variant "r025={$R}" --variant "r025_trust01={$R, \"selection_trust_coef\": 0.1}" --out specialization_v0_9_selection_trust_heldout.json
# Pendulum, seeds 5-9 (learning_v0_9_pendulum_selection_trust_heldout.*)
C='"balance_coef": 1.0, "coherence_coef": 0.3, "balance_horizon": 50, "selection_grad_ratio": 0.25, "policy_kwargs": {"temperature": "auto", "target_alpha_entropy": 0.2}'
python benchmarks/learning.py --cases pendulum-ppo --seeds 5 6 7 8 9 --out learning_v0_9_pendulum_selection_trust_heldout.json \
  --variants c025 c025_t01 --x2 c025 c025_t01 --x2-only --variant "c025={$C}" --variant "c025_t01={$C, \"selection_trust_coef\": 0.1}"
# With the preset's c = 1 (specialization_v0_9_selection_trust_c1.*)
P='"preset": "competition", "policy_kwargs": {"n_primitives": 2}'
python benchmarks/specialization.py --tasks twocontext fourrooms2 --seeds 0 1 2 3 4 --variants c1_t003 c1_t001 \
  --variant "c1_t003={$P, \"selection_trust_coef\": 0.03}" --variant "c1_t001={$P, \"selection_trust_coef\": 0.01}" \
  --out specialization_v0_9_selection_trust_c1.json
# selection_gradient="encoder" with the preset (specialization_v0_9_selection_encoder.*, learning_v0_9_pendulum_selection_encoder.*)
python benchmarks/specialization.py --tasks twocontext fourrooms2 bandits --seeds 0 1 2 3 4 --variants r025_enc r1_enc \
  --variant 'r025_enc={"preset": "competition", "policy_kwargs": {"n_primitives": 2, "selection_gradient": "encoder"}, "selection_grad_ratio": 0.25}' \
  --variant 'r1_enc={"preset": "competition", "policy_kwargs": {"n_primitives": 2, "selection_gradient": "encoder"}}' \
  --out specialization_v0_9_selection_encoder.json
python benchmarks/learning.py --cases pendulum-ppo --seeds 0 1 --out learning_v0_9_pendulum_selection_encoder.json \
  --variants c025_enc --x2 c025_enc --x2-only --variant 'c025_enc={"balance_coef": 1.0, "coherence_coef": 0.3, "balance_horizon": 50, "selection_grad_ratio": 0.25, "policy_kwargs": {"temperature": "auto", "target_alpha_entropy": 0.2, "selection_gradient": "encoder"}}'
