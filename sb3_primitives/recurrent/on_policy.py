"""What RecurrentPrimitivesPPO and RecurrentPrimitivesA2C share: rollouts that carry the cells' states.

``collect_rollouts`` reproduces sb3-contrib 2.9.2's ``RecurrentPPO.collect_rollouts`` in its line order, with the
per-primitive lines of :class:`sb3_primitives.common.on_policy.PrimitivesOnPolicyMixin` (marked ``# primitives:``). The update
is the feed-forward one: the recurrent buffer's minibatches carry their sequences, which the policy runs.
"""

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.common.checks import check_finite_actions, check_finite_step
from sb3_primitives.common.ensemble import RecurrentState
from sb3_primitives.common.on_policy import PrimitivesOnPolicyMixin
from sb3_primitives.common.vec_env import step_env
from sb3_primitives.recurrent.buffers import RecurrentPrimitivesDictRolloutBuffer, RecurrentPrimitivesRolloutBuffer
from sb3_primitives.recurrent.policies import RecurrentInfoBottleneckEnsemblePolicy

# sb3-contrib code reproduced here and in policies.predict_primitive; tests/test_compat.py checks the installed copies.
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

    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: RolloutBuffer,
        n_rollout_steps: int,
    ) -> bool:
        """
        sb3-contrib 2.9.2's ``RecurrentPPO.collect_rollouts`` with the per-primitive fields (the feed-forward
        ``collect_rollouts``'s lines): the encoder noise, alpha, the acting primitive, ``V_k``, the split rewards
        ``r_k = alpha_k r`` and each primitive's own timeout bootstrap, from the cells' states.
        """
        assert isinstance(rollout_buffer, (RecurrentPrimitivesRolloutBuffer, RecurrentPrimitivesDictRolloutBuffer)), (
            f"{rollout_buffer} doesn't support recurrent policy"
        )

        assert self._last_obs is not None, "No previous observation was provided"
        # Switch to eval mode (this affects batch norm / dropout)
        self.policy.set_training_mode(False)

        n_steps = 0
        rollout_buffer.reset()

        callback.on_rollout_start()

        # primitives: a state for another number of envs (set_env) starts from zeros
        if self._last_lstm_states is None or self._last_lstm_states[0].shape[1] != env.num_envs:
            self._last_lstm_states = self.policy.initial_state(env.num_envs)
        lstm_states = self._last_lstm_states

        while n_steps < n_rollout_steps:
            with th.no_grad():
                # Convert to pytorch tensor or to TensorDict
                obs_tensor = obs_as_tensor(self._last_obs, self.device)
                episode_starts = th.tensor(self._last_episode_starts, dtype=th.float32, device=self.device)
                # primitives: + extras (and the new states in extras.states)
                action_tensor, values, log_probs, extras = self.policy.rollout_step(obs_tensor, lstm_states, episode_starts)
                assert extras.states is not None
                lstm_states = extras.states

            actions = action_tensor.cpu().numpy()

            # Rescale and perform action
            clipped_actions = actions
            # Clip the actions to avoid out of bound error
            if isinstance(self.action_space, spaces.Box):
                clipped_actions = np.clip(actions, self.action_space.low, self.action_space.high)

            check_finite_actions(clipped_actions, n_steps)  # primitives: fail fast on non-finite actions
            new_obs, rewards, dones, infos = step_env(env, clipped_actions, n_steps)  # a dead worker: its env index
            # primitives: fail fast on non-finite observations / rewards
            check_finite_step(new_obs, rewards, n_steps)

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

            # primitives: split the reward, r_k = alpha_k r (paper §3.2)
            env_rewards = np.asarray(rewards, dtype=np.float32).copy()
            rewards_k = extras.alpha.cpu().numpy() * env_rewards[:, None]
            # Handle timeout by bootstraping with value function
            # see GitHub issue #633
            # primitives: each primitive bootstraps its own share with gamma V_k(s_T)
            for idx, done_ in enumerate(dones):
                if (
                    done_
                    and infos[idx].get("terminal_observation") is not None
                    and infos[idx].get("TimeLimit.truncated", False)
                ):
                    terminal_obs = self.policy.obs_to_tensor(infos[idx]["terminal_observation"])[0]
                    with th.no_grad():
                        terminal_lstm_state = (
                            lstm_states[0][:, idx : idx + 1, :].contiguous(),
                            lstm_states[1][:, idx : idx + 1, :].contiguous(),
                        )
                        episode_starts = th.tensor([False], dtype=th.float32, device=self.device)
                        terminal_value = self.policy.predict_primitive_values(
                            terminal_obs, terminal_lstm_state, episode_starts
                        )
                    terminal_values = terminal_value[0].cpu().numpy()
                    rewards_k[idx] += self.gamma * terminal_values
                    rewards[idx] += self.gamma * terminal_values.sum()

            rollout_buffer.add_primitive_fields(
                extras.noise, extras.alpha, extras.chosen, extras.values, rewards_k, env_rewards, extras.info_costs
            )
            rollout_buffer.add(
                self._last_obs,
                actions,
                rewards,
                self._last_episode_starts,
                values,
                log_probs,
                lstm_states=self._last_lstm_states,
            )

            self._last_obs = new_obs
            self._last_episode_starts = dones
            self._last_lstm_states = lstm_states

        with th.no_grad():
            # Compute value for the last timestep
            episode_starts = th.tensor(dones, dtype=th.float32, device=self.device)
            # primitives: V_k of every primitive
            values = self.policy.predict_primitive_values(obs_as_tensor(new_obs, self.device), lstm_states, episode_starts)

        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)

        callback.on_rollout_end()

        return True
