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
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple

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
    """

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

    def master_parameters(self) -> list[nn.Parameter]:
        """:return: Every master parameter."""
        modules = (self.master_extractor, self.master_net, self.master_action, self.master_value)
        return [p for m in modules for p in m.parameters()]

    def reset_master(self) -> None:
        """Re-initialise the master (networks and optimizer state): MLSH's ``policy.reset()`` at each new task."""
        gains = {
            self.master_extractor: np.sqrt(2),
            self.master_net: np.sqrt(2),
            self.master_action: 0.01,
            self.master_value: 1.0,
        }
        for module, gain in gains.items():
            for layer in module.modules():  # PyTorch's default initialisation of every layer
                reset = getattr(layer, "reset_parameters", None)
                if callable(reset):
                    reset()
            if self.ortho_init:
                module.apply(partial(self.init_weights, gain=gain))
        self.master_optimizer = self.optimizer_class(
            self.master_parameters(),
            lr=self._master_lr_schedule(1),
            **self.optimizer_kwargs,  # type: ignore[call-arg]
        )

    # --- forward pieces --------------------------------------------------------------------------------------------
    def master_forward(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """
        :param obs: Observation batch (not preprocessed)
        :return: Master logits ``(B, K)`` and values ``(B,)``
        """
        features = self.extract_features(obs, self.master_extractor)
        latent_pi, latent_vf = self.master_net(features)
        return self.master_action(latent_pi), self.master_value(latent_vf)[:, 0]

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

    def master_values(self, obs: PyTorchObs) -> th.Tensor:
        """:return: ``V_master(s)``, ``(B,)``."""
        return self.master_forward(obs)[1]

    def evaluate_master(self, obs: PyTorchObs, chosen: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """
        :param obs: Decision observations
        :param chosen: The sub-policies chosen there ``(B,)``
        :return: Master values, log-probabilities of ``chosen`` and entropies, each ``(B,)``
        """
        logits, values = self.master_forward(obs)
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
        :return: An :class:`MLSHStep`
        """
        duration = self.macro_duration if macro_duration is None else macro_duration
        decided = (remaining <= 0) | episode_start.bool()
        logits, master_values = self.master_forward(obs)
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
    ) -> tuple[np.ndarray, MLSHState]:
        """
        Actions from observations, holding each env's sub-policy for ``macro_duration`` steps (sb3-contrib's
        recurrent ``predict`` API: pass the returned state back with the next observation).

        :param observation: Observation(s)
        :param state: ``(chosen, remaining)`` per env, or None (every env chooses now)
        :param episode_start: Whether each env starts an episode (forces a choice); None: no env does
        :param deterministic: Mode of both levels
        :param macro_duration: N; None: ``self.macro_duration``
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
        with th.no_grad():
            out = self.step(
                obs_tensor,
                th.as_tensor(chosen, device=self.device),
                th.as_tensor(remaining, device=self.device),
                th.as_tensor(starts, device=self.device),
                macro_duration,
                deterministic,
            )
        actions = out.actions.cpu().numpy().reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        if isinstance(self.action_space, spaces.Box):
            actions = np.clip(actions, self.action_space.low, self.action_space.high)
        new_state = (out.chosen.cpu().numpy().astype(np.int64), out.remaining.cpu().numpy().astype(np.int64))
        if not vectorized_env:
            actions = actions.squeeze(axis=0)
        return actions, new_state


__all__ = ["MLSHPolicy", "MLSHState", "MLSHStep"]
