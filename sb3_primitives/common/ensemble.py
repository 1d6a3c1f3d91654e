"""The K primitives as one batched module.

Every primitive owns its parameters, but they are stored stacked along a leading axis of size K, and the forward pass
runs all primitives at once (``torch.baddbmm`` for the MLPs, ``torch.func.vmap`` for arbitrary features extractors):
there is no Python loop over primitives on the forward path. The internal layout is ``(K, batch, features)``.
"""

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import torch as th
from torch import nn
from torch.nn import functional as F

from sb3_primitives.common.torch_layers import BatchedLinear, BatchedMLP, StackedExtractor

ENCODER_LOG_STD_MIN, ENCODER_LOG_STD_MAX = -10.0, 2.0
GATING_MODES = ("information", "learned")
VALUE_INPUTS = ("features", "features_and_latent")
ENCODER_MEANS = ("linear", "trunk")
INFORMATION_COSTS = ("mean", "sum")
ENCODER_LOG_STD_CLAMPS = ("hard", "soft")
SELECTION_GRADIENTS = ("full", "encoder")
PRIMITIVE_ROLES = ("primitive", "decoder", "value", "gate")


class PrimitiveAxis(NamedTuple):
    """
    Where the primitives sit in a stacked tensor (``PrimitiveEnsemble.primitive_axes``).

    Along axis ``dim`` the tensor has ``groups * K`` entries; primitive k of group g is at ``g * K + k`` (two groups:
    the policy and the value copies of a fused trunk or of unshared extractors). ``role`` says what transfer does
    with the slice: ``"primitive"`` (copied, frozen with the primitive), ``"decoder"`` (the same, and re-initialised
    when the action space changes), ``"value"`` (the same, and rescaled when a primitive is copied so that
    ``V = sum_k V_k`` is kept) and ``"gate"`` (the learned gate's output for primitive k: copied, never frozen).
    """

    dim: int
    groups: int = 1
    role: str = "primitive"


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
    states: "RecurrentState | None" = None  # the recurrent cells' states after this batch (recurrent ensembles only)


RecurrentState = tuple[th.Tensor, th.Tensor]  # (h, c) of the stacked cells, each (n_cells, n_envs, H); c unused by a GRU


class SequenceInputs(NamedTuple):
    """
    How a flat minibatch of B steps sits in padded sequences (sb3-contrib's sequence minibatching): row ``i`` of the
    minibatch is entry ``mask.nonzero()[i]`` of the ``(n_seq * max_len)`` padded layout, sequence-major.
    """

    states: RecurrentState  # each (n_cells, n_seq, H): the cells' states before each sequence's first step
    episode_starts: th.Tensor  # (n_seq * max_len,) float, padded
    mask: th.Tensor  # (n_seq * max_len,) bool, False on padding


def gaussian_kl(mean: th.Tensor, log_std: th.Tensor, std: th.Tensor | None = None) -> th.Tensor:
    """
    KL(N(mean, exp(log_std)^2) || N(0, I)) summed over the last axis (paper eq. 1).

    :param mean: Mean ``(..., d)``
    :param log_std: Log-std ``(..., d)``
    :param std: ``exp(log_std)`` if already computed
    :return: ``(...)``
    """
    std = th.exp(log_std) if std is None else std
    return 0.5 * (mean.square() + std.square() - 2 * log_std).sum(-1) - 0.5 * mean.shape[-1]


