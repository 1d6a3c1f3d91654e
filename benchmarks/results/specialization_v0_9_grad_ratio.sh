# The cap on the selection's gradient (selection_grad_ratio, 0.9) beside the 0.9 competition preset without it.
# Run on the 2-core machine, nice 5, two or three jobs at a time (the train seconds are not comparable).
# comp_h50 (seeds 0-4, the preset without the cap) is in specialization_v0_9_horizon.json; its runs are copied into
# specialization_v0_9_grad_ratio.json beside these (same code path: selection_grad_ratio=None is 0.9's update).
# c chosen on seeds 0-4 (c = 0.5 / 1 / 2), then checked on seeds 5-9.
R='"preset": "competition", "policy_kwargs": {"n_primitives": 2}'
python benchmarks/specialization.py --tasks fourrooms2 twocontext --seeds 0 1 2 3 4 --out s_sweep.json --resume --variants comp_r1 comp_r05 \
  --variant "comp_r1={$R, \"selection_grad_ratio\": 1.0}" --variant "comp_r05={$R, \"selection_grad_ratio\": 0.5}"
python benchmarks/specialization.py --tasks bandits fourrooms4 --seeds 0 1 2 3 4 --out s_sweep.json --resume --variants comp_r1 \
  --variant "comp_r1={$R, \"selection_grad_ratio\": 1.0}"
python benchmarks/specialization.py --tasks twocontext --seeds 0 1 2 3 4 --out s_sweep.json --resume --variants comp_r1_k4 \
  --variant 'comp_r1_k4={"preset": "competition", "selection_grad_ratio": 1.0, "policy_kwargs": {"n_primitives": 4}}'
python benchmarks/specialization.py --tasks fourrooms2 bandits fourrooms4 twocontext --seeds 0 1 2 3 4 --out s_r2.json --resume \
  --variants comp_r2 --variant "comp_r2={$R, \"selection_grad_ratio\": 2.0}"
# held-out seeds
python benchmarks/specialization.py --tasks twocontext fourrooms2 --seeds 5 6 7 8 9 --out s_heldout.json --resume \
  --variants comp_r2 comp_nocap comp_r1 --variant "comp_r2={$R, \"selection_grad_ratio\": 2.0}" \
  --variant "comp_nocap={$R, \"selection_grad_ratio\": null}" --variant "comp_r1={$R, \"selection_grad_ratio\": 1.0}"
python benchmarks/specialization.py --tasks bandits fourrooms4 --seeds 5 6 7 8 9 --out s_heldout2.json --resume \
  --variants comp_r1 --variant "comp_r1={$R, \"selection_grad_ratio\": 1.0}"
python benchmarks/specialization.py --tasks fourrooms4 fourrooms2 bandits --seeds 0 1 2 3 4 --out s_k4.json --variants comp_r1_k4 \
  --variant 'comp_r1_k4={"preset": "competition", "selection_grad_ratio": 1.0, "policy_kwargs": {"n_primitives": 4}}'
python benchmarks/specialization.py --tasks unlockpickup --variants competition --seeds 0 --out s_unlock.json  # the 0.9 preset
# merged into specialization_v0_9_grad_ratio.json (runs and meta lists concatenated), with comp_h50 / comp_h50_k4
# from specialization_v0_9_horizon.json
# The learning benchmark, quick mode (learning_quick_competition_v0_9.*; K=4, the benchmark's default):
C='"policy_kwargs": {"temperature": "auto", "target_alpha_entropy": 0.2}, "balance_coef": 1.0, "coherence_coef": 0.3, "balance_horizon": 50'
python benchmarks/learning.py --quick --out learning_quick_competition_v0_9.json --resume \
  --variants stock comp comp_r1 comp_r2 --x2 comp comp_r1 comp_r2 --variant "comp={$C}" \
  --variant "comp_r1={$C, \"selection_grad_ratio\": 1.0}" --variant "comp_r2={$C, \"selection_grad_ratio\": 2.0}"
# The gradient norms without the cap (competition_grad_norms_v0_9.txt):
for t in fourrooms2 twocontext bandits; do
  python benchmarks/results/competition_grad_norms_v0_9.py $t '{"preset": "competition", "selection_grad_ratio": null}' 0
done
# The spatial map (docs/images/spatial_usage_fourrooms_competition.png):
sb3-primitives train --env Primitives-FourRooms2Goals-v0 --algo primitives_ppo --seed 4 -n 30000 --log-dir runs --num-threads 1 \
  --eval-episodes 40 --eval-envs 8 "policy_kwargs=dict(n_primitives=2, net_arch=[64, 64], temperature='auto', target_alpha_entropy=0.2)" \
  balance_coef=1.0 coherence_coef=0.3 balance_horizon=50 selection_grad_ratio=1.0
sb3-primitives plot runs/primitives_ppo/Primitives-FourRooms2Goals-v0_1
