"""The package's one rollout loop and one PPO epoch loop: SB3's ``OnPolicyAlgorithm`` with hooks.

:meth:`HookedOnPolicyAlgorithm.collect_rollouts` reproduces stable-baselines3 2.9.2's
``OnPolicyAlgorithm.collect_rollouts`` and ``HookedOnPolicyAlgorithm._train_epochs`` the epoch loop of its
``PPO.train``, in their line order (SB3 has no hook in either); the lines that differ are marked ``# hook:``. Every
algorithm of the package runs them and overrides hooks instead of copying them: the primitives
(:class:`~sb3_primitives.common.on_policy.PrimitivesOnPolicyMixin`, whose A2C runs one epoch of one batch), their
recurrent variant (:mod:`sb3_primitives.recurrent.on_policy`), Option-Critic and MLSH (once per level).
"""

from collections.abc import Callable, Iterable
from contextlib import AbstractContextManager
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.utils import obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.common.checks import check_finite_actions, check_finite_parameters, check_finite_step
from sb3_primitives.common.vec_env import step_env

# The SB3 code reproduced in the package follows this version: collect_rollouts and PPO.train's epoch loop here,
# the rest of PPO.train (which A2C runs with one epoch) in common/on_policy.py, BasePolicy.predict in
# common/policies.py; tests/test_compat.py fails when the installed SB3's copies differ (hashes of inspect.getsource).
SB3_VERSION = "2.9.2"
SB3_SOURCE_HASHES = {
    "OnPolicyAlgorithm.collect_rollouts": "07f9eed35d9d7392",
    "PPO.train": "7c8d09940123242f",
    "A2C.train": "298ebd063ccbd989",
    "BasePolicy.predict": "47903eef7db6a63f",
}


class RolloutStep(NamedTuple):
    """What ``HookedOnPolicyAlgorithm._rollout_step`` returns for one step of every env."""

    actions: th.Tensor
    values: th.Tensor  # what the buffer stores as SB3's ``values``
    log_probs: th.Tensor
    extras: Any = None  # what the algorithm's other hooks need (per-primitive fields, the option state, ...)
    carry: Any = None  # what the next step starts from (recurrent states, the acting sub-policy, ...)


