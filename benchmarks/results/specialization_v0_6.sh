#!/usr/bin/env bash
# benchmarks/specialization.py runs behind README "Specialisation" and docs/DESIGN.md §1 (0.6), on the 2-core machine
# (two runs at a time, one torch thread each, under nice). The three files were merged into specialization_v0_6.json.
V="default uniform learned_gate paper tau0.02 auto auto_balance competition k4 competition_k4"
nice python benchmarks/specialization.py --tasks twocontext --variants $V --seeds 0 1 2 3 4 --out logs/spec_twocontext.json --resume
nice python benchmarks/specialization.py --tasks fourrooms2 bandits --variants $V --seeds 0 1 2 3 4 --out logs/spec_fr_bandits.json --resume
nice python benchmarks/specialization.py --tasks fourrooms4 --variants default learned_gate competition --seeds 0 1 2 3 4 --out logs/spec_fourrooms4.json
# UnlockPickup (paper extractor): one seed at 100k frames, for the phase NMI only
nice python benchmarks/specialization.py --tasks unlockpickup --variants default competition --seeds 0 --budget 100000 --out logs/spec_unlockpickup.json
python benchmarks/specialization.py --report --out benchmarks/results/specialization_v0_6.json > benchmarks/results/specialization_v0_6.txt
python benchmarks/specialization.py --report --markdown --out benchmarks/results/specialization_v0_6.json >> benchmarks/results/specialization_v0_6.txt
# The 2-seed sweeps of docs/DESIGN.md §1 (soft clamp, sample selection, warm-up, split gradient, encoder-only and
# tau = 1-scaled selection gradients, tau floor 0.01, coherence 1 / 3) ran as --variant JSON on seeds 0 1 of
# twocontext, fourrooms2 and bandits; their records are in specialization_v0_6_sweeps.json. The variants named
# unit_* ran with the selection gradient taken at tau = 1 and comp_floor with tau >= 0.01: temporary code changes
# for those runs (SB3P_GATE_GRAD_UNIT=1, SB3P_TAU_MIN=0.01), not kept in 0.6.
# Four-rooms at 5x the budget (records in specialization_v0_6_sweeps.json as <variant>_150k)
nice python benchmarks/specialization.py --tasks fourrooms2 --budget 150000 --seeds 0 1 --out logs/spec_fr_long.json \
  --variant 'enc_b1_c1={"policy_kwargs": {"n_primitives": 2, "temperature": "auto", "selection_gradient": "encoder"}, "balance_coef": 1.0, "coherence_coef": 1.0}' \
  --variants auto_balance enc_b1_c1
