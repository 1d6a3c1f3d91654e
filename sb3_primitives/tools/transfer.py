"""Plug-and-play primitives: copy, combine, add, remove, freeze and transfer them (paper §4.2, appendices C–F).

The paper's transfer experiments move primitives between tasks: two primitives trained on MiniGrid task A are
retrained on B ("retrain"), extended with a copy of themselves to four and trained on B ("copy and combine"), the
Four-rooms primitives are carried from 2 to 4 to 8 goals (continual learning), and one ant-walking primitive trained
in an open arena is copied four times into a cross maze whose observation also holds the goal (AntMaze, appendix F).

Every function here takes a model (``sb3_primitives.PPO`` / ``A2C``) or an ``InfoBottleneckEnsemblePolicy`` and returns
the same kind of object. Parameters are stacked tensors with the primitives along one axis (``ensemble.py``), so a
change of K builds a **new** object of the same class with SB3's own machinery (the same steps as
``BaseAlgorithm.load``: constructor with ``_init_setup_model=False``, the saved attributes, ``_setup_model``), which
rebuilds the optimizer, the rollout buffer and everything else that depends on K, and then copies the parameter
slices into it. The optimizer state is not carried over (a new task starts with fresh moments).

**Values.** SB3 sees ``V = sum_k V_k``. When primitives are copied the value heads are rescaled so that the total is
preserved: new primitive j drawn from source primitive (m, k) gets its head multiplied by ``1 / (c_mk * M)``, where
``c_mk`` is the number of new primitives drawn from (m, k) and M the number of source models. Hence combining a model
with a copy of itself, or copying every primitive n times, keeps ``V`` exactly; combining two different models gives
the mean of their value estimates; removing primitives keeps the remaining heads as they are (``V`` loses the removed
``V_k``). ``scale_values=False`` copies the heads unchanged.

**Growing the observation.** A 1-D Box observation ``x`` may grow to ``[x, g]`` (the new entries appended): every
parameter whose shape grows along one axis (the first layer that sees the observation) gets the old weights in the
leading block and zeros for the new inputs, so the transferred policy acts exactly as before until it learns to use
``g`` (AntMaze phase 1 -> phase 2, appendix F). A layer that is not linear in its input (e.g. a LayerNorm on the raw
observation) would break that guarantee.

**Freezing.** Slices of stacked tensors cannot use ``requires_grad``. Freezing primitives swaps the policy's optimizer
for a subclass of the same optimizer (:class:`SliceFreezingOptimizer`) that (1) zeroes the frozen slices' gradients
with tensor hooks, so gradient clipping and the moment estimates never see them, and (2) snapshots the frozen slices
before every ``step`` and restores them after it (``register_step_pre_hook`` / ``register_step_post_hook``), which is
exact under momentum and weight decay. Its class and the frozen slices live in ``policy_kwargs['optimizer_class']`` /
``['optimizer_kwargs']``: they are saved by ``model.save`` / ``policy.save`` and re-applied by SB3's ``load`` with no
extra call. A frozen primitive keeps its policy trunk, encoder, decoder, log-std, value trunk and value head fixed;
shared parts (``share_primitive_trunk=True`` trunk, the learned gate) are not frozen.
"""

from __future__ import annotations

import copy
from collections import Counter
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.common.checks import check_bool, check_int
from sb3_primitives.common.ensemble import PrimitiveAxis
from sb3_primitives.common.policies import InfoBottleneckEnsemblePolicy
from sb3_primitives.tools import freezing
from sb3_primitives.tools.freezing import (
    ModelOrPolicy,
    PrimitiveFreezingAdam,
    PrimitiveFreezingAdamW,
    PrimitiveFreezingRMSprop,
    PrimitiveFreezingSGD,
    SliceFreezingOptimizer,
    _base_optimizer,
    _check_indices,
    _ensemble_of,
    _policy_of,
    _set_frozen,
    freeze_primitives,
    freezing_optimizer_class,
    frozen_primitives,
    unfreeze_primitives,
)

Source = tuple[int, int] | None  # (index of the source model, primitive index in it), or None for a fresh primitive