class HookedOnPolicyAlgorithm(OnPolicyAlgorithm):
    """
    SB3's ``OnPolicyAlgorithm`` with the package's one rollout loop: SB3 2.9.2's ``collect_rollouts`` in its line
    order, with hooks for what differs between the algorithms (the policy step, what a step stores, the timeout
    bootstrap, the buffer's ``add``, the last values) and the checks every algorithm gets: finite actions, finite
    observations and rewards (:mod:`~sb3_primitives.common.checks`), a dead env worker named
    (``common.vec_env.step_env``), non-finite parameters named when the policy cannot act.
    The defaults are SB3's lines (no ``use_sde``).
    """

    _who = "the policy"  # in the error messages

    def _rollout_no_grad(self) -> AbstractContextManager[Any]:
        """:return: the mode the rollout's forward passes run in (SB3: ``th.no_grad()``)."""
        return th.no_grad()

    def _start_rollout(self, env: VecEnv, rollout_buffer: RolloutBuffer) -> Any:
        """
        Called first (before SB3's first line): check the buffer, prepare the rollout.

        :return: the first step's ``carry`` (:class:`RolloutStep`)
        """
        return None

    def _rollout_step(self, obs_tensor: Any, carry: Any) -> RolloutStep:
        """The policy's step on the observations (under :meth:`_rollout_no_grad`), from the previous step's carry."""
        actions, values, log_probs = self.policy(obs_tensor)
        return RolloutStep(actions, values, log_probs)

    def _step_rewards(self, rewards: np.ndarray, step: RolloutStep) -> Any:
        """:return: what the algorithm derives from the env's rewards before the timeout bootstrap (None: nothing)."""
        return None

    def _terminal_values(self, terminal_obs: Any, idx: int, step: RolloutStep) -> Any:
        """:return: the values a timeout of env ``idx`` bootstraps with (under :meth:`_rollout_no_grad`)."""
        return self.policy.predict_values(terminal_obs)[0]

    def _bootstrap_timeout(self, rewards: np.ndarray, idx: int, terminal_values: Any, step_rewards: Any) -> None:
        """Add the discounted terminal values to env ``idx``'s rewards (SB3 GitHub issue #633)."""
        rewards[idx] += self.gamma * terminal_values

    def _add_step(
        self, rollout_buffer: RolloutBuffer, actions: np.ndarray, rewards: np.ndarray, step: RolloutStep, step_rewards: Any
    ) -> None:
        """Store the step (before ``_last_obs`` and ``_last_episode_starts`` move on)."""
        rollout_buffer.add(
            self._last_obs,  # type: ignore[arg-type]
            actions,
            rewards,
            self._last_episode_starts,  # type: ignore[arg-type]
            step.values,
            step.log_probs,
        )

    def _last_values(self, new_obs: Any, dones: np.ndarray, carry: Any) -> Any:
        """:return: the values of the rollout's last observations (under :meth:`_rollout_no_grad`)."""
        return self.policy.predict_values(obs_as_tensor(new_obs, self.device))

    def _compute_returns(self, rollout_buffer: RolloutBuffer, values: Any, dones: np.ndarray, carry: Any) -> None:
        """The returns and advantages of the rollout, from the last values."""
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)

    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: RolloutBuffer,
        n_rollout_steps: int,
    ) -> bool:
        """
        SB3 2.9.2's ``OnPolicyAlgorithm.collect_rollouts`` (line order kept; the hooks and checks marked ``# hook:``).

        :param env: The training environment
        :param callback: Callback called at each step (and at the start and end of the rollout)
        :param rollout_buffer: Buffer to fill with the rollout
        :param n_rollout_steps: Steps per env
        :return: True if the rollout was collected, False if the callback stopped it
        """
        carry = self._start_rollout(env, rollout_buffer)  # hook: a new MLSH task, the recurrent states, ...
        assert self._last_obs is not None, "No previous observation was provided"
        # Switch to eval mode (this affects batch norm / dropout)
        self.policy.set_training_mode(False)

        n_steps = 0
        rollout_buffer.reset()

        callback.on_rollout_start()

        while n_steps < n_rollout_steps:
            with self._rollout_no_grad():  # hook: (SB3: no_grad)
                # Convert to pytorch tensor or to TensorDict
                obs_tensor = obs_as_tensor(self._last_obs, self.device)
                try:
                    step = self._rollout_step(obs_tensor, carry)  # hook: (SB3: self.policy(obs_tensor))
                except (ValueError, RuntimeError):  # torch.distributions refuse NaN: say why when the parameters are
                    check_finite_parameters(self.policy, self._who)
                    raise
                carry = step.carry
            actions = step.actions.cpu().numpy()

            # Rescale and perform action
            clipped_actions = actions

            if isinstance(self.action_space, spaces.Box):
                # Clip the actions to avoid out of bound error as we are sampling from an unbounded Gaussian
                clipped_actions = np.clip(actions, self.action_space.low, self.action_space.high)

            check_finite_actions(clipped_actions, n_steps, self._who)  # hook: fail fast on non-finite actions
            new_obs, rewards, dones, infos = step_env(env, clipped_actions, n_steps)  # a dead worker: its env index
            # hook: fail fast on non-finite observations / rewards (one NaN would poison every parameter)
            check_finite_step(new_obs, rewards, n_steps, self._who)

            self.num_timesteps += env.num_envs

            # Give access to local variables
            callback.update_locals(locals())
            if not callback.on_step():
                return False

            self._update_info_buffer(infos, dones)
            n_steps += 1

            if isinstance(self.action_space, spaces.Discrete):
                # Reshape in case of discrete action
                actions = actions.reshape(-1, 1)

            step_rewards = self._step_rewards(rewards, step)  # hook: e.g. the primitives' reward shares
            # Handle timeout by bootstrapping with value function
            # see GitHub issue #633
            for idx, done in enumerate(dones):
                if (
                    done
                    and infos[idx].get("terminal_observation") is not None
                    and infos[idx].get("TimeLimit.truncated", False)
                ):
                    terminal_obs = self.policy.obs_to_tensor(infos[idx]["terminal_observation"])[0]
                    with self._rollout_no_grad():
                        terminal_values = self._terminal_values(terminal_obs, idx, step)  # hook
                    self._bootstrap_timeout(rewards, idx, terminal_values, step_rewards)  # hook

            self._add_step(rollout_buffer, actions, rewards, step, step_rewards)  # hook: (SB3: rollout_buffer.add)
            self._last_obs = new_obs
            self._last_episode_starts = dones

        with self._rollout_no_grad():
            # Compute value for the last timestep
            values = self._last_values(new_obs, dones, carry)  # hook

        self._compute_returns(rollout_buffer, values, dones, carry)  # hook

        callback.update_locals(locals())

        callback.on_rollout_end()

        return True

    target_kl: float | None = None

    def _train_epochs(
        self,
        n_epochs: int,
        batches: Callable[[], Iterable[Any]],
        minibatch_loss: Callable[[Any], tuple[th.Tensor, th.Tensor]],
        optimizer: th.optim.Optimizer,
        clip_gradients: Callable[[], Any],
        label: str = "",
        count_updates: bool = True,
    ) -> tuple[list[list[np.ndarray]], th.Tensor]:
        """
        SB3 2.9.2's ``PPO.train`` epoch loop (its line order): the minibatches of each epoch, the approximate KL and
        its early stop (``target_kl``), the optimizer step. What differs between the algorithms (the loss and its
        logs) is ``minibatch_loss``.

        :param n_epochs: Passes over the rollout
        :param batches: A new pass of minibatches (each has ``old_log_prob``)
        :param minibatch_loss: A minibatch -> its loss and the new log-probs (logging what else the algorithm logs)
        :param optimizer: The optimizer to step
        :param clip_gradients: Clips the gradients (after ``backward``)
        :param label: In the early-stopping message
        :param count_updates: Whether each epoch counts one update (``_n_updates``, as SB3's)
        :return: the approximate KL of each minibatch, per epoch run (SB3 logs the last epoch's), and the last
            minibatch's loss
        """
        loss = th.zeros(())
        epochs_kl_divs: list[list[np.ndarray]] = []
        continue_training = True
        # train for n_epochs epochs
        for epoch in range(n_epochs):
            approx_kl_divs: list[np.ndarray] = []
            epochs_kl_divs.append(approx_kl_divs)
            # Do a complete pass on the rollout buffer
            for rollout_data in batches():
                loss, log_prob = minibatch_loss(rollout_data)  # hook: the algorithm's loss

                # Calculate approximate form of reverse KL Divergence for early stopping (SB3 issue #417)
                with th.no_grad():
                    log_ratio = log_prob - rollout_data.old_log_prob
                    approx_kl_div = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
                    approx_kl_divs.append(approx_kl_div)

                if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                    continue_training = False
                    if self.verbose >= 1:
                        print(f"Early stopping{label} at step {epoch} due to reaching max kl: {approx_kl_div:.2f}")
                    break

                # Optimization step
                optimizer.zero_grad()
                loss.backward()
                # Clip grad norm
                clip_gradients()
                optimizer.step()

            if count_updates:
                self._n_updates += 1
            if not continue_training:
                break
        return epochs_kl_divs, loss

    def _clip_grad_norm(self) -> None:
        """SB3's gradient clipping: the norm of every parameter's gradient to ``max_grad_norm``."""
        th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)


__all__ = ["SB3_SOURCE_HASHES", "SB3_VERSION", "HookedOnPolicyAlgorithm", "RolloutStep"]
