"""Recurrent primitives (the paper's observation-rnn per primitive) on sb3-contrib's recurrent machinery."""

from sb3_primitives.recurrent.a2c import RecurrentPrimitivesA2C
from sb3_primitives.recurrent.buffers import RecurrentPrimitivesDictRolloutBuffer, RecurrentPrimitivesRolloutBuffer
from sb3_primitives.recurrent.ensemble import BatchedRNNCell, RecurrentPrimitiveEnsemble
from sb3_primitives.recurrent.policies import (
    MultiInputRecurrentInfoBottleneckEnsemblePolicy,
    RecurrentInfoBottleneckEnsembleCnnPolicy,
    RecurrentInfoBottleneckEnsemblePolicy,
)
from sb3_primitives.recurrent.ppo import RecurrentPrimitivesPPO

__all__ = [
    "BatchedRNNCell",
    "MultiInputRecurrentInfoBottleneckEnsemblePolicy",
    "RecurrentInfoBottleneckEnsembleCnnPolicy",
    "RecurrentInfoBottleneckEnsemblePolicy",
    "RecurrentPrimitiveEnsemble",
    "RecurrentPrimitivesA2C",
    "RecurrentPrimitivesDictRolloutBuffer",
    "RecurrentPrimitivesPPO",
    "RecurrentPrimitivesRolloutBuffer",
]
