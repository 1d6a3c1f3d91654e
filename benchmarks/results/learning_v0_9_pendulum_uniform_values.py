"""Run a benchmark script with every value head trained on R / K (the sum of the reward shares split evenly, so each
V_k target is smooth) instead of its own share alpha_k r. A test of whether the K value heads' sharp share targets are
what costs Pendulum under a sharp selection (README "0.9: a smaller cap"); measured, not kept:

    python benchmarks/results/learning_v0_9_pendulum_uniform_values.py benchmarks/learning.py --cases pendulum-ppo ...
"""

import runpy
import sys

import numpy as np

from sb3_primitives.common import buffers


def _even(add_primitive_fields):
    def patched(self, noise, alphas, chosen, values_k, rewards_k, env_rewards, info_costs):
        k = rewards_k.shape[-1]
        even = np.repeat(rewards_k.sum(-1, keepdims=True) / k, k, axis=-1)
        return add_primitive_fields(self, noise, alphas, chosen, values_k, even, env_rewards, info_costs)

    return patched


for cls in (buffers.PrimitivesRolloutBuffer, buffers.PrimitivesDictRolloutBuffer):
    if "add_primitive_fields" in vars(cls):
        cls.add_primitive_fields = _even(cls.add_primitive_fields)
if __name__ == "__main__":
    script = sys.argv[1]
    sys.argv = [script, *sys.argv[2:]]
    runpy.run_path(script, run_name="__main__")