def __getattr__(name: str) -> Any:  # PEP 562: PrimitiveFreezing<torch.optim class> pickled under this path (0.7)
    if name.startswith(freezing._FREEZING_PREFIX):
        return getattr(freezing, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# --- small helpers ------------------------------------------------------------------------------------------------
def _action_space_difference(old: spaces.Space, new: spaces.Space) -> str | None:
    """:return: how two action spaces differ, or None when the decoders fit both."""
    if type(old) is not type(new):
        return f"{type(old).__name__} vs {type(new).__name__}"
    if old.shape != new.shape:
        return f"shape {old.shape} vs {new.shape}"
    # (old and new have the same type: the isinstance checks on new only narrow it for mypy)
    if isinstance(old, spaces.Discrete) and isinstance(new, spaces.Discrete) and old.n != new.n:
        return f"n = {old.n} vs {new.n}"
    if (
        isinstance(old, spaces.MultiDiscrete)
        and isinstance(new, spaces.MultiDiscrete)
        and not np.array_equal(old.nvec, new.nvec)
    ):
        return f"nvec {old.nvec.tolist()} vs {new.nvec.tolist()}"
    if (
        isinstance(old, spaces.Box)
        and isinstance(new, spaces.Box)
        and not (np.array_equal(old.low, new.low) and np.array_equal(old.high, new.high))
    ):
        return f"bounds [{old.low.min()}, {old.high.max()}] vs [{new.low.min()}, {new.high.max()}]"
    return None


def _check_action_spaces(policies: Sequence[ActorCriticPolicy]) -> None:
    reference = policies[0].action_space
    for i, policy in enumerate(policies[1:], start=1):
        difference = _action_space_difference(reference, policy.action_space)
        if difference is not None:
            raise ValueError(
                f"models must share one action space: model 0 has {reference}, model {i} has {policy.action_space} "
                f"({difference})"
            )


def _check_observation_growth(old: spaces.Space, new: spaces.Space) -> None:
    """Same observation layout, or a 1-D Box ``x`` grown to ``[x, g]``; anything else is a ValueError."""
    if isinstance(old, spaces.Box) and isinstance(new, spaces.Box):
        if old.shape == new.shape:
            return
        if len(old.shape) != 1 or len(new.shape) != 1:
            raise ValueError(f"only a 1-D Box observation can grow ([x] -> [x, g]); got shape {old.shape} -> {new.shape}")
        if new.shape[0] < old.shape[0]:
            raise ValueError(
                f"the new observation must not be smaller than the old one: {old.shape[0]} -> {new.shape[0]} entries "
                "(only growing [x] -> [x, g] is supported)"
            )
        return
    if isinstance(old, spaces.Dict) and isinstance(new, spaces.Dict):
        if set(old.spaces) != set(new.spaces):
            raise ValueError(f"Dict observations must have the same keys: {sorted(old.spaces)} vs {sorted(new.spaces)}")
        for key in old.spaces:
            if old[key].shape != new[key].shape or type(old[key]) is not type(new[key]):
                raise ValueError(f"observation {key!r} differs: {old[key]} vs {new[key]} (only 1-D Box growth is supported)")
        return
    if type(old) is not type(new) or old.shape != new.shape:
        raise ValueError(f"observation spaces must match (or a 1-D Box may grow): {old} vs {new}")


def _axes_of(policy: ActorCriticPolicy) -> dict[str, PrimitiveAxis | None]:
    """:return: every state-dict key's primitive axis (None: shared); a flat SB3 policy has no primitive axis."""
    if isinstance(policy, InfoBottleneckEnsemblePolicy):
        return policy.primitive_axes()
    return dict.fromkeys(policy.state_dict())


def _slices(axis: PrimitiveAxis, n_primitives: int, k: int) -> list[tuple[slice | int, ...]]:
    """:return: the index tuples of primitive ``k``'s slices (one per group) along ``axis``."""
    return [(slice(None),) * axis.dim + (g * n_primitives + k,) for g in range(axis.groups)]


def _copy_grow(target: th.Tensor, source: th.Tensor, key: str) -> None:
    """Copy ``source`` into ``target``; if one axis grew (a new input), zero the new part (paper appendix F)."""
    if target.shape == source.shape:
        target.copy_(source)
        return
    grown = [t != s for t, s in zip(target.shape, source.shape, strict=False)]
    if target.dim() != source.dim() or sum(grown) != 1 or any(t < s for t, s in zip(target.shape, source.shape, strict=True)):
        raise ValueError(
            f"cannot transfer parameter {key!r} of shape {tuple(source.shape)} to shape {tuple(target.shape)}: only an "
            "observation that grows by appended entries ([x] -> [x, g]) is supported"
        )
    target.zero_()
    target[tuple(slice(0, s) for s in source.shape)].copy_(source)


# --- rebuilding with another K / observation space -----------------------------------------------------------------
def _new_model(
    model: BaseAlgorithm, env: Any, policy_updates: dict[str, Any], observation_space: spaces.Space | None
) -> BaseAlgorithm:
    """A fresh model of ``type(model)`` with ``model``'s saved attributes, built like ``BaseAlgorithm.load`` does."""
    data = model.__dict__.copy()
    exclude = set(model._excluded_save_params())
    state_dicts, torch_variables = model._get_torch_save_params()
    exclude.update(name.split(".")[0] for name in state_dicts + torch_variables)
    for name in exclude:
        data.pop(name, None)
    data = copy.deepcopy(data)
    base_class, base_kwargs = _base_optimizer(model.policy.optimizer_class, model.policy.optimizer_kwargs)
    policy_kwargs = dict(data.get("policy_kwargs") or {})
    policy_kwargs.update(optimizer_class=base_class, optimizer_kwargs=base_kwargs, **policy_updates)
    data["policy_kwargs"] = policy_kwargs
    data["_last_obs"] = None  # forces a reset before training (as SB3's load with an env)
    data["_last_episode_starts"] = None
    data["_last_original_obs"] = None
    new = type(model)(policy=data["policy_class"], env=env, device=model.device, _init_setup_model=False)  # type: ignore[call-arg]
    if new.env is not None:
        data["n_envs"] = new.env.num_envs
        data["observation_space"] = new.observation_space
        data["action_space"] = new.action_space
    elif observation_space is not None:
        data["observation_space"] = observation_space
    new.__dict__.update(data)
    new._setup_model()
    usage = getattr(new, "balance_usage", None)
    if usage is not None and len(usage) != new.policy.n_primitives:
        new.__dict__["balance_usage"] = None  # the balance's running usage was of other primitives: uniform again
    return new


def _new_policy(
    policy: ActorCriticPolicy, policy_updates: dict[str, Any], observation_space: spaces.Space
) -> ActorCriticPolicy:
    """A fresh policy of ``type(policy)``, built like ``BasePolicy.load`` does (constructor parameters)."""
    data = policy._get_constructor_parameters()
    base_class, base_kwargs = _base_optimizer(data["optimizer_class"], data.get("optimizer_kwargs"))
    data.update(
        optimizer_class=base_class, optimizer_kwargs=base_kwargs, observation_space=observation_space, **policy_updates
    )
    return type(policy)(**data).to(policy.device)


def _spaces_of(env: Any) -> tuple[spaces.Space, spaces.Space | None]:
    """:return: the observation and action spaces of an env / VecEnv / env id (no action space for a ``Space``)."""
    if isinstance(env, spaces.Space):
        return env, None
    if isinstance(env, str):
        with gym.make(env) as made:
            return made.observation_space, made.action_space
    if isinstance(env, (gym.Env, VecEnv)):
        return env.observation_space, env.action_space
    raise TypeError(f"env must be a gymnasium Env, a VecEnv, an env id or an observation Space, got {type(env).__name__}")


def _fill_parameters(
    new_policy: ActorCriticPolicy,
    policies: Sequence[ActorCriticPolicy],
    sources: Sequence[Source] | None,
    scale_values: bool,
    reset_decoder: bool = False,
) -> None:
    """
    Copy every parameter slice of ``new_policy`` from its source (``sources[j]`` for new primitive j), by the
    primitive axes the ensemble declares (``PrimitiveEnsemble.primitive_axes``).
    """
    src_states = [p.state_dict() for p in policies]
    state = {key: value.detach().clone() for key, value in new_policy.state_dict().items()}
    axes = _axes_of(new_policy)
    used = sorted({s[0] for s in sources if s is not None}) if sources is not None else [0]
    if not used:
        raise ValueError("at least one primitive must come from an existing model")
    k_new = len(sources) if sources is not None else 0
    k_src = [getattr(p, "n_primitives", 0) for p in policies]
    counts = Counter(s for s in sources if s is not None) if sources is not None else Counter()
    with th.no_grad():
        for key, target in state.items():
            axis = None if sources is None else axes[key]
            if axis is not None and axis.role == "decoder" and reset_decoder:
                continue  # a new action space: the decoders keep the new model's initialisation
            if axis is None:  # non-primitive: one source; combining distinct models needs them equal
                reference = src_states[used[0]][key]
                for m in used[1:]:
                    if not th.equal(src_states[m][key], reference):
                        raise ValueError(
                            f"parameter {key!r} is shared by all primitives (shared trunk or learned gate) and differs "
                            "between the models: their primitives cannot be combined"
                        )
                _copy_grow(target, reference, key)
                continue
            assert sources is not None
            for j, source in enumerate(sources):
                if source is None:
                    continue  # a fresh primitive keeps the new model's initialisation
                m, k = source
                src = src_states[m][key]
                for new_index, src_index in zip(_slices(axis, k_new, j), _slices(axis, k_src[m], k), strict=True):
                    _copy_grow(target[new_index], src[src_index], key)
                    if axis.role == "value" and scale_values:  # keep V = sum_k V_k (module docstring)
                        target[new_index] *= 1.0 / (counts[source] * len(used))
    new_policy.load_state_dict(state)


def _rebuild(
    template: ModelOrPolicy,
    items: Sequence[Any],
    sources: Sequence[Source] | None,
    env: Any = None,
    scale_values: bool = True,
    reset_decoder: bool = False,
) -> ModelOrPolicy:
    """Build an object like ``template`` holding the primitives ``sources`` of ``items`` (None: a flat copy)."""
    policies = [_policy_of(item, f"models[{i}]") for i, item in enumerate(items)]
    _check_action_spaces(policies)
    old_space = policies[0].observation_space
    new_space, new_actions = _spaces_of(env) if env is not None else (old_space, None)
    _check_observation_growth(old_space, new_space)
    updates: dict[str, Any] = {} if sources is None else {"n_primitives": len(sources)}
    old_actions = policies[0].action_space
    difference = None if new_actions is None else _action_space_difference(old_actions, new_actions)
    if difference is not None and not reset_decoder:
        raise ValueError(
            f"the new env's action space differs from the model's: {old_actions} vs {new_actions} ({difference}); "
            "pass reset_decoder=True to re-initialise every primitive's decoder for the new action space"
        )
    if difference is not None and sources is None:
        raise ValueError(f"a flat SB3 policy cannot change its action space ({difference})")
    if difference is not None and not isinstance(template, BaseAlgorithm):
        updates["action_space"] = new_actions  # a model takes its env's action space
    reset_decoder = difference is not None
    if isinstance(template, BaseAlgorithm):
        if env is None:
            env = template.get_env()
        elif isinstance(env, spaces.Space):
            env = None
        new: Any = _new_model(template, env, updates, new_space)
        new_policy = new.policy
    else:
        new = new_policy = _new_policy(template, updates, new_space)
    _fill_parameters(new_policy, policies, sources, scale_values, reset_decoder)
    if sources is not None:  # a primitive copied from a frozen one stays frozen
        frozen_src = [set(frozen_primitives(p)) for p in policies]
        frozen = [j for j, s in enumerate(sources) if s is not None and s[1] in frozen_src[s[0]]]
        if frozen:
            _set_frozen(new, frozen)
    return new


# --- public API ---------------------------------------------------------------------------------------------------
def transfer_to_env(
    model: ModelOrPolicy,
    env: Any,
    primitives: Sequence[int] | None = None,
    scale_values: bool = True,
    reset_decoder: bool = False,
) -> ModelOrPolicy:
    """
    Copy a model's primitives into a new model for another environment (paper §4.2: retrain, AntMaze).

    The observation layout may be the same, or a 1-D Box ``x`` may grow to ``[x, g]``: the new inputs get zero
    weights, so the result acts exactly as before until it learns to use ``g``. A flat SB3 model (``ActorCriticPolicy``)
    can be transferred too (``primitives`` must then be None).

    :param model: A trained model (or policy)
    :param env: The new environment (Env, VecEnv or id); for a policy, also an observation ``Space``
    :param primitives: Which primitives to copy, in order, repeats allowed (``[0, 0, 0, 0]``: four copies of
        primitive 0, appendix F); None: all of them
    :param scale_values: Rescale copied value heads so that ``V`` is preserved (module docstring)
    :param reset_decoder: Allow an env with another action space: every primitive keeps its extractor, trunks,
        encoder and value head, and gets a freshly initialised decoder (``decoder_net``, ``action_net`` and the
        Gaussian ``log_std``) for the new action space. Without it a different action space is a ``ValueError``
    :return: A new model of the same class (new optimizer and rollout buffer; ``learn()`` continues)
    """
    policy = _policy_of(model)
    if not isinstance(policy, InfoBottleneckEnsemblePolicy):
        if primitives is not None:
            raise TypeError(f"primitives can only be chosen for an InfoBottleneckEnsemblePolicy, got {type(policy).__name__}")
        return _rebuild(model, [model], None, env)
    chosen = (
        list(range(policy.n_primitives))
        if primitives is None
        else _check_indices(primitives, policy.n_primitives, "primitives", allow_repeats=True)
    )
    if not chosen:
        raise ValueError("primitives must name at least one primitive")
    return _rebuild(model, [model], [(0, k) for k in chosen], env, scale_values, check_bool("reset_decoder", reset_decoder))


def combine(*models: Any, env: Any = None, scale_values: bool = True, reset_decoder: bool = False) -> Any:
    """
    One ensemble of ``K1 + K2 + ...`` primitives from several models / policies (paper §4.2, copy and combine).

    The primitives keep their order (model 0's first). Combining a model with a copy of itself gives the same action
    distribution (``alpha`` halves per copy, the mixture is unchanged) and, with ``scale_values``, the same value.

    :param models: Models (or policies) with the same action and observation spaces and the same architecture
    :param env: Env of the result (default: the first model's)
    :param scale_values: Rescale the value heads so that ``V`` is the mean of the models' values (module docstring)
    :param reset_decoder: Allow an ``env`` with another action space (fresh decoders, see :func:`transfer_to_env`)
    :return: A new object of the first one's class
    """
    if len(models) == 1 and isinstance(models[0], (list, tuple)):
        models = tuple(models[0])
    if len(models) < 1:
        raise ValueError("combine needs at least one model")
    policies = [_ensemble_of(m, f"models[{i}]") for i, m in enumerate(models)]
    _check_action_spaces(policies)
    reference = policies[0]
    ignore = ("n_primitives", "lr_schedule", "optimizer_class", "optimizer_kwargs", "observation_space", "action_space")
    ref_params = {k: v for k, v in reference._get_constructor_parameters().items() if k not in ignore}
    for i, policy in enumerate(policies[1:], start=1):
        if policy.observation_space != reference.observation_space:
            raise ValueError(
                f"models must share one observation space: model 0 has {reference.observation_space}, model {i} has "
                f"{policy.observation_space} (transfer_to_env first)"
            )
        params = {k: v for k, v in policy._get_constructor_parameters().items() if k not in ignore}
        diff = sorted(k for k in ref_params if params.get(k) != ref_params[k])
        if diff:
            raise ValueError(f"models must have the same architecture: model {i} differs from model 0 in {diff}")
    sources = [(m, k) for m, policy in enumerate(policies) for k in range(policy.n_primitives)]
    return _rebuild(models[0], models, sources, env, scale_values, check_bool("reset_decoder", reset_decoder))


def add_primitives(
    model: ModelOrPolicy,
    n_fresh: int = 0,
    copies: Sequence[int] = (),
    scale_values: bool = True,
) -> ModelOrPolicy:
    """
    Add primitives: copies of existing ones and / or freshly initialised ones (appended in that order).

    :param model: A primitives model or policy
    :param n_fresh: Number of new, freshly initialised primitives
    :param copies: Existing primitives to copy (repeats allowed)
    :param scale_values: A primitive and its copies share its value head (``V`` preserved by the copies)
    :return: A new object of the same class with ``K + len(copies) + n_fresh`` primitives
    """
    policy = _ensemble_of(model)
    n_fresh = check_int("n_fresh", n_fresh, minimum=0)
    copied = _check_indices(copies, policy.n_primitives, "copies", allow_repeats=True) if len(np.atleast_1d(copies)) else []
    if n_fresh == 0 and not copied:
        raise ValueError("add_primitives needs n_fresh >= 1 or at least one index in copies")
    sources: list[Source] = [(0, k) for k in range(policy.n_primitives)] + [(0, k) for k in copied] + [None] * int(n_fresh)
    return _rebuild(model, [model], sources, None, scale_values)


def remove_primitives(model: ModelOrPolicy, indices: int | Sequence[int]) -> ModelOrPolicy:
    """
    Remove primitives; the selection ``alpha`` renormalises over the rest (the softmax runs over the remaining ones).

    :param model: A primitives model or policy
    :param indices: Primitive(s) to remove
    :return: A new object of the same class with the remaining primitives, in their order
    """
    policy = _ensemble_of(model)
    removed = set(_check_indices(indices, policy.n_primitives, "indices"))
    kept = [k for k in range(policy.n_primitives) if k not in removed]
    if not kept:
        raise ValueError(f"cannot remove every primitive ({policy.n_primitives} of {policy.n_primitives}): keep at least one")
    return _rebuild(model, [model], [(0, k) for k in kept], None, scale_values=False)


__all__ = [
    "PrimitiveFreezingAdam",
    "PrimitiveFreezingAdamW",
    "PrimitiveFreezingRMSprop",
    "PrimitiveFreezingSGD",
    "SliceFreezingOptimizer",
    "add_primitives",
    "combine",
    "freeze_primitives",
    "freezing_optimizer_class",
    "frozen_primitives",
    "remove_primitives",
    "transfer_to_env",
    "unfreeze_primitives",
]
