"""The MLSH policy: a master over K sub-policies (Frans et al. 2018, §3-4; openai/mlsh ``policy_network.py``,
``subpolicy_network.py``).

- **Master** ``pi_theta(k | s)``: an SB3-style MLP actor-critic whose "action" is the index of a sub-policy
  (Categorical over K) with its own value head. It is re-initialised for every task (:meth:`MLSHPolicy.reset_master`).
- **Sub-policies** ``pi_phi_k(a | s)``: K actor-critics stored on a leading axis with this package's batched ensemble
  pieces (:class:`~sb3_primitives.common.ensemble.StackedExtractor`, :class:`~sb3_primitives.common.ensemble.BatchedMLP`,
  :class:`~sb3_primitives.common.ensemble.BatchedLinear`): all K run in one call, the chosen one's row is gathered.
- The chosen sub-policy acts for ``macro_duration`` steps, then the master chooses again; an episode start also
  forces a new choice. The per-env state ``(chosen, remaining)`` is what :meth:`MLSHPolicy.predict` carries (like
  sb3-contrib's recurrent ``predict``): ``remaining`` is the number of steps the current sub-policy still acts before
  the next choice (0: choose at the next step).
- **Task groups** (``n_masters`` = MLSHPPO's ``n_task_groups``): G masters, one per group of envs; master 0 keeps
  the attributes above, masters 1..G-1 are in ``group_masters``; ``groups`` (``(B,)`` group per sample) picks the
  master of each sample, None: master 0.
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import (
    CategoricalDistribution,
    DiagGaussianDistribution,
    Distribution,
    make_proba_distribution,
)
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim, preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor, MlpExtractor
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_primitives.common.checks import OptionError, check_bool, check_float, check_int, check_int_list
from sb3_primitives.common.ensemble import BatchedLinear, BatchedMLP, StackedExtractor

MLSHState = tuple[np.ndarray, np.ndarray]  # (chosen, remaining), each (n_envs,) int64


class MLSHStep(NamedTuple):
    """One step of the two-level policy for a batch of envs (tensors, batch first)."""

    actions: th.Tensor  # (B, ...) sub-policy actions
    chosen: th.Tensor  # (B,) acting sub-policy
    remaining: th.Tensor  # (B,) steps it still acts after this one
    decided: th.Tensor  # (B,) bool: the master chose at this step
    master_values: th.Tensor  # (B,) V_master(s) (meaningful where decided)
    master_log_prob: th.Tensor  # (B,) log pi_master(chosen | s) (meaningful where decided)
    values: th.Tensor  # (B,) V_chosen(s)
    log_prob: th.Tensor  # (B,) log pi_chosen(a | s)


def _arch(name: str, value: Any) -> tuple[list[int], list[int]]:
    if isinstance(value, dict):
        unknown = set(value) - {"pi", "vf"}
        if unknown:
            raise OptionError(f"{name} must be a list of ints or dict(pi=[...], vf=[...]), got the keys {sorted(unknown)}")
        return check_int_list(f"{name}['pi']", value.get("pi", []), 1), check_int_list(f"{name}['vf']", value.get("vf", []), 1)
    arch = check_int_list(name, value, 1)
    return arch, arch


class MLSHPolicy(BasePolicy):
    """
    Master policy over K shared sub-policies (MLSH).

    :param observation_space: Observation space (Box, Discrete, MultiDiscrete or MultiBinary)
    :param action_space: Action space of the sub-policies
    :param lr_schedule: Learning-rate schedule of the sub-policies
    :param master_lr_schedule: Learning-rate schedule of the master (None: ``lr_schedule``)
    :param n_subpolicies: K (MLSH: 2 for the moving bandits)
    :param macro_duration: N, the steps a chosen sub-policy acts before the master chooses again (MLSH: 10 for the
        bandits); ``MLSHPPO`` passes its own
    :param net_arch: Hidden layers of each sub-policy's policy and value networks (list, or dict(pi=..., vf=...));
        None: ``[32, 32]`` (MLSH)
    :param master_net_arch: Hidden layers of the master's policy and value networks; None: ``[32, 32]`` (MLSH)
    :param activation_fn: Activation (MLSH: tanh)
    :param ortho_init: SB3's orthogonal initialisation (gains sqrt(2), action 0.01, value 1)
    :param use_sde: Not supported (must be False; SB3 passes it)
    :param log_std_init: Initial log-std of Gaussian actions
    :param features_extractor_class: Features extractor of the master and of each sub-policy (one instance each)
    :param features_extractor_kwargs: Its keyword arguments
    :param normalize_images: Divide image observations by 255
    :param optimizer_class: Optimizer of both levels (one instance each)
    :param optimizer_kwargs: Its keyword arguments
    :param n_masters: G, the masters (one per task group; ``MLSHPPO`` passes its ``n_task_groups``)
    """

    master_optimizer: th.optim.Optimizer

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        master_lr_schedule: Schedule | None = None,
        n_subpolicies: int = 2,
        macro_duration: int = 10,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        master_net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.Tanh,
        ortho_init: bool = True,
        use_sde: bool = False,
        log_std_init: float = 0.0,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_masters: int = 1,
    ) -> None:
        if isinstance(observation_space, spaces.Dict):
            raise OptionError("MLSHPolicy supports Box, Discrete, MultiDiscrete and MultiBinary observations, not Dict")
        if check_bool("use_sde", use_sde):
            raise OptionError("use_sde must be False: MLSHPolicy does not support gSDE")
        if optimizer_kwargs is None:
            optimizer_kwargs = {}
            if optimizer_class == th.optim.Adam:
                optimizer_kwargs["eps"] = 1e-5  # SB3's ActorCriticPolicy default
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs or {},
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            normalize_images=normalize_images,
            squash_output=False,
        )
        self.n_subpolicies = check_int("n_subpolicies", n_subpolicies, minimum=1)
        self.macro_duration = check_int("macro_duration", macro_duration, minimum=1)
        self.n_masters = check_int("n_masters", n_masters, minimum=1)
        self.net_arch = [32, 32] if net_arch is None else net_arch
        self.master_net_arch = [32, 32] if master_net_arch is None else master_net_arch
        self._sub_arch = _arch("net_arch", self.net_arch)
        self._master_arch = _arch("master_net_arch", self.master_net_arch)
        if not (isinstance(activation_fn, type) and issubclass(activation_fn, nn.Module)):
            raise OptionError(f"activation_fn must be a torch.nn.Module class (e.g. nn.Tanh), got {activation_fn!r}")
        self.activation_fn = activation_fn
        self.ortho_init = check_bool("ortho_init", ortho_init)
        self.log_std_init = check_float("log_std_init", log_std_init)
        self.use_sde = False
        self.action_dist = make_proba_distribution(action_space)
        self.master_dist = CategoricalDistribution(self.n_subpolicies)
        self._build(lr_schedule, master_lr_schedule or lr_schedule)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                n_subpolicies=self.n_subpolicies,
                macro_duration=self.macro_duration,
                n_masters=self.n_masters,
                net_arch=self.net_arch,
                master_net_arch=self.master_net_arch,
                activation_fn=self.activation_fn,
                ortho_init=self.ortho_init,
                log_std_init=self.log_std_init,
                lr_schedule=self._dummy_schedule,  # dummy lr schedule, not needed for loading policy alone
                master_lr_schedule=self._dummy_schedule,
            )
        )
        return data

    # --- networks --------------------------------------------------------------------------------------------------
    def _build(self, lr_schedule: Schedule, master_lr_schedule: Schedule) -> None:
        k = self.n_subpolicies
        make_extractor = partial(self.features_extractor_class, self.observation_space, **self.features_extractor_kwargs)
        # sub-policies: K stacked actor-critics
        self.sub_extractor = StackedExtractor(make_extractor, k)
        features_dim = self.sub_extractor.features_dim
        pi_arch, vf_arch = self._sub_arch
        self.sub_pi = BatchedMLP(k, features_dim, pi_arch, self.activation_fn)
        self.sub_vf = BatchedMLP(k, features_dim, vf_arch, self.activation_fn)
        pi_out = self.sub_pi.out_features
        self.gaussian = isinstance(self.action_dist, DiagGaussianDistribution)
        if self.gaussian:
            n_params = get_action_dim(self.action_space)
            self.sub_log_std = nn.Parameter(th.full((k, n_params), self.log_std_init))
        elif isinstance(self.action_space, spaces.Discrete):
            n_params = int(self.action_space.n)
        elif isinstance(self.action_space, spaces.MultiDiscrete):
            n_params = int(np.sum(self.action_space.nvec))
        elif isinstance(self.action_space, spaces.MultiBinary):
            n_params = int(np.prod(self.action_space.shape))
        else:
            raise OptionError(f"MLSHPolicy does not support the action space {self.action_space}")
        self.sub_action = BatchedLinear(k, pi_out, n_params)
        self.sub_value = BatchedLinear(k, self.sub_vf.out_features, 1)
        # master: an SB3 MLP actor-critic over the K choices
        self.master_extractor = make_extractor()
        master_pi, master_vf = self._master_arch
        self.master_net = MlpExtractor(
            self.master_extractor.features_dim, dict(pi=master_pi, vf=master_vf), self.activation_fn, self.device
        )
        self.master_action = nn.Linear(self.master_net.latent_dim_pi, k)
        self.master_value = nn.Linear(self.master_net.latent_dim_vf, 1)
        self.group_masters = nn.ModuleList()  # masters 1..G-1 (empty with one task group)
        for _ in range(self.n_masters - 1):
            extractor = make_extractor()
            net = MlpExtractor(extractor.features_dim, dict(pi=master_pi, vf=master_vf), self.activation_fn, self.device)
            action, value = nn.Linear(net.latent_dim_pi, k), nn.Linear(net.latent_dim_vf, 1)
            self.group_masters.append(nn.ModuleDict(dict(extractor=extractor, net=net, action=action, value=value)))
        if self.ortho_init:
            self.sub_extractor.reset_parameters(np.sqrt(2))
            self.sub_pi.reset_parameters(np.sqrt(2))
            self.sub_vf.reset_parameters(np.sqrt(2))
            self.sub_action.reset_parameters(0.01)
            self.sub_value.reset_parameters(1.0)
        self._lr_schedule, self._master_lr_schedule = lr_schedule, master_lr_schedule
        self.sub_optimizer = self.optimizer_class(self.subpolicy_parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]
        self.optimizer = self.sub_optimizer  # SB3 code that reads policy.optimizer
        self.reset_master()

    def subpolicy_parameters(self) -> list[nn.Parameter]:
        """:return: Every sub-policy parameter (each has the K sub-policies on its first axis)."""
        modules = (self.sub_extractor, self.sub_pi, self.sub_vf, self.sub_action, self.sub_value)
        params = [p for m in modules for p in m.parameters()]
        return params + ([self.sub_log_std] if self.gaussian else [])

    def master_modules(self, group: int = 0) -> tuple[nn.Module, MlpExtractor, nn.Linear, nn.Linear]:
        """:return: Master ``group``'s features extractor, MLP, action and value layers."""
        if group == 0:
            return self.master_extractor, self.master_net, self.master_action, self.master_value
        m = cast(nn.ModuleDict, self.group_masters[group - 1])
        return m["extractor"], m["net"], m["action"], m["value"]  # type: ignore[return-value]

    def master_parameters(self, group: int | None = None) -> list[nn.Parameter]:
        """:return: Every master parameter (of master ``group`` only, if given)."""
        groups = range(self.n_masters) if group is None else [group]
        return [p for g in groups for m in self.master_modules(g) for p in m.parameters()]

    def reset_master(self, group: int | None = None) -> None:
        """
        Re-initialise the master (networks and optimizer state): MLSH's ``policy.reset()`` at each new task.

        :param group: Only this task group's master (its parameters' optimizer state is dropped); None: all
        """
        for g in range(self.n_masters) if group is None else [group]:
            extractor, net, action, value = self.master_modules(g)
            gains = {extractor: np.sqrt(2), net: np.sqrt(2), action: 0.01, value: 1.0}
            for module, gain in gains.items():
                for layer in module.modules():  # PyTorch's default initialisation of every layer
                    reset = getattr(layer, "reset_parameters", None)
                    if callable(reset):
                        reset()
                if self.ortho_init:
                    module.apply(partial(self.init_weights, gain=gain))
        if group is not None:
            for p in self.master_parameters(group):
                self.master_optimizer.state.pop(p, None)
            return
        params: Any = self.master_parameters()
        if self.n_masters > 1:  # one parameter group per master
            params = [dict(params=self.master_parameters(g)) for g in range(self.n_masters)]
        self.master_optimizer = self.optimizer_class(
            params,
            lr=self._master_lr_schedule(1),
            **self.optimizer_kwargs,  # type: ignore[call-arg]
        )

    # --- forward pieces --------------------------------------------------------------------------------------------
    def master_forward(self, obs: PyTorchObs, groups: th.Tensor | None = None) -> tuple[th.Tensor, th.Tensor]:
        """
        :param obs: Observation batch (not preprocessed)
        :param groups: Task group of each observation ``(B,)`` (its master acts); None: master 0
        :return: Master logits ``(B, K)`` and values ``(B,)``
        """
        if groups is None or self.n_masters == 1:
            return self._one_master(obs, 0)
        assert isinstance(obs, th.Tensor)
        indices = [th.nonzero(groups == g).flatten() for g in range(self.n_masters)]
        parts = [self._one_master(obs[idx], g) for g, idx in enumerate(indices) if len(idx) > 0]
        inverse = th.argsort(th.cat(indices))  # back to the batch's order
        return th.cat([p[0] for p in parts])[inverse], th.cat([p[1] for p in parts])[inverse]

    def _one_master(self, obs: PyTorchObs, group: int) -> tuple[th.Tensor, th.Tensor]:
        extractor, net, action, value = self.master_modules(group)
        latent_pi, latent_vf = net(self.extract_features(obs, extractor))  # type: ignore[arg-type]
        return action(latent_pi), value(latent_vf)[:, 0]

    def _masters(self, obs: PyTorchObs, groups: th.Tensor | None) -> tuple[th.Tensor, th.Tensor]:
        return self.master_forward(obs) if groups is None else self.master_forward(obs, groups)

    def subpolicy_forward(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """
        All K sub-policies at once.

        :param obs: Observation batch (not preprocessed)
        :return: Action-distribution parameters ``(K, B, P)`` and values ``(K, B)``
        """
        preprocessed = preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images)
        features = self.sub_extractor(preprocessed)
        if features.dim() == 2:  # a stateless extractor: shared by all K
            features = features.unsqueeze(0).expand(self.n_subpolicies, -1, -1)
        params = self.sub_action(self.sub_pi(features))
        values = self.sub_value(self.sub_vf(features))[..., 0]
        return params, values

    def _sub_distribution(self, params: th.Tensor, chosen: th.Tensor) -> Distribution:
        batch = th.arange(params.shape[1], device=params.device)
        picked = params[chosen, batch]
        if self.gaussian:
            return self.action_dist.proba_distribution(picked, self.sub_log_std[chosen])
        return self.action_dist.proba_distribution(picked)

    def subpolicy_values(self, obs: PyTorchObs, chosen: th.Tensor) -> th.Tensor:
        """:return: ``V_chosen(s)``, ``(B,)``."""
        _, values = self.subpolicy_forward(obs)
        return values[chosen, th.arange(values.shape[1], device=values.device)]

    def master_values(self, obs: PyTorchObs, groups: th.Tensor | None = None) -> th.Tensor:
        """:return: ``V_master(s)``, ``(B,)`` (each observation's group's master; None: master 0)."""
        return self._masters(obs, groups)[1]

    def evaluate_master(
        self, obs: PyTorchObs, chosen: th.Tensor, groups: th.Tensor | None = None
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """
        :param obs: Decision observations
        :param chosen: The sub-policies chosen there ``(B,)``
        :param groups: Task group of each ``(B,)``; None: master 0
        :return: Master values, log-probabilities of ``chosen`` and entropies, each ``(B,)``
        """
        logits, values = self._masters(obs, groups)
        dist = self.master_dist.proba_distribution(logits)
        return values, dist.log_prob(chosen), dist.entropy()

    def evaluate_actions(
        self, obs: PyTorchObs, actions: th.Tensor, chosen: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        """
        :param obs: Observations
        :param actions: Actions taken
        :param chosen: The sub-policy that took each ``(B,)``
        :return: ``V_chosen(s)``, ``log pi_chosen(a | s)`` and its entropy, each ``(B,)``
        """
        params, values = self.subpolicy_forward(obs)
        dist = self._sub_distribution(params, chosen)
        values = values[chosen, th.arange(values.shape[1], device=values.device)]
        if isinstance(self.action_space, spaces.MultiBinary):
            actions = actions.float()  # the buffer keeps the space's int8: torch's Bernoulli wants floats
        return values, dist.log_prob(actions), dist.entropy()

    # --- acting ----------------------------------------------------------------------------------------------------
    def step(
        self,
        obs: PyTorchObs,
        chosen: th.Tensor,
        remaining: th.Tensor,
        episode_start: th.Tensor,
        macro_duration: int | None = None,
        deterministic: bool = False,
        random_prob: float = 0.0,
        groups: th.Tensor | None = None,
    ) -> MLSHStep:
        """
        One step for a batch of envs: the master chooses where ``remaining == 0`` or an episode starts, then the
        chosen sub-policies act. Rollouts and :meth:`predict` both act through this.

        :param obs: Observations ``(B, ...)``
        :param chosen: Current sub-policy per env ``(B,)``
        :param remaining: Steps it still acts ``(B,)``
        :param episode_start: Whether each env starts an episode ``(B,)`` bool
        :param macro_duration: N, the steps a chosen sub-policy acts (None: ``self.macro_duration``)
        :param deterministic: Mode of both levels (else samples)
        :param random_prob: Probability of a uniformly random choice at a decision (MLSH's 0.1 during training)
        :param groups: Task group of each env ``(B,)`` (its master chooses); None: master 0
        :return: An :class:`MLSHStep`
        """
        duration = self.macro_duration if macro_duration is None else macro_duration
        decided = (remaining <= 0) | episode_start.bool()
        logits, master_values = self._masters(obs, groups)
        master = self.master_dist.proba_distribution(logits)
        new_choice = master.get_actions(deterministic=deterministic)
        if random_prob > 0.0:
            explore = th.rand(new_choice.shape, device=new_choice.device) < random_prob
            new_choice = th.where(explore, th.randint_like(new_choice, self.n_subpolicies), new_choice)
        chosen = th.where(decided, new_choice, chosen.long())
        remaining = th.where(decided, th.full_like(remaining, duration), remaining) - 1
        params, values = self.subpolicy_forward(obs)
        dist = self._sub_distribution(params, chosen)
        actions = dist.get_actions(deterministic=deterministic)
        values = values[chosen, th.arange(values.shape[1], device=values.device)]
        return MLSHStep(
            actions, chosen, remaining, decided, master_values, master.log_prob(chosen), values, dist.log_prob(actions)
        )

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        """Stateless action: every observation is a decision point (use :meth:`predict` to hold sub-policies)."""
        n = self._batch_size(obs)
        zeros = th.zeros(n, dtype=th.long, device=self.device)
        return self.step(obs, zeros, zeros, th.ones(n, dtype=th.bool, device=self.device), 1, deterministic).actions

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self.forward(observation, deterministic)

    @staticmethod
    def _batch_size(obs: PyTorchObs) -> int:
        assert isinstance(obs, th.Tensor)
        return int(obs.shape[0])

    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray,
        state: MLSHState | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
        macro_duration: int | None = None,
        task_group: int | np.ndarray | None = None,
    ) -> tuple[np.ndarray, MLSHState]:
        """
        Actions from observations, holding each env's sub-policy for ``macro_duration`` steps (sb3-contrib's
        recurrent ``predict`` API: pass the returned state back with the next observation).

        :param observation: Observation(s)
        :param state: ``(chosen, remaining)`` per env, or None (every env chooses now)
        :param episode_start: Whether each env starts an episode (forces a choice); None: no env does
        :param deterministic: Mode of both levels
        :param macro_duration: N; None: ``self.macro_duration``
        :param task_group: Whose master chooses: a task group for every env, or one per env; None: group 0's
        :return: The actions and the next state
        """
        macro_duration = self.macro_duration if macro_duration is None else macro_duration
        macro_duration = check_int("macro_duration", macro_duration, minimum=1)
        self.set_training_mode(False)
        obs_tensor, vectorized_env = self.obs_to_tensor(observation)
        n_envs = self._batch_size(obs_tensor)
        if state is None:
            state = (np.zeros(n_envs, dtype=np.int64), np.zeros(n_envs, dtype=np.int64))
        chosen, remaining = (np.asarray(s, dtype=np.int64).reshape(-1) for s in state)
        if chosen.shape[0] != n_envs or remaining.shape[0] != n_envs:
            raise OptionError(
                f"state must hold (chosen, remaining) for {n_envs} envs, got shapes {chosen.shape}, {remaining.shape}"
            )
        if chosen.min() < 0 or chosen.max() >= self.n_subpolicies:
            raise OptionError(f"state's chosen sub-policies must be in [0, {self.n_subpolicies}), got {chosen}")
        starts = np.zeros(n_envs, dtype=bool) if episode_start is None else np.asarray(episode_start, dtype=bool).reshape(-1)
        groups = None
        if task_group is not None:
            groups = np.broadcast_to(np.asarray(task_group, dtype=np.int64), (n_envs,)).copy()
            if groups.min() < 0 or groups.max() >= self.n_masters:
                raise OptionError(f"task_group must be in [0, {self.n_masters}), got {task_group}")
        with th.no_grad():
            out = self.step(
                obs_tensor,
                th.as_tensor(chosen, device=self.device),
                th.as_tensor(remaining, device=self.device),
                th.as_tensor(starts, device=self.device),
                macro_duration,
                deterministic,
                groups=None if groups is None else th.as_tensor(groups, device=self.device),
            )
        actions = out.actions.cpu().numpy().reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        if isinstance(self.action_space, spaces.Box):
            actions = np.clip(actions, self.action_space.low, self.action_space.high)
        new_state = (out.chosen.cpu().numpy().astype(np.int64), out.remaining.cpu().numpy().astype(np.int64))
        if not vectorized_env:
            actions = actions.squeeze(axis=0)
        return actions, new_state


__all__ = ["MLSHPolicy", "MLSHState", "MLSHStep"]
