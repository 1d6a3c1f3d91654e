"""Option-Critic with PPO updates (PPOC), the baseline the paper compares with (issue 14).

:class:`OptionCriticPPO` sits beside the primitives algorithms like sb3-contrib's algorithms sit beside SB3: its own
policy (:mod:`~sb3_primitives.option_critic.policies`), rollout buffer (:mod:`~sb3_primitives.option_critic.buffers`)
and update (:mod:`~sb3_primitives.option_critic.ppoc`).
"""

from sb3_primitives.option_critic.buffers import OptionDictRolloutBuffer, OptionRolloutBuffer, option_usage_statistics
from sb3_primitives.option_critic.policies import (
    CnnPolicy,
    MlpPolicy,
    MultiInputPolicy,
    OptionCriticCnnPolicy,
    OptionCriticMultiInputPolicy,
    OptionCriticPolicy,
)
from sb3_primitives.option_critic.ppoc import OptionCriticPPO, SelfOptionCriticPPO

__all__ = [
    "CnnPolicy",
    "MlpPolicy",
    "MultiInputPolicy",
    "OptionCriticCnnPolicy",
    "OptionCriticMultiInputPolicy",
    "OptionCriticPPO",
    "OptionCriticPolicy",
    "OptionDictRolloutBuffer",
    "OptionRolloutBuffer",
    "SelfOptionCriticPPO",
    "option_usage_statistics",
]
