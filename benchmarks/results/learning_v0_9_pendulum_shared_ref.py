"""Run a benchmark script with the cap on the selection's gradient measured against SB3's gradient on only the
parameters the selection's gradient reaches (elementwise, where it is nonzero: the policy trunk's rows, the encoder),
instead of against all of SB3's gradient (whose norm on Pendulum is the value loss's). A rule measured, not kept
(README "0.9: a smaller cap, measured as a default"):

    python benchmarks/results/learning_v0_9_pendulum_shared_ref.py benchmarks/learning.py --cases pendulum-ppo ...
"""

import runpy
import sys

import torch as th

from sb3_primitives.common import on_policy
from sb3_primitives.common.on_policy import _total_norm


def _clip_with_selection(self, selection_grads):
    ratio = self.selection_grad_ratio
    params = list(self.policy.parameters())
    pairs = [(param, grad) for param, grad in zip(params, selection_grads) if grad is not None]
    if pairs:
        shared = [param.grad * (grad != 0) for param, grad in pairs if param.grad is not None]
        sb3_norm = _total_norm(shared) if shared else th.zeros(())
        scale = th.clamp(ratio * sb3_norm / (_total_norm([grad for _, grad in pairs]) + 1e-6), max=1.0)
        for param, grad in pairs:
            param.grad = grad * scale if param.grad is None else param.grad + grad * scale
    self._clip_grad_norm()


on_policy.PrimitivesOnPolicyMixin._clip_with_selection = _clip_with_selection
if __name__ == "__main__":
    script = sys.argv[1]
    sys.argv = [script, *sys.argv[2:]]
    runpy.run_path(script, run_name="__main__")
