"""Rollout buffers that keep what the competitive update needs per step (docs/DESIGN.md §2).

Beyond SB3's fields they store the encoder noise ``eps`` (K x d), the selection weights ``alpha`` (K), the primitive
that acted, the per-primitive values ``V_k``, the split rewards ``r_k = alpha_k r`` (with each primitive's own
timeout bootstrap), the raw environment reward and the information costs. GAE runs per primitive, vectorised over K;
SB3's own fields hold the totals (``values = sum_k V_k``, ``advantages = sum_k A_k``), so everything in SB3 that reads
them (explained variance, callbacks) keeps working.
"""

from collections.abc import Generator
from typing import Any, NamedTuple, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictRolloutBuffer, RolloutBuffer
from stable_baselines3.common.type_aliases import TensorDict
from stable_baselines3.common.vec_env import VecNormalize


class PrimitivesRolloutBufferSamples(NamedTuple):
    observations: th.Tensor | TensorDict
    actions: th.Tensor
    old_values: th.Tensor
    old_log_prob: th.Tensor
    advantages: th.Tensor
    returns: th.Tensor
    noise: th.Tensor  # (B, K, d)
    chosen: th.Tensor  # (B,) long
    old_values_k: th.Tensor  # (B, K)
    advantages_k: th.Tensor  # (B, K)
    returns_k: th.Tensor  # (B, K)
    env_rewards: th.Tensor  # (B,)
    previous_alphas: th.Tensor  # (B, K): alpha of the episode's previous step in the rollout, zeros where none
    old_alphas: th.Tensor  # (B, K): alpha of the step when it was collected


# what the update reads (in the samples' order; the buffer's values_k / alphas are the samples' old_values_k / old_alphas)
_SAMPLE_FIELDS = ("noise", "chosen", "values_k", "advantages_k", "returns_k", "env_rewards", "previous_alphas", "alphas")
_PER_STEP_FIELDS = ("chosen", "env_rewards")


