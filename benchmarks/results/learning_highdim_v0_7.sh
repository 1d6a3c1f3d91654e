# benchmarks/learning.py, the MiniGrid cases (issue 23, part 4), one torch thread under nice on 2 shared cores.
# The cases' 100k budgets did not fit: FlatObs Empty at 15k frames, the image case at 10k (--budget).
nice -n 10 python benchmarks/learning.py --cases minigrid_empty-ppo --budget minigrid_empty-ppo=15360 \
    --variants stock default --seeds 0 1 --out logs/learning_highdim.json --resume
nice -n 10 python benchmarks/learning.py --cases minigrid_empty_rgb-ppo --budget minigrid_empty_rgb-ppo=10240 \
    --variants stock default --seeds 0 1 --out logs/learning_highdim.json --resume
nice -n 10 python benchmarks/learning.py --cases minigrid_empty_rgb-ppo --budget minigrid_empty_rgb-ppo=10240 \
    --variants stock default --seeds 2 --out logs/learning_highdim.json --resume
python benchmarks/learning.py --report --curves --cases minigrid_empty-ppo minigrid_empty_rgb-ppo \
    --budget minigrid_empty-ppo=15360 --budget minigrid_empty_rgb-ppo=10240 --variants stock default --seeds 0 1 2 \
    --out benchmarks/results/learning_highdim_v0_7.json
