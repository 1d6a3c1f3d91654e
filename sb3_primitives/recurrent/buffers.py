"""Rollout buffers of the recurrent primitives: sb3-contrib's recurrent buffers (their storage of the states and
their sequence minibatching) with the per-primitive fields of :mod:`sb3_primitives.common.buffers`.

A minibatch holds its B steps unpadded, in sequence order, like the feed-forward samples (so the competitive update
is the same code), plus :class:`~sb3_primitives.common.ensemble.SequenceInputs`: the cells' states at each sequence's first
step and the padded layout (sb3-contrib's ``create_sequencers``) that the cells run over.
"""

from typing import Any, NamedTuple

import numpy as np
import torch as th
from sb3_contrib.common.recurrent.buffers import RecurrentDictRolloutBuffer, RecurrentRolloutBuffer, create_sequencers
from stable_baselines3.common.buffers import DictRolloutBuffer, RolloutBuffer
from stable_baselines3.common.type_aliases import TensorDict
from stable_baselines3.common.vec_env import VecNormalize

from sb3_primitives.common.buffers import _PrimitiveFieldsMixin
from sb3_primitives.common.ensemble import RecurrentState, SequenceInputs


class RecurrentPrimitivesRolloutBufferSamples(NamedTuple):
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
    previous_alphas: th.Tensor  # (B, K)
    old_alphas: th.Tensor  # (B, K)
    sequence: SequenceInputs


class _RecurrentPrimitiveFieldsMixin(_PrimitiveFieldsMixin):
    """
    The states and sequences on top of the per-primitive fields. sb3-contrib's arrays keep their meaning and layout
    ``(n_steps, n_cells, n_envs, H)`` (its ``n_layers`` axis holds the stacked cells); the cells' ``(h, c)`` go in its
    actor slots. One cell per primitive feeds both its policy and its value, so the critic slots are left empty.
    """

    _sb3_buffer: type[RolloutBuffer]  # the SB3 class whose _get_samples gives the flat fields
    hidden_states_pi: np.ndarray  # sb3-contrib's arrays (its reset)
    cell_states_pi: np.ndarray
    hidden_states_vf: np.ndarray
    cell_states_vf: np.ndarray

    def reset(self) -> None:
        super().reset()
        empty = np.zeros((self.buffer_size, 0, self.n_envs, 0), dtype=np.float32)
        self.hidden_states_vf, self.cell_states_vf = empty, empty.copy()

    def add(self, *args: Any, lstm_states: RecurrentState, **kwargs: Any) -> None:  # type: ignore[override]
        """
        SB3's ``add`` plus the cells' states before the step.

        :param lstm_states: ``(h, c)``, each ``(n_cells, n_envs, H)``
        """
        self.hidden_states_pi[self.pos] = lstm_states[0].cpu().numpy()
        self.cell_states_pi[self.pos] = lstm_states[1].cpu().numpy()
        self._sb3_buffer.add(self, *args, **kwargs)

    def _get_samples(  # type: ignore[override]
        self, batch_inds: np.ndarray, env_change: np.ndarray, env: VecNormalize | None = None
    ) -> RecurrentPrimitivesRolloutBufferSamples:
        flat = self._with_primitive_fields(self._sb3_buffer._get_samples(self, batch_inds, env), batch_inds)
        # sb3-contrib's sequences: a new one at every episode start and every change of env
        seq_start_indices, _, pad_and_flatten = create_sequencers(
            self.episode_starts[batch_inds], env_change[batch_inds], self.device
        )
        lengths = np.diff(np.append(seq_start_indices, len(batch_inds)))
        mask = np.arange(lengths.max())[None, :] < lengths[:, None]  # (n_seq, max_len)
        # (n_envs * n_steps, n_cells, H) -> (n_seq, n_cells, H) -> (n_cells, n_seq, H)
        states = tuple(
            self.to_torch(array[batch_inds][seq_start_indices].swapaxes(0, 1)).contiguous()
            for array in (self.hidden_states_pi, self.cell_states_pi)
        )
        sequence = SequenceInputs(
            (states[0], states[1]),
            pad_and_flatten(self.episode_starts[batch_inds]),
            th.as_tensor(mask.reshape(-1), device=self.device),
        )
        return RecurrentPrimitivesRolloutBufferSamples(*flat, sequence=sequence)


# misc: the mixin's get / _get_samples / add return other samples / take other states than sb3-contrib's
class RecurrentPrimitivesRolloutBuffer(_RecurrentPrimitiveFieldsMixin, RecurrentRolloutBuffer):  # type: ignore[misc]
    """
    sb3-contrib's ``RecurrentRolloutBuffer`` plus the per-primitive fields.

    :param buffer_size: Number of steps per environment
    :param observation_space: Observation space
    :param action_space: Action space
    :param hidden_state_shape: ``(n_steps, n_cells, n_envs, H)``
    :param device: PyTorch device
    :param gae_lambda: GAE lambda
    :param gamma: Discount factor
    :param n_envs: Number of parallel environments
    :param n_primitives: Number of primitives K
    :param latent_dim: Encoder size d
    """

    _sb3_buffer = RolloutBuffer


class RecurrentPrimitivesDictRolloutBuffer(_RecurrentPrimitiveFieldsMixin, RecurrentDictRolloutBuffer):  # type: ignore[misc]
    """
    sb3-contrib's ``RecurrentDictRolloutBuffer`` plus the per-primitive fields (arguments as
    :class:`RecurrentPrimitivesRolloutBuffer`).
    """

    _sb3_buffer = DictRolloutBuffer