class _PrimitiveFieldsMixin(RolloutBuffer):
    """
    Per-primitive storage and GAE, shared by the Box and Dict buffers (put before SB3's class in the bases; it
    subclasses ``RolloutBuffer``, so ``DictRolloutBuffer`` follows it in the MRO).
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        gae_lambda: float = 1,
        gamma: float = 0.99,
        n_envs: int = 1,
        n_primitives: int = 1,
        latent_dim: int = 1,
        **kwargs: Any,
    ):
        if n_primitives < 1 or latent_dim < 1:
            raise ValueError(f"n_primitives and latent_dim must be >= 1, got {n_primitives} and {latent_dim}")
        self.n_primitives = n_primitives
        self.latent_dim = latent_dim
        # kwargs: what a buffer further down the MRO needs (sb3-contrib's recurrent buffers: hidden_state_shape)
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            gae_lambda=gae_lambda,
            gamma=gamma,
            n_envs=n_envs,
            **kwargs,
        )

    def reset(self) -> None:
        shape, k = (self.buffer_size, self.n_envs), self.n_primitives
        self.noise = np.zeros((*shape, k, self.latent_dim), dtype=np.float32)
        self.alphas = np.zeros((*shape, k), dtype=np.float32)
        self.chosen = np.zeros(shape, dtype=np.int64)
        self.values_k = np.zeros((*shape, k), dtype=np.float32)
        self.rewards_k = np.zeros((*shape, k), dtype=np.float32)
        self.advantages_k = np.zeros((*shape, k), dtype=np.float32)
        self.returns_k = np.zeros((*shape, k), dtype=np.float32)
        self.env_rewards = np.zeros(shape, dtype=np.float32)
        self.info_costs = np.zeros((*shape, k), dtype=np.float32)
        self.previous_alphas = np.zeros((*shape, k), dtype=np.float32)
        super().reset()

    def add_primitive_fields(
        self,
        noise: th.Tensor,
        alphas: th.Tensor,
        chosen: th.Tensor,
        values_k: th.Tensor,
        rewards_k: np.ndarray,
        env_rewards: np.ndarray,
        info_costs: th.Tensor,
    ) -> None:
        """
        Store the per-primitive fields of the step at ``self.pos`` (call before SB3's ``add``, which advances it).

        :param noise: Encoder noise ``(n_envs, K, d)``
        :param alphas: Selection weights ``(n_envs, K)``
        :param chosen: Acting primitive ``(n_envs,)``
        :param values_k: ``V_k(s)`` ``(n_envs, K)``
        :param rewards_k: Split rewards with timeout bootstrap ``(n_envs, K)``
        :param env_rewards: Raw environment rewards ``(n_envs,)``
        :param info_costs: ``L_k(s)`` ``(n_envs, K)``
        """
        self.noise[self.pos] = noise.cpu().numpy()
        self.alphas[self.pos] = alphas.cpu().numpy()
        self.chosen[self.pos] = chosen.cpu().numpy()
        self.values_k[self.pos] = values_k.cpu().numpy()
        self.rewards_k[self.pos] = rewards_k
        self.env_rewards[self.pos] = env_rewards
        self.info_costs[self.pos] = info_costs.cpu().numpy()

    def compute_returns_and_advantage(self, last_values: th.Tensor, dones: np.ndarray) -> None:
        """
        GAE(lambda) per primitive on its reward share, vectorised over K (follows SB3 2.9.2's RolloutBuffer).

        :param last_values: ``V_k`` of the observation after the last step, ``(n_envs, K)``
        :param dones: Whether the last step was terminal, ``(n_envs,)``
        """
        last_values_k = last_values.clone().cpu().numpy().reshape(self.n_envs, self.n_primitives)
        last_gae_lam = np.zeros((self.n_envs, self.n_primitives), dtype=np.float32)
        for step in reversed(range(self.buffer_size)):
            if step == self.buffer_size - 1:
                next_non_terminal = 1.0 - dones.astype(np.float32)
                next_values = last_values_k
            else:
                next_non_terminal = 1.0 - self.episode_starts[step + 1]
                next_values = self.values_k[step + 1]
            next_non_terminal = next_non_terminal[:, None]
            delta = self.rewards_k[step] + self.gamma * next_values * next_non_terminal - self.values_k[step]
            last_gae_lam = delta + self.gamma * self.gae_lambda * next_non_terminal * last_gae_lam
            self.advantages_k[step] = last_gae_lam
        self.returns_k = self.advantages_k + self.values_k
        # SB3's fields hold the totals: sum_k A_k is GAE on the total reward with V = sum_k V_k.
        self.values = self.values_k.sum(-1)
        self.advantages = self.advantages_k.sum(-1)
        self.returns = self.advantages + self.values
        # alpha of the same episode's previous step (none at an episode's or the rollout's first step)
        self.previous_alphas[1:] = self.alphas[:-1] * (1.0 - self.episode_starts[1:, :, None])
        self.previous_alphas[0] = 0.0

    # Like SB3's DictRolloutBuffer, these return other samples than RolloutBuffer's (hence its ignore[override]).
    def get(self, batch_size: int | None = None) -> Generator[PrimitivesRolloutBufferSamples, None, None]:  # type: ignore[override]
        if not self.generator_ready:
            for name in (*_SAMPLE_FIELDS, "info_costs", "rewards_k"):
                self.__dict__[name] = self.swap_and_flatten(self.__dict__[name])
        # SB3's get yields self._get_samples(...), i.e. ours below
        yield from cast(Generator[PrimitivesRolloutBufferSamples, None, None], super().get(batch_size))

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> PrimitivesRolloutBufferSamples:  # type: ignore[override]
        return self._with_primitive_fields(super()._get_samples(batch_inds, env), batch_inds)

    def _with_primitive_fields(self, base: tuple, batch_inds: np.ndarray) -> PrimitivesRolloutBufferSamples:
        """:return: SB3's samples ``base`` of ``batch_inds`` followed by the per-primitive fields."""
        # swap_and_flatten makes (T, E) fields (T * E, 1): flatten those like SB3 flattens values and log-probs
        extras = (
            self.__dict__[name][batch_inds].reshape(-1) if name in _PER_STEP_FIELDS else self.__dict__[name][batch_inds]
            for name in _SAMPLE_FIELDS
        )
        return PrimitivesRolloutBufferSamples(*base, *(self.to_torch(x) for x in extras))


class PrimitivesRolloutBuffer(_PrimitiveFieldsMixin, RolloutBuffer):
    """
    SB3's ``RolloutBuffer`` plus the per-primitive fields.

    :param buffer_size: Number of steps per environment
    :param observation_space: Observation space
    :param action_space: Action space
    :param device: PyTorch device
    :param gae_lambda: GAE lambda
    :param gamma: Discount factor
    :param n_envs: Number of parallel environments
    :param n_primitives: Number of primitives K
    :param latent_dim: Encoder size d
    """


# misc: the mixin's get / _get_samples override DictRolloutBuffer's with other samples, as DictRolloutBuffer's own
# override RolloutBuffer's (SB3 marks those ignore[override])
class PrimitivesDictRolloutBuffer(_PrimitiveFieldsMixin, DictRolloutBuffer):  # type: ignore[misc]
    """
    SB3's ``DictRolloutBuffer`` plus the per-primitive fields (same arguments as ``PrimitivesRolloutBuffer``).
    """
