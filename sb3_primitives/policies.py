"""InfoBottleneckEnsemblePolicy: K information-constrained primitives selected without a meta-controller.

Paper §3.1–3.2 (DESIGN.md §1): primitive k encodes the observation into ``z_k ~ N(mu_k(s), sigma_k(s)^2)``, pays the
information cost ``L_k = KL(N(mu_k, sigma_k^2) || N(0, I))`` and decodes an action distribution ``pi_k(a | z_k)``;
the selection weights are ``alpha = softmax(L / tau)`` (eq. 2). Each primitive also has a value head ``V_k`` for its
share of the reward; SB3 sees ``V = sum_k V_k``.
"""

import math
import warnings
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_primitives.distributions import SELECTION_MODES, PrimitiveMixtureDistribution, n_action_params
from sb3_primitives.ensemble import BatchedLinear, BatchedMLP, StackedExtractor

GATING_MODES = ("information", "learned")
ENCODER_LOG_STD_MIN, ENCODER_LOG_STD_MAX = -10.0, 2.0


class PrimitiveOutputs(NamedTuple):
    """Everything the K primitives compute for a batch (shapes use B = batch, K = primitives, d = latent_dim)."""

    mean: th.Tensor  # (B, K, d) encoder mean
    log_std: th.Tensor  # (B, K, d) encoder log-std (clamped)
    z: th.Tensor  # (B, K, d) encoder sample (z = mean when no noise)
    info_costs: th.Tensor  # (B, K) L_k = KL(p_enc(z_k | s) || N(0, I))
    gate_logits: th.Tensor  # (B, K) L / tau (information gating) or the gate network's logits / tau (learned)
    log_alpha: th.Tensor  # (B, K) log softmax(gate_logits)
    action_params: th.Tensor  # (B, K, P) decoder outputs
    values: th.Tensor | None  # (B, K) V_k


class PrimitiveAction(NamedTuple):
    """What the ensemble did on a batch: the one way it acts (``InfoBottleneckEnsemblePolicy.act``)."""

    actions: th.Tensor  # (B, *action_shape), not clipped
    chosen: th.Tensor  # (B,) the primitive that acted
    log_prob: th.Tensor  # (B,) log-prob of the action as the update sees it (joint with the choice in sample mode)
    alpha: th.Tensor  # (B, K) selection weights
    info_costs: th.Tensor  # (B, K) L_k
    action_params: th.Tensor  # (B, K, P) decoder outputs (logits, or Gaussian means)
    noise: th.Tensor | None  # (B, K, d) encoder noise eps; None when deterministic (z = mu)
    values: th.Tensor | None  # (B, K) V_k, when asked for


class RolloutExtras(NamedTuple):
    """What the primitives algorithms store per step beyond SB3's (actions, values, log_probs)."""

    noise: th.Tensor  # (B, K, d) encoder noise eps
    alpha: th.Tensor  # (B, K)
    chosen: th.Tensor  # (B,) the primitive that acted
    values: th.Tensor  # (B, K) V_k
    info_costs: th.Tensor  # (B, K) L_k


def gaussian_kl(mean: th.Tensor, log_std: th.Tensor) -> th.Tensor:
    """KL(N(mean, exp(log_std)^2) || N(0, I)) summed over the last axis (paper eq. 1)."""
    return 0.5 * (mean.pow(2) + th.exp(2 * log_std) - 1.0 - 2 * log_std).sum(-1)


def _check_positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _check_arch(name: str, value: Any) -> list[int]:
    if value is None:
        return []
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, (int, np.integer)) and v > 0 for v in value):
        raise ValueError(f"{name} must be a list of positive layer sizes, got {value!r}")
    return [int(v) for v in value]


