#!/bin/bash
# The reproduction runs of this folder (issue 13), resumable: rerunning this script continues them.
# 5 seeds, primitives vs the flat transfer baseline, success over 500 episodes on 10 envs (stochastic), 2 CPU cores.
set -e
cd "$(dirname "$0")/../../.."
OUT=benchmarks/results/reproduction
sb3-primitives reproduce bandits --methods primitives flat_transfer --seeds 0 1 2 3 4 \
    --budget 100000 --eval-freq 25000 --out $OUT --n-jobs 2
sb3-primitives reproduce fourrooms_continual --methods primitives flat_transfer --seeds 0 1 2 3 4 \
    --budget 100000 --eval-freq 25000 --out $OUT --n-jobs 2
# 1M frames per phase (issue 25): the bandits, the defaults (primitives), the competition preset and the flat transfer
# baseline; results in 1M/ (its README_table.md: sb3-primitives reproduce --report benchmarks/results/reproduction/1M)
sb3-primitives reproduce bandits --methods flat_transfer primitives competition --seeds 0 1 2 3 4 \
    --budget 1000000 --out $OUT/1M --n-jobs 2
# MiniGrid retrain at 1M frames on A (Pickup), B (Unlock) until 0.9 success (at most 1M): frames to B's threshold,
# evaluated every 25k frames on 200 episodes (finer than the bandits' 200k: B is reached within 200k). Run at 3907358
# (the trunks' torch.tanh; 1b40712 computes it as 2 sigmoid(2x) - 1).
sb3-primitives reproduce minigrid_retrain --methods flat_transfer primitives competition --seeds 0 1 2 3 4 \
    --budget 1000000 --eval-freq 25000 --eval-episodes 200 --out $OUT/1M --n-jobs 2
# MiniGrid copy and combine at 1M frames on A (Pickup, 2 primitives), B (Unlock, the 2 copied to 4) until 0.9 success
# (at most 1M), as the retrain; run at 398e75c (the trunks' sigmoid-form tanh). primitives_scratch not run.
sb3-primitives reproduce minigrid_copy_combine --methods flat_transfer primitives --seeds 0 1 2 3 4 \
    --budget 1000000 --eval-freq 25000 --eval-episodes 200 --out $OUT/1M --n-jobs 2
# MiniGrid zero-shot: C (UnlockPickup, 4 primitives) for 2 x --budget = 1M frames, then A and B evaluated without
# training; run at 97906a0-2e2373e (MiniGrid code as at 398e75c), in processes of disjoint seeds without a report, then
# the report alone (sb3-primitives reproduce --report $OUT/1M).
sb3-primitives reproduce minigrid_zero_shot --methods primitives flat --seeds 0 1 2 3 4 --no-report \
    --budget 500000 --eval-freq 200000 --eval-episodes 200 --out $OUT/1M --n-jobs 2
sb3-primitives reproduce --report $OUT/1M
