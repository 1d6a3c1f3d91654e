"""Freezing primitives: an optimizer that keeps slices of stacked parameters fixed (``tools/transfer.py``, "Freezing").

Slices of stacked tensors cannot use ``requires_grad``. Freezing primitives swaps the policy's optimizer for a
subclass of the same optimizer (:class:`SliceFreezingOptimizer`, built by :func:`freezing_optimizer_class`); its class
and the frozen slices live in ``policy_kwargs['optimizer_class']`` / ``['optimizer_kwargs']``, so ``model.save`` stores
them and SB3's ``load`` re-applies them. Re-exported by :mod:`sb3_primitives.tools.transfer`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any, TypeVar

import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy

from sb3_primitives.common.checks import check_indices
from sb3_primitives.common.policies import InfoBottleneckEnsemblePolicy

ModelOrPolicy = TypeVar("ModelOrPolicy", BaseAlgorithm, ActorCriticPolicy)

_FREEZE_KWARGS = ("frozen_slices", "frozen_primitives")


# --- small helpers ------------------------------------------------------------------------------------------------
def _policy_of(obj: Any, name: str = "model") -> ActorCriticPolicy:
    if isinstance(obj, BaseAlgorithm):
        policy = obj.policy
    else:
        policy = obj
    if not isinstance(policy, ActorCriticPolicy):
        raise TypeError(f"{name} must be an SB3 on-policy model or an ActorCriticPolicy, got {type(obj).__name__}")
    return policy


def _ensemble_of(obj: Any, name: str = "model") -> InfoBottleneckEnsemblePolicy:
    policy = _policy_of(obj, name)
    if not isinstance(policy, InfoBottleneckEnsemblePolicy):
        raise TypeError(
            f"{name} must use an InfoBottleneckEnsemblePolicy (sb3_primitives.PPO / A2C), got {type(policy).__name__}"
        )
    return policy


def _check_indices(indices: Any, n_primitives: int, name: str = "indices", allow_repeats: bool = False) -> list[int]:
    return check_indices(name, indices, n_primitives, allow_repeats=allow_repeats)



# --- freezing -----------------------------------------------------------------------------------------------------
def _zero_slices(grad: th.Tensor, dim: int, index: th.Tensor) -> th.Tensor:
    return grad.index_fill(dim, index, 0.0)


class SliceFreezingOptimizer(th.optim.Optimizer):
    """
    Mixin for a ``torch.optim.Optimizer`` class that keeps chosen slices of stacked parameters fixed (frozen primitives).

    Use through :func:`freeze_primitives`; the concrete classes are ``PrimitiveFreezing<Base>`` (e.g.
    ``PrimitiveFreezingAdam``), built by :func:`freezing_optimizer_class` with this class before ``Base`` in the bases
    (it subclasses ``Optimizer``, whose API it uses, so ``Base`` follows it in the MRO).

    :param params: The parameters, in the policy's ``parameters()`` order
    :param frozen_slices: For every parameter, ``None`` or ``[dim, [indices]]``: the slices to keep fixed
    :param frozen_primitives: The frozen primitive indices (informative: what :func:`frozen_primitives` returns)
    """

    base_optimizer_class: type[th.optim.Optimizer]

    def __init__(
        self, params: Any, *args: Any, frozen_slices: Sequence[Any] = (), frozen_primitives: Sequence[int] = (), **kwargs: Any
    ):
        params = list(params)
        super().__init__(params, *args, **kwargs)
        self.frozen_primitives = [int(k) for k in frozen_primitives]
        flat = [p for group in self.param_groups for p in group["params"]]
        if len(frozen_slices) != len(flat):
            raise ValueError(f"frozen_slices must have one entry per parameter ({len(flat)}), got {len(frozen_slices)}")
        self._frozen: list[tuple[th.Tensor, int, th.Tensor]] = []
        self._hook_handles: list[Any] = []
        for param, spec in zip(flat, frozen_slices, strict=True):
            if spec is None:
                continue
            dim, indices = int(spec[0]), th.as_tensor(list(spec[1]), dtype=th.long, device=param.device)
            self._frozen.append((param, dim, indices))
            # (1) the frozen slices never contribute a gradient (nor to clip_grad_norm_ or the moments)
            self._hook_handles.append(param.register_hook(functools.partial(_zero_slices, dim=dim, index=indices)))
        self._snapshot: list[th.Tensor] = []
        # (2) exact under momentum / weight decay: restore the frozen slices after every step
        self.register_step_pre_hook(SliceFreezingOptimizer._take_snapshot)
        self.register_step_post_hook(SliceFreezingOptimizer._restore_snapshot)

    @staticmethod
    def _take_snapshot(optimizer: SliceFreezingOptimizer, args: Any, kwargs: Any) -> None:
        with th.no_grad():
            optimizer._snapshot = [p.index_select(dim, idx).clone() for p, dim, idx in optimizer._frozen]

    @staticmethod
    def _restore_snapshot(optimizer: SliceFreezingOptimizer, args: Any, kwargs: Any) -> None:
        with th.no_grad():
            for (param, dim, index), saved in zip(optimizer._frozen, optimizer._snapshot, strict=True):
                param.index_copy_(dim, index, saved)
        optimizer._snapshot = []

    def release(self) -> None:
        """Remove the gradient hooks from the parameters (called when the optimizer is replaced)."""
        for handle in self._hook_handles:
            handle.remove()
        self._hook_handles = []
        self._frozen = []


_FREEZING_CLASSES: dict[type, type] = {}
_FREEZING_PREFIX = "PrimitiveFreezing"


def freezing_optimizer_class(base: type[th.optim.Optimizer]) -> type[th.optim.Optimizer]:
    """
    :param base: A ``torch.optim.Optimizer`` subclass (Adam, RMSprop, ...)
    :return: ``PrimitiveFreezing<Base>``: ``base`` with :class:`SliceFreezingOptimizer`, importable from this module
        (so that SB3's save pickles it by reference)
    """
    if isinstance(base, type) and issubclass(base, SliceFreezingOptimizer):
        return base
    if not (isinstance(base, type) and issubclass(base, th.optim.Optimizer)):
        raise TypeError(f"base must be a torch.optim.Optimizer subclass, got {base!r}")
    if base not in _FREEZING_CLASSES:
        name = _FREEZING_PREFIX + base.__name__
        cls = type(
            name, (SliceFreezingOptimizer, base), {"__module__": __name__, "__qualname__": name, "base_optimizer_class": base}
        )
        _FREEZING_CLASSES[base] = cls
        if getattr(th.optim, base.__name__, None) is base:
            globals()[name] = cls
    return _FREEZING_CLASSES[base]


def __getattr__(name: str) -> Any:  # PEP 562: unpickling PrimitiveFreezing<torch.optim class> in a fresh process
    if name.startswith(_FREEZING_PREFIX):
        base = getattr(th.optim, name[len(_FREEZING_PREFIX) :], None)
        if isinstance(base, type) and issubclass(base, th.optim.Optimizer):
            return freezing_optimizer_class(base)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


for _base in (th.optim.Adam, th.optim.AdamW, th.optim.RMSprop, th.optim.SGD):
    freezing_optimizer_class(_base)


def _base_optimizer(optimizer_class: type, optimizer_kwargs: dict[str, Any] | None) -> tuple[type, dict[str, Any]]:
    kwargs = {k: v for k, v in (optimizer_kwargs or {}).items() if k not in _FREEZE_KWARGS}
    if isinstance(optimizer_class, type) and issubclass(optimizer_class, SliceFreezingOptimizer):
        return optimizer_class.base_optimizer_class, kwargs
    return optimizer_class, kwargs


def _frozen_slices(policy: InfoBottleneckEnsemblePolicy, frozen: Sequence[int]) -> list[Any]:
    k = policy.n_primitives
    axes = policy.primitive_axes()
    specs: list[Any] = []
    for name, _ in policy.named_parameters():
        axis = axes[name]
        if axis is None or axis.role == "gate":  # shared parts and the learned gate are not frozen
            specs.append(None)
        else:
            specs.append([axis.dim, [g * k + f for g in range(axis.groups) for f in frozen]])
    return specs


def frozen_primitives(model: BaseAlgorithm | ActorCriticPolicy) -> list[int]:
    """
    :param model: A primitives model or policy
    :return: The indices of its frozen primitives (sorted)
    """
    policy = _ensemble_of(model)
    return sorted(int(k) for k in (policy.optimizer_kwargs or {}).get("frozen_primitives", []))


def _set_frozen(obj: BaseAlgorithm | ActorCriticPolicy, frozen: Sequence[int]) -> None:
    """Install an optimizer that keeps ``frozen`` fixed (or the plain base optimizer when empty), keeping its state."""
    policy = _ensemble_of(obj)
    frozen = sorted(set(frozen))
    base_class, base_kwargs = _base_optimizer(policy.optimizer_class, policy.optimizer_kwargs)
    if frozen:
        optimizer_class = freezing_optimizer_class(base_class)
        optimizer_kwargs = dict(base_kwargs, frozen_slices=_frozen_slices(policy, frozen), frozen_primitives=frozen)
    else:
        optimizer_class, optimizer_kwargs = base_class, base_kwargs
    old = getattr(policy, "optimizer", None)
    lr = old.param_groups[0]["lr"] if old is not None else policy._dummy_schedule(1.0)
    optimizer = optimizer_class(policy.parameters(), lr=lr, **optimizer_kwargs)  # type: ignore[call-arg]
    if old is not None:
        optimizer.load_state_dict(old.state_dict())  # same parameters, same base class: keep the moments
        if isinstance(old, SliceFreezingOptimizer):
            old.release()
    policy.optimizer = optimizer
    policy.optimizer_class = optimizer_class
    policy.optimizer_kwargs = optimizer_kwargs
    if isinstance(obj, BaseAlgorithm):  # what model.save stores and SB3's load rebuilds the policy from
        obj.policy_kwargs = dict(obj.policy_kwargs, optimizer_class=optimizer_class, optimizer_kwargs=optimizer_kwargs)


def freeze_primitives(model: ModelOrPolicy, indices: int | Sequence[int]) -> ModelOrPolicy:
    """
    Keep primitives fixed while the rest trains (fine-tuning after a transfer). In place; returns ``model``.

    Their policy trunk, encoder, decoder, log-std, value trunk and value head do not move during ``learn()``, with any
    optimizer (momentum included); the frozen set is saved with the model and re-applied by ``load``.

    :param model: A primitives model (``sb3_primitives.PPO`` / ``A2C``) or policy
    :param indices: Primitive(s) to freeze (added to those already frozen)
    :return: ``model``
    """
    policy = _ensemble_of(model)
    new = _check_indices(indices, policy.n_primitives, "indices")
    _set_frozen(model, sorted(set(frozen_primitives(model)) | set(new)))
    return model


def unfreeze_primitives(model: ModelOrPolicy, indices: int | Sequence[int] | None = None) -> ModelOrPolicy:
    """
    Let frozen primitives train again. In place; returns ``model``.

    :param model: A primitives model or policy
    :param indices: Primitive(s) to unfreeze; None: all
    :return: ``model``
    """
    policy = _ensemble_of(model)
    remaining: set[int] = set()
    if indices is not None:
        remaining = set(frozen_primitives(model)) - set(_check_indices(indices, policy.n_primitives, "indices"))
    _set_frozen(model, sorted(remaining))
    return model



__all__ = [
    "ModelOrPolicy",
    "SliceFreezingOptimizer",
    "freeze_primitives",
    "freezing_optimizer_class",
    "frozen_primitives",
    "unfreeze_primitives",
]
