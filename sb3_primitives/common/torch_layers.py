"""Stacked layers: K networks whose parameters are stacked along a leading axis, run in one call (no loop over K).

:class:`BatchedLinear` and :class:`BatchedMLP` (``torch.baddbmm``) for the MLPs, :class:`StackedExtractor`
(``torch.func.vmap``) for arbitrary features extractors; the internal layout is ``(K, batch, features)``. Used by
:class:`~sb3_primitives.common.ensemble.PrimitiveEnsemble` (which re-exports them) and the option-critic and MLSH
policies.
"""

import copy
import warnings
from collections.abc import Callable
from typing import Any, cast

import torch as th
from torch import nn
from torch.func import functional_call, stack_module_state, vmap


class _SigmoidTanh(th.autograd.Function):
    """``tanh(x) = 2 sigmoid(2x) - 1``; the backward is tanh's, ``grad * (1 - y^2)``, from the output."""

    generate_vmap_rule = True

    @staticmethod
    def forward(x: th.Tensor) -> th.Tensor:
        return th.sigmoid(x * 2.0).mul_(2.0).sub_(1.0)

    @staticmethod
    def setup_context(ctx: Any, inputs: tuple[th.Tensor], output: th.Tensor) -> None:
        ctx.save_for_backward(output)

    @staticmethod
    def backward(ctx: Any, grad: th.Tensor) -> th.Tensor:
        (output,) = ctx.saved_tensors
        return th.ops.aten.tanh_backward(grad, output)


def tanh(x: th.Tensor) -> th.Tensor:
    """
    ``torch.tanh``; on CPU, for float32, computed as ``2 sigmoid(2x) - 1``: torch's CPU tanh kernel ran 3-10x slower
    than its sigmoid on this project's machine (torch 2.13, AVX512; a (32, 256, 64) tensor: 1.1-2.4 ms against
    0.2-0.6 ms) and was the second cost of a primitive's update after the matmuls
    (``benchmarks/results/profile_update_k4_k16_v0_9.txt``). The two agree to 2e-7 (absolute); the gradient is
    tanh's, from the output.

    :param x: Any tensor
    :return: ``tanh(x)``
    """
    if not x.is_cpu or x.dtype != th.float32:
        return th.tanh(x)
    if x.requires_grad and th.is_grad_enabled():
        return _SigmoidTanh.apply(x)  # one backward node (tanh's), not the four of the formula's operators
    return _SigmoidTanh.forward(x)  # rollouts: the same arithmetic without autograd's overhead


class Tanh(nn.Tanh):
    """``nn.Tanh`` computed with :func:`tanh` (what :class:`BatchedMLP` builds for ``activation_fn=nn.Tanh``)."""

    def forward(self, input: th.Tensor) -> th.Tensor:
        return tanh(input)


class BatchedLinear(nn.Module):
    """
    ``n`` independent linear layers applied in one call.

    :param n: Number of stacked layers (primitives)
    :param in_features: Input size of each layer
    :param out_features: Output size of each layer
    """

    def __init__(self, n: int, in_features: int, out_features: int) -> None:
        super().__init__()
        self.n = n
        self.in_features = in_features
        self.out_features = out_features
        self.weight = nn.Parameter(th.empty(n, in_features, out_features))
        self.bias = nn.Parameter(th.zeros(n, out_features))
        self.reset_parameters()

    def reset_parameters(self, gain: float | None = None) -> None:
        """
        Initialise every slice like ``nn.Linear`` (``gain=None``) or orthogonally with ``gain`` (SB3's ``ortho_init``).

        :param gain: Orthogonal gain, or None for PyTorch's default initialisation
        """
        with th.no_grad():
            for k in range(self.n):  # construction time only
                if gain is None:
                    layer = nn.Linear(self.in_features, self.out_features)
                    self.weight[k].copy_(layer.weight.T)
                    self.bias[k].copy_(layer.bias)
                else:
                    nn.init.orthogonal_(self.weight[k].T, gain=gain)
                    self.bias[k].zero_()

    def forward(self, x: th.Tensor) -> th.Tensor:
        """
        :param x: ``(n, batch, in_features)``, or ``(batch, in_features)`` shared by all layers
        :return: ``(n, batch, out_features)``
        """
        if x.dim() == 2:
            x = x.unsqueeze(0).expand(self.n, -1, -1)
        return th.baddbmm(self.bias.unsqueeze(1), x, self.weight)

    def extra_repr(self) -> str:
        return f"n={self.n}, in_features={self.in_features}, out_features={self.out_features}"


class BatchedMLP(nn.Sequential):
    """
    ``n`` independent MLPs (``BatchedLinear`` + activation per hidden layer).

    :param n: Number of stacked networks
    :param in_features: Input size
    :param net_arch: Hidden layer sizes (may be empty: identity)
    :param activation_fn: Activation class (``nn.Tanh``: :class:`Tanh`, the same function computed faster on CPU)
    """

    def __init__(self, n: int, in_features: int, net_arch: list[int], activation_fn: type[nn.Module]) -> None:
        layers: list[nn.Module] = []
        last = in_features
        for size in net_arch:
            layers += [BatchedLinear(n, last, size), Tanh() if activation_fn is nn.Tanh else activation_fn()]
            last = size
        super().__init__(*layers)
        self.out_features = last

    def reset_parameters(self, gain: float | None = None) -> None:
        for module in self:
            if isinstance(module, BatchedLinear):
                module.reset_parameters(gain)

    def forward(self, x: th.Tensor) -> th.Tensor:
        if len(self) == 0 and x.dim() == 2:
            return x.unsqueeze(0)
        return super().forward(x)


