"""Rollout buffers for Option-Critic: the option of every step, its termination, and the option-level advantages.

Per step ``t`` and env, besides SB3's fields (``values`` holds ``Q_Omega(s_t, o_t)``):

- ``chosen`` ``(n_steps, n_envs)`` int: the option ``o_t`` that acted (what the usage statistics read),
- ``previous_options``: ``o_{t-1}`` (``-1`` at an episode start),
- ``terminated``: whether ``o_{t-1}``'s termination ``beta_{o_{t-1}}(s_t)`` fired (never at an episode start),
- ``redrawn``: whether ``o_t`` was drawn from the policy over options (terminated or episode start),
- ``option_log_probs``: ``log pi_Omega(o_t | s_t)``; ``state_values``: ``V_Omega(s_t)``,
- ``termination_advantages``: ``Q_Omega(s_t, o_{t-1}) - V_Omega(s_t) + xi + c`` (Bacon et al. 2017, sec. 4, with the
  regularizer ``xi`` and the deliberation cost ``c`` of Harb et al. 2018),
- ``next_values``: the value the step bootstraps from (the algorithm's ``option_value`` choice), set one step later,
- after ``compute_returns_and_advantage``: ``advantages`` (GAE of the intra-option policies) and
  ``option_advantages`` (the policy over options' advantage, the algorithm's ``option_advantage`` choice).
"""

from __future__ import annotations

from collections.abc import Generator
from typing import NamedTuple, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictRolloutBuffer, RolloutBuffer
from stable_baselines3.common.type_aliases import TensorDict
from stable_baselines3.common.vec_env import VecNormalize

from sb3_primitives.common.checks import check_choice, check_int

OPTION_ADVANTAGES = ("critic", "return")


class OptionRolloutBufferSamples(NamedTuple):
    observations: th.Tensor | TensorDict
    actions: th.Tensor
    old_values: th.Tensor
    old_log_prob: th.Tensor
    advantages: th.Tensor
    returns: th.Tensor
    chosen: th.Tensor  # (B,) long
    previous_options: th.Tensor  # (B,) long, -1 at episode starts
    redrawn: th.Tensor  # (B,) float 0 / 1
    old_option_log_prob: th.Tensor  # (B,)
    option_advantages: th.Tensor  # (B,)
    termination_advantages: th.Tensor  # (B,)


_SAMPLE_FIELDS = ("chosen", "previous_options", "redrawn", "option_log_probs", "option_advantages", "termination_advantages")
_OPTION_FIELDS = (*_SAMPLE_FIELDS, "terminated", "state_values", "next_values")
_INT_FIELDS = ("chosen", "previous_options")


