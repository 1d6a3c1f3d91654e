"""sb3-primitives: competitive ensembles of information-constrained primitives for Stable-Baselines3."""

from sb3_primitives.a2c import PrimitivesA2C
from sb3_primitives.common import compat
from sb3_primitives.common.buffers import PrimitivesDictRolloutBuffer, PrimitivesRolloutBuffer
from sb3_primitives.common.policies import (
    InfoBottleneckEnsembleCnnPolicy,
    InfoBottleneckEnsemblePolicy,
    MultiInputInfoBottleneckEnsemblePolicy,
)
from sb3_primitives.mlsh import MLSHPPO
from sb3_primitives.option_critic import OptionCriticPPO
from sb3_primitives.ppo import CnnPolicy, MlpPolicy, MultiInputPolicy, PrimitivesPPO
from sb3_primitives.presets import PRESETS, preset
from sb3_primitives.recurrent import (
    RecurrentInfoBottleneckEnsemblePolicy,
    RecurrentPrimitivesA2C,
    RecurrentPrimitivesPPO,
)

try:  # register the paper's environments (sb3_primitives/envs)
    import sb3_primitives.envs  # noqa: F401
except ImportError:  # pragma: no cover - the envs package is optional at import time
    pass

compat.install()  # old module paths (sb3_primitives.transfer, ...) for one release

PPO = PrimitivesPPO
A2C = PrimitivesA2C

__version__ = "0.8.0"

__all__ = [
    "A2C",
    "MLSHPPO",
    "PPO",
    "PRESETS",
    "CnnPolicy",
    "InfoBottleneckEnsembleCnnPolicy",
    "InfoBottleneckEnsemblePolicy",
    "MlpPolicy",
    "MultiInputInfoBottleneckEnsemblePolicy",
    "MultiInputPolicy",
    "OptionCriticPPO",
    "PrimitivesA2C",
    "PrimitivesDictRolloutBuffer",
    "PrimitivesPPO",
    "PrimitivesRolloutBuffer",
    "RecurrentInfoBottleneckEnsemblePolicy",
    "RecurrentPrimitivesA2C",
    "RecurrentPrimitivesPPO",
    "preset",
]
