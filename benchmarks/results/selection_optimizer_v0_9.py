"""Run a benchmark with the selection's (capped) gradient applied by its own optimizer instance (same class, same
learning rate, separate moment estimates), so that it does not inflate the second moments that scale SB3's terms'
step (env SEL_LR_SCALE: its learning rate relative to the policy's, default 1). docs/DESIGN.md §1, "The policy
gradient through the selection"; measured, not kept::

    python benchmarks/results/selection_optimizer_v0_9.py benchmarks/learning.py --quick --cases 'identity_*-a2c' \
        --variants r1_sep --x2 r1_sep --variant 'r1_sep={"preset": "competition"}' --out ...

Results: the r1_sep rows of surrogate_selection_v0_9.{json,txt}.
"""

import os
import runpy
import sys

import torch as th

from sb3_primitives.common import on_policy

SCALE = float(os.environ.get("SEL_LR_SCALE", "1"))


def _clip_with_selection(self, selection_grads):
    ratio = self.selection_grad_ratio
    params = list(self.policy.parameters())
    sb3_grads = [p.grad for p in params if p.grad is not None]
    grads = [g for g in selection_grads if g is not None]
    self._clip_grad_norm()  # SB3's clip of SB3's terms alone
    if not grads:
        return
    sb3_norm = on_policy._total_norm(sb3_grads) if sb3_grads else th.zeros(())
    scale = th.clamp(ratio * sb3_norm / (on_policy._total_norm(grads) + 1e-6), max=1.0)
    opt = self.policy.optimizer
    if getattr(self, "_sel_opt", None) is None:
        self._sel_opt = type(opt)(params, **opt.defaults)
    for group, main in zip(self._sel_opt.param_groups, opt.param_groups):
        group["lr"] = main["lr"] * SCALE
    saved = [p.grad for p in params]
    for p, g in zip(params, selection_grads):
        p.grad = None if g is None else g * scale
    self._sel_opt.step()
    for p, g in zip(params, saved):
        p.grad = g


on_policy.PrimitivesOnPolicyMixin._clip_with_selection = _clip_with_selection
if __name__ == "__main__":
    script = sys.argv[1]
    sys.argv = [script, *sys.argv[2:]]
    runpy.run_path(script, run_name="__main__")
