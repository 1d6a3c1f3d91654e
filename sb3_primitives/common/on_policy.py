"""What PrimitivesPPO and PrimitivesA2C share: rollouts with the per-primitive fields and the competitive update.

The rollouts are the package's one loop (:class:`~sb3_primitives.common.on_policy_algorithm.HookedOnPolicyAlgorithm`,
SB3 2.9.2's ``collect_rollouts``) with the primitives' hooks; ``train`` reproduces stable-baselines3 2.9.2's
``PPO.train`` in its line order (SB3 has no hook in it); the lines that differ are marked ``# primitives:``.
The two algorithms differ only in ``_policy_loss`` (the surrogate) and in how many epochs / minibatches they run.
"""

import io
import math
import pathlib
import warnings
import zipfile
from contextlib import AbstractContextManager
from functools import partial
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictRolloutBuffer, RolloutBuffer
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.save_util import json_to_data, load_from_zip_file, open_path
from stable_baselines3.common.utils import explained_variance, obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.analysis.usage import record_usage, usage_statistics
from sb3_primitives.common.buffers import PrimitivesDictRolloutBuffer, PrimitivesRolloutBuffer, _PrimitiveFieldsMixin
from sb3_primitives.common.checks import (
    check_bool,
    check_choice,
    check_finite_losses,
    check_finite_observation,
    check_float,
    check_int,
)
from sb3_primitives.common.files import atomic_save
from sb3_primitives.common.losses import (
    ADVANTAGE_NORMALIZATIONS,
    REWARD_SHARE_BASELINES,
    REWARD_SHARE_SCALES,
    LossCoefficients,
    loss_parts,
    primitive_losses,
    selection_temperature,
)
from sb3_primitives.common.on_policy_algorithm import SB3_SOURCE_HASHES, SB3_VERSION, HookedOnPolicyAlgorithm, RolloutStep
from sb3_primitives.common.policies import InfoBottleneckEnsemblePolicy, is_v0_1_0_state_dict

__all__ = [
    "PRE_0_3_POLICY_KWARGS",
    "PRE_0_4_POLICY_KWARGS",
    "SB3_SOURCE_HASHES",  # defined in on_policy_algorithm, still importable from here
    "SB3_VERSION",
    "HookedOnPolicyAlgorithm",
    "PrimitivesOnPolicyMixin",
    "RolloutStep",
]
_LOGGED_TERMS = ("policy_loss", "value_loss", "entropy_loss", "info_ind", "l_reg", "reward_share_cov")


# the rollouts' check of the observations (sb3_primitives.common.checks), under its old name
_check_finite_obs = check_finite_observation


# What a model saved before 0.3 was built with, where 0.3 changed the default (README "Learning efficiency")
PRE_0_3_POLICY_KWARGS = dict(encoder_mean="linear", information_cost="sum", encoder_log_std_init=0.0)
# ... and before 0.4 (the encoder's log-std clamp, 2 then)
PRE_0_4_POLICY_KWARGS = dict(encoder_log_std_max=2.0)


def _saved_data(path: str | pathlib.Path | io.BufferedIOBase) -> dict[str, Any]:
    """:return: the data (attributes, ``policy_kwargs``) saved in a model zip file, {} if none; a stream is rewound."""

    def read(file: Any) -> dict[str, Any]:
        with zipfile.ZipFile(file) as archive:
            if "data" not in archive.namelist():
                return {}
            return dict(json_to_data(archive.read("data").decode()))

    if isinstance(path, (str, pathlib.Path)):
        with open_path(path, "r", verbose=0, suffix="zip") as file:
            return read(file)
    start = path.tell()
    try:
        return read(path)
    finally:
        path.seek(start)


def _total_norm(tensors: list[th.Tensor]) -> th.Tensor:
    """:return: the 2-norm of the tensors taken together, as ``clip_grad_norm_`` measures a gradient (torch's
    ``get_total_norm`` is 2.6+; the package supports 2.3)."""
    return th.linalg.vector_norm(th.stack([th.linalg.vector_norm(tensor) for tensor in tensors]))


