"""Two-level rollout buffer of MLSH (openai/mlsh ``rollouts.py``: ``add_advantage_macro``, ``prepare_allrolls``).

Per step ``t`` and env it stores SB3's fields for the sub-policy that acted (its value and log-prob) and

- ``chosen`` ``(n_steps, n_envs)`` int64: the acting sub-policy (what the usage statistics read),
- ``decisions`` ``(n_steps, n_envs)`` bool: the master chose at this step,
- ``master_values``, ``master_log_probs``: ``V_master(s_t)`` and ``log pi_master(chosen | s_t)`` (at decisions),
- ``master_rewards``: the environment reward (plus the master's timeout bootstrap).

Sub-policy advantages: SB3's GAE over the per-step rewards with ``V_chosen`` (as MLSH: one pass over the whole
segment, across sub-policy switches). Master advantages: GAE over the decisions, with the reward of a decision the
sum of the rewards until the next decision or the episode's end (MLSH's ``add_advantage_macro``); a rollout starts
with a decision in every env (``MLSHPPO`` forces it), so every step's reward belongs to a decision of the rollout.

With ``n_task_groups = G > 1`` env ``i`` belongs to group ``i // (n_envs / G)``: advantages are normalised per group
(per group and sub-policy for the sub-policies, as each MLSH worker does on its own rollout), the minibatches carry
each sample's group and :meth:`MLSHRolloutBuffer.get` can keep only some groups' steps.
"""

from __future__ import annotations

from collections.abc import Generator
from typing import NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.vec_env import VecNormalize

from sb3_primitives.common.checks import check_int


class MLSHRolloutBufferSamples(NamedTuple):
    """A sub-policy minibatch (SB3's ``RolloutBufferSamples`` plus the acting sub-policy)."""

    observations: th.Tensor
    actions: th.Tensor
    old_values: th.Tensor
    old_log_prob: th.Tensor
    advantages: th.Tensor
    returns: th.Tensor
    chosen: th.Tensor
    groups: th.Tensor | None = None  # task group of each sample (None: one group)


class MasterRolloutBufferSamples(NamedTuple):
    """A master minibatch: decision steps only; the master's action is ``chosen``."""

    observations: th.Tensor
    chosen: th.Tensor
    old_values: th.Tensor
    old_log_prob: th.Tensor
    advantages: th.Tensor
    returns: th.Tensor
    groups: th.Tensor | None = None  # task group of each sample (None: one group)


def _normalize(advantages: np.ndarray, groups: np.ndarray | None = None, n_groups: int = 1) -> np.ndarray:
    """Advantages minus their mean over their sub-policy's samples, over that std (MLSH normalises per sub-policy)."""
    out = advantages.astype(np.float32).copy()
    if groups is None:
        groups, n_groups = np.zeros(len(advantages), dtype=np.int64), 1
    for k in range(n_groups):
        mask = groups == k
        if mask.sum() > 1:
            out[mask] = (advantages[mask] - advantages[mask].mean()) / (advantages[mask].std() + 1e-8)
    return out


