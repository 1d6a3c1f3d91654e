"""InfoBottleneckEnsemblePolicy: K information-constrained primitives selected without a meta-controller.

Paper §3.1–3.2 (docs/DESIGN.md §1): primitive k encodes the observation into
``z_k ~ N(mu_k(s), sigma_k(s)^2)``, pays the information cost ``L_k = KL(N(mu_k, sigma_k^2) || N(0, I))`` and decodes
an action distribution ``pi_k(a | z_k)``; the selection weights are ``alpha = softmax(L / tau)`` (eq. 2). Each primitive
also has a value head ``V_k`` for its share of the reward; SB3 sees ``V = sum_k V_k``.

The networks are one module, :class:`~sb3_primitives.common.ensemble.PrimitiveEnsemble` (``policy.ensemble``); this class is
the SB3 adapter around it: option checks, ``_build``, SB3's ``ActorCriticPolicy`` API, and :meth:`act`, the one way
the ensemble acts (rollouts, ``predict``, usage evaluation, videos, success evaluation).
"""

import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_primitives.common.checks import OptionError, check_bool, check_choice, check_float, check_int, check_int_list
from sb3_primitives.common.distributions import (
    DETERMINISTIC_ACTIONS,
    SELECTION_MODES,
    PrimitiveMixtureDistribution,
    n_action_params,
)
from sb3_primitives.common.ensemble import (
    ENCODER_LOG_STD_CLAMPS,
    ENCODER_LOG_STD_MAX,
    ENCODER_LOG_STD_MIN,
    ENCODER_MEANS,
    GATING_MODES,
    INFORMATION_COSTS,
    SELECTION_GRADIENTS,
    VALUE_INPUTS,
    PrimitiveAxis,
    PrimitiveEnsemble,
    PrimitiveOutputs,
    RecurrentState,
    SequenceInputs,
    gaussian_kl,
)
from sb3_primitives.common.legacy import _convert_v0_1_0, is_v0_1_0_state_dict
from sb3_primitives.common.stock_api import StockEntryPoints
from sb3_primitives.common.type_aliases import PrimitiveAction, RolloutExtras

__all__ = [
    "ENCODER_LOG_STD_MAX",
    "ENCODER_LOG_STD_MIN",
    "GATING_MODES",
    "POLICY_ALIASES",
    "InfoBottleneckEnsembleCnnPolicy",
    "InfoBottleneckEnsemblePolicy",
    "MultiInputInfoBottleneckEnsemblePolicy",
    "PrimitiveAction",
    "PrimitiveOutputs",
    "RolloutExtras",
    "gaussian_kl",
    "is_v0_1_0_state_dict",
]

_SB3_EXTRACTORS = ("features_extractor", "pi_features_extractor", "vf_features_extractor")
DEFAULT_LATENT_DIM = 16  # latent_dim=None with a linear mean layer