class InfoBottleneckEnsemblePolicy(ActorCriticPolicy):
    """
    Actor-critic policy made of K competing, information-constrained primitives (Goyal et al., ICLR 2020).

    Takes every argument of SB3's ``ActorCriticPolicy``; ``net_arch`` is the network of each primitive (its policy
    trunk before the encoder and its value trunk). With stock ``stable_baselines3.PPO`` / ``A2C`` it trains as a plain
    gated mixture with a noise-free encoder (``z = mu``), so that PPO's ratio stays exact; the information terms, the
    encoder noise and the reward split need ``sb3_primitives.PPO`` / ``A2C``.

    :param observation_space: Observation space
    :param action_space: Action space (Discrete, MultiDiscrete, MultiBinary or Box)
    :param lr_schedule: Learning rate schedule
    :param net_arch: Hidden layers of each primitive's policy and value trunks (SB3 format)
    :param activation_fn: Activation function
    :param ortho_init: Orthogonal initialisation (SB3's gains)
    :param use_sde: Not supported (must be False)
    :param log_std_init: Initial log-std of Gaussian decoders
    :param full_std: Unused (gSDE only)
    :param use_expln: Unused (gSDE only)
    :param squash_output: Unused (gSDE only)
    :param features_extractor_class: Features extractor; each primitive owns one instance
    :param features_extractor_kwargs: Keyword arguments of the features extractor
    :param share_features_extractor: Whether a primitive's policy and value trunks share its extractor
    :param normalize_images: Whether to divide images by 255
    :param optimizer_class: Optimizer class
    :param optimizer_kwargs: Optimizer keyword arguments
    :param n_primitives: Number of primitives K
    :param latent_dim: Size of each primitive's encoder output z_k
    :param selection: ``"mixture"``, ``"sample"`` or ``"argmax"`` (DESIGN.md §1)
    :param temperature: Softmax temperature tau of the selection ``alpha = softmax(L / tau)``
    :param gating: ``"information"`` (the paper) or ``"learned"`` (an explicit gate network over the same primitives:
        the paper's "explicit high-level policy" baseline)
    :param share_primitive_trunk: Share one features extractor across all primitives
    :param decoder_net_arch: Hidden layers of each primitive's decoder ``z_k -> action`` (default: linear decoder)
    :param encoder_log_std_init: Initial bias of the encoder's log-std
    :param encoder_init_gain: Orthogonal gain of the encoder mean layer (with ``ortho_init``); the default 0.01 starts
        every ``L_k`` near 0, so alpha starts uniform
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.Tanh,
        ortho_init: bool = True,
        use_sde: bool = False,
        log_std_init: float = 0.0,
        full_std: bool = True,
        use_expln: bool = False,
        squash_output: bool = False,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        share_features_extractor: bool = True,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_primitives: int = 4,
        latent_dim: int = 16,
        selection: str = "mixture",
        temperature: float = 1.0,
        gating: str = "information",
        share_primitive_trunk: bool = False,
        decoder_net_arch: list[int] | None = None,
        encoder_log_std_init: float = 0.0,
        encoder_init_gain: float = 0.01,
    ):
        # Attributes used by _build, which ActorCriticPolicy.__init__ calls: set them first.
        self.n_primitives = _check_positive_int("n_primitives", n_primitives)
        self.latent_dim = _check_positive_int("latent_dim", latent_dim)
        if selection not in SELECTION_MODES:
            raise ValueError(f"selection must be one of {SELECTION_MODES}, got {selection!r}")
        if gating not in GATING_MODES:
            raise ValueError(f"gating must be one of {GATING_MODES}, got {gating!r}")
        if isinstance(temperature, bool) or not isinstance(temperature, (int, float)) or not math.isfinite(temperature):
            raise ValueError(f"temperature must be a finite number > 0, got {temperature!r}")
        if temperature <= 0:
            raise ValueError(f"temperature must be > 0, got {temperature!r}")
        if use_sde:
            raise ValueError("use_sde=True is not supported by InfoBottleneckEnsemblePolicy: use use_sde=False")
        if isinstance(action_space, (spaces.Dict, spaces.Tuple)):
            raise TypeError(
                f"action_space must be Discrete, MultiDiscrete, MultiBinary or Box, got {type(action_space).__name__}"
            )
        n_action_params(action_space)  # raises TypeError for anything else
        self.selection = selection
        self.temperature = float(temperature)
        self.gating = gating
        self.share_primitive_trunk = bool(share_primitive_trunk)
        self.decoder_net_arch = _check_arch("decoder_net_arch", decoder_net_arch)
        self.encoder_log_std_init = float(encoder_log_std_init)
        if (
            isinstance(encoder_init_gain, bool)
            or not isinstance(encoder_init_gain, (int, float))
            or not (math.isfinite(encoder_init_gain) and encoder_init_gain > 0)
        ):
            raise ValueError(f"encoder_init_gain must be a finite number > 0, got {encoder_init_gain!r}")
        self.encoder_init_gain = float(encoder_init_gain)
        self._stock_warning_issued = False
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=net_arch,
            activation_fn=activation_fn,
            ortho_init=ortho_init,
            use_sde=False,
            log_std_init=log_std_init,
            full_std=full_std,
            use_expln=use_expln,
            squash_output=squash_output,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            share_features_extractor=share_features_extractor,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                share_features_extractor=self.share_features_extractor,  # omitted by SB3's ActorCriticPolicy
                n_primitives=self.n_primitives,
                latent_dim=self.latent_dim,
                selection=self.selection,
                temperature=self.temperature,
                gating=self.gating,
                share_primitive_trunk=self.share_primitive_trunk,
                decoder_net_arch=self.decoder_net_arch,
                encoder_log_std_init=self.encoder_log_std_init,
                encoder_init_gain=self.encoder_init_gain,
            )
        )
        return data

    # --- construction ------------------------------------------------------------------------------------------
    def _arch(self) -> tuple[list[int], list[int]]:
        net_arch = self.net_arch
        if isinstance(net_arch, dict):
            return _check_arch("net_arch['pi']", net_arch.get("pi", [])), _check_arch("net_arch['vf']", net_arch.get("vf", []))
        arch = _check_arch("net_arch", net_arch)
        return arch, arch

    def _build(self, lr_schedule: Schedule) -> None:
        k, d = self.n_primitives, self.latent_dim
        pi_arch, vf_arch = self._arch()
        # One extractor instance per primitive (x2 when policy and value do not share it); one in total with a shared
        # trunk. The extractors made by ActorCriticPolicy.__init__ are replaced by the stacked module.
        n_trunks = 1 if self.share_primitive_trunk else k
        self.n_extractors = n_trunks * (1 if self.share_features_extractor else 2)
        self.features_extractor = StackedExtractor(self.make_features_extractor, self.n_extractors)
        self.pi_features_extractor = self.vf_features_extractor = self.features_extractor
        features_dim = self.features_extractor.features_dim
        self.features_dim = features_dim

        self.pi_net = BatchedMLP(k, features_dim, pi_arch, self.activation_fn)
        self.vf_net = BatchedMLP(k, features_dim, vf_arch, self.activation_fn)
        self.encoder_mean = BatchedLinear(k, self.pi_net.out_features, d)
        self.encoder_log_std = BatchedLinear(k, self.pi_net.out_features, d)
        self.decoder_net = BatchedMLP(k, d, self.decoder_net_arch, self.activation_fn)
        self.action_net = BatchedLinear(k, self.decoder_net.out_features, n_action_params(self.action_space))
        self.value_net = BatchedLinear(k, self.vf_net.out_features, 1)
        if isinstance(self.action_space, spaces.Box):
            self.log_std = nn.Parameter(th.full((k, n_action_params(self.action_space)), float(self.log_std_init)))
        if self.gating == "learned":
            self.gate_extractor = StackedExtractor(self.make_features_extractor, 1)
            self.gate_net = BatchedMLP(1, features_dim, pi_arch, self.activation_fn)
            self.gate_head = BatchedLinear(1, self.gate_net.out_features, k)
        self.action_dist = PrimitiveMixtureDistribution(self.action_space, self.selection)

        if self.ortho_init:
            gain = float(np.sqrt(2))
            extractors = [self.features_extractor] + ([self.gate_extractor] if self.gating == "learned" else [])
            for module in extractors:
                module.reset_parameters(gain)
            for module in [self.pi_net, self.vf_net, self.decoder_net] + ([self.gate_net] if self.gating == "learned" else []):
                module.reset_parameters(gain)
            self.encoder_mean.reset_parameters(self.encoder_init_gain)  # small: L_k ~ 0, alpha starts uniform
            self.encoder_log_std.reset_parameters(0.01)
            self.action_net.reset_parameters(0.01)
            self.value_net.reset_parameters(1.0)
            if self.gating == "learned":
                self.gate_head.reset_parameters(0.01)
        with th.no_grad():
            self.encoder_log_std.bias.fill_(self.encoder_log_std_init)

        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

    # --- the batched forward pass ------------------------------------------------------------------------------
    def _features(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """:return: policy and value features, each ``(K, B, F)`` or ``(B, F)`` when the trunk is shared."""
        preprocessed = preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images)
        features = self.features_extractor(preprocessed)  # (n_extractors, B, F)
        if self.share_features_extractor:
            pi_features = vf_features = features
        else:
            half = self.n_extractors // 2
            pi_features, vf_features = features[:half], features[half:]
        if self.share_primitive_trunk:
            return pi_features[0], vf_features[0]
        return pi_features, vf_features

    def _values_from_features(self, vf_features: th.Tensor) -> th.Tensor:
        return self.value_net(self.vf_net(vf_features)).squeeze(-1).transpose(0, 1)  # (B, K)

    def _gate_logits(self, obs: PyTorchObs, info_costs: th.Tensor) -> th.Tensor:
        if self.gating == "information":
            return info_costs / self.temperature  # paper eq. 2: alpha = softmax(L)
        preprocessed = preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images)
        logits = self.gate_head(self.gate_net(self.gate_extractor(preprocessed)[0]))  # (1, B, K)
        return logits[0] / self.temperature

    def primitive_forward(self, obs: PyTorchObs, noise: th.Tensor | None = None, with_values: bool = True) -> PrimitiveOutputs:
        """
        Run all K primitives on a batch.

        :param obs: Observation tensor (or dict of tensors)
        :param noise: Encoder noise ``eps`` of shape ``(B, K, d)``; None for the noise-free encoder ``z = mu``
        :param with_values: Also compute the value heads
        :return: The primitives' outputs
        """
        pi_features, vf_features = self._features(obs)
        latent = self.pi_net(pi_features)  # (K, B, H)
        mean = self.encoder_mean(latent).transpose(0, 1)  # (B, K, d)
        log_std = self.encoder_log_std(latent).transpose(0, 1).clamp(ENCODER_LOG_STD_MIN, ENCODER_LOG_STD_MAX)
        z = mean if noise is None else mean + th.exp(log_std) * noise  # reparameterised sample
        info_costs = gaussian_kl(mean, log_std)
        gate_logits = self._gate_logits(obs, info_costs)
        action_params = self.action_net(self.decoder_net(z.transpose(0, 1))).transpose(0, 1)  # (B, K, P)
        values = self._values_from_features(vf_features) if with_values else None
        return PrimitiveOutputs(
            mean, log_std, z, info_costs, gate_logits, th.log_softmax(gate_logits, dim=-1), action_params, values
        )

    def distribution_from_outputs(
        self, outputs: PrimitiveOutputs, chosen: th.Tensor | None = None
    ) -> PrimitiveMixtureDistribution:
        """
        :param outputs: The primitives' outputs
        :param chosen: The acting primitive, if known: the distribution of the pair (k, a) (``sample`` / ``argmax``)
        :return: A new distribution object (never shared between calls)
        """
        return PrimitiveMixtureDistribution(self.action_space, self.selection).proba_distribution(
            outputs.action_params, outputs.log_alpha, getattr(self, "log_std", None), chosen=chosen
        )

    def sample_noise(self, batch_size: int) -> th.Tensor:
        """:return: encoder noise ``eps ~ N(0, I)`` of shape ``(batch_size, K, latent_dim)``."""
        return th.randn(batch_size, self.n_primitives, self.latent_dim, device=self.device)

    def _batch_size(self, obs: PyTorchObs) -> int:
        if isinstance(obs, dict):
            return next(iter(obs.values())).shape[0]
        return obs.shape[0]

    def act(self, obs: PyTorchObs, deterministic: bool = False, with_values: bool = False) -> PrimitiveAction:
        """
        The one way the ensemble acts (rollouts, ``predict``, usage evaluation, videos, success evaluation).

        Deterministic: ``z = mu``, the most informed primitive (``argmax alpha``) acts with its mode. Otherwise fresh
        encoder noise, a primitive selected as in training (mixture / sample / argmax) and a sampled action.

        :param obs: Observation tensor (or dict of tensors), batch first
        :param deterministic: Noise-free encoder, argmax selection, the acting primitive's mode
        :param with_values: Also compute ``V_k``
        :return: actions, acting primitive, log-prob, alpha, information costs, decoder outputs, noise, values
        """
        noise = None if deterministic else self.sample_noise(self._batch_size(obs))
        outputs = self.primitive_forward(obs, noise, with_values=with_values)
        distribution = self.distribution_from_outputs(outputs)
        actions, chosen = distribution.act(deterministic)
        log_prob = self.distribution_from_outputs(outputs, chosen=chosen).log_prob(actions)
        actions = actions.reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        return PrimitiveAction(
            actions,
            chosen,
            log_prob,
            outputs.log_alpha.exp(),
            outputs.info_costs,
            outputs.action_params,
            noise,
            outputs.values,
        )

    # --- used by sb3_primitives.PPO / A2C ------------------------------------------------------------------------
    def rollout_step(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor, th.Tensor, RolloutExtras]:
        """
        Act with fresh encoder noise and return what the rollout buffer stores.

        :param obs: Observation
        :return: actions, total values ``(B, 1)``, log-probs ``(B,)`` and the per-primitive extras
        """
        step = self.act(obs, deterministic=False, with_values=True)
        assert step.noise is not None and step.values is not None
        extras = RolloutExtras(step.noise, step.alpha, step.chosen, step.values, step.info_costs)
        return step.actions, step.values.sum(-1, keepdim=True), step.log_prob, extras

    def evaluate_primitives(
        self, obs: PyTorchObs, actions: th.Tensor, noise: th.Tensor, chosen: th.Tensor
    ) -> tuple[PrimitiveOutputs, PrimitiveMixtureDistribution, th.Tensor]:
        """
        Re-evaluate stored actions with the stored noise and choice (``z = mu_new + sigma_new * eps_old``).

        :return: the outputs, the distribution and ``log pi_k(a)`` for every primitive ``(B, K)``
        """
        outputs = self.primitive_forward(obs, noise)
        distribution = self.distribution_from_outputs(outputs, chosen=chosen)
        return outputs, distribution, distribution.primitive_log_prob(actions)

    def predict_primitive_values(self, obs: PyTorchObs) -> th.Tensor:
        """:return: ``V_k(s)`` of every primitive, ``(B, K)``."""
        _, vf_features = self._features(obs)
        return self._values_from_features(vf_features)

    def primitive_weights(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """:return: the information costs ``L_k`` and the selection weights ``alpha``, each ``(B, K)``."""
        outputs = self.primitive_forward(obs, None, with_values=False)
        return outputs.info_costs, outputs.log_alpha.exp()

    # --- SB3's ActorCriticPolicy API -----------------------------------------------------------------------------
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
        """Deterministic: ``z = mu``, the most informed primitive acts with its mode. Else: noise, selection, sample."""
        return self.act(observation, deterministic=deterministic).actions

    def predict_primitive(
        self, observation: np.ndarray | dict[str, np.ndarray], deterministic: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        ``predict`` that also says which primitive acted and with which weights (SB3 2.9.2's ``BasePolicy.predict``
        line order, through :meth:`act`).

        :param observation: The observation (batched, or one observation)
        :param deterministic: As in ``predict``
        :return: the actions (clipped to a Box), the acting primitive ``(n,)`` and alpha ``(n, K)``
        """
        # Switch to eval mode (this affects batch norm / dropout)
        self.set_training_mode(False)
        obs_tensor, vectorized_env = self.obs_to_tensor(observation)
        with th.no_grad():
            step = self.act(obs_tensor, deterministic=deterministic)
        # Convert to numpy, and reshape to the original action shape
        actions = step.actions.cpu().numpy().reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        if isinstance(self.action_space, spaces.Box):
            # Actions could be on arbitrary scale, so clip the actions to avoid out of bound error
            actions = np.clip(actions, self.action_space.low, self.action_space.high)
        chosen, alpha = step.chosen.cpu().numpy().reshape(-1), step.alpha.cpu().numpy()
        # Remove batch dimension if needed
        if not vectorized_env:
            actions = actions.squeeze(axis=0)
        return actions, chosen, alpha

    def predict_values(self, obs: PyTorchObs) -> th.Tensor:
        """:return: ``V = sum_k V_k``, ``(B, 1)``."""
        return self.predict_primitive_values(obs).sum(-1, keepdim=True)


