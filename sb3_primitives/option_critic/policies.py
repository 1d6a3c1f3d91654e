"""The Option-Critic policy: intra-option policies, terminations, option values and the policy over options.

Networks (Bacon et al. 2017, sec. 3; Klissarov et al. 2017, sec. 3), all on one shared features extractor:

- ``K`` intra-option policies ``pi_o(a | s)``: one :class:`~sb3_primitives.common.ensemble.BatchedMLP` trunk and one
  :class:`~sb3_primitives.common.ensemble.BatchedLinear` head, stacked on a leading option axis, so a single forward gives the
  ``(K, B, ...)`` parameters of every option. Categorical (``Discrete``) or diagonal Gaussian with a state-independent
  log-std per option (``Box``).
- Option values ``Q_Omega(s, o)``: an MLP with ``K`` outputs (``net_arch["vf"]``).
- Terminations ``beta_o(s)``: an MLP with ``K`` sigmoid outputs (same architecture, its own parameters).
- The policy over options ``pi_Omega(o | s)`` (``option_policy``):

  * ``"softmax"``: a learned softmax over ``K`` logits (a third MLP of that architecture), trained with a clipped PPO
    objective on the steps where an option was drawn (PPOC, Klissarov et al. 2017),
  * ``"epsilon_greedy"``: epsilon-greedy over ``Q_Omega(s, .)`` (Bacon et al. 2017), no parameters of its own.

  ``V_Omega(s) = sum_o pi_Omega(o | s) Q_Omega(s, o)`` in both cases (the greedy max of Bacon et al. when epsilon is 0).

  These two or three networks are also stacked (:class:`~sb3_primitives.common.ensemble.BatchedMLP`): one call each.

Acting (:meth:`OptionCriticPolicy.act`): at an episode start the option is drawn from ``pi_Omega``; otherwise the
previous option ``o`` terminates with probability ``beta_o(s)`` and, if it does, a new option is drawn from
``pi_Omega(. | s)`` (which may draw ``o`` again). The action is then drawn from ``pi_o(. | s)`` of the current option.
With ``deterministic=True`` the action is the mode, an option terminates when ``beta_o(s) >= 0.5`` and the drawn
option is the most likely one under ``pi_Omega``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor, FlattenExtractor, NatureCNN
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_primitives.common.checks import OptionError, check_bool, check_choice, check_float, check_int
from sb3_primitives.common.ensemble import BatchedLinear, BatchedMLP

OPTION_POLICIES = ("softmax", "epsilon_greedy")
NET_ARCH_KEYS = ("pi", "vf")


class OptionOutputs(NamedTuple):
    """Everything one forward computes, for a batch of ``B`` observations and ``K`` options."""

    action_params: th.Tensor  # (K, B, n): logits (Discrete) or Gaussian means (Box) of every option
    q_values: th.Tensor  # (B, K) Q_Omega(s, o)
    terminations: th.Tensor  # (B, K) beta_o(s)
    option_log_probs: th.Tensor  # (B, K) log pi_Omega(o | s)


class OptionStep(NamedTuple):
    """One acting step (:meth:`OptionCriticPolicy.act`), per env."""

    actions: th.Tensor
    options: th.Tensor  # (B,) current option o_t
    terminated: th.Tensor  # (B,) bool: the previous option's termination fired (never at an episode start)
    redrawn: th.Tensor  # (B,) bool: a new option was drawn (terminated or episode start)
    log_prob: th.Tensor  # (B,) log pi_{o_t}(a_t | s_t)
    option_log_prob: th.Tensor  # (B,) log pi_Omega(o_t | s_t)
    q_chosen: th.Tensor  # (B,) Q_Omega(s_t, o_t)
    q_previous: th.Tensor  # (B,) Q_Omega(s_t, o_{t-1}) (0 at an episode start)
    beta_previous: th.Tensor  # (B,) beta_{o_{t-1}}(s_t) (0 at an episode start)
    state_value: th.Tensor  # (B,) V_Omega(s_t)


def check_action_space(action_space: spaces.Space) -> None:
    """Option-Critic's action spaces: ``Discrete`` or a 1-D ``Box`` (else an :class:`OptionError` naming it)."""
    if not isinstance(action_space, (spaces.Discrete, spaces.Box)):
        raise OptionError(
            f"action_space must be a gymnasium Discrete or Box space for Option-Critic, got {type(action_space).__name__}"
        )
    if isinstance(action_space, spaces.Box) and len(action_space.shape) != 1:
        raise OptionError(f"action_space: a Box must be 1-D for Option-Critic, got shape {action_space.shape}")


