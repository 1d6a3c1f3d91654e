"""Models saved by sb3-primitives 0.1.0: their policy state dict in this version's layout (``ensemble.*``).

``InfoBottleneckEnsemblePolicy.load_state_dict`` converts such a state dict (with a warning); the algorithms' ``load``
uses :func:`is_v0_1_0_state_dict` to recognise it.
"""

from typing import Any

import torch as th

# 0.1.0 kept every network on the policy itself; these are its state-dict prefixes (see _convert_v0_1_0).
_V0_1_0_MODULES = ("pi_net.", "vf_net.", "encoder_mean.", "encoder_log_std.", "decoder_net.", "action_net.", "value_net.")
_V0_1_0_FUSED = ("encoder_mean.", "encoder_log_std.")


def is_v0_1_0_state_dict(state: Any) -> bool:
    """:return: whether ``state`` is a policy state dict saved by sb3-primitives 0.1.0 (networks on the policy)."""
    return not any(key.startswith("ensemble.") for key in state) and any(key.startswith(_V0_1_0_MODULES) for key in state)


def _convert_v0_1_0(state: dict[str, th.Tensor], fused_trunks: bool) -> dict[str, th.Tensor]:
    """
    A state dict saved by sb3-primitives 0.1.0 (networks on the policy) in this version's layout (``ensemble.*``).

    :param state: The old state dict
    :param fused_trunks: Whether the new policy stacks its policy and value trunks in one module
    :return: The converted state dict
    """
    new: dict[str, th.Tensor] = {}
    for key, value in state.items():
        if key.startswith(("pi_features_extractor.", "vf_features_extractor.")):
            continue  # the same module as features_extractor
        if key.startswith("features_extractor."):
            new["ensemble.extractor." + key[len("features_extractor.") :]] = value
        elif key.startswith(_V0_1_0_FUSED) or (fused_trunks and key.startswith(("pi_net.", "vf_net."))):
            continue  # fused below
        else:
            new["ensemble." + key] = value
    for name in ("weight", "bias"):
        new[f"ensemble.encoder.{name}"] = th.cat([state[f"encoder_mean.{name}"], state[f"encoder_log_std.{name}"]], dim=-1)
    if fused_trunks:
        for key in [k for k in state if k.startswith("pi_net.")]:
            rest = key[len("pi_net.") :]
            new["ensemble.trunk." + rest] = th.cat([state[key], state["vf_net." + rest]], dim=0)
    return new


__all__ = ["is_v0_1_0_state_dict"]