class MLSHRolloutBuffer(RolloutBuffer):
    """
    SB3's ``RolloutBuffer`` with the master's fields (see the module docstring).

    :param buffer_size: Steps per env (``n_steps``)
    :param observation_space: Observation space
    :param action_space: Action space
    :param device: Torch device
    :param gae_lambda: GAE lambda of the sub-policies
    :param gamma: Discount of the sub-policies
    :param n_envs: Number of envs
    :param n_subpolicies: K
    :param master_gamma: Discount per master decision (MLSH: 0.99)
    :param master_gae_lambda: GAE lambda of the master (MLSH: 0.98)
    :param n_task_groups: G, groups of ``n_envs / G`` consecutive envs (see the module docstring)
    """

    chosen: np.ndarray
    decisions: np.ndarray
    master_values: np.ndarray
    master_log_probs: np.ndarray
    master_rewards: np.ndarray
    master_advantages: np.ndarray
    master_returns: np.ndarray

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        gae_lambda: float = 1,
        gamma: float = 0.99,
        n_envs: int = 1,
        n_subpolicies: int = 2,
        master_gamma: float = 0.99,
        master_gae_lambda: float = 0.98,
        n_task_groups: int = 1,
    ) -> None:
        self.n_subpolicies = check_int("n_subpolicies", n_subpolicies, minimum=1)
        self.n_task_groups = check_int("n_task_groups", n_task_groups, minimum=1)
        if n_envs % self.n_task_groups != 0:
            raise ValueError(f"n_envs={n_envs} must be a multiple of n_task_groups={n_task_groups}")
        self.env_groups = np.arange(n_envs) // (n_envs // self.n_task_groups)
        self.master_gamma = master_gamma
        self.master_gae_lambda = master_gae_lambda
        super().__init__(buffer_size, observation_space, action_space, device, gae_lambda, gamma, n_envs)

    def reset(self) -> None:
        shape = (self.buffer_size, self.n_envs)
        self.chosen = np.zeros(shape, dtype=np.int64)
        self.decisions = np.zeros(shape, dtype=bool)
        self.master_values = np.zeros(shape, dtype=np.float32)
        self.master_log_probs = np.zeros(shape, dtype=np.float32)
        self.master_rewards = np.zeros(shape, dtype=np.float32)
        self.master_advantages = np.zeros(shape, dtype=np.float32)
        self.master_returns = np.zeros(shape, dtype=np.float32)
        super().reset()

    def add(  # type: ignore[override]
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        episode_start: np.ndarray,
        value: th.Tensor,
        log_prob: th.Tensor,
        *,
        chosen: th.Tensor,
        decision: th.Tensor,
        master_value: th.Tensor,
        master_log_prob: th.Tensor,
        master_reward: np.ndarray,
    ) -> None:
        """
        SB3's ``add`` plus the master's fields of the step (keyword-only).

        :param obs: Observation
        :param action: Action
        :param reward: Sub-policy reward (with the sub-policy's timeout bootstrap)
        :param episode_start: Start of episode signal
        :param value: ``V_chosen(s)``
        :param log_prob: ``log pi_chosen(a | s)``
        :param chosen: Acting sub-policy ``(n_envs,)``
        :param decision: Whether the master chose at this step ``(n_envs,)``
        :param master_value: ``V_master(s)``
        :param master_log_prob: ``log pi_master(chosen | s)``
        :param master_reward: Reward of the step for the master (with the master's timeout bootstrap)
        """
        self.chosen[self.pos] = chosen.cpu().numpy().reshape(-1)
        self.decisions[self.pos] = decision.cpu().numpy().reshape(-1)
        self.master_values[self.pos] = master_value.cpu().numpy().reshape(-1)
        self.master_log_probs[self.pos] = master_log_prob.cpu().numpy().reshape(-1)
        self.master_rewards[self.pos] = np.asarray(master_reward).reshape(-1)
        super().add(obs, action, reward, episode_start, value, log_prob)

    def compute_master_returns_and_advantage(self, last_values: th.Tensor, dones: np.ndarray) -> None:
        """
        GAE over the master's decisions (MLSH's ``add_advantage_macro``, per env and with episode ends).

        :param last_values: ``V_master`` of the observation after the rollout (a decision: the next rollout starts
            with one)
        :param dones: Whether the last step ended an episode
        """
        if not self.decisions[0].all():
            raise ValueError("a rollout must start with a master decision in every env (MLSHPPO.collect_rollouts forces it)")
        next_values = last_values.clone().cpu().numpy().flatten().astype(np.float32)
        next_non_terminal = 1.0 - dones.astype(np.float32)
        macro_reward = np.zeros(self.n_envs, dtype=np.float32)  # reward of the open macro step, summed backwards
        last_gae_lam = np.zeros(self.n_envs, dtype=np.float32)
        for step in reversed(range(self.buffer_size)):
            if step < self.buffer_size - 1:
                ended = self.episode_starts[step + 1] > 0  # the episode ended at `step`: no bootstrap across it
                next_non_terminal = np.where(ended, 0.0, next_non_terminal)
            macro_reward = macro_reward + self.master_rewards[step]
            decided = self.decisions[step]
            delta = macro_reward + self.master_gamma * next_values * next_non_terminal - self.master_values[step]
            gae = delta + self.master_gamma * self.master_gae_lambda * next_non_terminal * last_gae_lam
            self.master_advantages[step] = np.where(decided, gae, 0.0)
            last_gae_lam = np.where(decided, gae, last_gae_lam)
            next_values = np.where(decided, self.master_values[step], next_values)
            next_non_terminal = np.where(decided, 1.0, next_non_terminal)
            macro_reward = np.where(decided, 0.0, macro_reward)
        self.master_returns = np.where(self.decisions, self.master_advantages + self.master_values, 0.0).astype(np.float32)

    def _flatten(self, normalize_advantage: bool) -> None:
        if self.generator_ready:
            return
        names = ["observations", "actions", "values", "log_probs", "advantages", "returns", "chosen", "decisions"]
        names += ["master_values", "master_log_probs", "master_advantages", "master_returns"]
        for name in names:
            self.__dict__[name] = self.swap_and_flatten(self.__dict__[name])
        chosen, decisions = self.chosen.reshape(-1), self.decisions.reshape(-1)
        self._decision_indices = np.flatnonzero(decisions)
        self._groups = np.repeat(self.env_groups, self.buffer_size)  # swap_and_flatten's order: env-major
        g, k = self.n_task_groups, self.n_subpolicies
        if normalize_advantage and g > 1:  # per group (and sub-policy): each MLSH worker normalises its own rollout
            self._sub_advantages = _normalize(self.advantages.reshape(-1), self._groups * k + chosen, g * k)
            master = self.master_advantages.reshape(-1).copy()
            decisions = self._decision_indices
            master[decisions] = _normalize(master[decisions], self._groups[decisions], g)
            self._master_advantages = master
        elif normalize_advantage:
            self._sub_advantages = _normalize(self.advantages.reshape(-1), chosen, self.n_subpolicies)
            master = self.master_advantages.reshape(-1).copy()
            master[self._decision_indices] = _normalize(master[self._decision_indices])
            self._master_advantages = master
        else:
            self._sub_advantages = self.advantages.reshape(-1)
            self._master_advantages = self.master_advantages.reshape(-1)
        self.generator_ready = True

    def get(  # type: ignore[override]
        self, batch_size: int | None = None, normalize_advantage: bool = True, groups: np.ndarray | None = None
    ) -> Generator[MLSHRolloutBufferSamples, None, None]:
        """
        Sub-policy minibatches over every step (SB3's ``get`` order: one permutation, consecutive slices).

        :param batch_size: Minibatch size (None: all the steps used)
        :param normalize_advantage: Normalise the advantages per sub-policy over the rollout (MLSH)
        :param groups: Only the steps of these task groups (None: every step)
        """
        assert self.full, ""
        self._flatten(normalize_advantage)
        if groups is None:
            total = self.buffer_size * self.n_envs
            indices = np.random.permutation(total)
        else:
            indices = np.random.permutation(np.flatnonzero(np.isin(self._groups, groups)))
            total = len(indices)
        batch_size = total if batch_size is None else batch_size
        for start in range(0, total, batch_size):
            idx = indices[start : start + batch_size]
            data = (
                self.observations[idx],
                self.actions[idx],
                self.values[idx].flatten(),
                self.log_probs[idx].flatten(),
                self._sub_advantages[idx],
                self.returns[idx].flatten(),
            )
            yield self._samples(data, self.chosen[idx], None if self.n_task_groups == 1 else self._groups[idx])

    def get_master(
        self, batch_size: int | None = None, normalize_advantage: bool = True
    ) -> Generator[MasterRolloutBufferSamples, None, None]:
        """
        Master minibatches over the decision steps.

        :param batch_size: Minibatch size (None: all decisions)
        :param normalize_advantage: Normalise the master advantages over the rollout's decisions
        """
        assert self.full, ""
        self._flatten(normalize_advantage)
        decisions = np.random.permutation(self._decision_indices)
        batch_size = len(decisions) if batch_size is None else batch_size
        for start in range(0, len(decisions), batch_size):
            idx = decisions[start : start + batch_size]
            yield MasterRolloutBufferSamples(
                self.to_torch(self.observations[idx]),
                self.to_torch(self.chosen[idx].flatten()).long(),
                self.to_torch(self.master_values[idx].flatten()),
                self.to_torch(self.master_log_probs[idx].flatten()),
                self.to_torch(self._master_advantages[idx]),
                self.to_torch(self.master_returns[idx].flatten()),
                None if self.n_task_groups == 1 else self.to_torch(self._groups[idx]).long(),
            )

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> MLSHRolloutBufferSamples:  # type: ignore[override]
        data = (
            self.observations[batch_inds],
            self.actions[batch_inds],
            self.values[batch_inds].flatten(),
            self.log_probs[batch_inds].flatten(),
            self.advantages[batch_inds].flatten(),
            self.returns[batch_inds].flatten(),
        )
        return self._samples(data, self.chosen[batch_inds])

    def _samples(
        self, data: tuple[np.ndarray, ...], chosen: np.ndarray, groups: np.ndarray | None = None
    ) -> MLSHRolloutBufferSamples:
        obs, actions, values, log_probs, advantages, returns = (self.to_torch(d) for d in data)
        return MLSHRolloutBufferSamples(
            obs,
            actions,
            values,
            log_probs,
            advantages,
            returns,
            self.to_torch(chosen.flatten()).long(),
            None if groups is None else self.to_torch(groups).long(),
        )


