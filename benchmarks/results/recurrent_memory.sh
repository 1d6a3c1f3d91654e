# Results: recurrent_memory.jsonl (one line per run), recurrent_memory.txt (this summary: --report)
python benchmarks/recurrent_memory.py --env CueMemory --timesteps 10000 --seeds 0 1 2 3 4
python benchmarks/recurrent_memory.py --env CueMemory --timesteps 20000 --seeds 0 1 2 3 4 --methods recurrent_primitives recurrent_ppo
# stopped after seeds 0 and 1 (each RecurrentPPO run took 6-15 min on the shared cores)
python benchmarks/recurrent_memory.py --env Primitives-FourRoomsOpposite-v0 --timesteps 200000 --seeds 0 1 2 \
  --methods recurrent_primitives recurrent_ppo primitives flat_ppo
python benchmarks/recurrent_memory.py --report benchmarks/results/recurrent_memory.jsonl > benchmarks/results/recurrent_memory.txt