class _OptionFieldsMixin(RolloutBuffer):
    """Option fields and GAE, shared by the Box and Dict buffers (before SB3's class in the bases)."""

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        gae_lambda: float = 1,
        gamma: float = 0.99,
        n_envs: int = 1,
        n_options: int = 1,
        option_advantage: str = "critic",
    ):
        self.n_options = check_int("n_options", n_options, minimum=1)
        self.option_advantage = check_choice("option_advantage", option_advantage, OPTION_ADVANTAGES)
        super().__init__(buffer_size, observation_space, action_space, device, gae_lambda, gamma, n_envs)

    def reset(self) -> None:
        shape = (self.buffer_size, self.n_envs)
        self.chosen = np.zeros(shape, dtype=np.int64)
        self.previous_options = np.zeros(shape, dtype=np.int64)
        self.terminated = np.zeros(shape, dtype=bool)
        self.redrawn = np.zeros(shape, dtype=np.float32)
        self.option_log_probs = np.zeros(shape, dtype=np.float32)
        self.option_advantages = np.zeros(shape, dtype=np.float32)
        self.termination_advantages = np.zeros(shape, dtype=np.float32)
        self.state_values = np.zeros(shape, dtype=np.float32)
        self.next_values = np.zeros(shape, dtype=np.float32)
        super().reset()

    def add_option_fields(
        self,
        chosen: th.Tensor,
        previous_options: th.Tensor,
        terminated: th.Tensor,
        redrawn: th.Tensor,
        option_log_probs: th.Tensor,
        state_values: th.Tensor,
        termination_advantages: th.Tensor,
        previous_next_values: th.Tensor | None,
    ) -> None:
        """
        Store the option fields of the step at ``self.pos`` (call before SB3's ``add``, which advances it).

        :param chosen: ``o_t`` ``(n_envs,)``
        :param previous_options: ``o_{t-1}`` (``-1`` at episode starts)
        :param terminated: Whether ``o_{t-1}`` terminated at ``s_t``
        :param redrawn: Whether ``o_t`` was drawn
        :param option_log_probs: ``log pi_Omega(o_t | s_t)``
        :param state_values: ``V_Omega(s_t)``
        :param termination_advantages: ``Q(s_t, o_{t-1}) - V(s_t) + xi + c``
        :param previous_next_values: The bootstrap value of the previous step (known only now), or None
        """
        pos = self.pos
        self.chosen[pos] = chosen.cpu().numpy()
        self.previous_options[pos] = previous_options.cpu().numpy()
        self.terminated[pos] = terminated.cpu().numpy()
        self.redrawn[pos] = redrawn.cpu().numpy()
        self.option_log_probs[pos] = option_log_probs.cpu().numpy()
        self.state_values[pos] = state_values.cpu().numpy()
        self.termination_advantages[pos] = termination_advantages.cpu().numpy()
        if previous_next_values is not None and pos > 0:
            self.next_values[pos - 1] = previous_next_values.cpu().numpy()

    def compute_returns_and_advantage(self, last_values: th.Tensor, dones: np.ndarray) -> None:
        """
        GAE(lambda) of the intra-option policies with ``Q_Omega(s_t, o_t)`` as baseline and the stored bootstrap
        values (follows SB3 2.9.2's RolloutBuffer loop), then the option advantages.

        :param last_values: Bootstrap of the last step, ``U(s_T, o_{T-1})``, ``(n_envs,)``
        :param dones: Whether the last step ended its episode, ``(n_envs,)``
        """
        self.next_values[-1] = last_values.clone().cpu().numpy().flatten()
        last_gae_lam = np.zeros(self.n_envs, dtype=np.float32)
        for step in reversed(range(self.buffer_size)):
            if step == self.buffer_size - 1:
                next_non_terminal = 1.0 - dones.astype(np.float32)
            else:
                next_non_terminal = 1.0 - self.episode_starts[step + 1]
            delta = self.rewards[step] + self.gamma * self.next_values[step] * next_non_terminal - self.values[step]
            last_gae_lam = delta + self.gamma * self.gae_lambda * next_non_terminal * last_gae_lam
            self.advantages[step] = last_gae_lam
        self.returns = self.advantages + self.values
        if self.option_advantage == "critic":  # PPOC: A_Omega(s, o) = Q_Omega(s, o) - V_Omega(s)
            self.option_advantages = self.values - self.state_values
        else:  # the option's lambda-return minus V_Omega(s)
            self.option_advantages = self.returns - self.state_values

    # Like SB3's DictRolloutBuffer, these return other samples than RolloutBuffer's (hence its ignore[override]).
    def get(self, batch_size: int | None = None) -> Generator[OptionRolloutBufferSamples, None, None]:  # type: ignore[override]
        if not self.generator_ready:
            for name in _OPTION_FIELDS:
                self.__dict__[name] = self.swap_and_flatten(self.__dict__[name])
        yield from cast(Generator[OptionRolloutBufferSamples, None, None], super().get(batch_size))

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> OptionRolloutBufferSamples:  # type: ignore[override]
        base = super()._get_samples(batch_inds, env)
        extras = []
        for name in _SAMPLE_FIELDS:
            values = self.__dict__[name][batch_inds].reshape(-1)
            tensor = th.as_tensor(values, device=self.device)
            extras.append(tensor if name in _INT_FIELDS else tensor.float())
        return OptionRolloutBufferSamples(*base, *extras)


