# The cap at c = 0.25 (the "competition" preset with selection_grad_ratio=0.25, "comp_r025" / "c025" / "r025") as a
# candidate default (issue 23), on the 2-core machine, 2-4 jobs at a time (train seconds not comparable).
P='"preset": "competition"'
# 1. The A2C identity cases, what the cap at 1 loses (learning_quick_a2c_ablation_v0_9.*): one term off at a time
python benchmarks/learning.py --quick --cases 'identity_*-a2c' --out learning_quick_a2c_ablation_v0_9.json --resume \
  --variants stock r1 r1_nocoh r1_nobal r1_t05 r025 r1_tau002 --x2 r1 r1_nocoh r1_nobal r1_t05 r025 r1_tau002 \
  --variant "r1={$P}" --variant "r1_nocoh={$P, \"coherence_coef\": 0.0}" --variant "r1_nobal={$P, \"balance_coef\": 0.0}" \
  --variant "r1_t05={$P, \"policy_kwargs\": {\"target_alpha_entropy\": 0.5}}" --variant "r025={$P, \"selection_grad_ratio\": 0.25}" \
  --variant "r1_tau002={$P, \"policy_kwargs\": {\"temperature\": 0.02}}"
# 2. Quick mode, every case (learning_quick_r025_v0_9.*)
python benchmarks/learning.py --quick --out learning_quick_r025_v0_9.json --resume --variants stock r025 r05 --x2 r025 r05 \
  --variant "r025={$P, \"selection_grad_ratio\": 0.25}" --variant "r05={$P, \"selection_grad_ratio\": 0.5}"
# 3. Full mode at 2x only (learning_v0_9_r025.*); stock's runs copied from learning_v0_5_final.json (same hashes:
#    --resume skipped them); three processes on disjoint cases, their files merged
V='c025={"preset": "competition", "selection_grad_ratio": 0.25}'
python benchmarks/learning.py --out lfA.json --resume --variants stock c025 --x2 c025 --x2-only --variant "$V" --cases cartpole-a2c
python benchmarks/learning.py --out lfB.json --resume --variants stock c025 --x2 c025 --x2-only --variant "$V" --cases 'identity_*'
python benchmarks/learning.py --out lfC.json --resume --variants stock c025 --x2 c025 --x2-only --variant "$V" \
  --cases cartpole-ppo pendulum-ppo fourrooms-ppo bandits-ppo
# 4. Pendulum at 1x, seeds 0 1 (learning_v0_9_pendulum_r025.*): which term costs it
Q='"preset": "competition", "selection_grad_ratio": 0.25'
python benchmarks/learning.py --cases pendulum-ppo --seeds 0 1 --out pend.json --resume --x2 --variants p_t1 p_nocoh p_nobal \
  --variant "p_t1={$Q, \"policy_kwargs\": {\"temperature\": 1.0}}" --variant "p_nocoh={$Q, \"coherence_coef\": 0.0}" \
  --variant "p_nobal={$Q, \"balance_coef\": 0.0}"
#    the cap against SB3's gradient on the parameters the selection reaches (the update patched; variants renamed
#    shared_r025 / shared_r1 in the merged file)
python benchmarks/results/learning_v0_9_pendulum_shared_ref.py benchmarks/learning.py --cases pendulum-ppo --seeds 0 1 \
  --out pend_shared.json --resume --x2 --variants s025 s1 --variant "s025={$P, \"selection_grad_ratio\": 0.25}" \
  --variant "s1={$P, \"selection_grad_ratio\": 1.0}"
#    gradient norms over one run (pendulum_grad_norms_v0_9.txt)
python benchmarks/results/pendulum_grad_norms_v0_9.py
# 5. Specialisation (specialization_v0_9_r025.*): seeds 0-4 as comp_r025; seeds 5-9 and K=4 ran as "default" / "k4" in a
#    working tree whose defaults were these keys (the change was reverted), renamed comp_r025 / comp_r025_k4 here (seed 0
#    ran in both and gave the same numbers)
R='"preset": "competition", "policy_kwargs": {"n_primitives": 2}'
python benchmarks/specialization.py --tasks twocontext fourrooms2 bandits fourrooms4 --seeds 0 1 2 3 4 --out sp_r025.json --resume \
  --variants comp_r025 --variant "comp_r025={$R, \"selection_grad_ratio\": 0.25}"
python benchmarks/specialization.py --tasks twocontext fourrooms2 bandits fourrooms4 --seeds 5 6 7 8 9 --out sp_def.json --variants default
python benchmarks/specialization.py --tasks twocontext fourrooms2 bandits fourrooms4 --seeds 0 1 2 3 4 --out sp_def.json --variants k4
#    every value head on R / K instead of its share (the buffer patched; variant renamed uniform_values_r025)
python benchmarks/results/learning_v0_9_pendulum_uniform_values.py benchmarks/learning.py --cases pendulum-ppo --seeds 0 1 \
  --out pend_uv.json --resume --x2 --variants uv025 --variant "uv025={$Q}"
#    a softer target entropy (0.4 of ln K instead of 0.2), one process per seed
python benchmarks/learning.py --cases pendulum-ppo --seeds 0 --out pend_t0.json --resume --x2 --variants p_t04 \
  --variant "p_t04={$Q, \"policy_kwargs\": {\"target_alpha_entropy\": 0.4}}"   # and --seeds 1 --out pend_t1.json
