# The balance over a running usage (balance_horizon, 0.9) and the balance off, beside 0.8's competition preset
# (benchmarks/results/specialization_v0_6.json holds that preset's runs: the same code, bit-identical defaults).
# Run on the 2-core machine, nice 5, beside other jobs (the train seconds are not comparable).
python benchmarks/specialization.py --tasks twocontext --seeds 0 1 2 3 4 --out benchmarks/results/specialization_v0_9_horizon.json --resume \
  --variants comp_h10 comp_h50 comp_nobal \
  --variant 'comp_h10={"preset": "competition", "balance_horizon": 10, "policy_kwargs": {"n_primitives": 2}}' \
  --variant 'comp_h50={"preset": "competition", "balance_horizon": 50, "policy_kwargs": {"n_primitives": 2}}' \
  --variant 'comp_nobal={"preset": "competition", "balance_coef": 0.0, "policy_kwargs": {"n_primitives": 2}}'
python benchmarks/specialization.py --tasks fourrooms2 bandits --seeds 0 1 2 3 4 --out benchmarks/results/specialization_v0_9_horizon.json --resume \
  --variants comp_h50 comp_nobal \
  --variant 'comp_h50={"preset": "competition", "balance_horizon": 50, "policy_kwargs": {"n_primitives": 2}}' \
  --variant 'comp_nobal={"preset": "competition", "balance_coef": 0.0, "policy_kwargs": {"n_primitives": 2}}'
python benchmarks/specialization.py --tasks fourrooms4 twocontext --seeds 0 1 2 3 4 --out benchmarks/results/specialization_v0_9_horizon.json --resume \
  --variants comp_h50 comp_h50_k4 \
  --variant 'comp_h50={"preset": "competition", "balance_horizon": 50, "policy_kwargs": {"n_primitives": 2}}' \
  --variant 'comp_h50_k4={"preset": "competition", "balance_horizon": 50, "policy_kwargs": {"n_primitives": 4}}'
# (the preset "competition" has balance_horizon=50 since 0.9: comp_h50 is it; the variant names are those of the runs)
# NMI over training (seed 0, 0.8's competition preset, evaluation of 8 episodes every 10k frames; the second run turns
# the balance off at 20k frames): logs/nmi_over_training.py, copied as specialization_v0_9_nmi_over_training.json
# balance_horizon=50 with selection_gradient="encoder" (stopped after 3 seeds of the two-context task: NMI 0.13 / 0.69 / 0.04)
python benchmarks/specialization.py --tasks twocontext fourrooms2 --seeds 0 1 2 3 4 --out benchmarks/results/specialization_v0_9_horizon.json --resume --variants comp_h50_enc \
  --variant 'comp_h50_enc={"preset": "competition", "balance_horizon": 50, "policy_kwargs": {"n_primitives": 2, "selection_gradient": "encoder"}}'
# the NMI over training: (cd benchmarks/results && python specialization_v0_9_nmi_over_training.py 0 a.json) and
# ... 0 b.json 20000 '{"balance_coef": 0.0}'  (run before balance_horizon existed, with 0.8's preset)
# The 0.9 preset over training, 100k frames, NMI every 10k (specialization_v0_9_curve_100k.json):
python benchmarks/specialization.py --tasks twocontext --variants competition --seeds 0 --curve 10000 --budget 100000 --out s0.json
python benchmarks/specialization.py --tasks twocontext --variants competition --seeds 1 --curve 10000 --budget 100000 --out s1.json