def _check_arch(name: str, value: Any) -> list[int]:
    if not isinstance(value, (list, tuple)) or any(
        isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1 for size in value
    ):
        raise OptionError(f"{name} must be a list of positive layer sizes, got {value!r}")
    return [int(size) for size in value]


class OptionCriticPolicy(BasePolicy):
    """
    Option-Critic policy (module docstring): ``K`` batched intra-option policies, terminations ``beta_o(s)``, option
    values ``Q_Omega(s, o)`` and a policy over options.

    :param observation_space: Observation space
    :param action_space: Action space (``Discrete`` or ``Box``)
    :param lr_schedule: Learning rate schedule
    :param n_options: Number of options K (>= 1)
    :param option_policy: ``"softmax"`` (learned, PPOC) or ``"epsilon_greedy"`` over ``Q_Omega`` (Bacon et al.)
    :param option_epsilon: Epsilon of ``"epsilon_greedy"`` (in [0, 1]; ignored by ``"softmax"``)
    :param net_arch: Hidden layers: a list (used by every network) or a dict with keys ``pi`` (each intra-option
        policy) and ``vf`` (each of ``Q_Omega``, the terminations and the softmax policy over options). Default
        ``dict(pi=[64, 64], vf=[64, 64])``
    :param activation_fn: Activation function
    :param ortho_init: Orthogonal initialisation like SB3's ``ActorCriticPolicy`` (gains sqrt(2) / 0.01 / 1)
    :param log_std_init: Initial log-std of the Gaussian intra-option policies (``Box`` actions)
    :param features_extractor_class: Features extractor (shared by all networks)
    :param features_extractor_kwargs: Its keyword arguments
    :param normalize_images: Whether to divide images by 255
    :param optimizer_class: Optimizer
    :param optimizer_kwargs: Its keyword arguments (excluding the learning rate)
    :param use_sde: Not supported (must be False; OnPolicyAlgorithm passes it)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        n_options: int = 4,
        option_policy: str = "softmax",
        option_epsilon: float = 0.05,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.Tanh,
        ortho_init: bool = True,
        log_std_init: float = 0.0,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        use_sde: bool = False,
    ) -> None:
        check_action_space(action_space)
        if check_bool("use_sde", use_sde):
            raise OptionError("use_sde must be False: gSDE is not supported by the Option-Critic policy")
        if optimizer_kwargs is None:
            optimizer_kwargs = {}
            if optimizer_class == th.optim.Adam:
                optimizer_kwargs["eps"] = 1e-5  # SB3's ActorCriticPolicy default
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            normalize_images=normalize_images,
            squash_output=False,
        )
        self.n_options = check_int("n_options", n_options, minimum=1)
        self.option_policy = check_choice("option_policy", option_policy, OPTION_POLICIES)
        self.option_epsilon = check_float("option_epsilon", option_epsilon, minimum=0.0, maximum=1.0)
        self.ortho_init = check_bool("ortho_init", ortho_init)
        self.log_std_init = check_float("log_std_init", log_std_init)
        self.activation_fn = activation_fn
        if net_arch is None:
            net_arch = dict(pi=[64, 64], vf=[64, 64])
        if isinstance(net_arch, dict):
            unknown = set(net_arch) - set(NET_ARCH_KEYS)
            if unknown:
                raise OptionError(f"net_arch: unknown keys {sorted(unknown)}, allowed {NET_ARCH_KEYS}")
            archs = {key: _check_arch(f"net_arch[{key!r}]", net_arch.get(key, [64, 64])) for key in NET_ARCH_KEYS}
        else:
            shared = _check_arch("net_arch", net_arch)
            archs = {key: list(shared) for key in NET_ARCH_KEYS}
        self.net_arch = archs
        self._build(lr_schedule)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                n_options=self.n_options,
                option_policy=self.option_policy,
                option_epsilon=self.option_epsilon,
                net_arch=self.net_arch,
                activation_fn=self.activation_fn,
                ortho_init=self.ortho_init,
                log_std_init=self.log_std_init,
                lr_schedule=self._dummy_schedule,  # SB3's placeholder (the optimizer is restored on load)
                features_extractor_class=self.features_extractor_class,
                features_extractor_kwargs=self.features_extractor_kwargs,
                normalize_images=self.normalize_images,
                optimizer_class=self.optimizer_class,
                optimizer_kwargs=self.optimizer_kwargs,
            )
        )
        return data

    def _build(self, lr_schedule: Schedule) -> None:
        self.features_extractor = self.make_features_extractor()
        features_dim = self.features_extractor.features_dim
        k = self.n_options
        self.is_discrete = isinstance(self.action_space, spaces.Discrete)
        n_out = int(self.action_space.n) if isinstance(self.action_space, spaces.Discrete) else int(self.action_space.shape[0])  # type: ignore[index]
        # K intra-option policies, stacked
        self.pi_trunk = BatchedMLP(k, features_dim, self.net_arch["pi"], self.activation_fn)
        self.action_head = BatchedLinear(k, self.pi_trunk.out_features, n_out)
        if not self.is_discrete:
            self.log_std = nn.Parameter(th.full((k, n_out), self.log_std_init))
        # Q_Omega, beta and (softmax) pi_Omega: separate networks stacked on one axis, each with K outputs
        self.n_critic_nets = 3 if self.option_policy == "softmax" else 2
        self.critic_trunk = BatchedMLP(self.n_critic_nets, features_dim, self.net_arch["vf"], self.activation_fn)
        self.critic_head = BatchedLinear(self.n_critic_nets, self.critic_trunk.out_features, k)
        if self.ortho_init:
            self.pi_trunk.reset_parameters(float(np.sqrt(2)))
            self.action_head.reset_parameters(0.01)
            self.critic_trunk.reset_parameters(float(np.sqrt(2)))
            with th.no_grad():
                for i, gain in enumerate((1.0, 0.01, 0.01)[: self.n_critic_nets]):  # Q, beta, pi_Omega
                    nn.init.orthogonal_(self.critic_head.weight[i].T, gain=gain)
                self.critic_head.bias.zero_()
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

    # --- the networks -----------------------------------------------------------------------------------------------
    def outputs(self, obs: PyTorchObs) -> OptionOutputs:
        """
        One forward of every network (the K intra-option heads in one batched call).

        :param obs: Observations (batch of B)
        :return: :class:`OptionOutputs`
        """
        features = self.extract_features(obs, self.features_extractor)
        latent = self.pi_trunk(features)
        action_params = self.action_head(latent.expand(self.n_options, -1, -1) if latent.shape[0] == 1 else latent)
        critic_latent = self.critic_trunk(features)
        critic = self.critic_head(
            critic_latent.expand(self.n_critic_nets, -1, -1) if critic_latent.shape[0] == 1 else critic_latent
        )
        q_values = critic[0]
        terminations = th.sigmoid(critic[1])
        if self.n_critic_nets == 3:
            option_log_probs = th.log_softmax(critic[2], dim=-1)
        else:
            k = self.n_options
            greedy = nn.functional.one_hot(q_values.argmax(dim=-1), k).to(q_values.dtype)
            option_log_probs = th.log(self.option_epsilon / k + (1.0 - self.option_epsilon) * greedy)
        return OptionOutputs(action_params, q_values, terminations, option_log_probs)

    def _chosen_params(self, action_params: th.Tensor, options: th.Tensor) -> th.Tensor:
        return action_params[options, th.arange(options.shape[0], device=options.device)]

    def _sample(self, params: th.Tensor, options: th.Tensor, deterministic: bool) -> th.Tensor:
        if self.is_discrete:
            return params.argmax(dim=-1) if deterministic else th.multinomial(th.softmax(params, dim=-1), 1).squeeze(-1)
        return params if deterministic else params + self.log_std[options].exp() * th.randn_like(params)

    def _log_prob_entropy(self, params: th.Tensor, options: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Log-prob and entropy of ``actions`` under ``pi_o`` (Categorical or diagonal Gaussian, written out)."""
        if self.is_discrete:
            log_probs = th.log_softmax(params, dim=-1)
            log_prob = log_probs.gather(-1, actions.long().reshape(-1, 1)).squeeze(-1)
            return log_prob, -(log_probs.exp() * log_probs).sum(-1)
        log_std = self.log_std[options]
        log_prob = -0.5 * (((actions - params) / log_std.exp()) ** 2) - log_std - 0.5 * float(np.log(2 * np.pi))
        return log_prob.sum(-1), (log_std + 0.5 + 0.5 * float(np.log(2 * np.pi))).sum(-1)

    @staticmethod
    def state_values(outputs: OptionOutputs) -> th.Tensor:
        """:return: ``V_Omega(s) = sum_o pi_Omega(o | s) Q_Omega(s, o)``, ``(B,)``"""
        return (outputs.option_log_probs.exp() * outputs.q_values).sum(-1)

    def continuation_values(self, obs: PyTorchObs, options: th.Tensor, deliberation_cost: float = 0.0) -> th.Tensor:
        """
        ``U(s, o) = (1 - beta_o(s)) Q_Omega(s, o) + beta_o(s) (V_Omega(s) - c)``: the value of arriving in ``s`` with
        option ``o`` (Bacon et al. 2017, eq. 2; deliberation cost ``c`` of Harb et al. 2018).

        :param obs: Observations
        :param options: ``(B,)`` option that arrives
        :param deliberation_cost: The cost ``c`` paid when the option terminates
        :return: ``(B,)``
        """
        out = self.outputs(obs)
        rows = th.arange(options.shape[0], device=options.device)
        beta = out.terminations[rows, options]
        return (1.0 - beta) * out.q_values[rows, options] + beta * (self.state_values(out) - deliberation_cost)

    # --- acting -----------------------------------------------------------------------------------------------------
    def act(
        self, obs: PyTorchObs, previous_options: th.Tensor, episode_starts: th.Tensor, deterministic: bool = False
    ) -> OptionStep:
        """
        One step: terminate the previous option (or start the episode), draw a new option if needed, act.

        :param obs: Observations (batch of B)
        :param previous_options: ``(B,)`` option of the previous step (ignored where ``episode_starts``)
        :param episode_starts: ``(B,)`` whether the observation starts an episode (the option is then re-drawn)
        :param deterministic: Mode of the action, termination at ``beta >= 0.5``, most likely option
        :return: :class:`OptionStep`
        """
        out = self.outputs(obs)
        batch = out.q_values.shape[0]
        rows = th.arange(batch, device=out.q_values.device)
        starts = episode_starts.to(device=rows.device, dtype=th.bool).reshape(batch)
        previous = previous_options.to(device=rows.device, dtype=th.long).reshape(batch).clamp(0, self.n_options - 1)
        beta_previous = out.terminations[rows, previous]
        fired = beta_previous >= 0.5 if deterministic else th.bernoulli(beta_previous).bool()
        terminated = fired & ~starts
        redrawn = terminated | starts
        if deterministic:
            drawn = out.option_log_probs.argmax(dim=-1)
        else:
            drawn = th.multinomial(out.option_log_probs.exp(), 1).squeeze(-1)
        options = th.where(redrawn, drawn, previous)
        params = self._chosen_params(out.action_params, options)
        actions = self._sample(params, options, deterministic)
        log_prob, _ = self._log_prob_entropy(params, options, actions)
        keep = (~starts).to(out.q_values.dtype)
        return OptionStep(
            actions=actions,
            options=options,
            terminated=terminated,
            redrawn=redrawn,
            log_prob=log_prob,
            option_log_prob=out.option_log_probs[rows, options],
            q_chosen=out.q_values[rows, options],
            q_previous=out.q_values[rows, previous] * keep,
            beta_previous=beta_previous * keep,
            state_value=self.state_values(out),
        )

    def evaluate(
        self, obs: PyTorchObs, actions: th.Tensor, options: th.Tensor, previous_options: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
        """
        The update's quantities for stored steps.

        :param obs: Observations
        :param actions: Stored actions (long ``(B,)`` for ``Discrete``)
        :param options: ``(B,)`` stored current options ``o_t``
        :param previous_options: ``(B,)`` stored previous options ``o_{t-1}`` (any valid index at episode starts)
        :return: ``log pi_{o_t}(a_t | s_t)``, its entropy, ``Q_Omega(s_t, o_t)``, ``beta_{o_{t-1}}(s_t)``,
            ``log pi_Omega(o_t | s_t)`` and the entropy of ``pi_Omega(. | s_t)``, each ``(B,)``
        """
        out = self.outputs(obs)
        rows = th.arange(options.shape[0], device=options.device)
        log_prob, entropy = self._log_prob_entropy(self._chosen_params(out.action_params, options), options, actions)
        option_probs = out.option_log_probs.exp()
        option_entropy = -(option_probs * out.option_log_probs).sum(-1)
        previous = previous_options.clamp(0, self.n_options - 1)
        return (
            log_prob,
            entropy,
            out.q_values[rows, options],
            out.terminations[rows, previous],
            out.option_log_probs[rows, options],
            option_entropy,
        )

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        """Stateless SB3 API: every call is treated as an episode start (use :meth:`predict` with ``state``)."""
        first = observation[next(iter(observation))] if isinstance(observation, dict) else observation
        batch = first.shape[0]
        starts = th.ones(batch, dtype=th.bool, device=self.device)
        return self.act(observation, th.zeros(batch, dtype=th.long, device=self.device), starts, deterministic).actions

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """
        Actions and the next option state, like sb3-contrib's recurrent policies.

        :param observation: The observation(s)
        :param state: ``(options,)`` with ``options`` the current option of each env, ``(n_envs,)`` int, as returned
            by the previous call; None at the start (every env draws an option)
        :param episode_start: ``(n_envs,)`` whether each observation starts an episode (its option is re-drawn);
            None means no starts when ``state`` is given
        :param deterministic: Deterministic actions, terminations (``beta >= 0.5``) and option choices
        :return: The actions and ``(options,)``
        """
        self.set_training_mode(False)
        obs_tensor, vectorized_env = self.obs_to_tensor(observation)
        if isinstance(obs_tensor, dict):
            n_envs = obs_tensor[next(iter(obs_tensor.keys()))].shape[0]
        else:
            n_envs = obs_tensor.shape[0]
        if state is None:
            options = np.zeros(n_envs, dtype=np.int64)
            starts = np.ones(n_envs, dtype=bool)
        else:
            if not isinstance(state, tuple) or len(state) != 1:
                raise OptionError(f"state must be None or the tuple (options,) returned by predict, got {state!r}")
            options = np.asarray(state[0]).reshape(-1)
            if options.shape != (n_envs,) or not np.issubdtype(options.dtype, np.integer):
                raise OptionError(f"state: options must be {n_envs} integers, got {state[0]!r}")
            if ((options < 0) | (options >= self.n_options)).any():
                raise OptionError(f"state: options must be in [0, {self.n_options}), got {options!r}")
            starts = np.zeros(n_envs, dtype=bool)
        if episode_start is not None:
            starts = starts | np.asarray(episode_start, dtype=bool).reshape(n_envs)
        with th.no_grad():
            step = self.act(
                obs_tensor,
                th.as_tensor(options, device=self.device),
                th.as_tensor(starts, device=self.device),
                deterministic=deterministic,
            )
        actions = step.actions.cpu().numpy().reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        if isinstance(self.action_space, spaces.Box):
            actions = np.clip(actions, self.action_space.low, self.action_space.high)
        if not vectorized_env:
            actions = actions.squeeze(axis=0)
        return actions, (step.options.cpu().numpy(),)


class OptionCriticCnnPolicy(OptionCriticPolicy):
    """:class:`OptionCriticPolicy` with SB3's ``NatureCNN`` extractor by default (same arguments)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("features_extractor_class", NatureCNN)
        super().__init__(*args, **kwargs)


class OptionCriticMultiInputPolicy(OptionCriticPolicy):
    """:class:`OptionCriticPolicy` with SB3's ``CombinedExtractor`` by default, for ``Dict`` observations."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("features_extractor_class", CombinedExtractor)
        super().__init__(*args, **kwargs)


MlpPolicy = OptionCriticPolicy
CnnPolicy = OptionCriticCnnPolicy
MultiInputPolicy = OptionCriticMultiInputPolicy
