"""Diagnostic patch (docs/DESIGN.md §1, "What a sharp partition costs Pendulum"): the decoders also learn as a
uniform mixture, ``AUX * -mean_B A_norm log sum_k pi_k(a | z_k)`` among SB3's terms, so each decoder's gradient at
a state is weighted by its uniform-mixture responsibility ``pi_k(a) / sum_j pi_j(a)`` whatever alpha is there (a
decoder that could not have taken the action gets none; compare pendulum_decoder_all_states_v0_9.py, which weighs
every decoder alike). Usage::

    AUX=1 python benchmarks/results/pendulum_decoder_uniform_mixture_v0_9.py benchmarks/learning.py --cases pendulum-ppo ...
"""

import os
import runpy
import sys

import torch as th

from sb3_primitives.common import losses, policies

AUX = float(os.environ["AUX"])
_orig_eval = policies.InfoBottleneckEnsemblePolicy.evaluate_primitives
_orig_losses = losses.primitive_losses


def evaluate_primitives(self, *args, **kwargs):
    out = _orig_eval(self, *args, **kwargs)
    self._last_log_pi = out[2]
    return out


def primitive_losses(policy, rollout_data, surrogate, coefs, clip_range_vf=None):
    result = _orig_losses(policy, rollout_data, surrogate, coefs, clip_range_vf)
    adv = rollout_data.advantages
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    aux = -(adv * th.logsumexp(policy._last_log_pi, dim=-1)).mean()  # the decoders as a uniform mixture
    result["loss"] = result["loss"] + AUX * aux
    result["policy_loss"] = result["policy_loss"] + AUX * aux
    return result


policies.InfoBottleneckEnsemblePolicy.evaluate_primitives = evaluate_primitives
losses.primitive_losses = primitive_losses
import sb3_primitives.common.on_policy as on_policy  # noqa: E402

on_policy.primitive_losses = primitive_losses
if __name__ == "__main__":
    script = sys.argv[1]
    sys.argv = [script, *sys.argv[2:]]
    runpy.run_path(script, run_name="__main__")