class InfoBottleneckEnsemblePolicy(StockEntryPoints):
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
    :param latent_dim: Size of each primitive's encoder output z_k (the paper's MiniGrid value net reads 320 = 64 + 256
        inputs, appendix C, i.e. z of size 64). None: the policy trunk's width with ``encoder_mean="trunk"``, else 16
    :param selection: ``"mixture"``, ``"sample"`` or ``"argmax"`` (docs/DESIGN.md §1)
    :param temperature: Softmax temperature tau of the selection ``alpha = softmax(L / tau)``, or ``"auto"``: tau is
        set before every rollout so that the mean entropy of alpha over the previous rollout's states is
        ``target_alpha_entropy * ln K`` (docs/DESIGN.md §1)
    :param gating: ``"information"`` (the paper) or ``"learned"`` (an explicit gate network over the same primitives:
        the paper's "explicit high-level policy" baseline)
    :param share_primitive_trunk: Share one features extractor across all primitives
    :param decoder_net_arch: Hidden layers of each primitive's decoder ``z_k -> action`` (default: linear decoder)
    :param encoder_log_std_init: Initial bias of the encoder's log-std (default -3: the state's signal in ``z``
        dominates its noise from the start; README "Learning efficiency")
    :param encoder_init_gain: Orthogonal gain of the linear mean layer (``encoder_mean="linear"``, with ``ortho_init``);
        the default 0.01 starts every ``L_k`` near 0 (alpha uniform), but with the action head's 0.01 the product of the
        two learns slowly at small budgets
    :param value_input: What each primitive's value trunk reads: ``"features"`` (as SB3's critic) or
        ``"features_and_latent"`` (``[features, mu_k]``, the paper's MiniGrid value net, appendix C)
    :param encoder_mean: ``"trunk"`` (the policy trunk's last hidden layer is ``mu_k``, so ``latent_dim`` is its width;
        the encoder layer gives the log-std only: one primitive without information terms is SB3's policy plus the
        encoder noise), ``"linear"`` (a linear layer on the trunk gives a ``latent_dim``-sized ``mu_k``) or ``"auto"``
        (default: ``"trunk"`` unless ``latent_dim`` is given or the policy trunk has no hidden layer; docs/DESIGN.md §1)
    :param information_cost: ``L_k`` is the encoder's KL per latent dimension (``"mean"``, default) or summed over the
        dimensions (``"sum"``, eq. 1 as written: the 0.2 behaviour); selection and information terms use the same
        ``L_k``. ``"mean"`` keeps the selection's sharpness and the beta terms independent of ``latent_dim``
    :param encoder_log_std_max: Upper clamp of the encoder's log-std, at most ``ENCODER_LOG_STD_MAX`` = 2. None
        (default): ``encoder_log_std_init``, so the encoder noise never grows above its initial scale (the information
        terms can then lower ``L_k`` only through the mean; docs/DESIGN.md §1)
    :param target_alpha_entropy: With ``temperature="auto"``: the selection's target mean entropy, as a fraction of
        ``ln K`` in (0, 1) (0.2: for K=2, mean max alpha about 0.97)
    :param target_alpha_entropy_warmup: With ``temperature="auto"``: the share of the training (``learn``'s
        progress) over which the target falls linearly from ``ln K`` (uniform alpha) to ``target_alpha_entropy``
    :param encoder_log_std_clamp: ``"hard"`` (the log-std is clamped at ``encoder_log_std_max``: above it no
        gradient reaches the encoder's log-std layer) or ``"soft"`` (``max - softplus(max - raw)``)
    :param selection_gradient: ``"full"`` or ``"encoder"``: what the selection's gradient reaches (``PrimitiveEnsemble``)
    :param deterministic_action: The deterministic action (``predict(deterministic=True)``, ``act``) of a Box action
        space: ``"argmax"`` (default: the Gaussian mean of the primitive with the largest alpha), ``"mean"`` (the
        mixture's mean ``sum_k alpha_k mu_k``) or ``"mode"`` (the mixture's mode: mean-shift from every ``mu_k``,
        the densest point visited; ``PrimitiveMixtureDistribution.mixture_mode``). The encoder is noise-free
        (``z = mu``) under every rule, and the acting primitive reported is ``argmax alpha`` under every rule. With
        ``selection="argmax"`` every rule is ``"argmax"`` (the acting law is that primitive's alone); Discrete,
        MultiDiscrete and MultiBinary action spaces always use ``"argmax"`` (the option is accepted and ignored there;
        docs/DESIGN.md §1)
    """

    recurrent: bool = False  # RecurrentInfoBottleneckEnsemblePolicy: True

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
        latent_dim: int | None = None,
        selection: str = "mixture",
        temperature: float | str = 1.0,
        gating: str = "information",
        share_primitive_trunk: bool = False,
        decoder_net_arch: list[int] | None = None,
        encoder_log_std_init: float = -3.0,
        encoder_init_gain: float = 0.01,
        value_input: str = "features",
        encoder_mean: str = "auto",
        information_cost: str = "mean",
        encoder_log_std_max: float | None = None,
        target_alpha_entropy: float = 0.2,
        target_alpha_entropy_warmup: float = 0.0,
        encoder_log_std_clamp: str = "hard",
        selection_gradient: str = "full",
        deterministic_action: str = "argmax",
    ):
        # Attributes used by _build, which ActorCriticPolicy.__init__ calls: set them first.
        self.n_primitives = check_int("n_primitives", n_primitives, minimum=1)
        # "auto" and latent_dim=None are resolved in _build, when the policy trunk's architecture is known
        self.encoder_mean = check_choice("encoder_mean", encoder_mean, ("auto", *ENCODER_MEANS))
        self.latent_dim = check_int("latent_dim", latent_dim, minimum=1) if latent_dim is not None else 0
        self.information_cost = check_choice("information_cost", information_cost, INFORMATION_COSTS)
        self.selection = check_choice("selection", selection, SELECTION_MODES)
        self.deterministic_action = check_choice("deterministic_action", deterministic_action, DETERMINISTIC_ACTIONS)
        self.gating = check_choice("gating", gating, GATING_MODES)
        if temperature == "auto":
            self.temperature: float | str = "auto"
        elif isinstance(temperature, str):
            raise OptionError(f"temperature must be a positive number or 'auto', got {temperature!r}")
        else:
            self.temperature = check_float("temperature", temperature, minimum=0.0, min_inclusive=False)
        self.selection_gradient = check_choice("selection_gradient", selection_gradient, SELECTION_GRADIENTS)
        self.target_alpha_entropy_warmup = check_float(
            "target_alpha_entropy_warmup", target_alpha_entropy_warmup, minimum=0.0, maximum=1.0
        )
        self.encoder_log_std_clamp = check_choice("encoder_log_std_clamp", encoder_log_std_clamp, ENCODER_LOG_STD_CLAMPS)
        self.target_alpha_entropy = check_float(
            "target_alpha_entropy", target_alpha_entropy, minimum=0.0, maximum=1.0, min_inclusive=False, max_inclusive=False
        )
        if use_sde:
            raise OptionError("use_sde=True is not supported by InfoBottleneckEnsemblePolicy: use use_sde=False")
        if isinstance(action_space, (spaces.Dict, spaces.Tuple)):
            raise TypeError(
                f"action_space must be Discrete, MultiDiscrete, MultiBinary or Box, got {type(action_space).__name__}"
            )
        n_action_params(action_space)  # raises TypeError for anything else
        self.share_primitive_trunk = check_bool("share_primitive_trunk", share_primitive_trunk)
        check_bool("share_features_extractor", share_features_extractor)
        check_bool("ortho_init", ortho_init)
        self.decoder_net_arch = check_int_list("decoder_net_arch", decoder_net_arch, minimum=1, allow_none=True)
        if encoder_log_std_max is not None:
            encoder_log_std_max = check_float(
                "encoder_log_std_max",
                encoder_log_std_max,
                minimum=ENCODER_LOG_STD_MIN,
                maximum=ENCODER_LOG_STD_MAX,
                min_inclusive=False,
            )
        # An initial log-std outside the clamp would get no gradient: the bottleneck would never learn.
        self.encoder_log_std_init = check_float(
            "encoder_log_std_init",
            encoder_log_std_init,
            minimum=ENCODER_LOG_STD_MIN,
            maximum=ENCODER_LOG_STD_MAX if encoder_log_std_max is None else encoder_log_std_max,
        )
        # None: the noise never grows above its initial scale (docs/DESIGN.md §1)
        self.encoder_log_std_max = self.encoder_log_std_init if encoder_log_std_max is None else encoder_log_std_max
        self.encoder_init_gain = check_float("encoder_init_gain", encoder_init_gain, minimum=0.0, min_inclusive=False)
        self.value_input = check_choice("value_input", value_input, VALUE_INPUTS)
        check_float("log_std_init", log_std_init)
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
                value_input=self.value_input,
                encoder_mean=self.encoder_mean,
                information_cost=self.information_cost,
                encoder_log_std_max=self.encoder_log_std_max,
                target_alpha_entropy=self.target_alpha_entropy,
                target_alpha_entropy_warmup=self.target_alpha_entropy_warmup,
                encoder_log_std_clamp=self.encoder_log_std_clamp,
                selection_gradient=self.selection_gradient,
                deterministic_action=self.deterministic_action,
            )
        )
        return data

    # --- construction ------------------------------------------------------------------------------------------
    def _arch(self) -> tuple[list[int], list[int]]:
        net_arch = self.net_arch
        if isinstance(net_arch, dict):
            unknown = sorted(set(net_arch) - {"pi", "vf"})
            if unknown:
                raise OptionError(f"net_arch as a dict may only have the keys 'pi' and 'vf', got {unknown}")
            pi = check_int_list("net_arch['pi']", net_arch.get("pi", []), minimum=1, allow_none=True)
            return pi, check_int_list("net_arch['vf']", net_arch.get("vf", []), minimum=1, allow_none=True)
        arch = check_int_list("net_arch", net_arch, minimum=1, allow_none=True)
        return arch, arch

    def _ensemble_kwargs(self) -> dict[str, Any]:
        """:return: the ensemble's constructor arguments (a subclass adds its own)."""
        pi_arch, vf_arch = self._arch()
        if self.encoder_mean == "auto":  # the trunk's last layer, unless a latent size is asked for (or no trunk)
            self.encoder_mean = "trunk" if not self.latent_dim and pi_arch else "linear"
        if not self.latent_dim:  # latent_dim=None
            self.latent_dim = pi_arch[-1] if self.encoder_mean == "trunk" and pi_arch else DEFAULT_LATENT_DIM
        return dict(
            make_extractor=self.make_features_extractor,
            n_primitives=self.n_primitives,
            latent_dim=self.latent_dim,
            n_action_params=n_action_params(self.action_space),
            gaussian_actions=isinstance(self.action_space, spaces.Box),
            pi_arch=pi_arch,
            vf_arch=vf_arch,
            activation_fn=self.activation_fn,
            share_features_extractor=self.share_features_extractor,
            share_primitive_trunk=self.share_primitive_trunk,
            decoder_arch=self.decoder_net_arch,
            gating=self.gating,
            temperature=self.temperature,
            ortho_init=self.ortho_init,
            log_std_init=self.log_std_init,
            encoder_log_std_init=self.encoder_log_std_init,
            encoder_init_gain=self.encoder_init_gain,
            value_input=self.value_input,
            encoder_mean=self.encoder_mean,
            information_cost=self.information_cost,
            encoder_log_std_max=self.encoder_log_std_max,
            encoder_log_std_clamp=self.encoder_log_std_clamp,
            selection_gradient=self.selection_gradient,
        )

    def _make_ensemble(self) -> PrimitiveEnsemble:
        return PrimitiveEnsemble(**self._ensemble_kwargs())

    def _build(self, lr_schedule: Schedule) -> None:
        self.ensemble = self._make_ensemble()
        # The extractors ActorCriticPolicy.__init__ made are replaced by the ensemble's (the properties below).
        for name in _SB3_EXTRACTORS:
            self._modules.pop(name, None)
            self.__dict__.pop("_sb3_" + name, None)
        self.features_dim = self.ensemble.features_dim
        self.action_dist = PrimitiveMixtureDistribution(self.action_space, self.selection, self.deterministic_action)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

    # SB3's attribute names for the extractors (features_extractor, pi_ / vf_features_extractor) are properties
    # returning the ensemble's stacked extractor: see _sb3_extractor_property below the class.

    # override: a read-only view of the ensemble's parameter, where SB3's _build (replaced here) assigns an attribute
    @property
    def log_std(self) -> nn.Parameter:  # type: ignore[override]
        """Gaussian action log-std per primitive ``(K, action_dim)`` (Box actions only)."""
        return self.ensemble.log_std

    def primitive_axes(self) -> dict[str, PrimitiveAxis | None]:
        """:return: for every ``state_dict`` key of the policy, where its primitives are (``PrimitiveEnsemble``)."""
        return {"ensemble." + key: axis for key, axis in self.ensemble.primitive_axes().items()}

    def load_state_dict(self, state_dict: Any, strict: bool = True, assign: bool = False) -> Any:
        """``nn.Module.load_state_dict``; a state dict saved by sb3-primitives 0.1.0 is converted (with a warning)."""
        if is_v0_1_0_state_dict(state_dict):
            warnings.warn(
                "loading parameters saved by sb3-primitives 0.1.0: converted to this version's layout; "
                "save the model again to store the new layout",
                UserWarning,
                stacklevel=2,
            )
            try:
                state_dict = _convert_v0_1_0(dict(state_dict), self.ensemble.fused_trunks)
            except KeyError as error:
                raise ValueError(
                    f"cannot convert these 0.1.0 parameters (missing {error}); load the model with "
                    "sb3-primitives 0.1.0 and save its policy_kwargs and parameters with model.get_parameters()"
                ) from error
        return super().load_state_dict(state_dict, strict=strict, assign=assign)

    # --- the batched forward pass ------------------------------------------------------------------------------
    def primitive_forward(
        self,
        obs: PyTorchObs,
        noise: th.Tensor | None = None,
        with_values: bool = True,
        states: RecurrentState | None = None,
        episode_starts: th.Tensor | None = None,
        mask: th.Tensor | None = None,
    ) -> PrimitiveOutputs:
        """
        Run all K primitives on a batch (:meth:`PrimitiveEnsemble.forward` on the preprocessed observation).

        :param obs: Observation tensor (or dict of tensors)
        :param noise: Encoder noise ``eps`` of shape ``(B, K, d)``; None for the noise-free encoder ``z = mu``
        :param with_values: Also compute the value heads
        :param states: Recurrent policies: the cells' states before this batch
        :param episode_starts: Recurrent policies: which envs start an episode (the states are reset there)
        :param mask: Recurrent policies: a minibatch of padded sequences (``SequenceInputs.mask``)
        :return: The primitives' outputs
        """
        preprocessed = preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images)
        return self.ensemble(preprocessed, noise, with_values, states, episode_starts, mask)

    def distribution_from_outputs(
        self, outputs: PrimitiveOutputs, chosen: th.Tensor | None = None
    ) -> PrimitiveMixtureDistribution:
        """
        :param outputs: The primitives' outputs
        :param chosen: The acting primitive, if known: the distribution of the pair (k, a) (``sample`` / ``argmax``)
        :return: A new distribution object (never shared between calls)
        """
        log_std = self.ensemble.log_std if isinstance(self.action_space, spaces.Box) else None
        distribution = PrimitiveMixtureDistribution(self.action_space, self.selection, self.deterministic_action)
        return distribution.proba_distribution(
            outputs.action_params, outputs.log_alpha, log_std, chosen=chosen
        )

    def initial_state(self, n_envs: int) -> RecurrentState | None:
        """:return: the states to start ``n_envs`` episodes from: None (recurrent policies: zeros)."""
        return None

    def sample_noise(self, batch_size: int) -> th.Tensor:
        """:return: encoder noise ``eps ~ N(0, I)`` of shape ``(batch_size, K, latent_dim)``."""
        device = self.ensemble.encoder.bias.device  # (SB3's self.device walks every parameter: once per step adds up)
        return th.randn(batch_size, self.n_primitives, self.latent_dim, device=device)

    def _batch_size(self, obs: PyTorchObs) -> int:
        if isinstance(obs, dict):
            return next(iter(obs.values())).shape[0]
        return obs.shape[0]

    def act(
        self,
        obs: PyTorchObs,
        deterministic: bool = False,
        with_values: bool = False,
        states: RecurrentState | None = None,
        episode_starts: th.Tensor | None = None,
    ) -> PrimitiveAction:
        """
        The one way the ensemble acts (rollouts, ``predict``, usage evaluation, videos, success evaluation).

        Deterministic: ``z = mu``, the most informed primitive (``argmax alpha``) acts with its mode (Box: the rule
        ``deterministic_action``, the mixture's mean or mode; ``chosen`` is still ``argmax alpha``). Otherwise fresh
        encoder noise, a primitive selected as in training (mixture / sample / argmax) and a sampled action.

        :param obs: Observation tensor (or dict of tensors), batch first
        :param deterministic: Noise-free encoder, argmax selection, the acting primitive's mode
        :param with_values: Also compute ``V_k``
        :param states: Recurrent policies: the cells' states before this step, ``(n_cells, B, H)`` each
        :param episode_starts: Recurrent policies: ``(B,)``, 1 where an episode starts (the states are reset there)
        :return: actions, acting primitive, log-prob, alpha, information costs, decoder outputs, noise, values, and
            the new states (recurrent policies)
        :raises ValueError: on non-finite decoder outputs or information costs
        """
        noise = None if deterministic else self.sample_noise(self._batch_size(obs))
        outputs = self.primitive_forward(obs, noise, with_values, states, episode_starts)
        self._check_finite(outputs)
        distribution = self.distribution_from_outputs(outputs)
        actions, chosen = distribution.act(deterministic)
        log_prob = distribution.log_prob_with_choice(actions, chosen)
        actions = actions.reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        alpha = outputs.log_alpha.exp()
        return PrimitiveAction(
            actions, chosen, log_prob, alpha, outputs.info_costs, outputs.action_params, noise, outputs.values, outputs.states
        )

    # --- used by sb3_primitives.PPO / A2C ------------------------------------------------------------------------
    def rollout_step(
        self, obs: PyTorchObs, states: RecurrentState | None = None, episode_starts: th.Tensor | None = None
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor, RolloutExtras]:
        """
        Act with fresh encoder noise and return what the rollout buffer stores.

        :param obs: Observation
        :param states: Recurrent policies: the cells' states before this step
        :param episode_starts: Recurrent policies: where an episode starts
        :return: actions, total values ``(B, 1)``, log-probs ``(B,)`` and the per-primitive extras (with the new states)
        """
        step = self.act(obs, deterministic=False, with_values=True, states=states, episode_starts=episode_starts)
        assert step.noise is not None and step.values is not None
        extras = RolloutExtras(step.noise, step.alpha, step.chosen, step.values, step.info_costs, step.states)
        return step.actions, step.values.sum(-1, keepdim=True), step.log_prob, extras

    def evaluate_primitives(
        self,
        obs: PyTorchObs,
        actions: th.Tensor,
        noise: th.Tensor,
        chosen: th.Tensor,
        sequence: SequenceInputs | None = None,
    ) -> tuple[PrimitiveOutputs, PrimitiveMixtureDistribution, th.Tensor]:
        """
        Re-evaluate stored actions with the stored noise and choice (``z = mu_new + sigma_new * eps_old``).

        :param sequence: Recurrent policies: where the minibatch's steps sit in padded sequences
        :return: the outputs, the distribution and ``log pi_k(a)`` for every primitive ``(B, K)``
        """
        if sequence is None:
            outputs = self.primitive_forward(obs, noise)
        else:
            outputs = self.primitive_forward(obs, noise, True, sequence.states, sequence.episode_starts, sequence.mask)
        distribution = self.distribution_from_outputs(outputs, chosen=chosen)
        return outputs, distribution, distribution.primitive_log_prob(actions)

    def predict_primitive_values(
        self, obs: PyTorchObs, states: RecurrentState | None = None, episode_starts: th.Tensor | None = None
    ) -> th.Tensor:
        """:return: ``V_k(s)`` of every primitive, ``(B, K)`` (recurrent policies: from ``states``, ``episode_starts``)."""
        preprocessed = preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images)
        return self.ensemble.values(preprocessed, states, episode_starts)

    def primitive_weights(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """:return: the information costs ``L_k`` and the selection weights ``alpha``, each ``(B, K)``."""
        outputs = self.primitive_forward(obs, None, with_values=False)
        return outputs.info_costs, outputs.log_alpha.exp()

    def predict_primitive(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        deterministic: bool = False,
        state: Any = None,
        episode_start: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, Any]:
        """
        ``predict`` that also says which primitive acted and with which weights (SB3 2.9.2's ``BasePolicy.predict``
        line order, through :meth:`act`). The same call serves recurrent policies, which carry a state.

        :param observation: The observation (batched, or one observation)
        :param deterministic: As in ``predict``
        :param state: The recurrent state (``predict``'s); None here (a feed-forward policy has none)
        :param episode_start: Per env, whether an episode starts (recurrent policies reset their state there)
        :return: the actions (clipped to a Box), the acting primitive ``(n,)``, alpha ``(n, K)`` and the next state
            (None)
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
        return actions, chosen, alpha, state


def _sb3_extractor_property(name: str) -> property:
    """
    SB3's extractor attribute ``name`` on the ensemble policy: the ensemble's stacked extractor once it is built.
    Before (inside ``ActorCriticPolicy.__init__``) it holds what SB3 assigns, so SB3's constructor runs unchanged.
    """

    def get(self: "InfoBottleneckEnsemblePolicy") -> Any:
        ensemble = self._modules.get("ensemble")
        if ensemble is not None:
            return ensemble.extractor
        return self._modules.get(name, self.__dict__.get("_sb3_" + name))

    def set(self: "InfoBottleneckEnsemblePolicy", value: Any) -> None:
        self.__dict__["_sb3_" + name] = value

    return property(get, set, doc=f"SB3's ``{name}``: the ensemble's stacked extractor (``policy.ensemble.extractor``).")


for _name in _SB3_EXTRACTORS:
    setattr(InfoBottleneckEnsemblePolicy, _name, _sb3_extractor_property(_name))


class InfoBottleneckEnsembleCnnPolicy(InfoBottleneckEnsemblePolicy):
    """``InfoBottleneckEnsemblePolicy`` with SB3's ``NatureCNN`` per primitive (``CnnPolicy``)."""

    def __init__(self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN, **kwargs: Any):
        kwargs["features_extractor_class"] = features_extractor_class
        super().__init__(*args, **kwargs)


class MultiInputInfoBottleneckEnsemblePolicy(InfoBottleneckEnsemblePolicy):
    """``InfoBottleneckEnsemblePolicy`` with SB3's ``CombinedExtractor`` per primitive (``MultiInputPolicy``)."""

    def __init__(self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor, **kwargs: Any):
        kwargs["features_extractor_class"] = features_extractor_class
        super().__init__(*args, **kwargs)


# Read-only: each algorithm copies it into its own ``policy_aliases`` dict (as every SB3 algorithm has its own).
POLICY_ALIASES: Mapping[str, type[InfoBottleneckEnsemblePolicy]] = {
    "MlpPolicy": InfoBottleneckEnsemblePolicy,
    "CnnPolicy": InfoBottleneckEnsembleCnnPolicy,
    "MultiInputPolicy": MultiInputInfoBottleneckEnsemblePolicy,
    "InfoBottleneckEnsemblePolicy": InfoBottleneckEnsemblePolicy,
}
