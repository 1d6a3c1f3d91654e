"""SB3's ``ActorCriticPolicy`` entry points of the ensemble policy, for stock SB3 algorithms (``forward``,
``evaluate_actions``, ``get_distribution``, ``_predict``, ``predict_values``).

Stock SB3 cannot store the encoder noise, so through these the encoder is noise-free (``z = mu``) and the log-prob
is the marginal one: PPO's ratio stays exact (docs/DESIGN.md §3).
:class:`~sb3_primitives.common.policies.InfoBottleneckEnsemblePolicy` derives from :class:`StockEntryPoints` and
defines the ensemble's own methods, which these call.
"""

import math
import warnings

import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.type_aliases import PyTorchObs

from sb3_primitives.common.distributions import PrimitiveMixtureDistribution
from sb3_primitives.common.ensemble import PrimitiveOutputs, RecurrentState
from sb3_primitives.common.type_aliases import PrimitiveAction

__all__ = ["StockEntryPoints"]


class StockEntryPoints(ActorCriticPolicy):
    """
    SB3's ``ActorCriticPolicy`` API over the ensemble's :meth:`primitive_forward`, :meth:`distribution_from_outputs`,
    :meth:`act` and :meth:`predict_primitive_values`, which a subclass defines.
    """

    _stock_warning_issued: bool

    def primitive_forward(
        self,
        obs: PyTorchObs,
        noise: th.Tensor | None = None,
        with_values: bool = True,
        states: RecurrentState | None = None,
        episode_starts: th.Tensor | None = None,
        mask: th.Tensor | None = None,
    ) -> PrimitiveOutputs:
        """Run all K primitives on a batch (defined by the ensemble policy)."""
        raise NotImplementedError

    def distribution_from_outputs(
        self, outputs: PrimitiveOutputs, chosen: th.Tensor | None = None
    ) -> PrimitiveMixtureDistribution:
        """The action distribution of the primitives' outputs (defined by the ensemble policy)."""
        raise NotImplementedError

    def act(
        self,
        obs: PyTorchObs,
        deterministic: bool = False,
        with_values: bool = False,
        states: RecurrentState | None = None,
        episode_starts: th.Tensor | None = None,
    ) -> PrimitiveAction:
        """The one way the ensemble acts (defined by the ensemble policy)."""
        raise NotImplementedError

    def predict_primitive_values(
        self, obs: PyTorchObs, states: RecurrentState | None = None, episode_starts: th.Tensor | None = None
    ) -> th.Tensor:
        """``V_k(s)`` of every primitive (defined by the ensemble policy)."""
        raise NotImplementedError

    @staticmethod
    def _check_finite(outputs: PrimitiveOutputs) -> None:
        """Fail fast: a NaN / inf observation or parameter must not be acted on (or trained on) silently."""
        if not math.isfinite((outputs.action_params.sum() + outputs.info_costs.sum()).item()):
            raise ValueError(
                "InfoBottleneckEnsemblePolicy: non-finite decoder outputs or information costs (NaN / inf). The "
                "observation holds NaN / inf, or the parameters became non-finite (check rewards, learning rate; "
                "wrap the env in stable_baselines3.common.vec_env.VecCheckNan to find the step)"
            )

    def _warn_stock(self) -> None:
        if not self._stock_warning_issued:
            self._stock_warning_issued = True
            warnings.warn(
                "InfoBottleneckEnsemblePolicy is trained by an algorithm that does not store the encoder noise: it acts "
                "as a plain gated mixture with z = mu (so PPO's ratio stays exact), without the information terms "
                "(beta_ind, beta_reg) or the reward split. Use sb3_primitives.PPO / sb3_primitives.A2C for those.",
                UserWarning,
                stacklevel=3,
            )

    def forward(self, obs: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """SB3's forward (stock algorithms): noise-free encoder, marginal log-prob. :return: actions, values, log-probs"""
        self._warn_stock()
        outputs = self.primitive_forward(obs, None)
        self._check_finite(outputs)
        distribution = self.distribution_from_outputs(outputs)  # the marginal (mixture / sample) or recomputed argmax
        actions = distribution.get_actions(deterministic=deterministic)
        log_prob = distribution.log_prob(actions)
        actions = actions.reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        assert outputs.values is not None
        return actions, outputs.values.sum(-1, keepdim=True), log_prob

    def evaluate_actions(self, obs: PyTorchObs, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        """SB3's evaluate_actions (stock algorithms): noise-free encoder, marginal log-prob."""
        self._warn_stock()
        outputs = self.primitive_forward(obs, None)
        distribution = self.distribution_from_outputs(outputs)
        assert outputs.values is not None
        return outputs.values.sum(-1, keepdim=True), distribution.log_prob(actions), distribution.entropy()

    def get_distribution(self, obs: PyTorchObs) -> PrimitiveMixtureDistribution:
        """:return: the action distribution with the noise-free encoder ``z = mu``."""
        return self.distribution_from_outputs(self.primitive_forward(obs, None, with_values=False))

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        """Deterministic: ``z = mu`` and ``deterministic_action``'s rule (:meth:`act`). Else: noise, selection, sample."""
        return self.act(observation, deterministic=deterministic).actions

    def predict_values(self, obs: PyTorchObs) -> th.Tensor:
        """:return: ``V = sum_k V_k``, ``(B, 1)``."""
        return self.predict_primitive_values(obs).sum(-1, keepdim=True)
