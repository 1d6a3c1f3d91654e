"""MLSH (Frans et al., ICLR 2018, "Meta Learning Shared Hierarchies") as an SB3 algorithm: :class:`MLSHPPO`.

A master policy picks one of K shared sub-policies every ``macro_duration`` steps; the master is re-initialised for
every task drawn from a task distribution (:mod:`sb3_primitives.mlsh.tasks`), trained alone for ``warmup_time``
updates, then jointly with the sub-policies for ``train_time`` updates; PPO at both levels.
"""

from sb3_primitives.mlsh.buffers import (
    MasterRolloutBufferSamples,
    MLSHRolloutBuffer,
    MLSHRolloutBufferSamples,
    subpolicy_usage_statistics,
)
from sb3_primitives.mlsh.mlsh import MLSHPPO, SelfMLSHPPO, is_mlsh_model
from sb3_primitives.mlsh.policies import MLSHPolicy, MLSHState, MLSHStep
from sb3_primitives.mlsh.tasks import (
    BalancedTasks,
    FixedTask,
    TaskDistribution,
    TaskEnv,
    UniformTasks,
    env_num_tasks,
    keep_env_tasks,
)

MlpPolicy = MLSHPolicy

__all__ = [
    "MLSHPPO",
    "BalancedTasks",
    "FixedTask",
    "MLSHPolicy",
    "MLSHRolloutBuffer",
    "MLSHRolloutBufferSamples",
    "MLSHState",
    "MLSHStep",
    "MasterRolloutBufferSamples",
    "MlpPolicy",
    "SelfMLSHPPO",
    "TaskDistribution",
    "TaskEnv",
    "UniformTasks",
    "env_num_tasks",
    "is_mlsh_model",
    "keep_env_tasks",
    "subpolicy_usage_statistics",
]