class InfoBottleneckEnsembleCnnPolicy(InfoBottleneckEnsemblePolicy):
    """``InfoBottleneckEnsemblePolicy`` with SB3's ``NatureCNN`` per primitive (``CnnPolicy``)."""

    def __init__(self, *args, features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN, **kwargs):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)


class MultiInputInfoBottleneckEnsemblePolicy(InfoBottleneckEnsemblePolicy):
    """``InfoBottleneckEnsemblePolicy`` with SB3's ``CombinedExtractor`` per primitive (``MultiInputPolicy``)."""

    def __init__(self, *args, features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor, **kwargs):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)


MlpPolicy = InfoBottleneckEnsemblePolicy
CnnPolicy = InfoBottleneckEnsembleCnnPolicy
MultiInputPolicy = MultiInputInfoBottleneckEnsemblePolicy

POLICY_ALIASES: dict[str, type[InfoBottleneckEnsemblePolicy]] = {
    "MlpPolicy": InfoBottleneckEnsemblePolicy,
    "CnnPolicy": InfoBottleneckEnsembleCnnPolicy,
    "MultiInputPolicy": MultiInputInfoBottleneckEnsemblePolicy,
    "InfoBottleneckEnsemblePolicy": InfoBottleneckEnsemblePolicy,
}