class OptionRolloutBuffer(_OptionFieldsMixin, RolloutBuffer):
    """
    SB3's ``RolloutBuffer`` plus the option fields (module docstring).

    :param buffer_size: Number of steps per environment
    :param observation_space: Observation space
    :param action_space: Action space
    :param device: PyTorch device
    :param gae_lambda: GAE lambda
    :param gamma: Discount factor
    :param n_envs: Number of parallel environments
    :param n_options: Number of options K
    :param option_advantage: ``"critic"`` or ``"return"`` (see ``OptionCriticPPO``)
    """


# misc: as in sb3_primitives.common.buffers, the mixin's get / _get_samples override DictRolloutBuffer's
class OptionDictRolloutBuffer(_OptionFieldsMixin, DictRolloutBuffer):  # type: ignore[misc]
    """SB3's ``DictRolloutBuffer`` plus the option fields (same arguments as :class:`OptionRolloutBuffer`)."""


def option_usage_statistics(
    source: RolloutBuffer | np.ndarray, redrawn: np.ndarray | None = None, n_options: int | None = None
) -> dict[str, float]:
    """
    Option usage of a rollout (what the usage callback logs).

    :param source: A buffer with ``chosen`` and ``redrawn`` (:class:`OptionRolloutBuffer`, before ``get`` flattens
        it), or the ``chosen`` array ``(n_steps, n_envs)``
    :param redrawn: With an array: whether each step drew its option, ``(n_steps, n_envs)`` (episode starts count)
    :param n_options: With an array: number of options K (default: the largest option + 1); a buffer knows it
    :return: ``usage_k`` (share of the steps where option k acted) for each k, ``mean_duration`` (steps per option
        execution: the steps over the executions, an execution starting at each draw, including a redraw of the same
        option, and at step 0 of each env where the rollout continues an option) and ``redraw_rate`` (share of the
        steps where an option was drawn)
    """
    if isinstance(source, RolloutBuffer):
        if not hasattr(source, "chosen") or not hasattr(source, "redrawn"):
            raise TypeError(f"source must be an option rollout buffer (with chosen and redrawn), got {type(source).__name__}")
        chosen = np.asarray(source.chosen)
        redrawn = np.asarray(source.redrawn)
        n_options = int(source.n_options) if n_options is None and hasattr(source, "n_options") else n_options
        if getattr(source, "generator_ready", False):  # flattened by get(): (T * E, 1) in env-major order
            chosen = chosen.reshape(source.n_envs, source.buffer_size).T
            redrawn = redrawn.reshape(source.n_envs, source.buffer_size).T
    else:
        if redrawn is None:
            raise TypeError("redrawn is required when source is the chosen array")
        chosen = np.asarray(source)
        redrawn = np.asarray(redrawn)
    if chosen.ndim == 1:
        chosen, redrawn = chosen[:, None], redrawn.reshape(-1, 1)
    if chosen.ndim != 2 or chosen.shape != redrawn.shape or chosen.size == 0:
        raise ValueError(
            f"chosen and redrawn must be non-empty (n_steps, n_envs) arrays, got {chosen.shape} and {redrawn.shape}"
        )
    k = int(chosen.max()) + 1 if n_options is None else check_int("n_options", n_options, minimum=1)
    if chosen.min() < 0 or chosen.max() >= k:
        raise ValueError(f"chosen must be options in [0, {k}), got values from {chosen.min()} to {chosen.max()}")
    draws = redrawn.astype(bool)
    counts = np.bincount(chosen.reshape(-1), minlength=k)
    executions = int(draws.sum() + (~draws[0]).sum())
    stats = {f"usage_{i}": float(counts[i] / chosen.size) for i in range(k)}
    stats["mean_duration"] = float(chosen.size / executions)
    stats["redraw_rate"] = float(draws.mean())
    return stats
