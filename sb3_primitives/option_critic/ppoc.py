"""Option-Critic trained with PPO (PPOC: Klissarov, Bacon, Harb & Precup 2017, "Learnings Options End-to-End for
Continuous Action Tasks"), as an SB3 on-policy algorithm.

The architecture is Bacon, Harb & Precup 2017 ("The Option-Critic Architecture"); see
:mod:`sb3_primitives.option_critic.policies`. One update (per rollout, ``n_epochs`` passes over minibatches):

- **Intra-option policies**: PPO's clipped surrogate on ``log pi_{o_t}(a_t | s_t)`` with the GAE(lambda) advantage
  whose baseline is ``Q_Omega(s_t, o_t)`` (intra-option policy gradient, Bacon et al. sec. 3, eq. 4). The bootstrap
  value of step ``t`` is chosen by ``option_value``:

  * ``"sampled"``: ``Q_Omega(s_{t+1}, o_{t+1})`` of the option actually used next (minus the deliberation cost where
    it was drawn by a termination): an unbiased sample of ``U(s_{t+1}, o_t)``, as in the PPOC code,
  * ``"expected"``: ``U(s_{t+1}, o_t) = (1 - beta) Q_Omega(s_{t+1}, o_t) + beta (V_Omega(s_{t+1}) - c)`` with
    ``beta = beta_{o_t}(s_{t+1})`` (Bacon et al. eq. 2), lower variance.

  The last step of a rollout and timeouts always bootstrap with ``U`` (SB3's timeout handling, GitHub issue #633).
- **Option values**: ``Q_Omega(s_t, o_t)`` regressed on the lambda-returns (``vf_coef``; SB3's ``values`` field).
- **Terminations**: the termination gradient (Bacon et al. theorem 2) as the loss
  ``mean_t beta_{o_{t-1}}(s_t) * (Q_Omega(s_t, o_{t-1}) - V_Omega(s_t) + xi + c)`` over the steps that continue an
  option (not episode starts), with the advantage from the rollout's critic (no gradient through it). ``xi`` is the
  termination regularizer ``termination_reg`` (Bacon et al. sec. 4: it favours longer options) and ``c`` the
  deliberation cost ``deliberation_cost`` (Harb et al. 2018, "When Waiting is Not an Option"), which also enters the
  critic's targets: a switch by termination costs ``c`` in the value ``U`` the previous step bootstraps from.
- **Policy over options** (``option_policy="softmax"`` in the policy): PPO's clipped surrogate on
  ``log pi_Omega(o_t | s_t)`` over the steps where an option was drawn, with the advantage chosen by
  ``option_advantage``: ``"critic"``: ``Q_Omega(s_t, o_t) - V_Omega(s_t)`` (PPOC), or ``"return"``: the lambda-return
  of ``(s_t, o_t)`` minus ``V_Omega(s_t)``. Normalised over the drawn steps of the minibatch when
  ``normalize_advantage``. ``"epsilon_greedy"`` has nothing to train here (it reads ``Q_Omega``).
- **Entropy**: ``ent_coef`` times the intra-option policy's entropy plus, for the softmax, that of ``pi_Omega``.

``rollout_buffer.chosen`` holds the acting option of every step; :func:`option_usage_statistics` summarises it and is
logged as ``options/*`` at every update.
"""

from __future__ import annotations

from functools import partial
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import FloatSchedule, explained_variance, obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv
from torch.nn import functional as F

from sb3_primitives.common.checks import (
    OptionError,
    check_bool,
    check_choice,
    check_finite_losses,
    check_float,
    check_int,
    check_optional,
)
from sb3_primitives.common.files import atomic_save
from sb3_primitives.common.losses import ppo_surrogate
from sb3_primitives.common.on_policy_algorithm import HookedOnPolicyAlgorithm, RolloutStep
from sb3_primitives.option_critic.buffers import (
    OPTION_ADVANTAGES,
    OptionDictRolloutBuffer,
    OptionRolloutBuffer,
    option_usage_statistics,
)
from sb3_primitives.option_critic.policies import (
    OptionCriticCnnPolicy,
    OptionCriticMultiInputPolicy,
    OptionCriticPolicy,
    check_action_space,
)

