"""RecurrentPrimitivesPPO: PPO with recurrent competitive primitives, on sb3-contrib's recurrent machinery."""

from typing import Any, ClassVar, TypeVar

import torch as th
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule

from sb3_primitives.ppo import PrimitivesPPO
from sb3_primitives.recurrent.on_policy import RecurrentPrimitivesOnPolicyMixin
from sb3_primitives.recurrent.policies import RECURRENT_POLICY_ALIASES, RecurrentInfoBottleneckEnsemblePolicy

SelfRecurrentPrimitivesPPO = TypeVar("SelfRecurrentPrimitivesPPO", bound="RecurrentPrimitivesPPO")


class RecurrentPrimitivesPPO(RecurrentPrimitivesOnPolicyMixin, PrimitivesPPO):
    """
    :class:`~sb3_primitives.ppo.ppo.PrimitivesPPO` with a recurrent cell per primitive (the paper's observation-rnn): the
    cells' states are carried through the rollout, reset at episode starts and stored, and minibatches are
    sequences (sb3-contrib's ``RecurrentPPO`` buffer and sequence minibatching). Same arguments as ``PrimitivesPPO``,
    with sb3-contrib ``RecurrentPPO``'s defaults (``n_steps=128``, ``batch_size=128``).

    The policy must be a ``RecurrentInfoBottleneckEnsemblePolicy`` ("MlpPolicy", "CnnPolicy", "MultiInputPolicy");
    ``predict(observation, state, episode_start, deterministic)`` works as sb3-contrib's.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = dict(RECURRENT_POLICY_ALIASES)

    def __init__(
        self,
        policy: str | type[RecurrentInfoBottleneckEnsemblePolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        n_steps: int = 128,
        batch_size: int | None = 128,
        n_epochs: int = 10,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        clip_range: float | Schedule = 0.2,
        clip_range_vf: float | Schedule | None = None,
        normalize_advantage: bool = True,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        rollout_buffer_class: type[RolloutBuffer] | None = None,
        rollout_buffer_kwargs: dict[str, Any] | None = None,
        target_kl: float | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        beta_ind: float = 0.005,
        beta_reg: float = 0.005,
        reward_split: bool = False,
        reward_share_coef: float = 0.1,
        reward_share_baseline: str = "mean",
        advantage_normalization: str = "shared",
        reward_share_scale: str = "advantage",
        balance_coef: float = 0.0,
        coherence_coef: float = 0.0,
        balance_horizon: int = 1,
        selection_grad_ratio: float | None = None,
        selection_trust_coef: float = 0.0,
        _init_setup_model: bool = True,
    ):
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            batch_size=batch_size,  # type: ignore[arg-type]
            n_epochs=n_epochs,
            gamma=gamma,
            gae_lambda=gae_lambda,
            clip_range=clip_range,
            clip_range_vf=clip_range_vf,
            normalize_advantage=normalize_advantage,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            rollout_buffer_class=rollout_buffer_class,
            rollout_buffer_kwargs=rollout_buffer_kwargs,
            target_kl=target_kl,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            beta_ind=beta_ind,
            beta_reg=beta_reg,
            reward_split=reward_split,
            reward_share_coef=reward_share_coef,
            reward_share_baseline=reward_share_baseline,
            advantage_normalization=advantage_normalization,
            reward_share_scale=reward_share_scale,
            balance_coef=balance_coef,
            coherence_coef=coherence_coef,
            balance_horizon=balance_horizon,
            selection_grad_ratio=selection_grad_ratio,
            selection_trust_coef=selection_trust_coef,
            _init_setup_model=_init_setup_model,
        )

    def learn(
        self: SelfRecurrentPrimitivesPPO,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "RecurrentPrimitivesPPO",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRecurrentPrimitivesPPO:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
