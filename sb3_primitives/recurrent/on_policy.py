"""What RecurrentPrimitivesPPO and RecurrentPrimitivesA2C share: rollouts that carry the cells' states.

The rollout is the package's one loop (:class:`~sb3_primitives.common.on_policy_algorithm.HookedOnPolicyAlgorithm`); the hooks
here reproduce sb3-contrib 2.9.2's ``RecurrentPPO.collect_rollouts`` lines that differ from SB3's (the states carried,
reset at episode starts, stored, and used for the timeout and last values), with the per-primitive lines of
:class:`sb3_primitives.common.on_policy.PrimitivesOnPolicyMixin` (marked ``# primitives:``). The update is the
feed-forward one: the recurrent buffer's minibatches carry their sequences, which the policy runs.
"""

from contextlib import AbstractContextManager
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.utils import obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.common.buffers import _PrimitiveFieldsMixin
from sb3_primitives.common.ensemble import RecurrentState
from sb3_primitives.common.on_policy import PrimitivesOnPolicyMixin, RolloutStep
from sb3_primitives.recurrent.buffers import RecurrentPrimitivesDictRolloutBuffer, RecurrentPrimitivesRolloutBuffer
from sb3_primitives.recurrent.policies import RecurrentInfoBottleneckEnsemblePolicy

# sb3-contrib code reproduced here (the rollout hooks) and in policies.predict_primitive; tests/test_compat.py checks
# the installed copies.
SB3_CONTRIB_VERSION = "2.9.2"
SB3_CONTRIB_SOURCE_HASHES = {
    "RecurrentPPO.collect_rollouts": "8a5c6a8c7a45346f",
    "RecurrentActorCriticPolicy.predict": "b0e0a1bfec04cd0a",
}


class RecurrentPrimitivesOnPolicyMixin(PrimitivesOnPolicyMixin):
    """
    The competitive update for recurrent primitives (docs/DESIGN.md §5); put it first in the bases, before a
    feed-forward primitives algorithm: ``class RecurrentPrimitivesPPO(RecurrentPrimitivesOnPolicyMixin, PrimitivesPPO)``.
    """

    policy: RecurrentInfoBottleneckEnsemblePolicy
    rollout_buffer: RecurrentPrimitivesRolloutBuffer | RecurrentPrimitivesDictRolloutBuffer  # type: ignore[assignment]
    _recurrent = True
    _buffer_classes = (RecurrentPrimitivesRolloutBuffer, RecurrentPrimitivesDictRolloutBuffer)
    _last_lstm_states: RecurrentState | None = None

    def _buffer_kwargs(self) -> dict[str, Any]:
        n_cells, hidden = self.policy.state_shape
        return dict(hidden_state_shape=(self.n_steps, n_cells, self.n_envs, hidden))

    def _setup_model(self) -> None:
        super()._setup_model()
        self._last_lstm_states = self.policy.initial_state(self.n_envs)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_last_lstm_states"]

    # --- the rollout's hooks: sb3-contrib 2.9.2's RecurrentPPO.collect_rollouts lines that carry the cells' states ---
    def _rollout_no_grad(self) -> AbstractContextManager[Any]:
        return th.no_grad()  # sb3-contrib's

    def _start_rollout(self, env: VecEnv, rollout_buffer: RolloutBuffer) -> RecurrentState:
        super()._start_rollout(env, rollout_buffer)
        # primitives: a state for another number of envs (set_env) starts from zeros
        if self._last_lstm_states is None or self._last_lstm_states[0].shape[1] != env.num_envs:
            self._last_lstm_states = self.policy.initial_state(env.num_envs)
        return self._last_lstm_states

    def _rollout_step(self, obs_tensor: Any, carry: RecurrentState) -> RolloutStep:
        episode_starts = th.tensor(self._last_episode_starts, dtype=th.float32, device=self.device)
        # primitives: + extras (and the new states in extras.states)
        action_tensor, values, log_probs, extras = self.policy.rollout_step(obs_tensor, carry, episode_starts)
        assert extras.states is not None
        return RolloutStep(action_tensor, values, log_probs, extras, carry=extras.states)

    def _terminal_values(self, terminal_obs: Any, idx: int, step: RolloutStep) -> np.ndarray:
        lstm_states = step.carry
        terminal_lstm_state = (
            lstm_states[0][:, idx : idx + 1, :].contiguous(),
            lstm_states[1][:, idx : idx + 1, :].contiguous(),
        )
        episode_starts = th.tensor([False], dtype=th.float32, device=self.device)
        terminal_value = self.policy.predict_primitive_values(terminal_obs, terminal_lstm_state, episode_starts)
        return terminal_value[0].cpu().numpy()

    def _add_kwargs(self) -> dict[str, Any]:
        return dict(lstm_states=self._last_lstm_states)

    def _add_step(  # type: ignore[override]
        self,
        rollout_buffer: _PrimitiveFieldsMixin,
        actions: np.ndarray,
        rewards: np.ndarray,
        step: RolloutStep,
        step_rewards: Any,
    ) -> None:
        super()._add_step(rollout_buffer, actions, rewards, step, step_rewards)
        self._last_lstm_states = step.carry

    def _last_values(self, new_obs: Any, dones: np.ndarray, carry: RecurrentState) -> th.Tensor:
        episode_starts = th.tensor(dones, dtype=th.float32, device=self.device)
        # primitives: V_k of every primitive
        return self.policy.predict_primitive_values(obs_as_tensor(new_obs, self.device), carry, episode_starts)