SelfOptionCriticPPO = TypeVar("SelfOptionCriticPPO", bound="OptionCriticPPO")
OPTION_VALUES = ("sampled", "expected")


def _check_schedule(name: str, value: Any, minimum: float, min_inclusive: bool) -> float | Schedule:
    if callable(value):
        return value
    return check_float(name, value, minimum=minimum, min_inclusive=min_inclusive)


def _masked_normalize(values: th.Tensor, mask: th.Tensor) -> th.Tensor:
    n = mask.sum()
    if n < 2:
        return values
    mean = (values * mask).sum() / n
    std = (((values - mean) ** 2 * mask).sum() / (n - 1)).sqrt()
    return (values - mean) / (std + 1e-8)


class OptionCriticPPO(HookedOnPolicyAlgorithm):
    """
    Option-Critic with PPO updates (PPOC; module docstring for the losses and the choices).

    The number of options, the policy over options (``"softmax"`` or ``"epsilon_greedy"``) and its epsilon are policy
    arguments: ``policy_kwargs=dict(n_options=4, option_policy="softmax", option_epsilon=0.05)``.

    :param policy: The policy (``"MlpPolicy"``, ``"CnnPolicy"``, ``"MultiInputPolicy"`` or an ``OptionCriticPolicy``)
    :param env: The environment (``Discrete`` or ``Box`` actions)
    :param learning_rate: Learning rate (or schedule of the remaining progress)
    :param n_steps: Steps per env per rollout
    :param batch_size: Minibatch size
    :param n_epochs: Passes over the rollout per update
    :param gamma: Discount factor
    :param gae_lambda: GAE lambda
    :param clip_range: PPO clip range (or schedule), for the intra-option policies and the policy over options
    :param normalize_advantage: Whether to normalise the advantages per minibatch
    :param ent_coef: Entropy coefficient (intra-option policies and the softmax policy over options)
    :param vf_coef: Coefficient of the option-value loss
    :param max_grad_norm: Gradient clipping norm
    :param termination_reg: ``xi``, added to the option advantage in the termination loss (> 0 favours longer options;
        Bacon et al. use 0.01)
    :param deliberation_cost: ``c >= 0``, the cost of switching by termination (Harb et al. 2018): added to the
        termination advantage and subtracted from the critic's bootstrap value at a switch
    :param termination_coef: Weight of the termination loss
    :param option_value: Bootstrap of the intra-option advantages: ``"sampled"`` (``Q_Omega`` of the next option) or
        ``"expected"`` (``U(s', o)``)
    :param option_advantage: Advantage of the policy over options: ``"critic"`` (``Q_Omega - V_Omega``) or ``"return"``
        (lambda-return minus ``V_Omega``)
    :param target_kl: Early stopping of an update at this approximate KL of the intra-option policies (None: off)
    :param stats_window_size: Episodes averaged in the rollout logs
    :param tensorboard_log: Tensorboard folder (None: off)
    :param policy_kwargs: Policy arguments (``n_options``, ``option_policy``, ``option_epsilon``, ``net_arch``, ...)
    :param verbose: Verbosity
    :param seed: Random seed
    :param device: Torch device
    :param _init_setup_model: Whether to build the networks now
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": OptionCriticPolicy,
        "CnnPolicy": OptionCriticCnnPolicy,
        "MultiInputPolicy": OptionCriticMultiInputPolicy,
    }
    policy: OptionCriticPolicy  # type: ignore[assignment]
    rollout_buffer: OptionRolloutBuffer | OptionDictRolloutBuffer

    def __init__(
        self,
        policy: str | type[OptionCriticPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        n_steps: int = 2048,
        batch_size: int = 64,
        n_epochs: int = 10,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        clip_range: float | Schedule = 0.2,
        normalize_advantage: bool = True,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        termination_reg: float = 0.01,
        deliberation_cost: float = 0.0,
        termination_coef: float = 1.0,
        option_value: str = "sampled",
        option_advantage: str = "critic",
        target_kl: float | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ):
        learning_rate = _check_schedule("learning_rate", learning_rate, 0.0, True)
        n_steps = check_int("n_steps", n_steps, minimum=1)
        self.normalize_advantage = check_bool("normalize_advantage", normalize_advantage)
        self.batch_size = check_int("batch_size", batch_size, minimum=2 if self.normalize_advantage else 1)
        self.n_epochs = check_int("n_epochs", n_epochs, minimum=1)
        self.clip_range = _check_schedule("clip_range", clip_range, 0.0, False)
        self.termination_reg = check_float("termination_reg", termination_reg)
        self.deliberation_cost = check_float("deliberation_cost", deliberation_cost, minimum=0.0)
        self.termination_coef = check_float("termination_coef", termination_coef, minimum=0.0)
        self.option_value = check_choice("option_value", option_value, OPTION_VALUES)
        self.option_advantage = check_choice("option_advantage", option_advantage, OPTION_ADVANTAGES)
        self.target_kl = check_optional(check_float, "target_kl", target_kl, minimum=0.0, min_inclusive=False)
        if policy_kwargs is not None and not isinstance(policy_kwargs, dict):
            raise OptionError(f"policy_kwargs must be a dict or None, got {policy_kwargs!r}")
        super().__init__(
            policy,  # type: ignore[arg-type]
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            gamma=check_float("gamma", gamma, minimum=0.0, maximum=1.0),
            gae_lambda=check_float("gae_lambda", gae_lambda, minimum=0.0, maximum=1.0),
            ent_coef=check_float("ent_coef", ent_coef, minimum=0.0),
            vf_coef=check_float("vf_coef", vf_coef, minimum=0.0),
            max_grad_norm=check_float("max_grad_norm", max_grad_norm, minimum=0.0, min_inclusive=False),
            use_sde=False,
            sde_sample_freq=-1,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            device=device,
            seed=seed,
            _init_setup_model=False,
        )
        # (SB3's supported_action_spaces check is a bare assert; no action space yet when load builds without an env)
        action_space = getattr(self, "action_space", None)
        if action_space is not None:
            check_action_space(action_space)
        if self.env is not None and self.normalize_advantage and self.env.num_envs * self.n_steps < 2:
            raise OptionError(
                f"n_steps * n_envs must be > 1 with normalize_advantage, got {self.n_steps} * {self.env.num_envs}"
            )
        if _init_setup_model:
            self._setup_model()

    #: SB3's ``save``, atomic (a temporary file in the same folder, then ``os.replace``: never half a model.zip)
    save = atomic_save(OnPolicyAlgorithm.save)

    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        self.policy = self.policy_class(  # type: ignore[assignment]
            self.observation_space, self.action_space, self.lr_schedule, **self.policy_kwargs
        )
        if not isinstance(self.policy, OptionCriticPolicy):
            raise OptionError(
                f"policy must be an OptionCriticPolicy (or one of {sorted(self.policy_aliases)}), got {self.policy_class}"
            )
        self.policy = self.policy.to(self.device)
        buffer_class = OptionDictRolloutBuffer if isinstance(self.observation_space, spaces.Dict) else OptionRolloutBuffer
        self.rollout_buffer = buffer_class(
            self.n_steps,
            self.observation_space,
            self.action_space,
            device=self.device,
            gamma=self.gamma,
            gae_lambda=self.gae_lambda,
            n_envs=self.n_envs,
            n_options=self.policy.n_options,
            option_advantage=self.option_advantage,
        )
        self._last_options = np.zeros(self.n_envs, dtype=np.int64)
        self.clip_range = FloatSchedule(self.clip_range)

    @property
    def n_options(self) -> int:
        """Number of options K."""
        return self.policy.n_options

    def _continuation_values(self, obs: Any, options: th.Tensor) -> th.Tensor:
        return self.policy.continuation_values(obs, options, self.deliberation_cost)

    # --- the rollout's hooks (HookedOnPolicyAlgorithm.collect_rollouts): act with the option state ------------------
    _who = "OptionCriticPPO"

    def _start_rollout(self, env: VecEnv, rollout_buffer: RolloutBuffer) -> None:
        assert isinstance(rollout_buffer, OptionRolloutBuffer | OptionDictRolloutBuffer)

    def _rollout_step(self, obs_tensor: Any, carry: Any) -> RolloutStep:
        """Terminate, re-draw, act; the extras are the step, the previous options and the episode starts."""
        previous = th.as_tensor(self._last_options, device=self.device)
        starts = th.as_tensor(self._last_episode_starts, device=self.device).bool()
        step = self.policy.act(obs_tensor, previous, starts)
        return RolloutStep(step.actions, step.q_chosen, step.log_prob, extras=(step, previous, starts))

    def _terminal_values(self, terminal_obs: Any, idx: int, step: RolloutStep) -> th.Tensor:
        # Timeouts bootstrap with U(s_T, o_t) (SB3 GitHub issue #633)
        return self._continuation_values(terminal_obs, step.extras[0].options[idx : idx + 1])[0]

    def _bootstrap_timeout(self, rewards: np.ndarray, idx: int, terminal_values: Any, step_rewards: Any) -> None:
        rewards[idx] += self.gamma * terminal_values.item()

    def _add_step(  # type: ignore[override]
        self,
        rollout_buffer: OptionRolloutBuffer | OptionDictRolloutBuffer,
        actions: np.ndarray,
        rewards: np.ndarray,
        rollout_step: RolloutStep,
        step_rewards: Any,
    ) -> None:
        """The option fields (:mod:`~sb3_primitives.option_critic.buffers`), then SB3's."""
        step, previous, starts = rollout_step.extras
        c = self.deliberation_cost
        if self.option_value == "sampled":
            previous_next = step.q_chosen - c * step.terminated.float()
        else:
            previous_next = (1 - step.beta_previous) * step.q_previous + step.beta_previous * (step.state_value - c)
        rollout_buffer.add_option_fields(
            chosen=step.options,
            previous_options=th.where(starts, th.full_like(step.options, -1), previous.long()),
            terminated=step.terminated,
            redrawn=step.redrawn,
            option_log_probs=step.option_log_prob,
            state_values=step.state_value,
            termination_advantages=step.q_previous - step.state_value + self.termination_reg + c,
            previous_next_values=previous_next,
        )
        super()._add_step(rollout_buffer, actions, rewards, rollout_step, step_rewards)
        self._last_options = step.options.cpu().numpy()

    def _last_values(self, new_obs: Any, dones: np.ndarray, carry: Any) -> th.Tensor:
        return self._continuation_values(
            obs_as_tensor(new_obs, self.device),
            th.as_tensor(self._last_options, device=self.device),
        )

    def train(self) -> None:
        """Update the networks on the rollout (the losses of the module docstring); PPO.train's structure (SB3 2.9.2)."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        for key, value in option_usage_statistics(self.rollout_buffer).items():
            self.logger.record(f"options/{key}", value)
        softmax = self.policy.option_policy == "softmax"

        entropy_losses, pg_losses, value_losses, clip_fractions = [], [], [], []
        option_losses, option_clip_fractions, termination_losses, betas = [], [], [], []

        def minibatch_loss(rollout_data: Any) -> tuple[th.Tensor, th.Tensor]:
            actions = rollout_data.actions
            if isinstance(self.action_space, spaces.Discrete):
                actions = rollout_data.actions.long().flatten()

            log_prob, entropy, q_chosen, beta_previous, option_log_prob, option_entropy = self.policy.evaluate(
                rollout_data.observations, actions, rollout_data.chosen, rollout_data.previous_options
            )
            advantages = rollout_data.advantages
            if self.normalize_advantage and len(advantages) > 1:
                advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)

            # intra-option policies: the ratio is exactly 1 at the first minibatch of an update
            policy_loss, ratio = ppo_surrogate(
                log_prob.unsqueeze(-1), rollout_data.old_log_prob, advantages.unsqueeze(-1), clip_range
            )
            pg_losses.append(policy_loss.item())
            clip_fractions.append(th.mean((th.abs(ratio - 1) > clip_range).float()).item())

            # policy over options, on the steps that drew an option
            entropy_loss = -th.mean(entropy)
            drawn = rollout_data.redrawn
            if softmax:
                n_drawn = drawn.sum().clamp(min=1.0)
                option_adv = rollout_data.option_advantages
                if self.normalize_advantage:
                    option_adv = _masked_normalize(option_adv, drawn)
                option_loss, option_ratio = ppo_surrogate(
                    option_log_prob.unsqueeze(-1),
                    rollout_data.old_option_log_prob,
                    option_adv.unsqueeze(-1),
                    clip_range,
                    weights=drawn,
                    total=n_drawn,
                )
                option_losses.append(option_loss.item())
                option_clip_fractions.append(
                    ((th.abs(option_ratio[:, 0] - 1) > clip_range).float() * drawn).sum().item() / n_drawn.item()
                )
                entropy_loss = entropy_loss - th.mean(option_entropy)
            else:
                option_loss = th.zeros((), device=self.device)

            # terminations, on the steps that continue an option
            continuing = (rollout_data.previous_options >= 0).float()
            termination_loss = (
                beta_previous * rollout_data.termination_advantages * continuing
            ).sum() / continuing.sum().clamp(min=1.0)
            termination_losses.append(termination_loss.item())
            betas.append(((beta_previous * continuing).sum() / continuing.sum().clamp(min=1.0)).item())

            value_loss = F.mse_loss(rollout_data.returns, q_chosen)
            value_losses.append(value_loss.item())
            entropy_losses.append(entropy_loss.item())

            loss = (
                policy_loss
                + option_loss
                + self.termination_coef * termination_loss
                + self.ent_coef * entropy_loss
                + self.vf_coef * value_loss
            )
            if not th.isfinite(loss):
                terms = dict(policy_loss=pg_losses[-1], option_loss=option_loss.item(), loss=loss.item())
                terms.update(termination_loss=termination_losses[-1], entropy_loss=entropy_losses[-1])
                terms.update(value_loss=value_losses[-1])
                check_finite_losses(terms, "OptionCriticPPO")
            return loss, log_prob

        # HookedOnPolicyAlgorithm._train_epochs: SB3's epoch loop
        kl_divs, loss = self._train_epochs(
            self.n_epochs,
            partial(self.rollout_buffer.get, self.batch_size),
            minibatch_loss,
            self.policy.optimizer,
            self._clip_grad_norm,
        )
        approx_kl_divs = kl_divs[-1]

        explained_var = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())

        self.logger.record("train/entropy_loss", np.mean(entropy_losses))
        self.logger.record("train/policy_gradient_loss", np.mean(pg_losses))
        self.logger.record("train/value_loss", np.mean(value_losses))
        self.logger.record("train/approx_kl", np.mean(approx_kl_divs))
        self.logger.record("train/clip_fraction", np.mean(clip_fractions))
        self.logger.record("train/termination_loss", np.mean(termination_losses))
        self.logger.record("train/termination_prob", np.mean(betas))
        if option_losses:
            self.logger.record("train/option_policy_loss", np.mean(option_losses))
            self.logger.record("train/option_clip_fraction", np.mean(option_clip_fractions))
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained_var)
        if hasattr(self.policy, "log_std"):
            self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)

    def learn(
        self: SelfOptionCriticPPO,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "OptionCriticPPO",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfOptionCriticPPO:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_last_options"]