class PrimitiveEnsemble(nn.Module):
    """
    The K primitives as one model (paper §3.1-3.2): per primitive a features extractor, a policy trunk, a Gaussian
    encoder ``N(mu_k, sigma_k^2)``, a decoder ``z_k -> action parameters`` and a value trunk and head; and, with
    ``gating="learned"``, a gate network. Every tensor stacks the primitives on its first axis and ``forward`` runs
    them all at once; :meth:`primitive_axes` declares, for every parameter and buffer, where its primitives are.

    Layout for speed: the policy and value trunks are one ``2K``-stacked MLP when their architectures are equal
    (rows ``[0, K)`` policy, ``[K, 2K)`` value), the encoder is one layer (``2d`` outputs, or ``d`` log-stds with the
    trunk as the mean), and the internal layout is ``(K, B, ...)``; the outputs are ``(B, K, ...)`` views.

    :param make_extractor: Builds one features-extractor instance
    :param n_primitives: K
    :param latent_dim: d, the size of each ``z_k``
    :param n_action_params: Decoder outputs per primitive (logits, or Gaussian means)
    :param gaussian_actions: Whether actions are a diagonal Gaussian (adds a state-independent ``log_std`` per primitive)
    :param pi_arch: Hidden layers of each policy trunk
    :param vf_arch: Hidden layers of each value trunk
    :param activation_fn: Activation class
    :param share_features_extractor: A primitive's policy and value trunks read one extractor (else two)
    :param share_primitive_trunk: One extractor for all primitives
    :param decoder_arch: Hidden layers of each decoder
    :param gating: ``"information"`` (alpha = softmax(L / tau), paper eq. 2) or ``"learned"`` (a gate network)
    :param temperature: tau, or ``"auto"``: a buffer ``log_temperature`` (0 at the start) that the algorithm sets
        between rollouts so that the selection's mean entropy meets a target (``losses.selection_temperature``)
    :param ortho_init: SB3's orthogonal initialisation (gains sqrt(2), action 0.01, value 1)
    :param log_std_init: Initial Gaussian action log-std
    :param encoder_log_std_init: Initial bias of the encoder log-std
    :param encoder_log_std_max: Upper clamp of the encoder log-std (the lower one is ``ENCODER_LOG_STD_MIN``)
    :param encoder_log_std_clamp: ``"hard"`` (``clamp``: no gradient above the ceiling) or ``"soft"``
        (``max - softplus(max - raw)``: below the ceiling everywhere, with a gradient everywhere)
    :param selection_gradient: ``"full"`` (the selection's gradient reaches everything ``L_k`` depends on: the mean,
        i.e. the trunk's features, and the log-std layer) or ``"encoder"`` (the same ``alpha``, but its gradient reaches
        only the encoder's log-std layer, with the trunk's features detached: the selection learns how much
        information each primitive asks for, not what the features are)
    :param encoder_init_gain: Orthogonal gain of the encoder mean
    :param value_input: What each value trunk reads: ``"features"`` (the primitive's features, as SB3's critic) or
        ``"features_and_latent"`` (``[features, mu_k]``, the paper's MiniGrid value net, appendix C; ``mu_k`` rather
        than the sample ``z_k`` so that ``V_k(s)`` does not depend on the encoder noise). The latter unfuses the trunks
    :param encoder_mean: ``"linear"`` (``mu_k`` is a linear layer on the policy trunk) or ``"trunk"`` (``mu_k`` is the
        policy trunk's last hidden layer itself, so ``d`` is its width; only the log-std has a layer of its own). With
        ``"trunk"``, one primitive without information terms is SB3's policy plus the encoder noise
    :param information_cost: ``L_k`` is the KL divergence per latent dimension (``"mean"``, its sum over the ``d``
        dimensions divided by ``d``) or the summed KL (``"sum"``, eq. 1 as written). The selection (eq. 2) and the
        information terms (eq. 5) both use this ``L_k``
    """

    log_temperature: th.Tensor  # temperature="auto" only: a buffer

    def __init__(
        self,
        make_extractor: Callable[[], nn.Module],
        n_primitives: int,
        latent_dim: int,
        n_action_params: int,
        gaussian_actions: bool,
        pi_arch: list[int],
        vf_arch: list[int],
        activation_fn: type[nn.Module],
        share_features_extractor: bool = True,
        share_primitive_trunk: bool = False,
        decoder_arch: list[int] | None = None,
        gating: str = "information",
        temperature: float | str = 1.0,
        ortho_init: bool = True,
        log_std_init: float = 0.0,
        encoder_log_std_init: float = -3.0,
        encoder_init_gain: float = 0.01,
        value_input: str = "features",
        encoder_mean: str = "trunk",
        information_cost: str = "mean",
        encoder_log_std_max: float = ENCODER_LOG_STD_MAX,
        encoder_log_std_clamp: str = "hard",
        selection_gradient: str = "full",
    ) -> None:
        super().__init__()
        if not ENCODER_LOG_STD_MIN < encoder_log_std_max <= ENCODER_LOG_STD_MAX:
            raise ValueError(
                f"encoder_log_std_max must be in ({ENCODER_LOG_STD_MIN}, {ENCODER_LOG_STD_MAX}], got {encoder_log_std_max}"
            )
        self.encoder_log_std_max = float(encoder_log_std_max)
        if encoder_log_std_clamp not in ENCODER_LOG_STD_CLAMPS:
            raise ValueError(f"encoder_log_std_clamp must be one of {ENCODER_LOG_STD_CLAMPS}, got {encoder_log_std_clamp!r}")
        self.encoder_log_std_clamp = encoder_log_std_clamp
        if selection_gradient not in SELECTION_GRADIENTS:
            raise ValueError(f"selection_gradient must be one of {SELECTION_GRADIENTS}, got {selection_gradient!r}")
        self.selection_gradient = selection_gradient
        k, d = n_primitives, latent_dim
        self.n_primitives, self.latent_dim = k, d
        self.share_features_extractor = share_features_extractor
        self.share_primitive_trunk = share_primitive_trunk
        self.gating = gating
        # temperature="auto": tau is a buffer that the algorithm sets between rollouts (selection_temperature)
        self.auto_temperature = temperature == "auto"
        self.temperature = 1.0 if self.auto_temperature else float(temperature)
        self.value_input = value_input
        if encoder_mean not in ENCODER_MEANS:
            raise ValueError(f"encoder_mean must be one of {ENCODER_MEANS}, got {encoder_mean!r}")
        if encoder_mean == "trunk" and (not pi_arch or pi_arch[-1] != d):
            raise ValueError(
                f"encoder_mean='trunk' makes the policy trunk's last hidden layer the mean of z: it needs a policy trunk "
                f"whose last layer has latent_dim={d} units, got net_arch pi={pi_arch}"
            )
        self.encoder_mean = encoder_mean
        if information_cost not in INFORMATION_COSTS:
            raise ValueError(f"information_cost must be one of {INFORMATION_COSTS}, got {information_cost!r}")
        self.information_cost = information_cost
        self._axes: dict[str, PrimitiveAxis | None] = {}
        if self.auto_temperature:
            self.register_buffer("log_temperature", th.zeros(()))
            self._axes["log_temperature"] = None  # one tau for the ensemble: belongs to no primitive
        # One extractor instance per primitive (x2 when policy and value do not share it); one in total with a
        # shared trunk (then it belongs to no primitive).
        self.n_trunks = 1 if share_primitive_trunk else k
        self.n_copies = 1 if share_features_extractor else 2
        self.extractor = self._add(
            "extractor",
            StackedExtractor(make_extractor, self.n_trunks * self.n_copies),
            None if share_primitive_trunk else PrimitiveAxis(0, self.n_copies),
        )
        self.features_dim: int = self.extractor.features_dim
        # What the trunks read: the extractor's features, or what a memory made of them (RecurrentPrimitiveEnsemble)
        trunk_in = self._build_memory(self.features_dim, None if share_primitive_trunk else PrimitiveAxis(0, self.n_copies))
        value_extra = d if value_input == "features_and_latent" else 0
        self.fused_trunks = pi_arch == vf_arch and value_extra == 0
        if self.fused_trunks:
            self.trunk = self._add("trunk", BatchedMLP(2 * k, trunk_in, pi_arch, activation_fn), PrimitiveAxis(0, 2))
            pi_out = vf_out = self.trunk.out_features
        else:
            self.pi_net = self._add("pi_net", BatchedMLP(k, trunk_in, pi_arch, activation_fn), PrimitiveAxis(0))
            vf_net = BatchedMLP(k, trunk_in + value_extra, vf_arch, activation_fn)
            self.vf_net = self._add("vf_net", vf_net, PrimitiveAxis(0))
            pi_out, vf_out = self.pi_net.out_features, self.vf_net.out_features
        # [mean, log-std] outputs, or the log-std only (encoder_mean="trunk": the mean is the trunk's output)
        self.n_mean_outputs = d if encoder_mean == "linear" else 0
        self.encoder = self._add("encoder", BatchedLinear(k, pi_out, self.n_mean_outputs + d), PrimitiveAxis(0))
        decoder = PrimitiveAxis(0, role="decoder")
        self.decoder_net = self._add("decoder_net", BatchedMLP(k, d, decoder_arch or [], activation_fn), decoder)
        self.action_net = self._add("action_net", BatchedLinear(k, self.decoder_net.out_features, n_action_params), decoder)
        self.value_net = self._add("value_net", BatchedLinear(k, vf_out, 1), PrimitiveAxis(0, role="value"))
        if gaussian_actions:
            self.log_std = nn.Parameter(th.full((k, n_action_params), float(log_std_init)))
            self._axes["log_std"] = decoder
        if gating == "learned":  # the paper's "explicit high-level policy" baseline: a gate that belongs to no primitive
            self.gate_extractor = self._add("gate_extractor", StackedExtractor(make_extractor, 1), None)
            self.gate_net = self._add("gate_net", BatchedMLP(1, self.features_dim, pi_arch, activation_fn), None)
            self.gate_head = BatchedLinear(1, self.gate_net.out_features, k)
            self._axes["gate_head.weight"] = PrimitiveAxis(2, role="gate")
            self._axes["gate_head.bias"] = PrimitiveAxis(1, role="gate")
        self.reset_parameters(ortho_init, encoder_log_std_init, encoder_init_gain)

    def _build_memory(self, features_dim: int, axis: PrimitiveAxis | None) -> int:
        """
        Hook for a memory between the extractor and the trunks (the feed-forward ensemble has none).

        :param features_dim: Size of the extractor's features
        :param axis: The extractor's primitive axis (a memory per extractor instance has the same)
        :return: The size of what the trunks read
        """
        return features_dim

    def _memory(
        self, features: th.Tensor, states: RecurrentState | None, episode_starts: th.Tensor | None, mask: th.Tensor | None
    ) -> tuple[th.Tensor, RecurrentState | None]:
        """:return: what the trunks read and the memory's new state (feed-forward: the features, None)."""
        return features, None

    def _add(self, name: str, module: nn.Module, axis: PrimitiveAxis | None) -> Any:
        self._axes[name] = axis
        return module

    def reset_parameters(self, ortho_init: bool, encoder_log_std_init: float, encoder_init_gain: float) -> None:
        """SB3's initialisation (orthogonal gains sqrt(2) hidden, 0.01 action, 1 value) and the encoder's."""
        d = self.n_mean_outputs  # first log-std output
        if ortho_init:
            gain = float(np.sqrt(2))
            hidden: list[Any] = [self.extractor, self.decoder_net]
            hidden += [self.trunk] if self.fused_trunks else [self.pi_net, self.vf_net]
            if self.gating == "learned":
                hidden += [self.gate_extractor, self.gate_net]
            for module in hidden:
                module.reset_parameters(gain)
            with th.no_grad():
                for k in range(self.n_primitives):  # construction time only
                    if d:
                        nn.init.orthogonal_(self.encoder.weight[k, :, :d].T, gain=encoder_init_gain)  # small: L_k ~ 0
                    nn.init.orthogonal_(self.encoder.weight[k, :, d:].T, gain=0.01)
                self.encoder.bias.zero_()
            self.action_net.reset_parameters(0.01)
            self.value_net.reset_parameters(1.0)
            if self.gating == "learned":
                self.gate_head.reset_parameters(0.01)
        with th.no_grad():
            self.encoder.bias[:, d:].fill_(encoder_log_std_init)

    def primitive_axes(self) -> dict[str, PrimitiveAxis | None]:
        """
        :return: for every parameter and buffer (``state_dict`` keys), its :class:`PrimitiveAxis`, or None when it
            belongs to no primitive (a shared extractor, the learned gate's trunk)
        :raises RuntimeError: if a parameter or buffer was never declared (a module added without a declaration)
        """
        axes = {}
        for key in self.state_dict():
            owner = max((name for name in self._axes if key == name or key.startswith(name + ".")), key=len, default=None)
            if owner is None:
                raise RuntimeError(f"PrimitiveEnsemble: {key!r} has no declared primitive axis (declare it in __init__)")
            axes[key] = self._axes[owner]
        return axes

    # --- forward --------------------------------------------------------------------------------------------------
    def _trunk_inputs(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """
        :param features: ``(B, F)`` (one evaluation for all), ``(n_trunks * n_copies, B, F)``
        :return: what the policy and the value trunks read: each ``(K, B, F)``, or ``(B, F)`` shared by all primitives
        """
        if features.dim() == 2:
            return features, features
        if self.share_primitive_trunk:  # (1 or 2, B, F): one trunk for all primitives
            return features[0], features[-1]
        if self.n_copies == 2:  # (2K, B, F): rows [0, K) policy, [K, 2K) value
            pi, vf = features.split(self.n_primitives)
            return pi, vf
        return features, features

    def _expand(self, x: th.Tensor) -> th.Tensor:
        """``(B, F)`` or ``(1, B, F)`` -> ``(K, B, F)`` (a view)."""
        return x.expand(self.n_primitives, *x.shape[-2:]) if x.dim() == 2 or x.shape[0] == 1 else x

    def _fused_trunks(self, pi_in: th.Tensor, vf_in: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """:return: the policy and value trunks' outputs from the one ``2K``-stacked MLP, each ``(K, B, H)``."""
        k = self.n_primitives
        if pi_in is vf_in and pi_in.dim() == 2:
            latent = self.trunk(pi_in)  # one (B, F) for all 2K rows
        elif pi_in is vf_in and pi_in.shape[0] == k and len(self.trunk) > 0:
            latent = self._shared_input_trunks(pi_in)
        else:
            latent = self.trunk(th.cat([self._expand(pi_in), self._expand(vf_in)]))
        if latent.shape[0] == 1:  # no hidden layer, 2-D input: one (B, F) for all
            latent = latent.expand(2 * k, -1, -1)
        pi, vf = latent.split(k)  # split: its backward is one cat (two slices would zero-fill two full gradients)
        return pi, vf

    def _shared_input_trunks(self, features: th.Tensor) -> th.Tensor:
        """
        The fused trunks when primitive k's policy and value trunks read the same features ``(K, B, F)``: the first
        layer as one matmul per primitive into ``[pi | vf]`` (its weights regrouped), not on the features copied twice.

        :return: ``(2K, B, H)``, as ``self.trunk(th.cat([features, features]))``
        """
        k, first = self.n_primitives, self.trunk[0]
        f, h = first.in_features, first.out_features
        weight = first.weight.view(2, k, f, h).permute(1, 2, 0, 3).reshape(k, f, 2 * h)
        bias = first.bias.view(2, k, 1, h).permute(1, 2, 0, 3).reshape(k, 1, 2 * h)
        hidden = th.baddbmm(bias, features, weight).view(k, -1, 2, h).permute(2, 0, 1, 3).reshape(2 * k, -1, h)
        for module in list(self.trunk)[1:]:
            hidden = module(hidden)
        return hidden

    def _value_trunk(self, vf_in: th.Tensor, mean: th.Tensor | None) -> th.Tensor:
        """:return: the value trunks' outputs ``(K, B, H)`` (unfused trunks; ``mean`` ``(K, B, d)`` for the latent input)."""
        if self.value_input == "features_and_latent":
            assert mean is not None
            vf_in = th.cat([self._expand(vf_in), mean], dim=-1)
        return self._expand(self.vf_net(vf_in))

    def forward(
        self,
        obs: th.Tensor | dict[str, th.Tensor],
        noise: th.Tensor | None = None,
        with_values: bool = True,
        states: RecurrentState | None = None,
        episode_starts: th.Tensor | None = None,
        mask: th.Tensor | None = None,
    ) -> PrimitiveOutputs:
        """
        Run all K primitives on a preprocessed batch.

        :param obs: Preprocessed observation (tensor or dict of tensors), batch first
        :param noise: Encoder noise ``eps`` ``(B, K, d)``; None for the noise-free encoder ``z = mu``
        :param with_values: Also compute the value heads
        :param states: Recurrent ensembles: the cells' states before this batch (one step per env, or the padded
            sequences' initial states with ``mask``)
        :param episode_starts: Recurrent ensembles: ``(B,)`` for one step per env, else padded (``SequenceInputs``)
        :param mask: Recurrent ensembles: the padded layout of a minibatch of sequences (``SequenceInputs``), or None
            for one step per env
        :return: The primitives' outputs
        """
        d = self.latent_dim
        features, new_states = self._memory(self.extractor(obs), states, episode_starts, mask)
        pi_in, vf_in = self._trunk_inputs(features)
        if self.fused_trunks:
            latent_pi, latent_vf = self._fused_trunks(pi_in, vf_in)
        else:
            latent_pi = self._expand(self.pi_net(pi_in))
        encoded = self.encoder(latent_pi)  # (K, B, 2d), or (K, B, d) with encoder_mean="trunk"
        if self.n_mean_outputs:
            mean, raw_log_std = encoded.split(d, dim=-1)
        else:
            mean, raw_log_std = latent_pi, encoded
        log_std = self._clamp_log_std(raw_log_std)
        std = th.exp(log_std)
        z = mean if noise is None else mean + std * noise.transpose(0, 1)  # reparameterised sample
        info_costs = self._cost(gaussian_kl(mean, log_std, std).T)  # (B, K), paper eq. 1
        if self.gating != "information":
            gate_logits = self._learned_gate(obs)
        elif self.selection_gradient == "encoder":  # same values; the selection moves only the log-std layer
            encoded = self.encoder(latent_pi.detach())
            selection_log_std = self._clamp_log_std(encoded[..., self.n_mean_outputs :])
            gate_logits = self._cost(gaussian_kl(mean.detach(), selection_log_std).T)
        else:
            gate_logits = info_costs  # paper eq. 2
        if self.auto_temperature:
            gate_logits = gate_logits * th.exp(-self.log_temperature)
        elif self.temperature != 1.0:
            gate_logits = gate_logits / self.temperature
        action_params = self.action_net(self.decoder_net(z)).transpose(0, 1)  # (B, K, P)
        values = None
        if with_values:
            if not self.fused_trunks:
                latent_vf = self._value_trunk(vf_in, mean)
            values = self.value_net(latent_vf)[..., 0].T  # (B, K)
        return PrimitiveOutputs(
            mean.transpose(0, 1),
            log_std.transpose(0, 1),
            z.transpose(0, 1),
            info_costs,
            gate_logits,
            th.log_softmax(gate_logits, dim=-1),
            action_params,
            values,
            new_states,
        )

    def _clamp_log_std(self, raw_log_std: th.Tensor) -> th.Tensor:
        """The encoder's log-std from its layer's output: hard or soft ceiling, hard floor."""
        if self.encoder_log_std_clamp == "soft":  # a gradient everywhere: the beta terms cannot park it above the ceiling
            raw_log_std = self.encoder_log_std_max - F.softplus(self.encoder_log_std_max - raw_log_std)
        return raw_log_std.clamp(ENCODER_LOG_STD_MIN, self.encoder_log_std_max)

    def _cost(self, kl: th.Tensor) -> th.Tensor:
        """``L_k`` from the summed KL ``(B, K)``: per latent dimension (``"mean"``) or summed."""
        return kl / self.latent_dim if self.information_cost == "mean" else kl

    def _learned_gate(self, obs: th.Tensor | dict[str, th.Tensor]) -> th.Tensor:
        """:return: the learned gate's logits ``(B, K)`` (``gating="learned"``)."""
        gate_features = self.gate_extractor(obs)
        return self.gate_head(self.gate_net(gate_features if gate_features.dim() == 2 else gate_features[0]))[0]

    def values(
        self,
        obs: th.Tensor | dict[str, th.Tensor],
        states: RecurrentState | None = None,
        episode_starts: th.Tensor | None = None,
    ) -> th.Tensor:
        """:return: ``V_k(s)`` of every primitive, ``(B, K)`` (only the value path runs, unless it reads ``mu_k``)."""
        if self.value_input == "features_and_latent":
            values = self.forward(obs, None, True, states, episode_starts).values
            assert values is not None
            return values
        features, _ = self._memory(self.extractor(obs), states, episode_starts, None)
        pi_in, vf_in = self._trunk_inputs(features)
        latent_vf = self._fused_trunks(pi_in, vf_in)[1] if self.fused_trunks else self._value_trunk(vf_in, None)
        return self.value_net(latent_vf)[..., 0].T


__all__ = [
    "ENCODER_LOG_STD_CLAMPS",
    "ENCODER_LOG_STD_MAX",
    "ENCODER_LOG_STD_MIN",
    "ENCODER_MEANS",
    "GATING_MODES",
    "INFORMATION_COSTS",
    "PRIMITIVE_ROLES",
    "SELECTION_GRADIENTS",
    "VALUE_INPUTS",
    "BatchedLinear",
    "BatchedMLP",
    "PrimitiveAxis",
    "PrimitiveEnsemble",
    "PrimitiveOutputs",
    "RecurrentState",
    "SequenceInputs",
    "StackedExtractor",
    "gaussian_kl",
]
