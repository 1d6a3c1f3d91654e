"""The policy names of :class:`~sb3_primitives.a2c.PrimitivesA2C` (as SB3's ``a2c/policies.py``)."""

from sb3_primitives.common.policies import (
    InfoBottleneckEnsembleCnnPolicy,
    InfoBottleneckEnsemblePolicy,
    MultiInputInfoBottleneckEnsemblePolicy,
)

MlpPolicy = InfoBottleneckEnsemblePolicy
CnnPolicy = InfoBottleneckEnsembleCnnPolicy
MultiInputPolicy = MultiInputInfoBottleneckEnsemblePolicy
