"""The policy names of :class:`~sb3_primitives.ppo.PrimitivesPPO` (as SB3's ``ppo/policies.py``)."""

from sb3_primitives.common.policies import (
    InfoBottleneckEnsembleCnnPolicy,
    InfoBottleneckEnsemblePolicy,
    MultiInputInfoBottleneckEnsemblePolicy,
)

MlpPolicy = InfoBottleneckEnsemblePolicy
CnnPolicy = InfoBottleneckEnsembleCnnPolicy
MultiInputPolicy = MultiInputInfoBottleneckEnsemblePolicy
