"""Named configurations of PrimitivesPPO / A2C (and their recurrent versions): keyword arguments to unpack.

``sb3_primitives.PPO("MlpPolicy", env, **preset("paper"))``; a preset's ``policy_kwargs`` are merged under the
caller's with :func:`preset` ``(name, policy_kwargs=...)``. Measured against each other with
``benchmarks/specialization.py`` and ``benchmarks/learning.py`` (docs/DESIGN.md §1, README "Specialisation").

- ``"default"``: the package's defaults (nothing set).
- ``"paper"``: eq. 1-5 as written: a linear mean layer, the KL summed over the latent dimensions, the encoder's
  sigma free up to ``e^2``, the reward-share term at eq. 5's weight 1 and the split policy gradient (each primitive
  learns from the advantage of its own share ``r_k = alpha_k r``); tau = 1.
- ``"competition"``: the selection made sharp and kept balanced and persistent: tau set before every rollout so that
  the mean ``H(alpha)`` is ``0.2 ln K`` (``temperature="auto"``), the balance term ``ln K - H(p)`` at 1 over the
  running usage ``p`` of the last ~50 rollouts (``balance_horizon=50``, since 0.9; the batch's own usage before),
  the coherence term ``KL(alpha(s_{t-1}) || alpha(s_t))`` at 0.3, and the gradient of these terms never larger than
  that of SB3's terms (``selection_grad_ratio=1``, since 0.9) (none of them is in the paper).
"""

from __future__ import annotations

import copy
from typing import Any

#: name -> keyword arguments of PrimitivesPPO / PrimitivesA2C (``policy_kwargs`` merged by :func:`preset`)
PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    "paper": dict(
        policy_kwargs=dict(encoder_mean="linear", information_cost="sum", encoder_log_std_max=2.0),
        reward_share_coef=1.0,
        reward_split=True,
    ),
    "competition": dict(
        policy_kwargs=dict(temperature="auto", target_alpha_entropy=0.2),
        balance_coef=1.0,
        coherence_coef=0.3,
        balance_horizon=50,
        selection_grad_ratio=1.0,
    ),
}


def preset(name: str, policy_kwargs: dict[str, Any] | None = None) -> dict[str, Any]:
    """
    :param name: One of :data:`PRESETS`
    :param policy_kwargs: The caller's policy keywords, merged over the preset's (``n_primitives``, ``net_arch``...)
    :return: keyword arguments for ``PrimitivesPPO`` / ``PrimitivesA2C`` (a fresh copy)
    """
    if name not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {name!r}")
    kwargs = copy.deepcopy(PRESETS[name])
    merged = {**kwargs.pop("policy_kwargs", {}), **(policy_kwargs or {})}
    if merged:
        kwargs["policy_kwargs"] = merged
    return kwargs


__all__ = ["PRESETS", "preset"]