def _flat_name(name: str) -> str:
    return name.replace(".", "__")


class StackedExtractor(nn.Module):
    """
    ``n`` instances of a features extractor with stacked parameters, evaluated with ``torch.func.vmap``.

    Each instance keeps its own slice of every parameter (so a primitive can be moved between models). An extractor
    without parameters or buffers (``FlattenExtractor``) is evaluated once and broadcast. An extractor with a method
    ``stacked_forward(params, buffers, observations) -> (n, batch, features_dim)`` computes its instances itself from
    the stacked state, without vmap (the MiniGrid extractor: grouped convolutions, batched matmuls). One whose operators
    have no vmap batching rule (``nn.GRU``, ``nn.LSTM``) falls back, with one warning, to a loop over the instances.

    :param make_extractor: Builds one extractor instance
    :param n: Number of instances
    """

    def __init__(self, make_extractor: Callable[[], nn.Module], n: int) -> None:
        super().__init__()
        instances = [make_extractor() for _ in range(n)]
        self.n = n
        self.features_dim = cast(int, instances[0].features_dim)  # an int attribute (Module.__getattr__: Tensor | Module)
        params, buffers = stack_module_state(instances)
        self.stateless = len(params) == 0 and len(buffers) == 0
        self._names = list(params)
        self._buffer_names = list(buffers)
        self.stacked_params = nn.ParameterDict({_flat_name(k): nn.Parameter(v.detach().clone()) for k, v in params.items()})
        for name, value in buffers.items():
            self.register_buffer("stacked_buffer__" + _flat_name(name), value.detach().clone())
        # Template without its own state: on the meta device, outside the module tree.
        template = instances[0] if self.stateless else copy.deepcopy(instances[0]).to("meta")
        self._template = [template]
        self._use_vmap = True

    @property
    def template(self) -> nn.Module:
        return self._template[0]

    def stacked_state(self) -> tuple[dict[str, th.Tensor], dict[str, th.Tensor]]:
        """:return: parameters and buffers, keyed by the template's names, each with a leading axis of size n."""
        params = {name: self.stacked_params[_flat_name(name)] for name in self._names}
        buffers = {name: getattr(self, "stacked_buffer__" + _flat_name(name)) for name in self._buffer_names}
        return params, buffers

    def _call_one(
        self, params: dict[str, th.Tensor], buffers: dict[str, th.Tensor], obs: th.Tensor | dict[str, th.Tensor]
    ) -> th.Tensor:
        return functional_call(self.template, (params, buffers), (obs,))

    def forward(self, obs: th.Tensor | dict[str, th.Tensor]) -> th.Tensor:
        """
        :param obs: Preprocessed observation (tensor or dict of tensors), batch first
        :return: Features of shape ``(n, batch, features_dim)``, or ``(batch, features_dim)`` for a stateless extractor
            (one evaluation shared by all instances)
        """
        if self.stateless:
            return self.template(obs)  # (batch, features_dim): the same for every instance
        params, buffers = self.stacked_state()
        stacked_forward = getattr(self.template, "stacked_forward", None)
        if stacked_forward is not None:  # the extractor batches its n instances itself
            return stacked_forward(params, buffers, obs)
        if self._use_vmap:
            try:
                return vmap(self._call_one, in_dims=(0, 0, None), randomness="different")(params, buffers, obs)
            except RuntimeError as error:
                if "Batching rule not implemented" not in str(error):
                    raise
                warnings.warn(
                    f"{type(self.template).__name__} has an operator without a vmap batching rule ({error}); "
                    "its primitives are evaluated in a loop. Write its recurrent layers from nn.Linear to batch them.",
                    stacklevel=2,
                )
                self._use_vmap = False
        outs = [
            self._call_one({k: v[i] for k, v in params.items()}, {k: v[i] for k, v in buffers.items()}, obs)
            for i in range(self.n)
        ]
        return th.stack(outs)

    def train(self, mode: bool = True) -> "StackedExtractor":
        """Training / evaluation mode, also for the template that runs every instance (Dropout, BatchNorm)."""
        super().train(mode)
        self.template.train(mode)
        return self

    def reset_parameters(self, gain: float | None) -> None:
        """Orthogonal initialisation (SB3's ``init_weights``) of every Linear / Conv2d weight slice."""
        if gain is None:
            return
        with th.no_grad():
            for name, module in self.template.named_modules():
                if isinstance(module, (nn.Linear, nn.Conv2d)):
                    prefix = f"{name}." if name else ""
                    weight = self.stacked_params[_flat_name(prefix + "weight")]
                    for i in range(self.n):
                        nn.init.orthogonal_(weight[i], gain=gain)
                    if module.bias is not None:
                        self.stacked_params[_flat_name(prefix + "bias")].zero_()

    def extra_repr(self) -> str:
        return f"n={self.n}, template={type(self.template).__name__}, stateless={self.stateless}"


__all__ = ["BatchedLinear", "BatchedMLP", "StackedExtractor", "Tanh", "tanh"]
