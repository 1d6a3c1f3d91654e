"""RecurrentPrimitivesA2C: A2C with recurrent competitive primitives (the paper's MiniGrid setup: A2C, RMSprop)."""

from typing import ClassVar, TypeVar

from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_primitives.a2c import PrimitivesA2C
from sb3_primitives.recurrent.on_policy import RecurrentPrimitivesOnPolicyMixin
from sb3_primitives.recurrent.policies import RECURRENT_POLICY_ALIASES

SelfRecurrentPrimitivesA2C = TypeVar("SelfRecurrentPrimitivesA2C", bound="RecurrentPrimitivesA2C")


class RecurrentPrimitivesA2C(RecurrentPrimitivesOnPolicyMixin, PrimitivesA2C):
    """
    :class:`~sb3_primitives.a2c.a2c.PrimitivesA2C` with a recurrent cell per primitive: one gradient step per rollout on
    its ``n_envs`` sequences of ``n_steps`` (split at episode starts), the cells' states carried between rollouts.
    Same arguments and defaults as ``PrimitivesA2C`` (SB3's A2C: ``n_steps=5``, RMSprop).

    The policy must be a ``RecurrentInfoBottleneckEnsemblePolicy`` ("MlpPolicy", "CnnPolicy", "MultiInputPolicy").
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = dict(RECURRENT_POLICY_ALIASES)

    def learn(
        self: SelfRecurrentPrimitivesA2C,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 100,
        tb_log_name: str = "RecurrentPrimitivesA2C",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRecurrentPrimitivesA2C:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
