"""PrimitivesPPO: SB3's PPO with the competitive information-bottleneck update (paper §3, docs/DESIGN.md §2)."""

from typing import Any, ClassVar, TypeVar

import torch as th
from stable_baselines3 import PPO as SB3PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule

from sb3_primitives.common.losses import ppo_surrogate
from sb3_primitives.common.on_policy import PrimitivesOnPolicyMixin
from sb3_primitives.common.policies import InfoBottleneckEnsemblePolicy
from sb3_primitives.ppo.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

SelfPrimitivesPPO = TypeVar("SelfPrimitivesPPO", bound="PrimitivesPPO")


class PrimitivesPPO(PrimitivesOnPolicyMixin, SB3PPO):
    """
    Proximal Policy Optimization with competitive ensembles of information-constrained primitives.

    Takes every argument of ``stable_baselines3.PPO`` (same meaning, same defaults), plus:

    :param beta_ind: Weight of the individual information cost ``sum_k L_k`` (paper eq. 5; grid {0.001, 0.005, 0.009})
    :param beta_reg: Weight of ``L_reg = sum_k alpha_k L_k`` (paper §3.3; same grid)
    :param reward_split: Primitive k's policy gradient uses the advantage of its own share ``alpha_k r`` (its value
        head's GAE) instead of the total advantage. Default False: the total advantage (K value heads' errors do not
        cancel in one primitive's share; docs/DESIGN.md §2); the competition acts through the selection either way
    :param reward_share_coef: Weight of the reward-share term (the direct gradient of ``r_k = alpha_k r``), default
        0.1 since 0.5 (eq. 5's weight is 1.0, which slowed Pendulum: docs/DESIGN.md §2)
    :param reward_share_baseline: ``"mean"``: that term uses ``r - mean(r)`` over the batch; ``"none"``: raw ``r``
    :param reward_share_scale: ``"advantage"``: with ``normalize_advantage``, that term's rewards are divided by the
        advantages' std, as the policy gradient is (eq. 5's ratio of the two; docs/DESIGN.md §2); ``"none"``: raw (0.3)
    :param advantage_normalization: With ``normalize_advantage``, ``"shared"`` (default: one scale, the total's std: a
        rarely active primitive keeps a small advantage) or ``"per_primitive"`` (each primitive's advantage by its own
        std, so its surrogate has SB3's scale); losses.normalize_advantages
    :param balance_coef: Weight of the balance term ``ln K - H(mean_B alpha)`` (not in the paper: 0 is eq. 5): it
        keeps every primitive selected somewhere without flattening alpha in any state (docs/DESIGN.md §1)
    :param coherence_coef: Weight of the coherence term ``KL(alpha(s_{t-1}) || alpha(s_t))`` (not in the paper: 0 is
        eq. 5): the selection is pulled toward the previous step's, so a primitive keeps consecutive states
    :param balance_horizon: Rollouts over which the balance term measures the usage: 1 (default) the batch's own
        ``mean_B alpha``; N > 1 a running mean of the past rollouts' alpha at rate 1 / N, so that a batch holding
        more of one part of the task than the task does is not pushed to share it out (docs/DESIGN.md §1)
    :param selection_grad_ratio: None (default): the loss's gradient as it is. A number c: the gradient of the
        selection's terms (information, reward share, balance, coherence) is scaled down to at most c times the norm
        of SB3's terms' (surrogate, value, entropy) before the two are summed and clipped (``max_grad_norm``), so that
        a sharp selection's gradient (multiplied by ``1 / tau``) cannot crowd out the policy's (docs/DESIGN.md §1)
    :param selection_trust_coef: Weight of a trust region on the selection, ``KL(alpha_old(s) || alpha(s))`` with
        ``alpha_old`` the rollout's (not in the paper: 0 is eq. 5; among the selection's terms for
        ``selection_grad_ratio``): which primitive owns a state moves little within one update, as PPO's clip bounds
        the policy (docs/DESIGN.md §1, "A trust region on the selection")

    The policy must be an ``InfoBottleneckEnsemblePolicy`` ("MlpPolicy", "CnnPolicy", "MultiInputPolicy").
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
        "InfoBottleneckEnsemblePolicy": InfoBottleneckEnsemblePolicy,
    }

    def __init__(
        self,
        policy: str | type[InfoBottleneckEnsemblePolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        n_steps: int = 2048,
        batch_size: int = 64,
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
        if use_sde:
            raise ValueError("use_sde=True is not supported by PrimitivesPPO: use use_sde=False")
        self._init_primitives(
            beta_ind,
            beta_reg,
            reward_split,
            reward_share_coef,
            reward_share_baseline,
            advantage_normalization,
            reward_share_scale,
            balance_coef,
            coherence_coef,
            balance_horizon,
            selection_grad_ratio,
            selection_trust_coef,
        )
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            batch_size=batch_size,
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
            _init_setup_model=_init_setup_model,
        )

    @property
    def _n_train_epochs(self) -> int:
        return self.n_epochs

    @property
    def _train_batch_size(self) -> int | None:
        return self.batch_size

    def _clip_ranges(self) -> tuple[float | None, float | None]:
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = None
        if self.clip_range_vf is not None:
            clip_range_vf = self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
        return clip_range, clip_range_vf

    def _policy_loss(
        self, log_prob_k: th.Tensor, old_log_prob: th.Tensor, advantages_k: th.Tensor, clip_range: float | None = None
    ) -> tuple[th.Tensor, th.Tensor | None]:
        assert clip_range is not None
        return ppo_surrogate(log_prob_k, old_log_prob, advantages_k, clip_range)

    def learn(
        self: SelfPrimitivesPPO,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "PrimitivesPPO",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfPrimitivesPPO:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
