"""RecurrentInfoBottleneckEnsemblePolicy: the primitives with a recurrent cell each (docs/DESIGN.md §5).

The API follows sb3-contrib's ``RecurrentActorCriticPolicy``: ``predict(observation, state, episode_start,
deterministic) -> (actions, state)``, where ``state`` is ``(h, c)``, numpy arrays of shape ``(n_cells, n_envs, H)``
(``n_cells = K`` with the defaults; ``c`` stays zero with a GRU).
"""

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor, NatureCNN
from stable_baselines3.common.type_aliases import PyTorchObs

from sb3_primitives.common.checks import check_choice, check_int
from sb3_primitives.common.ensemble import RecurrentState
from sb3_primitives.common.policies import InfoBottleneckEnsemblePolicy
from sb3_primitives.recurrent.ensemble import RNN_TYPES, RecurrentPrimitiveEnsemble

NumpyState = tuple[np.ndarray, np.ndarray]


class RecurrentInfoBottleneckEnsemblePolicy(InfoBottleneckEnsemblePolicy):
    """
    :class:`~sb3_primitives.common.policies.InfoBottleneckEnsemblePolicy` whose primitives each own a recurrent cell after
    their features extractor (the paper's observation-rnn, appendix C-F). Trained by
    :class:`~sb3_primitives.recurrent.RecurrentPrimitivesPPO` / ``RecurrentPrimitivesA2C``.

    :param rnn_type: ``"gru"`` (the paper) or ``"lstm"``
    :param rnn_hidden_size: Hidden size of each cell (the paper: 128)
    :param args: :class:`InfoBottleneckEnsemblePolicy`'s arguments
    :param kwargs: :class:`InfoBottleneckEnsemblePolicy`'s keyword arguments
    """

    recurrent = True

    def __init__(self, *args: Any, rnn_type: str = "gru", rnn_hidden_size: int = 128, **kwargs: Any):
        self.rnn_type = check_choice("rnn_type", rnn_type, RNN_TYPES)
        self.rnn_hidden_size = check_int("rnn_hidden_size", rnn_hidden_size, minimum=1)
        super().__init__(*args, **kwargs)

    ensemble: RecurrentPrimitiveEnsemble

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(rnn_type=self.rnn_type, rnn_hidden_size=self.rnn_hidden_size)
        return data

    def _make_ensemble(self) -> RecurrentPrimitiveEnsemble:
        return RecurrentPrimitiveEnsemble(
            rnn_type=self.rnn_type, rnn_hidden_size=self.rnn_hidden_size, **self._ensemble_kwargs()
        )

    @property
    def state_shape(self) -> tuple[int, int]:
        """:return: ``(n_cells, H)``: a state is ``(h, c)``, each ``(n_cells, n_envs, H)``."""
        return self.ensemble.n_cells, self.rnn_hidden_size

    def initial_state(self, n_envs: int) -> RecurrentState:
        """:return: zero states for ``n_envs`` envs (torch tensors on the policy's device)."""
        return self.ensemble.initial_state(n_envs)

    def _check_state(self, state: Any, n_envs: int) -> NumpyState:
        expected = (self.state_shape[0], n_envs, self.state_shape[1])
        if not isinstance(state, (tuple, list)) or len(state) != 2:
            raise ValueError(f"state must be None or the (h, c) pair predict returned, each of shape {expected}")
        arrays = tuple(np.asarray(x, dtype=np.float32) for x in state)
        for array in arrays:
            if array.shape != expected:
                raise ValueError(
                    f"state arrays must have shape (n_cells, n_envs, hidden) = {expected}, got {array.shape} (pass the "
                    "state predict returned, or None at the start)"
                )
        return arrays[0], arrays[1]

    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: NumpyState | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, NumpyState]:
        """
        sb3-contrib's ``RecurrentActorCriticPolicy.predict``: the action and the next state.

        :param observation: The observation (batched, or one observation)
        :param state: The previous ``(h, c)`` (None: zeros)
        :param episode_start: Per env, whether the observation starts an episode (the state is reset there); None:
            no env starts one
        :param deterministic: ``z = mu``, the most informed primitive, its mode
        :return: the actions and the next state
        """
        actions, _, _, state = self.predict_primitive(observation, deterministic, state, episode_start)
        return actions, state

    def predict_primitive(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        deterministic: bool = False,
        state: Any = None,
        episode_start: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, NumpyState]:
        """
        ``predict`` that also says which primitive acted and with which weights (sb3-contrib 2.9.2's
        ``RecurrentActorCriticPolicy.predict`` line order, through :meth:`act`, with the state checked).

        :return: the actions (clipped to a Box), the acting primitive ``(n,)``, alpha ``(n, K)`` and the next state
        """
        # Switch to eval mode (this affects batch norm / dropout)
        self.set_training_mode(False)
        obs_tensor, vectorized_env = self.obs_to_tensor(observation)
        n_envs = self._batch_size(obs_tensor)
        if state is None:
            state = (np.zeros((self.state_shape[0], n_envs, self.state_shape[1]), dtype=np.float32),) * 2
        state = self._check_state(state, n_envs)
        if episode_start is None:
            episode_start = np.zeros(n_envs, dtype=bool)
        episode_start = np.asarray(episode_start).reshape(-1)
        if episode_start.shape[0] != n_envs:
            raise ValueError(f"episode_start must have one entry per env ({n_envs}), got shape {episode_start.shape}")
        with th.no_grad():
            states = (th.as_tensor(state[0], device=self.device), th.as_tensor(state[1], device=self.device))
            starts = th.as_tensor(episode_start, dtype=th.float32, device=self.device)
            step = self.act(obs_tensor, deterministic=deterministic, states=states, episode_starts=starts)
        assert step.states is not None
        new_state = (step.states[0].cpu().numpy(), step.states[1].cpu().numpy())
        # Convert to numpy, and reshape to the original action shape
        actions = step.actions.cpu().numpy().reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        if isinstance(self.action_space, spaces.Box):
            # Actions could be on arbitrary scale, so clip the actions to avoid out of bound error
            actions = np.clip(actions, self.action_space.low, self.action_space.high)
        chosen, alpha = step.chosen.cpu().numpy().reshape(-1), step.alpha.cpu().numpy()
        # Remove batch dimension if needed
        if not vectorized_env:
            actions = actions.squeeze(axis=0)
        return actions, chosen, alpha, new_state

    # --- SB3's feed-forward entry points: a recurrent policy needs its states ------------------------------------
    def _no_state(self, name: str) -> TypeError:
        return TypeError(
            f"RecurrentInfoBottleneckEnsemblePolicy.{name} needs the recurrent states: train it with "
            "sb3_primitives.RecurrentPrimitivesPPO / RecurrentPrimitivesA2C and act with predict(obs, state, episode_start)"
        )

    def forward(self, obs: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        raise self._no_state("forward")

    def evaluate_actions(self, obs: PyTorchObs, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        raise self._no_state("evaluate_actions")

    def get_distribution(self, obs: PyTorchObs) -> Any:
        raise self._no_state("get_distribution")

    def predict_values(self, obs: PyTorchObs) -> th.Tensor:
        raise self._no_state("predict_values")

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        raise self._no_state("_predict")


class RecurrentInfoBottleneckEnsembleCnnPolicy(RecurrentInfoBottleneckEnsemblePolicy):
    """:class:`RecurrentInfoBottleneckEnsemblePolicy` with SB3's ``NatureCNN`` per primitive (image observations)."""

    def __init__(self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN, **kwargs: Any):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)


class MultiInputRecurrentInfoBottleneckEnsemblePolicy(RecurrentInfoBottleneckEnsemblePolicy):
    """:class:`RecurrentInfoBottleneckEnsemblePolicy` with SB3's ``CombinedExtractor`` per primitive (Dict observations)."""

    def __init__(self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor, **kwargs: Any):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)


RECURRENT_POLICY_ALIASES: dict[str, type[RecurrentInfoBottleneckEnsemblePolicy]] = {
    "MlpPolicy": RecurrentInfoBottleneckEnsemblePolicy,
    "CnnPolicy": RecurrentInfoBottleneckEnsembleCnnPolicy,
    "MultiInputPolicy": MultiInputRecurrentInfoBottleneckEnsemblePolicy,
    "RecurrentInfoBottleneckEnsemblePolicy": RecurrentInfoBottleneckEnsemblePolicy,
}
