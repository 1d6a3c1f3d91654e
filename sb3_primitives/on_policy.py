"""What PrimitivesPPO and PrimitivesA2C share: rollouts with the per-primitive fields and the competitive update.

``collect_rollouts`` and ``train`` reproduce stable-baselines3 2.9.2's ``OnPolicyAlgorithm.collect_rollouts`` and
``PPO.train`` in their line order (SB3 has no hook for either); the lines that differ are marked ``# primitives:``.
The two algorithms differ only in ``_policy_loss`` (the surrogate) and in how many epochs / minibatches they run.
"""

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictRolloutBuffer, RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import explained_variance, obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv
from torch.nn import functional as F

from sb3_primitives.buffers import PrimitivesDictRolloutBuffer, PrimitivesRolloutBuffer, PrimitivesRolloutBufferSamples
from sb3_primitives.losses import (
    REWARD_SHARE_BASELINES,
    information_terms,
    isolated_log_prob,
    normalize_advantages,
    reward_share_loss,
)
from sb3_primitives.policies import InfoBottleneckEnsemblePolicy


def _check_coef(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


class PrimitivesOnPolicyMixin:
    """
    The competitive information-bottleneck update (DESIGN.md §2), mixed into SB3's PPO / A2C.

    :param beta_ind: Weight of the individual information cost ``sum_k L_k`` (paper eq. 5)
    :param beta_reg: Weight of ``L_reg = sum_k alpha_k L_k`` (paper §3.3)
    :param reward_split: Each primitive learns from the advantage of its reward share ``r_k = alpha_k r`` through
        its own parameters only (the competitive update). If False, every primitive uses the total advantage
        (the ordinary joint gradient)
    :param reward_share_coef: Weight of the reward-share term ``-sum_t sum_k r_t alpha_k(s_t)`` (information gating
        only): the direct gradient of ``r_k = alpha_k r``
    :param reward_share_baseline: ``"mean"`` (subtract the batch's mean reward in that term) or ``"none"``
    """

    policy: InfoBottleneckEnsemblePolicy
    rollout_buffer: PrimitivesRolloutBuffer
    _n_train_epochs: int
    _train_batch_size: int | None
    target_kl: float | None

    def _init_primitives(
        self, beta_ind: float, beta_reg: float, reward_split: bool, reward_share_coef: float, reward_share_baseline: str
    ) -> None:
        self.beta_ind = _check_coef("beta_ind", beta_ind)
        self.beta_reg = _check_coef("beta_reg", beta_reg)
        self.reward_share_coef = _check_coef("reward_share_coef", reward_share_coef)
        if not isinstance(reward_split, (bool, np.bool_)):
            raise TypeError(f"reward_split must be a bool, got {reward_split!r}")
        self.reward_split = bool(reward_split)
        if reward_share_baseline not in REWARD_SHARE_BASELINES:
            raise ValueError(f"reward_share_baseline must be one of {REWARD_SHARE_BASELINES}, got {reward_share_baseline!r}")
        self.reward_share_baseline = reward_share_baseline

    def _setup_model(self) -> None:
        super()._setup_model()  # type: ignore[misc]
        if not isinstance(self.policy, InfoBottleneckEnsemblePolicy):
            raise TypeError(
                f"{type(self).__name__} needs an InfoBottleneckEnsemblePolicy (or 'MlpPolicy' / 'CnnPolicy' / "
                f"'MultiInputPolicy'), got {type(self.policy).__name__}; train flat policies with stable_baselines3"
            )
        self.policy._stock_warning_issued = True  # this algorithm never calls the stock entry points
        # primitives: replace SB3's buffer by one with the per-primitive fields (K is known once the policy exists).
        buffer_class = self.rollout_buffer_class  # type: ignore[has-type]
        if buffer_class in (None, RolloutBuffer, DictRolloutBuffer):
            is_dict = isinstance(self.observation_space, spaces.Dict)  # type: ignore[attr-defined]
            buffer_class = PrimitivesDictRolloutBuffer if is_dict else PrimitivesRolloutBuffer
        elif not issubclass(buffer_class, (PrimitivesRolloutBuffer, PrimitivesDictRolloutBuffer)):
            raise TypeError(
                "rollout_buffer_class must subclass PrimitivesRolloutBuffer or PrimitivesDictRolloutBuffer, "
                f"got {buffer_class.__name__}"
            )
        self.rollout_buffer_class = buffer_class
        self.rollout_buffer = buffer_class(
            self.n_steps,  # type: ignore[attr-defined]
            self.observation_space,  # type: ignore[attr-defined]
            self.action_space,  # type: ignore[attr-defined]
            device=self.device,  # type: ignore[attr-defined]
            gamma=self.gamma,  # type: ignore[attr-defined]
            gae_lambda=self.gae_lambda,  # type: ignore[attr-defined]
            n_envs=self.n_envs,  # type: ignore[attr-defined]
            n_primitives=self.policy.n_primitives,
            latent_dim=self.policy.latent_dim,
            **self.rollout_buffer_kwargs,  # type: ignore[attr-defined]
        )

    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: RolloutBuffer,
        n_rollout_steps: int,
    ) -> bool:
        """
        SB3 2.9.2's ``collect_rollouts``, storing the encoder noise, alpha, the acting primitive, ``V_k`` and the split
        rewards ``r_k = alpha_k r``; each primitive bootstraps its own share at a timeout.
        """
        assert isinstance(rollout_buffer, (PrimitivesRolloutBuffer, PrimitivesDictRolloutBuffer))
        assert self._last_obs is not None, "No previous observation was provided"  # type: ignore[has-type]
        # Switch to eval mode (this affects batch norm / dropout)
        self.policy.set_training_mode(False)

        n_steps = 0
        rollout_buffer.reset()

        callback.on_rollout_start()

        while n_steps < n_rollout_steps:
            with th.no_grad():
                # Convert to pytorch tensor or to TensorDict
                obs_tensor = obs_as_tensor(self._last_obs, self.device)  # type: ignore[has-type, attr-defined]
                actions, values, log_probs, extras = self.policy.rollout_step(obs_tensor)  # primitives: + extras
            actions = actions.cpu().numpy()

            # Rescale and perform action
            clipped_actions = actions

            if isinstance(self.action_space, spaces.Box):  # type: ignore[attr-defined]
                # Clip the actions to avoid out of bound error as we are sampling from an unbounded Gaussian
                clipped_actions = np.clip(actions, self.action_space.low, self.action_space.high)  # type: ignore[attr-defined]

            new_obs, rewards, dones, infos = env.step(clipped_actions)

            self.num_timesteps += env.num_envs

            # Give access to local variables
            callback.update_locals(locals())
            if not callback.on_step():
                return False

            self._update_info_buffer(infos, dones)  # type: ignore[attr-defined]
            n_steps += 1

            if isinstance(self.action_space, spaces.Discrete):  # type: ignore[attr-defined]
                # Reshape in case of discrete action
                actions = actions.reshape(-1, 1)

            # primitives: split the reward, r_k = alpha_k r (paper §3.2)
            env_rewards = np.asarray(rewards, dtype=np.float32).copy()
            rewards_k = extras.alpha.cpu().numpy() * env_rewards[:, None]
            # Handle timeout by bootstrapping with value function (see SB3 GitHub issue #633):
            # primitives: each primitive bootstraps its own share with gamma V_k(s_T)
            for idx, done in enumerate(dones):
                if (
                    done
                    and infos[idx].get("terminal_observation") is not None
                    and infos[idx].get("TimeLimit.truncated", False)
                ):
                    terminal_obs = self.policy.obs_to_tensor(infos[idx]["terminal_observation"])[0]
                    with th.no_grad():
                        terminal_values = self.policy.predict_primitive_values(terminal_obs)[0].cpu().numpy()
                    rewards_k[idx] += self.gamma * terminal_values  # type: ignore[attr-defined]
                    rewards[idx] += self.gamma * terminal_values.sum()  # type: ignore[attr-defined]

            rollout_buffer.add_primitive_fields(
                extras.noise, extras.alpha, extras.chosen, extras.values, rewards_k, env_rewards, extras.info_costs
            )
            rollout_buffer.add(
                self._last_obs,  # type: ignore[has-type, arg-type]
                actions,
                rewards,
                self._last_episode_starts,  # type: ignore[has-type, arg-type]
                values,
                log_probs,
            )
            self._last_obs = new_obs  # type: ignore[assignment]
            self._last_episode_starts = dones

        with th.no_grad():
            # Compute value for the last timestep
            values = self.policy.predict_primitive_values(obs_as_tensor(new_obs, self.device))  # type: ignore[arg-type, attr-defined]

        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)

        callback.update_locals(locals())

        callback.on_rollout_end()

        return True

    # --- the update ------------------------------------------------------------------------------------------------
    def _policy_loss(
        self, log_prob_k: th.Tensor, old_log_prob: th.Tensor, advantages_k: th.Tensor, clip_range: float | None
    ) -> tuple[th.Tensor, th.Tensor | None]:
        """The surrogate: what PPO and A2C do differently. :return: the loss and the ratio (PPO) or None."""
        raise NotImplementedError

    def _clip_ranges(self) -> tuple[float | None, float | None]:
        """:return: the current clip range and value clip range (None for A2C)."""
        return None, None

    def _log_primitives(self, rollout_buffer: PrimitivesRolloutBuffer) -> None:
        """Per-primitive usage (share of steps acted), mean alpha, mean L_k and H(alpha) of the last rollout."""
        k = self.policy.n_primitives
        alphas = rollout_buffer.alphas.reshape(-1, k)
        usage = np.bincount(rollout_buffer.chosen.reshape(-1), minlength=k) / alphas.shape[0]
        mean_alpha, mean_cost = alphas.mean(0), rollout_buffer.info_costs.reshape(-1, k).mean(0)
        alpha_entropy = -(alphas * np.log(np.clip(alphas, 1e-12, None))).sum(-1).mean()
        for i in range(k):  # logging only
            self.logger.record(f"primitives/usage_{i}", float(usage[i]))  # type: ignore[attr-defined]
            self.logger.record(f"primitives/alpha_{i}", float(mean_alpha[i]))  # type: ignore[attr-defined]
            self.logger.record(f"primitives/info_cost_{i}", float(mean_cost[i]))  # type: ignore[attr-defined]
        self.logger.record("primitives/alpha_entropy", float(alpha_entropy))  # type: ignore[attr-defined]

    def primitive_losses(
        self, rollout_data: PrimitivesRolloutBufferSamples, clip_range: float | None, clip_range_vf: float | None
    ) -> dict[str, th.Tensor]:
        """
        Every loss term of one minibatch (DESIGN.md §2): stored noise, the isolated competitive surrogate, the K value
        heads, the entropy, the information terms and the reward-share term.

        :return: the terms, and ``loss`` (their weighted sum), ``log_prob`` and ``ratio`` for PPO's statistics
        """
        actions = rollout_data.actions
        if isinstance(self.action_space, spaces.Discrete):  # type: ignore[attr-defined]
            # Convert discrete action from float to long
            actions = rollout_data.actions.long().flatten()

        outputs, distribution, log_pi = self.policy.evaluate_primitives(
            rollout_data.observations, actions, rollout_data.noise, rollout_data.chosen
        )
        values_k = outputs.values
        assert values_k is not None
        # Normalize advantage: one shared scale (DESIGN.md §2)
        advantages_k = rollout_data.advantages_k
        if self.normalize_advantage and len(advantages_k) > 1:  # type: ignore[attr-defined]
            advantages_k = normalize_advantages(advantages_k)

        log_prob = distribution.combine_log_prob(outputs.log_alpha, log_pi, rollout_data.chosen)
        if self.reward_split:
            log_prob_k = isolated_log_prob(distribution, outputs.gate_logits, log_pi, rollout_data.chosen, self.policy.gating)
        else:
            log_prob_k, advantages_k = log_prob.unsqueeze(-1), advantages_k.sum(-1, keepdim=True)
        policy_loss, ratio = self._policy_loss(log_prob_k, rollout_data.old_log_prob, advantages_k, clip_range)

        if clip_range_vf is None:
            # No clipping
            values_pred = values_k
        else:
            # Clip the difference between old and new value, per head
            values_pred = rollout_data.old_values_k + th.clamp(
                values_k - rollout_data.old_values_k, -clip_range_vf, clip_range_vf
            )
        # Value loss using the TD(gae_lambda) target of each primitive's share, summed over the K heads
        value_loss = F.mse_loss(rollout_data.returns_k, values_pred, reduction="none").sum(-1).mean()

        entropy = distribution.entropy()
        entropy_loss = -th.mean(entropy)

        alpha = outputs.log_alpha.exp()
        info_ind, info_reg = information_terms(outputs.info_costs, alpha)
        if self.policy.gating == "information" and self.reward_share_coef > 0:
            share_loss = reward_share_loss(outputs.gate_logits, rollout_data.env_rewards, self.reward_share_baseline)
        else:
            share_loss = th.zeros((), device=values_k.device)

        loss = (
            policy_loss
            + self.ent_coef * entropy_loss  # type: ignore[attr-defined]
            + self.vf_coef * value_loss  # type: ignore[attr-defined]
            + self.beta_ind * info_ind
            + self.beta_reg * info_reg
            + self.reward_share_coef * share_loss
        )
        return dict(
            loss=loss,
            policy_loss=policy_loss,
            value_loss=value_loss,
            entropy_loss=entropy_loss,
            info_ind=info_ind,
            l_reg=info_reg,
            reward_share_loss=share_loss,
            log_prob=log_prob,
            ratio=ratio if ratio is not None else th.ones_like(log_prob),
        )

    def train(self) -> None:
        """
        Update the primitives from the rollout buffer (SB3 2.9.2's ``PPO.train`` line order; A2C runs it with one
        epoch over one full batch and no clipping).
        """
        # Switch to train mode (this affects batch norm / dropout)
        self.policy.set_training_mode(True)
        # Update optimizer learning rate
        self._update_learning_rate(self.policy.optimizer)  # type: ignore[attr-defined]
        # Compute current clip range (PPO only)
        clip_range, clip_range_vf = self._clip_ranges()

        terms: dict[str, list[float]] = {}
        clip_fractions = []
        approx_kl_divs: list[float] = []

        continue_training = True
        # train for n_epochs epochs
        for epoch in range(self._n_train_epochs):
            approx_kl_divs = []
            # Do a complete pass on the rollout buffer
            for rollout_data in self.rollout_buffer.get(self._train_batch_size):
                losses = self.primitive_losses(rollout_data, clip_range, clip_range_vf)  # type: ignore[arg-type]
                loss = losses["loss"]

                # Logging
                for name in ("policy_loss", "value_loss", "entropy_loss", "info_ind", "l_reg", "reward_share_loss"):
                    terms.setdefault(name, []).append(losses[name].item())
                if clip_range is not None:
                    clip_fractions.append(th.mean((th.abs(losses["ratio"] - 1) > clip_range).float()).item())

                # Calculate approximate form of reverse KL Divergence for early stopping (SB3 issue #417)
                with th.no_grad():
                    log_ratio = losses["log_prob"] - rollout_data.old_log_prob
                    approx_kl_div = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
                    approx_kl_divs.append(float(approx_kl_div))

                if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                    continue_training = False
                    if self.verbose >= 1:  # type: ignore[attr-defined]
                        print(f"Early stopping at step {epoch} due to reaching max kl: {approx_kl_div:.2f}")
                    break

                # Optimization step
                self.policy.optimizer.zero_grad()
                loss.backward()
                # Clip grad norm
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)  # type: ignore[attr-defined]
                self.policy.optimizer.step()

            self._n_updates += 1  # type: ignore[attr-defined]
            if not continue_training:
                break

        explained_var = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())

        # Logs
        self.logger.record("train/entropy_loss", np.mean(terms.get("entropy_loss", [np.nan])))  # type: ignore[attr-defined]
        self.logger.record("train/policy_gradient_loss", np.mean(terms.get("policy_loss", [np.nan])))  # type: ignore[attr-defined]
        self.logger.record("train/value_loss", np.mean(terms.get("value_loss", [np.nan])))  # type: ignore[attr-defined]
        self.logger.record("train/info_ind_loss", np.mean(terms.get("info_ind", [np.nan])))  # type: ignore[attr-defined]
        self.logger.record("train/l_reg", np.mean(terms.get("l_reg", [np.nan])))  # type: ignore[attr-defined]
        self.logger.record("train/reward_share_loss", np.mean(terms.get("reward_share_loss", [np.nan])))  # type: ignore[attr-defined]
        self.logger.record("train/approx_kl", np.mean(approx_kl_divs) if approx_kl_divs else np.nan)  # type: ignore[attr-defined]
        if clip_range is not None:
            self.logger.record("train/clip_fraction", np.mean(clip_fractions) if clip_fractions else np.nan)  # type: ignore[attr-defined]
        self.logger.record("train/loss", loss.item())  # type: ignore[attr-defined]
        self.logger.record("train/explained_variance", explained_var)  # type: ignore[attr-defined]
        if hasattr(self.policy, "log_std"):
            self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())  # type: ignore[attr-defined]

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")  # type: ignore[attr-defined]
        if clip_range is not None:
            self.logger.record("train/clip_range", clip_range)  # type: ignore[attr-defined]
        if clip_range_vf is not None:
            self.logger.record("train/clip_range_vf", clip_range_vf)  # type: ignore[attr-defined]
        self._log_primitives(self.rollout_buffer)