def subpolicy_usage_statistics(
    chosen: np.ndarray, n_subpolicies: int, decisions: np.ndarray | None = None
) -> dict[str, float]:
    """
    Which sub-policy acts, over a set of steps (e.g. a rollout buffer's ``chosen`` / ``decisions``).

    :param chosen: Acting sub-policy per step, any shape (e.g. ``(n_steps, n_envs)``), integers in ``[0, K)``
    :param n_subpolicies: K
    :param decisions: Optional, same shape: whether the master chose at each step
    :return: ``usage_k`` (share of the steps sub-policy k acted), ``usage_entropy`` (entropy of those shares, nats),
        ``n_steps``; with ``decisions``: ``decision_rate`` (share of steps with a master choice) and ``switch_rate``
        (share of those choices, after an env's first, that changed the sub-policy)
    """
    k = check_int("n_subpolicies", n_subpolicies, minimum=1)
    chosen = np.asarray(chosen)
    if chosen.size == 0:
        raise ValueError("subpolicy_usage_statistics needs at least one step")
    if not np.issubdtype(chosen.dtype, np.integer) or chosen.min() < 0 or chosen.max() >= k:
        raise ValueError(f"chosen must hold integers in [0, {k}), got values in [{chosen.min()}, {chosen.max()}]")
    flat = chosen.reshape(-1)
    usage = np.bincount(flat, minlength=k) / flat.size
    positive = usage[usage > 0]
    stats = {f"usage_{i}": float(u) for i, u in enumerate(usage)}
    stats["usage_entropy"] = float(-(positive * np.log(positive)).sum())
    stats["n_steps"] = float(flat.size)
    if decisions is not None:
        decisions = np.asarray(decisions, dtype=bool)
        if decisions.shape != chosen.shape:
            raise ValueError(f"decisions must have the shape of chosen {chosen.shape}, got {decisions.shape}")
        stats["decision_rate"] = float(decisions.mean())
        if chosen.ndim >= 2:  # (n_steps, n_envs): compare each decision with the env's previous step
            previous, current, decided = chosen[:-1], chosen[1:], decisions[1:]
        else:
            previous, current, decided = flat[:-1], flat[1:], decisions.reshape(-1)[1:]
        n = int(decided.sum())
        stats["switch_rate"] = float((previous != current)[decided].sum() / n) if n > 0 else 0.0
    return stats


__all__ = ["MLSHRolloutBuffer", "MLSHRolloutBufferSamples", "MasterRolloutBufferSamples", "subpolicy_usage_statistics"]
