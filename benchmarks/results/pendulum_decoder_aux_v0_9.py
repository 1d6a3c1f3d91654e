"""Diagnostic patch (docs/DESIGN.md §1, "What a sharp partition costs Pendulum"): the decoders also learn from every
state, whatever alpha is there, so that they agree where the acting primitive switches; ``AUX`` times, among SB3's
terms, with the normalised advantage ``A``:

- ``FORM=all`` (pendulum_decoder_aux_v0_9.json): ``-mean_B A mean_k log pi_k(a | z_k)``, every decoder alike;
- ``FORM=mixture``: ``-mean_B A log sum_k pi_k(a | z_k)``, each decoder weighted by its responsibility under a
  uniform mixture (diverged on seeds 0 and 1: no result file).

    FORM=all AUX=1 python benchmarks/results/pendulum_decoder_aux_v0_9.py benchmarks/learning.py --cases pendulum-ppo ...
"""

import os
import runpy
import sys

import torch as th

from sb3_primitives.common import losses, policies

AUX = float(os.environ["AUX"])
FORM = os.environ["FORM"]
if FORM not in ("all", "mixture"):
    raise SystemExit(f"FORM must be 'all' or 'mixture', got {FORM!r}")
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
    if FORM == "all":
        aux = -(adv.unsqueeze(-1) * policy._last_log_pi).mean()
    else:
        aux = -(adv * th.logsumexp(policy._last_log_pi, dim=-1)).mean()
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