class PrimitivesOnPolicyMixin(HookedOnPolicyAlgorithm):
    """
    The competitive information-bottleneck update (docs/DESIGN.md §2), mixed into SB3's PPO / A2C (put it first in the
    bases: ``class PrimitivesPPO(PrimitivesOnPolicyMixin, PPO)``).

    :param beta_ind: Weight of the individual information cost ``sum_k L_k`` (paper eq. 5)
    :param beta_reg: Weight of ``L_reg = sum_k alpha_k L_k`` (paper §3.3)
    :param reward_split: Each primitive's policy gradient uses the advantage of its reward share ``r_k = alpha_k r``
        through its own parameters only. If False (the algorithms' default), every primitive uses the total advantage
        (the joint policy gradient; the selection stays competitive through the reward-share term)
    :param reward_share_coef: Weight of the reward-share term ``-sum_t sum_k r_t alpha_k(s_t)`` (information gating
        only): the direct gradient of ``r_k = alpha_k r``
    :param reward_share_baseline: ``"mean"`` (subtract the batch's mean reward in that term) or ``"none"``
    :param advantage_normalization: With ``normalize_advantage``: ``"shared"`` (one scale, the total advantage's std)
        or ``"per_primitive"`` (each primitive's own std)
    :param reward_share_scale: With ``normalize_advantage``: ``"advantage"`` (the reward-share term's rewards are
        divided by the total advantage's std, the factor the policy gradient is divided by, so that the two gradients
        of ``E[r_k]`` keep eq. 5's ratio) or ``"none"`` (raw rewards, 0.3)
    """

    policy: InfoBottleneckEnsemblePolicy
    rollout_buffer: PrimitivesRolloutBuffer | PrimitivesDictRolloutBuffer
    target_kl: float | None = None
    normalize_advantage: bool = True

    def _init_primitives(
        self,
        beta_ind: float,
        beta_reg: float,
        reward_split: bool,
        reward_share_coef: float,
        reward_share_baseline: str,
        advantage_normalization: str = "shared",
        reward_share_scale: str = "advantage",
        balance_coef: float = 0.0,
        coherence_coef: float = 0.0,
        balance_horizon: int = 1,
        selection_grad_ratio: float | None = None,
        selection_trust_coef: float = 0.0,
    ) -> None:
        self.beta_ind = check_float("beta_ind", beta_ind, minimum=0.0)
        self.beta_reg = check_float("beta_reg", beta_reg, minimum=0.0)
        self.reward_share_coef = check_float("reward_share_coef", reward_share_coef, minimum=0.0)
        self.reward_split = check_bool("reward_split", reward_split)
        self.reward_share_baseline = check_choice("reward_share_baseline", reward_share_baseline, REWARD_SHARE_BASELINES)
        self.advantage_normalization = check_choice(
            "advantage_normalization", advantage_normalization, ADVANTAGE_NORMALIZATIONS
        )
        self.reward_share_scale = check_choice("reward_share_scale", reward_share_scale, REWARD_SHARE_SCALES)
        self.balance_coef = check_float("balance_coef", balance_coef, minimum=0.0)
        self.coherence_coef = check_float("coherence_coef", coherence_coef, minimum=0.0)
        self.balance_horizon = check_int("balance_horizon", balance_horizon, minimum=1)
        self.selection_trust_coef = check_float("selection_trust_coef", selection_trust_coef, minimum=0.0)
        self.balance_usage: np.ndarray | None = None  # the running mean alpha of the past rollouts (balance_horizon > 1)
        self.selection_grad_ratio = (
            None
            if selection_grad_ratio is None
            else check_float("selection_grad_ratio", selection_grad_ratio, minimum=0.0, min_inclusive=False)
        )

    @property
    def _n_train_epochs(self) -> int:
        raise NotImplementedError

    @property
    def _train_batch_size(self) -> int | None:
        raise NotImplementedError

    def _setup_model(self) -> None:
        # SB3 builds its own buffer first: let it build a stock one (ours may need other arguments), replaced below
        buffer_class: Any = self.rollout_buffer_class
        self.rollout_buffer_class = None
        super()._setup_model()
        self.rollout_buffer_class = buffer_class
        if not isinstance(self.policy, InfoBottleneckEnsemblePolicy):
            raise TypeError(
                f"{type(self).__name__} needs an InfoBottleneckEnsemblePolicy (or 'MlpPolicy' / 'CnnPolicy' / "
                f"'MultiInputPolicy'), got {type(self.policy).__name__}; train flat policies with stable_baselines3"
            )
        self.policy._stock_warning_issued = True  # this algorithm never calls the stock entry points
        # Saved with the model: a later change of a default cannot change the shapes of a saved model.
        self.policy_kwargs = {
            **self.policy_kwargs,
            "latent_dim": self.policy.latent_dim,
            "encoder_mean": self.policy.encoder_mean,
            "information_cost": self.policy.information_cost,
            "temperature": self.policy.temperature,
            "encoder_log_std_init": self.policy.encoder_log_std_init,
            "encoder_log_std_max": self.policy.encoder_log_std_max,
        }
        if self.policy.recurrent != self._recurrent:
            hint = (
                "sb3_primitives.RecurrentPrimitivesPPO / RecurrentPrimitivesA2C"
                if self.policy.recurrent
                else "a RecurrentInfoBottleneckEnsemblePolicy"
            )
            raise TypeError(
                f"{type(self).__name__} cannot train a {'recurrent' if self.policy.recurrent else 'feed-forward'} "
                f"policy ({type(self.policy).__name__}): use {hint}"
            )
        # primitives: replace SB3's buffer by one with the per-primitive fields (K is known once the policy exists).
        box_buffer, dict_buffer = self._buffer_classes
        if buffer_class is None or buffer_class in (RolloutBuffer, DictRolloutBuffer):
            buffer_class = dict_buffer if isinstance(self.observation_space, spaces.Dict) else box_buffer
        elif not issubclass(buffer_class, (box_buffer, dict_buffer)):
            raise TypeError(
                f"rollout_buffer_class must subclass {box_buffer.__name__} or {dict_buffer.__name__}, "
                f"got {buffer_class.__name__}"
            )
        self.rollout_buffer_class = buffer_class
        self.rollout_buffer = buffer_class(
            self.n_steps,
            self.observation_space,
            self.action_space,
            device=self.device,
            gamma=self.gamma,
            gae_lambda=self.gae_lambda,
            n_envs=self.n_envs,
            n_primitives=self.policy.n_primitives,
            latent_dim=self.policy.latent_dim,
            **self._buffer_kwargs(),
            **self.rollout_buffer_kwargs,
        )

    #: SB3's ``save``, atomic (a temporary file in the same folder, then ``os.replace``: never half a model.zip)
    save = atomic_save(OnPolicyAlgorithm.save)

    _recurrent = False  # whether this algorithm trains recurrent policies
    _buffer_classes: tuple[type[Any], type[Any]] = (PrimitivesRolloutBuffer, PrimitivesDictRolloutBuffer)

    def _buffer_kwargs(self) -> dict[str, Any]:
        """:return: what this algorithm's buffer needs beyond the feed-forward one's arguments."""
        return {}

    @classmethod
    def load(
        cls,
        path: str | pathlib.Path | io.BufferedIOBase,
        env: Any = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> Any:
        """
        SB3's ``load``. A model saved before 0.3 (no ``encoder_mean`` in its ``policy_kwargs``) keeps what it was:
        ``encoder_mean="linear"`` (its mean layer) and ``information_cost="sum"`` (the defaults were changed in 0.3);
        one saved before 0.4 (no ``encoder_log_std_max``) keeps the log-std clamp at 2 and the raw rewards in the
        reward-share term (``reward_share_scale="none"``).
        """
        custom_objects = dict(custom_objects or {})
        data = _saved_data(path)
        policy_kwargs = data.get("policy_kwargs")
        if "policy_kwargs" not in custom_objects and isinstance(policy_kwargs, dict):
            if "encoder_mean" not in policy_kwargs:
                policy_kwargs = {**PRE_0_3_POLICY_KWARGS, **policy_kwargs}
            if "encoder_log_std_max" not in policy_kwargs:
                policy_kwargs = {**PRE_0_4_POLICY_KWARGS, **policy_kwargs}
            custom_objects["policy_kwargs"] = policy_kwargs
        model = super().load(path, env, device, custom_objects, print_system_info, force_reset, **kwargs)
        if "reward_share_scale" not in data:  # saved before 0.4: raw rewards in the reward-share term
            model.reward_share_scale = "none"
        return model

    def set_parameters(self, load_path_or_dict: Any, exact_match: bool = True, device: th.device | str = "auto") -> None:
        """
        SB3's ``set_parameters``; parameters saved by sb3-primitives 0.1.0 are converted by the policy, and their
        optimizer state (for the old parameter layout) is replaced by a fresh one, with a warning.
        """
        if not isinstance(load_path_or_dict, dict):
            _, load_path_or_dict, _ = load_from_zip_file(load_path_or_dict, device=device, load_data=False)
        params = dict(load_path_or_dict)
        old_state = params.get("policy")
        if old_state is not None and is_v0_1_0_state_dict(old_state) and "encoder_mean.weight" in old_state:
            latent_dim = int(old_state["encoder_mean.weight"].shape[-1])  # 0.1.0 did not save its default latent_dim (16)
            if latent_dim != self.policy.latent_dim:
                self.policy_kwargs = {**self.policy_kwargs, "latent_dim": latent_dim}
                self._setup_model()
        if old_state is not None and is_v0_1_0_state_dict(old_state) and "policy.optimizer" in params:
            warnings.warn(
                "the optimizer state saved by sb3-primitives 0.1.0 does not fit the new parameter layout: the "
                "optimizer starts afresh (new moment estimates)",
                UserWarning,
                stacklevel=2,
            )
            params["policy.optimizer"] = self.policy.optimizer.state_dict()
        super().set_parameters(params, exact_match=exact_match, device=device)

    # --- the rollout's hooks (HookedOnPolicyAlgorithm.collect_rollouts) ----------------------------------------------
    _who = "the primitives"

    def _start_rollout(self, env: VecEnv, rollout_buffer: RolloutBuffer) -> Any:
        assert isinstance(rollout_buffer, self._buffer_classes), f"{rollout_buffer} doesn't support {type(self).__name__}"
        return None

    def _rollout_no_grad(self) -> AbstractContextManager[Any]:
        return th.inference_mode()  # primitives: (SB3: no_grad) no version counters or view tracking per step

    def _rollout_step(self, obs_tensor: Any, carry: Any) -> RolloutStep:
        # primitives: + extras (the encoder noise, alpha, the acting primitive, V_k, L_k)
        return RolloutStep(*self.policy.rollout_step(obs_tensor))

    def _step_rewards(self, rewards: np.ndarray, step: RolloutStep) -> tuple[np.ndarray, np.ndarray]:
        """:return: the env's rewards and their split ``r_k = alpha_k r`` (paper §3.2)."""
        env_rewards = np.asarray(rewards, dtype=np.float32).copy()
        rewards_k = step.extras.alpha.cpu().numpy() * env_rewards[:, None]
        return env_rewards, rewards_k

    def _terminal_values(self, terminal_obs: Any, idx: int, step: RolloutStep) -> np.ndarray:
        return self.policy.predict_primitive_values(terminal_obs)[0].cpu().numpy()

    def _bootstrap_timeout(self, rewards: np.ndarray, idx: int, terminal_values: Any, step_rewards: Any) -> None:
        # primitives: each primitive bootstraps its own share with gamma V_k(s_T)
        rewards_k = step_rewards[1]
        rewards_k[idx] += self.gamma * terminal_values
        rewards[idx] += self.gamma * terminal_values.sum()

    def _add_step(  # type: ignore[override]
        self,
        rollout_buffer: _PrimitiveFieldsMixin,
        actions: np.ndarray,
        rewards: np.ndarray,
        step: RolloutStep,
        step_rewards: Any,
    ) -> None:
        env_rewards, rewards_k = step_rewards
        extras = step.extras
        rollout_buffer.add_primitive_fields(
            extras.noise, extras.alpha, extras.chosen, extras.values, rewards_k, env_rewards, extras.info_costs
        )
        rollout_buffer.add(
            self._last_obs,  # type: ignore[arg-type]
            actions,
            rewards,
            self._last_episode_starts,  # type: ignore[arg-type]
            step.values,
            step.log_probs,
            **self._add_kwargs(),
        )

    def _add_kwargs(self) -> dict[str, Any]:
        """:return: what this algorithm's buffer ``add`` needs beyond SB3's arguments."""
        return {}

    def _last_values(self, new_obs: Any, dones: np.ndarray, carry: Any) -> th.Tensor:
        # primitives: V_k of every primitive
        return self.policy.predict_primitive_values(obs_as_tensor(new_obs, self.device))

    # --- the update ------------------------------------------------------------------------------------------------
    def _policy_loss(
        self, log_prob_k: th.Tensor, old_log_prob: th.Tensor, advantages_k: th.Tensor, clip_range: float | None = None
    ) -> tuple[th.Tensor, th.Tensor | None]:
        """The surrogate: what PPO and A2C do differently. :return: the loss and the ratio (PPO) or None."""
        raise NotImplementedError

    def _clip_ranges(self) -> tuple[float | None, float | None]:
        """:return: the current clip range and value clip range (None for A2C)."""
        return None, None

    def _log_primitives(self, rollout_buffer: PrimitivesRolloutBuffer | PrimitivesDictRolloutBuffer) -> None:
        """Per-primitive usage (share of steps acted), mean alpha, mean L_k and H(alpha) of the last rollout."""
        stats = usage_statistics(rollout_buffer.alphas, rollout_buffer.chosen, rollout_buffer.info_costs)
        record_usage(self.logger, stats, prefix="primitives")

    def _loss_coefficients(self) -> LossCoefficients:
        return LossCoefficients(
            ent_coef=float(self.ent_coef),
            vf_coef=self.vf_coef,
            beta_ind=self.beta_ind,
            beta_reg=self.beta_reg,
            reward_share_coef=self.reward_share_coef,
            reward_share_baseline=self.reward_share_baseline,
            reward_split=self.reward_split,
            normalize_advantage=self.normalize_advantage,
            advantage_normalization=getattr(self, "advantage_normalization", "shared"),  # absent in 0.1.0 saves
            reward_share_scale=getattr(self, "reward_share_scale", "none"),
            balance_coef=getattr(self, "balance_coef", 0.0),  # absent before 0.6
            coherence_coef=getattr(self, "coherence_coef", 0.0),
            selection_trust_coef=getattr(self, "selection_trust_coef", 0.0),  # absent before 0.9
            balance_usage=self._running_usage(),
            balance_rate=1.0 / getattr(self, "balance_horizon", 1),  # absent before 0.9
        )

    def _running_usage(self) -> th.Tensor | None:
        """:return: the balance's running usage (uniform before the first rollout), or None (``balance_horizon`` 1)."""
        if getattr(self, "balance_horizon", 1) == 1:
            return None
        if self.balance_usage is None:
            return th.full((self.policy.n_primitives,), 1.0 / self.policy.n_primitives)
        return th.as_tensor(self.balance_usage, dtype=th.float32)

    def _update_balance_usage(self, rollout_buffer: PrimitivesRolloutBuffer | PrimitivesDictRolloutBuffer) -> None:
        """``balance_horizon`` > 1: the running usage takes this rollout's mean alpha at rate ``1 / balance_horizon``."""
        horizon = getattr(self, "balance_horizon", 1)
        if horizon == 1:
            return
        k = self.policy.n_primitives
        usage = self.balance_usage if self.balance_usage is not None else np.full(k, 1.0 / k)
        rate = 1.0 / horizon
        self.balance_usage = (1.0 - rate) * usage + rate * rollout_buffer.alphas.reshape(-1, k).mean(0)

    def train(self) -> None:
        """
        Update the primitives from the rollout buffer (SB3 2.9.2's ``PPO.train`` line order; A2C runs it with one
        epoch over one full batch and no clipping).
        """
        # Switch to train mode (this affects batch norm / dropout)
        self.policy.set_training_mode(True)
        # Update optimizer learning rate
        self._update_learning_rate(self.policy.optimizer)
        # Compute current clip range (PPO only)
        clip_range, clip_range_vf = self._clip_ranges()
        surrogate = partial(self._policy_loss, clip_range=clip_range)
        coefs = self._loss_coefficients()
        # the selection's terms are read (and checked) only when they are on
        logged_terms = _LOGGED_TERMS + ("balance_loss",) * (coefs.balance_coef > 0)
        logged_terms += ("coherence_loss",) * (coefs.coherence_coef > 0)
        logged_terms += ("selection_trust_loss",) * (coefs.selection_trust_coef > 0)

        terms: dict[str, list[float]] = {}
        clip_fractions = []

        selection_ratio = getattr(self, "selection_grad_ratio", None)  # absent before 0.9
        selection_grads: list[th.Tensor | None] = []

        def minibatch_loss(rollout_data: Any) -> tuple[th.Tensor, th.Tensor]:
            # primitives: every term of paper eq. 5 (losses.py); PPO and A2C differ in the surrogate only
            losses = primitive_losses(self.policy, rollout_data, surrogate, coefs, clip_range_vf)
            if selection_ratio is not None:  # the selection's gradient apart (_clip_with_selection)
                sb3_terms, selection = loss_parts(losses, coefs)
                params = list(self.policy.parameters())
                if selection.requires_grad:
                    selection_grads[:] = th.autograd.grad(selection, params, retain_graph=True, allow_unused=True)
                else:
                    selection_grads.clear()
                losses["loss"] = sb3_terms + selection.detach()  # backward: SB3's terms only

            # Logging
            values = {name: losses[name].item() for name in logged_terms}
            check_finite_losses(values)
            for name, value in values.items():
                terms.setdefault(name, []).append(value)
            if clip_range is not None:
                clip_fractions.append(th.mean((th.abs(losses["ratio"] - 1) > clip_range).float()).item())
            return losses["loss"], losses["log_prob"]

        # train for n_epochs epochs (HookedOnPolicyAlgorithm._train_epochs: SB3's loop)
        kl_divs, loss = self._train_epochs(
            self._n_train_epochs,
            partial(self.rollout_buffer.get, self._train_batch_size),
            minibatch_loss,
            self.policy.optimizer,
            self._clip_grad_norm if selection_ratio is None else partial(self._clip_with_selection, selection_grads),
        )
        approx_kl_divs = [float(kl) for kl in kl_divs[-1]]

        explained_var = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())

        # Logs
        self.logger.record("train/entropy_loss", np.mean(terms.get("entropy_loss", [np.nan])))
        # SB3's names: PPO logs policy_gradient_loss, A2C policy_loss
        policy_key = "train/policy_gradient_loss" if clip_range is not None else "train/policy_loss"
        self.logger.record(policy_key, np.mean(terms.get("policy_loss", [np.nan])))
        self.logger.record("train/value_loss", np.mean(terms.get("value_loss", [np.nan])))
        self.logger.record("train/info_ind_loss", np.mean(terms.get("info_ind", [np.nan])))
        self.logger.record("train/l_reg", np.mean(terms.get("l_reg", [np.nan])))
        # primitives: the reward-share loss is 0 in value (losses.reward_share_covariance): its covariance instead
        self.logger.record("train/reward_share_cov", np.mean(terms.get("reward_share_cov", [np.nan])))
        if coefs.balance_coef > 0:
            self.logger.record("train/balance_loss", np.mean(terms.get("balance_loss", [np.nan])))
        if coefs.coherence_coef > 0:
            self.logger.record("train/coherence_loss", np.mean(terms.get("coherence_loss", [np.nan])))
        if coefs.selection_trust_coef > 0:
            self.logger.record("train/selection_trust_loss", np.mean(terms.get("selection_trust_loss", [np.nan])))
        if clip_range is not None:  # PPO (SB3's A2C logs no approx_kl)
            self.logger.record("train/approx_kl", np.mean(approx_kl_divs) if approx_kl_divs else np.nan)
            self.logger.record("train/clip_fraction", np.mean(clip_fractions) if clip_fractions else np.nan)
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained_var)
        if isinstance(self.action_space, spaces.Box):
            self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if clip_range is not None:
            self.logger.record("train/clip_range", clip_range)
        if clip_range_vf is not None:
            self.logger.record("train/clip_range_vf", clip_range_vf)
        self._log_primitives(self.rollout_buffer)
        self._update_balance_usage(self.rollout_buffer)
        self._update_temperature(self.rollout_buffer)

    def _clip_with_selection(self, selection_grads: list[th.Tensor | None]) -> None:
        """
        ``selection_grad_ratio`` c: the selection's terms' gradient (``selection_grads``, one per parameter) scaled to
        at most c times the norm of SB3's terms' (in ``.grad`` after ``backward``), added to it, then SB3's clip of
        the sum (docs/DESIGN.md §1).
        """
        ratio = self.selection_grad_ratio
        assert ratio is not None
        params = list(self.policy.parameters())
        sb3_grads = [param.grad for param in params if param.grad is not None]
        grads = [grad for grad in selection_grads if grad is not None]
        if grads:
            sb3_norm = _total_norm(sb3_grads) if sb3_grads else th.zeros(())
            scale = th.clamp(ratio * sb3_norm / (_total_norm(grads) + 1e-6), max=1.0)
            for param, grad in zip(params, selection_grads):
                if grad is not None:
                    param.grad = grad * scale if param.grad is None else param.grad + grad * scale
        self._clip_grad_norm()

    def _update_temperature(self, rollout_buffer: PrimitivesRolloutBuffer | PrimitivesDictRolloutBuffer) -> None:
        """``temperature="auto"``: tau for the next rollout, from this rollout's ``L_k`` (docs/DESIGN.md §1)."""
        ensemble = self.policy.ensemble
        if not ensemble.auto_temperature:
            return
        k = self.policy.n_primitives
        if self.policy.gating == "information":
            logits = th.as_tensor(rollout_buffer.info_costs.reshape(-1, k))
        else:  # the learned gate's logits at tau = 1 (up to a constant per state)
            log_alpha = th.as_tensor(rollout_buffer.alphas.reshape(-1, k)).clamp_min(1e-12).log()
            logits = log_alpha * ensemble.log_temperature.exp()
        fraction = self.policy.target_alpha_entropy
        warmup = getattr(self.policy, "target_alpha_entropy_warmup", 0.0)
        done = 1.0 - self._current_progress_remaining
        if warmup > 0 and done < warmup:  # from uniform (1) down to the target
            fraction = 1.0 - (1.0 - fraction) * done / warmup
        tau = selection_temperature(logits, fraction * math.log(k))
        ensemble.log_temperature.fill_(math.log(tau))
        self.logger.record("train/temperature", tau)
