"""Where one primitive's marginal cost goes: torch.profiler over one PrimitivesPPO update on CartPole-v1 (8 envs x
256 steps, batch 256, 4 epochs as benchmarks/throughput.py; one thread) at K=4 and K=16, the operators sorted by how
much self time they add from K=4 to K=16 (issue 24; the tables in profile_update_k4_k16_v0_9.txt). ``--torch-tanh``:
the trunks' activation as torch.tanh (before 0.9's ``common.torch_layers.tanh``).

    python benchmarks/results/profile_update_k4_k16_v0_9.py [--torch-tanh]
"""

import sys

import torch as th
from stable_baselines3.common.env_util import make_vec_env
from torch.profiler import ProfilerActivity, profile

from sb3_primitives import PPO
from sb3_primitives.common import torch_layers

if "--torch-tanh" in sys.argv:
    torch_layers.Tanh.forward = lambda self, x: th.tanh(x)  # type: ignore[method-assign]
th.set_num_threads(1)
times: dict[int, dict[str, tuple[float, int]]] = {}
for k in (4, 16):
    env = make_vec_env("CartPole-v1", n_envs=8, seed=0)
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=256, n_epochs=4, seed=0, policy_kwargs=dict(n_primitives=k))
    model.learn(2048)  # one rollout and update: the buffer holds a rollout, the dispatches are warm
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        model.train()
    times[k] = {e.key: (e.self_cpu_time_total / 1e3, e.count) for e in prof.key_averages()}
    env.close()
total = {k: sum(t for t, _ in ops.values()) for k, ops in times.items()}
added = total[16] - total[4]
print(f"one update (2048 frames): self time K=4 {total[4]:.0f} ms, K=16 {total[16]:.0f} ms, added {added:.0f} ms")
print(f"{'operator':32s}{'K=4 ms':>9}{'K=16 ms':>9}{'added ms':>10}{'share':>7}{'calls':>7}")
names = sorted(set(times[4]) | set(times[16]), key=lambda n: times[4].get(n, (0, 0))[0] - times[16].get(n, (0, 0))[0])
for name in names[:16]:
    (a, _), (b, calls) = times[4].get(name, (0.0, 0)), times[16].get(name, (0.0, 0))
    print(f"{name[:31]:32s}{a:>9.1f}{b:>9.1f}{b - a:>10.1f}{(b - a) / added:>7.0%}{calls:>7d}")
