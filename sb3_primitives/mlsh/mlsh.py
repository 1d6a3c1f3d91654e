"""MLSHPPO: Meta-Learning Shared Hierarchies (Frans et al., ICLR 2018) with PPO at both levels.

Schedule (paper §4, Algorithm 1; openai/mlsh ``master.py``): for each task drawn from the task distribution,

1. re-initialise the master (networks and optimizer state),
2. **warm-up**: ``warmup_time`` rollouts, each followed by a PPO update of the master only (sub-policies fixed),
3. **joint**: ``train_time`` rollouts, each followed by a PPO update of the master and of the sub-policies,

then the next task. One rollout is ``n_steps`` steps of each of the ``n_envs`` envs, so a task lasts
``timesteps_per_task = (warmup_time + train_time) * n_steps * n_envs`` steps and ``learn(n * timesteps_per_task)``
trains over ``n`` tasks (:meth:`MLSHPPO.learn_tasks`).

The master picks one of K sub-policies every ``macro_duration`` steps (and at every episode start); the master's
transition is a decision, its reward the sum of the rewards until the next decision (``rollouts.py``). Each rollout
starts with a decision in every env, so make ``n_steps`` a multiple of ``macro_duration`` to never cut a macro short.
During training a decision is uniformly random with probability ``master_random_prob`` (MLSH: 0.1); the stored
log-probability is the master's (as in MLSH), so PPO's ratio is exactly 1 before the first step.

What MLSH does and this keeps: separate optimizers and learning rates (MLSH: master 1e-2, sub-policies 3e-5),
advantages normalised per sub-policy over the rollout, each sub-policy's loss a mean over its own samples (MLSH
splits the rollout by sub-policy, ``split_segments``). Per sub-policy gradient clipping (``max_grad_norm`` on each
sub-policy's own gradient), SB3's value-loss coefficient, optional value clipping and ``target_kl`` are SB3's.
MPI workers are replaced by SB3's ``n_envs`` parallel envs: by default all on one task at a time (a sub-policy the
master never picks can then stay unused, benchmarks/mlsh_bandits.py); ``n_task_groups=G`` splits them into MLSH's
concurrent task groups, each with its own task, master and staggered schedule, the sub-policy gradients averaged over
the groups in their joint phase (:mod:`sb3_primitives.mlsh.groups`). Not reproduced: MLSH's observation running-mean
filter (use ``VecNormalize``).
"""

from __future__ import annotations

import warnings
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import FloatSchedule, explained_variance, obs_as_tensor, update_learning_rate
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.common.checks import (
    OptionError,
    check_bool,
    check_choice,
    check_finite_losses,
    check_float,
    check_int,
    check_optional,
)
from sb3_primitives.common.files import atomic_save
from sb3_primitives.common.losses import ppo_surrogate
from sb3_primitives.common.on_policy_algorithm import HookedOnPolicyAlgorithm, RolloutStep
from sb3_primitives.mlsh.buffers import MasterRolloutBufferSamples, MLSHRolloutBuffer, subpolicy_usage_statistics
from sb3_primitives.mlsh.groups import (
    TaskSchedule,
    check_task_groups,
    clip_per_master,
    group_mean_weights,
    subpolicy_group_weights,
)
from sb3_primitives.mlsh.policies import MLSHPolicy, MLSHState
from sb3_primitives.mlsh.tasks import TaskDistribution

SelfMLSHPPO = TypeVar("SelfMLSHPPO", bound="MLSHPPO")


def _check_schedule(name: str, value: Any, minimum: float = 0.0, min_inclusive: bool = True) -> Any:
    if callable(value):
        return value
    return check_float(name, value, minimum=minimum, min_inclusive=min_inclusive)


def _clip_per_subpolicy(params: list[th.nn.Parameter], n: int, max_norm: float) -> th.Tensor:
    """Clip the gradient of each sub-policy (slice k of every stacked parameter) to norm ``max_norm``."""
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return th.zeros(n)
    sq = th.stack([g.reshape(n, -1).square().sum(1) for g in grads]).sum(0)
    norms = sq.sqrt()
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(scale.view(n, *([1] * (g.dim() - 1))))
    return norms


class MLSHPPO(TaskSchedule, HookedOnPolicyAlgorithm):
    """
    Meta-Learning Shared Hierarchies (Frans et al. 2018) with PPO for the master and the sub-policies.

    :param policy: The policy (``"MlpPolicy"`` = :class:`~sb3_primitives.mlsh.MLSHPolicy`)
    :param env: The environment (a task-interface env for :class:`~sb3_primitives.mlsh.tasks.UniformTasks`)
    :param learning_rate: Learning rate of the sub-policies (constant or schedule; MLSH: 3e-5)
    :param master_learning_rate: Learning rate of the master (MLSH: 1e-2)
    :param n_steps: Steps per env per rollout (make it a multiple of ``macro_duration``)
    :param batch_size: Sub-policy minibatch size
    :param master_batch_size: Master minibatch size (over decision steps; MLSH: 64)
    :param n_epochs: Epochs per update, both levels (MLSH: 10)
    :param gamma: Discount of the sub-policies (per step)
    :param gae_lambda: GAE lambda of the sub-policies
    :param master_gamma: Discount per master decision (None: ``gamma``)
    :param master_gae_lambda: GAE lambda of the master (None: ``gae_lambda``)
    :param clip_range: PPO clipping (both levels; constant or schedule)
    :param clip_range_vf: Value clipping (both levels), or None
    :param normalize_advantage: Normalise advantages over the rollout (per sub-policy for the sub-policies)
    :param ent_coef: Entropy coefficient of the sub-policies (MLSH: 0)
    :param master_ent_coef: Entropy coefficient of the master (MLSH: 0)
    :param vf_coef: Value-loss coefficient (both levels)
    :param max_grad_norm: Gradient clipping (master; and each sub-policy separately)
    :param macro_duration: N, steps between master decisions (MLSH bandits: 10)
    :param warmup_time: Master-only updates per task (openai/mlsh main.py example for the bandits: 60, with 1000-step rollouts)
    :param train_time: Joint updates per task (that example: 1; its AntBandits README line: warm-up 20, train 30)
    :param master_random_prob: Probability of a uniformly random sub-policy at a training decision (MLSH: 0.1)
    :param subpolicy_weighting: How the sub-policies' samples weigh in their loss: ``"mean"`` (MLSH's
        ``split_segments``): each sub-policy's loss is the mean over its own samples (with task groups: per group,
        averaged over the groups), so a sub-policy picked for a few steps (the random decisions) takes a full-size
        step from them; ``"share"`` (not MLSH): every sample weighs the same, so a sub-policy's step scales with its
        share of the steps (benchmarks/mlsh_bandits.py measures both)
    :param task_distribution: ``(env, rng) -> task`` called at each new task (:mod:`sb3_primitives.mlsh.tasks`);
        None: :class:`~sb3_primitives.mlsh.tasks.UniformTasks` when the env has a task interface, else the env keeps
        its own tasks (the master is still re-initialised every ``warmup_time + train_time`` rollouts)
    :param n_task_groups: G, MLSH's concurrent task groups (:mod:`sb3_primitives.mlsh.groups`): the ``n_envs`` envs
        (a multiple of G) in G groups, each with its own task, master and staggered schedule; 1: one task at a time.
        ``predict`` uses group 0's master unless given ``task_group``
    :param target_kl: Stop an update's epochs when the sub-policies' approximate KL exceeds 1.5 x this (None: never)
    :param stats_window_size: Episodes averaged in the rollout logs
    :param tensorboard_log: TensorBoard folder, or None
    :param policy_kwargs: Policy arguments (``n_subpolicies``, ``net_arch``, ``master_net_arch``, ...)
    :param verbose: 0, 1 or 2
    :param seed: Seed of the networks, the envs and the task draws
    :param device: Torch device
    :param _init_setup_model: Build the networks now
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MLSHPolicy}
    policy: MLSHPolicy  # type: ignore[assignment]
    rollout_buffer: MLSHRolloutBuffer

    def __init__(
        self,
        policy: str | type[MLSHPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        master_learning_rate: float | Schedule = 1e-2,
        n_steps: int = 200,
        batch_size: int = 64,
        master_batch_size: int = 64,
        n_epochs: int = 10,
        gamma: float = 0.99,
        gae_lambda: float = 0.98,
        master_gamma: float | None = None,
        master_gae_lambda: float | None = None,
        clip_range: float | Schedule = 0.2,
        clip_range_vf: float | Schedule | None = None,
        normalize_advantage: bool = True,
        ent_coef: float = 0.0,
        master_ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        macro_duration: int = 10,
        warmup_time: int = 9,
        train_time: int = 1,
        master_random_prob: float = 0.1,
        subpolicy_weighting: str = "mean",
        task_distribution: TaskDistribution | None = None,
        n_task_groups: int = 1,
        target_kl: float | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        _check_schedule("learning_rate", learning_rate)
        _check_schedule("master_learning_rate", master_learning_rate)
        n_steps = check_int("n_steps", n_steps, minimum=1)
        gamma = check_float("gamma", gamma, 0.0, 1.0)
        gae_lambda = check_float("gae_lambda", gae_lambda, 0.0, 1.0)
        if isinstance(getattr(env, "observation_space", None), spaces.Dict):
            raise OptionError("MLSHPPO supports Box, Discrete, MultiDiscrete and MultiBinary observations, not Dict")
        super().__init__(
            policy,  # type: ignore[arg-type]
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=check_float("ent_coef", ent_coef, minimum=0.0),
            vf_coef=check_float("vf_coef", vf_coef, minimum=0.0),
            max_grad_norm=check_float("max_grad_norm", max_grad_norm, minimum=0.0, min_inclusive=False),
            use_sde=False,
            sde_sample_freq=-1,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            device=device,
            seed=seed,
            _init_setup_model=False,
            supported_action_spaces=(spaces.Box, spaces.Discrete, spaces.MultiDiscrete, spaces.MultiBinary),
        )
        # (no observation space yet when SB3's load builds the model without an env)
        if isinstance(getattr(self, "observation_space", None), spaces.Dict):
            raise OptionError("MLSHPPO supports Box, Discrete, MultiDiscrete and MultiBinary observations, not Dict")
        self.master_learning_rate = master_learning_rate
        self.batch_size = check_int("batch_size", batch_size, minimum=2)
        self.master_batch_size = check_int("master_batch_size", master_batch_size, minimum=2)
        self.n_epochs = check_int("n_epochs", n_epochs, minimum=1)
        self.master_gamma = gamma if master_gamma is None else check_float("master_gamma", master_gamma, 0.0, 1.0)
        self.master_gae_lambda = (
            gae_lambda if master_gae_lambda is None else check_float("master_gae_lambda", master_gae_lambda, 0.0, 1.0)
        )
        self.clip_range: Any = _check_schedule("clip_range", clip_range, 0.0, min_inclusive=False)
        self.clip_range_vf: Any = (
            None if clip_range_vf is None else _check_schedule("clip_range_vf", clip_range_vf, 0.0, False)
        )
        self.normalize_advantage = check_bool("normalize_advantage", normalize_advantage)
        self.master_ent_coef = check_float("master_ent_coef", master_ent_coef, minimum=0.0)
        self.macro_duration = check_int("macro_duration", macro_duration, minimum=1)
        self.warmup_time = check_int("warmup_time", warmup_time, minimum=0)
        self.train_time = check_int("train_time", train_time, minimum=0)
        if self.warmup_time + self.train_time < 1:
            raise OptionError(f"warmup_time + train_time must be >= 1, got {warmup_time} + {train_time}")
        self.master_random_prob = check_float("master_random_prob", master_random_prob, 0.0, 1.0)
        self.subpolicy_weighting = check_choice("subpolicy_weighting", subpolicy_weighting, ("mean", "share"))
        if task_distribution is not None and not callable(task_distribution):
            raise OptionError(f"task_distribution must be None or a callable (env, rng) -> task, got {task_distribution!r}")
        self.task_distribution = task_distribution
        self.n_task_groups = check_task_groups(n_task_groups, None if self.env is None else self.n_envs)
        self.target_kl = check_optional(check_float, "target_kl", target_kl, minimum=0.0, min_inclusive=False)
        if self.n_steps % self.macro_duration != 0:
            warnings.warn(
                f"n_steps={self.n_steps} is not a multiple of macro_duration={self.macro_duration}: every rollout starts "
                "with a master decision, so the last macro step of each rollout is cut short",
                stacklevel=2,
            )
        if self.env is not None and self.n_envs * self.n_steps <= 1:
            raise OptionError("n_steps * n_envs must be > 1 (PPO needs minibatches of at least 2 steps)")
        # schedule state: the task index, the rollouts done in it, the task itself
        self.task_index = -1
        self.current_task: Any = None
        self._task_iteration: int | None = None  # None: start a task at the next rollout
        self.group_tasks: list[Any] = [None] * self.n_task_groups  # with task groups (G > 1)
        self.group_iterations: np.ndarray | None = None
        self._last_chosen: np.ndarray | None = None
        self._env_groups: th.Tensor | None = None  # the task group of each env during a rollout (None: one group)
        self.last_ratio_deviation: dict[str, float] = {}
        if _init_setup_model:
            self._setup_model()

    # --- setup -----------------------------------------------------------------------------------------------------
    #: SB3's ``save``, atomic (a temporary file in the same folder, then ``os.replace``: never half a model.zip)
    save = atomic_save(OnPolicyAlgorithm.save)

    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.master_lr_schedule = FloatSchedule(self.master_learning_rate)
        self.set_random_seed(self.seed)
        self._task_rng = np.random.default_rng(self.seed)
        self.policy_kwargs = dict(self.policy_kwargs)
        for name in ("macro_duration", "n_masters"):
            if name in self.policy_kwargs:
                raise OptionError(f"{name} is set by MLSHPPO (macro_duration, n_task_groups), not a policy_kwargs entry")
        check_task_groups(self.n_task_groups, self.n_envs)
        self.policy = self.policy_class(  # type: ignore[assignment]
            self.observation_space,
            self.action_space,
            self.lr_schedule,
            master_lr_schedule=self.master_lr_schedule,
            macro_duration=self.macro_duration,
            n_masters=self.n_task_groups,
            **self.policy_kwargs,
        )
        if not isinstance(self.policy, MLSHPolicy):
            raise OptionError(f"MLSHPPO needs an MLSHPolicy, got {type(self.policy).__name__}")
        self.policy = self.policy.to(self.device)
        self.rollout_buffer = MLSHRolloutBuffer(
            self.n_steps,
            self.observation_space,
            self.action_space,
            device=self.device,
            gamma=self.gamma,
            gae_lambda=self.gae_lambda,
            n_envs=self.n_envs,
            n_subpolicies=self.policy.n_subpolicies,
            master_gamma=self.master_gamma,
            master_gae_lambda=self.master_gae_lambda,
            n_task_groups=self.n_task_groups,
        )
        self.clip_range = FloatSchedule(self.clip_range)
        if self.clip_range_vf is not None:
            self.clip_range_vf = FloatSchedule(self.clip_range_vf)

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.master_optimizer", "policy.sub_optimizer"], []

    # --- the rollout's hooks (HookedOnPolicyAlgorithm.collect_rollouts), with the master's fields ------------------
    _who = "MLSHPPO"

    def _start_rollout(self, env: VecEnv, rollout_buffer: RolloutBuffer) -> tuple[th.Tensor, th.Tensor]:
        """
        Start a new task first when the current one has had its ``warmup_time + train_time`` updates (with task
        groups: for each group whose cycle is over). Every env starts the rollout with a master decision.

        :return: the acting sub-policies and the steps they still act (0: a decision in every env now)
        """
        assert isinstance(rollout_buffer, MLSHRolloutBuffer), "MLSHPPO needs an MLSHRolloutBuffer"
        self._start_due_tasks(env)
        self._env_groups = None  # the task group of each env (None: one group, master 0)
        if self.n_task_groups > 1:
            check_task_groups(self.n_task_groups, env.num_envs)
            self._env_groups = th.as_tensor(self.rollout_buffer.env_groups, device=self.device)
        self.policy.macro_duration = self.macro_duration
        chosen = th.as_tensor(
            self._last_chosen if self._last_chosen is not None else np.zeros(env.num_envs, dtype=np.int64), device=self.device
        )
        return chosen, th.zeros(env.num_envs, dtype=th.long, device=self.device)

    def _rollout_step(self, obs_tensor: Any, carry: tuple[th.Tensor, th.Tensor]) -> RolloutStep:
        chosen, remaining = carry
        starts = th.as_tensor(self._last_episode_starts, device=self.device)
        groups = self._env_groups
        out = self.policy.step(obs_tensor, chosen, remaining, starts, random_prob=self.master_random_prob, groups=groups)
        actions = out.actions
        if isinstance(self.action_space, spaces.Box):
            # the Gaussian is over the flattened action: the env gets its shape (a 2-D Box), the buffer flattens it
            actions = actions.reshape((-1, *self.action_space.shape))
        return RolloutStep(actions, out.values, out.log_prob, extras=out, carry=(out.chosen, out.remaining))

    def _step_rewards(self, rewards: np.ndarray, step: RolloutStep) -> np.ndarray:
        return np.array(rewards, dtype=np.float32)  # the master's rewards

    def _terminal_values(self, terminal_obs: Any, idx: int, step: RolloutStep) -> tuple[th.Tensor, th.Tensor]:
        # timeouts: each level bootstraps with its own value of the terminal observation (SB3 issue #633)
        terminal_value = self.policy.subpolicy_values(terminal_obs, step.extras.chosen[idx : idx + 1])[0]
        groups = None if self._env_groups is None else self._env_groups[idx : idx + 1]
        return terminal_value, self.policy.master_values(terminal_obs, groups)[0]

    def _bootstrap_timeout(self, rewards: np.ndarray, idx: int, terminal_values: Any, step_rewards: Any) -> None:
        terminal_value, terminal_master_value = terminal_values
        rewards[idx] += self.gamma * terminal_value.item()
        step_rewards[idx] += self.master_gamma * terminal_master_value.item()

    def _add_step(  # type: ignore[override]
        self, rollout_buffer: MLSHRolloutBuffer, actions: np.ndarray, rewards: np.ndarray, step: RolloutStep, step_rewards: Any
    ) -> None:
        out = step.extras
        rollout_buffer.add(
            self._last_obs,
            actions,
            rewards,
            self._last_episode_starts,
            out.values,
            out.log_prob,
            chosen=out.chosen,
            decision=out.decided,
            master_value=out.master_values,
            master_log_prob=out.master_log_prob,
            master_reward=step_rewards,
        )

    def _last_values(self, new_obs: Any, dones: np.ndarray, carry: tuple[th.Tensor, th.Tensor]) -> tuple[th.Tensor, th.Tensor]:
        new_obs_tensor = obs_as_tensor(new_obs, self.device)
        master_values = self.policy.master_values(new_obs_tensor, self._env_groups)
        return self.policy.subpolicy_values(new_obs_tensor, carry[0]), master_values

    def _compute_returns(  # type: ignore[override]
        self, rollout_buffer: MLSHRolloutBuffer, values: Any, dones: np.ndarray, carry: tuple[th.Tensor, th.Tensor]
    ) -> None:
        """Both levels' returns and advantages; the usage of the sub-policies is logged (``mlsh/*``)."""
        values, master_values = values
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        rollout_buffer.compute_master_returns_and_advantage(last_values=master_values, dones=dones)
        self._last_chosen = carry[0].cpu().numpy()
        stats = subpolicy_usage_statistics(rollout_buffer.chosen, self.policy.n_subpolicies, rollout_buffer.decisions)
        for key, value in stats.items():
            if key != "n_steps":
                self.logger.record(f"mlsh/{key}", value)

    # --- update (SB3 2.9.2 PPO.train, line order kept, once for the master and once for the sub-policies) ---------
    def _ppo_epochs(self, level: str) -> dict[str, float]:
        clip_range = self.clip_range(self._current_progress_remaining)
        clip_range_vf = None
        if self.clip_range_vf is not None:
            clip_range_vf = self.clip_range_vf(self._current_progress_remaining)
        master = level == "master"
        optimizer = self.policy.master_optimizer if master else self.policy.sub_optimizer
        params = self.policy.master_parameters() if master else self.policy.subpolicy_parameters()
        ent_coef = self.master_ent_coef if master else self.ent_coef
        k = self.policy.n_subpolicies
        entropy_losses, pg_losses, value_losses, clip_fractions = [], [], [], []
        max_deviation = 0.0

        n_groups = self.n_task_groups

        def batches() -> Any:
            if master:  # master_batch_size per master
                return self.rollout_buffer.get_master(self.master_batch_size * n_groups, self.normalize_advantage)
            if n_groups > 1:  # the steps of the groups in their joint phase
                return self.rollout_buffer.get(self.batch_size, self.normalize_advantage, groups=self.joint_groups())
            return self.rollout_buffer.get(self.batch_size, self.normalize_advantage)

        def minibatch_loss(data: Any) -> tuple[th.Tensor, th.Tensor]:
            nonlocal max_deviation
            entropy: th.Tensor | None
            if isinstance(data, MasterRolloutBufferSamples):
                values, log_prob, entropy = self.policy.evaluate_master(data.observations, data.chosen, data.groups)
                if data.groups is None:
                    weights = th.full_like(log_prob, 1.0 / len(log_prob))
                else:  # the sum of each master's mean over its own decisions
                    weights = group_mean_weights(data.groups, n_groups, log_prob.dtype)
            else:
                actions = data.actions
                if isinstance(self.action_space, spaces.Discrete):
                    actions = actions.long().flatten()
                values, log_prob, entropy = self.policy.evaluate_actions(data.observations, actions, data.chosen)
                # each sub-policy's loss is a mean over its own samples (MLSH's split_segments)
                if self.subpolicy_weighting == "share":  # ... or every sample alike (a step by the share of steps)
                    weights = th.full_like(log_prob, 1.0 / len(log_prob))
                elif data.groups is None:
                    counts = th.bincount(data.chosen, minlength=k).to(log_prob.dtype)
                    weights = 1.0 / counts[data.chosen]
                else:  # ... averaged over the joint-phase groups (MLSH averages the workers' gradients)
                    weights = subpolicy_group_weights(data.chosen, data.groups, k, n_groups, log_prob.dtype)
            advantages = data.advantages

            policy_loss, ratio = ppo_surrogate(
                log_prob.unsqueeze(-1), data.old_log_prob, advantages.unsqueeze(-1), clip_range, weights=weights
            )
            max_deviation = max(max_deviation, (ratio - 1).abs().max().item())
            pg_losses.append(policy_loss.item())
            clip_fractions.append(th.mean((th.abs(ratio - 1) > clip_range).float()).item())

            if clip_range_vf is None:
                values_pred = values
            else:
                values_pred = data.old_values + th.clamp(values - data.old_values, -clip_range_vf, clip_range_vf)
            value_loss = ((data.returns - values_pred).square() * weights).sum()
            value_losses.append(value_loss.item())

            entropy_loss = (log_prob * weights).sum() if entropy is None else -(entropy * weights).sum()
            entropy_losses.append(entropy_loss.item())

            loss = policy_loss + ent_coef * entropy_loss + self.vf_coef * value_loss
            if not th.isfinite(loss):
                terms = dict(policy_loss=pg_losses[-1], value_loss=value_losses[-1], entropy_loss=entropy_losses[-1])
                check_finite_losses(dict(terms, loss=loss.item()), f"MLSHPPO ({level})")
            return loss, log_prob

        def clip_gradients() -> None:
            if master and n_groups > 1:
                clip_per_master(self.policy, self.max_grad_norm)
            elif master:
                th.nn.utils.clip_grad_norm_(params, self.max_grad_norm)
            else:
                _clip_per_subpolicy(params, k, self.max_grad_norm)

        # HookedOnPolicyAlgorithm._train_epochs: SB3's epoch loop (the updates are counted in train)
        kl_divs, _ = self._train_epochs(
            self.n_epochs, batches, minibatch_loss, optimizer, clip_gradients, label=f" ({level})", count_updates=False
        )
        approx_kl_divs = [kl for epoch_kl_divs in kl_divs for kl in epoch_kl_divs]  # MLSH: every epoch's
        self.last_ratio_deviation[level] = max_deviation
        return dict(
            entropy_loss=float(np.mean(entropy_losses)) if entropy_losses else float("nan"),
            policy_gradient_loss=float(np.mean(pg_losses)) if pg_losses else float("nan"),
            value_loss=float(np.mean(value_losses)) if value_losses else float("nan"),
            approx_kl=float(np.mean(approx_kl_divs)) if approx_kl_divs else float("nan"),
            clip_fraction=float(np.mean(clip_fractions)) if clip_fractions else float("nan"),
        )

    def train(self) -> None:
        """One update: the master(s) always; the sub-policies too once the task's (a group's) warm-up is over (MLSH)."""
        self.policy.set_training_mode(True)
        warmup = self.in_warmup
        self._update_learning_rate(self.policy.sub_optimizer)
        master_lr = self.master_lr_schedule(self._current_progress_remaining)
        update_learning_rate(self.policy.master_optimizer, master_lr)
        self.logger.record("train/master_learning_rate", master_lr)

        master_logs = self._ppo_epochs("master")
        for key, value in master_logs.items():
            self.logger.record(f"train/master_{key}", value)
        decisions = self.rollout_buffer.decisions.reshape(-1)
        self.logger.record(
            "train/master_explained_variance",
            explained_variance(
                self.rollout_buffer.master_values.reshape(-1)[decisions],
                self.rollout_buffer.master_returns.reshape(-1)[decisions],
            ),
        )
        if not warmup:
            sub_logs = self._ppo_epochs("subpolicies")
            for key, value in sub_logs.items():
                self.logger.record(f"train/{key}", value)
            self.logger.record(
                "train/explained_variance",
                explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten()),
            )
        self._n_updates += self.n_epochs
        if self.n_task_groups > 1:
            self.logger.record("mlsh/joint_groups", len(self.joint_groups()))
        self._advance_schedule()
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", self.clip_range(self._current_progress_remaining))
        self.logger.record("mlsh/task_index", self.task_index)
        self.logger.record("mlsh/warmup", float(warmup))
        if isinstance(self.current_task, (int, float, np.integer, np.floating)):
            self.logger.record("mlsh/task", float(self.current_task))

    # --- learning and acting ---------------------------------------------------------------------------------------
    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        if reset_num_timesteps:
            self._task_iteration = self.group_iterations = None  # a new task (per group) at the first rollout
        return super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)

    def learn(
        self: SelfMLSHPPO,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "MLSHPPO",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfMLSHPPO:
        """
        SB3's ``learn``; ``total_timesteps = n * timesteps_per_task`` trains over ``n`` tasks. With
        ``reset_num_timesteps=True`` the first rollout starts a new task; with False the current task goes on.
        """
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def learn_tasks(self: SelfMLSHPPO, n_tasks: int, **kwargs: Any) -> SelfMLSHPPO:
        """
        Train over ``n_tasks`` tasks (each: master reset, ``warmup_time`` master-only updates, ``train_time`` joint).

        :param n_tasks: Number of tasks
        :param kwargs: Passed to :meth:`learn`
        """
        n_tasks = check_int("n_tasks", n_tasks, minimum=1)
        return self.learn(n_tasks * self.timesteps_per_task, **kwargs)

    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: MLSHState | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
        task_group: int | np.ndarray | None = None,
    ) -> tuple[np.ndarray, MLSHState]:
        """
        Actions, holding each env's sub-policy for ``macro_duration`` steps.

        :param observation: Observation(s)
        :param state: ``(chosen, remaining)`` per env from the previous call, or None (every env chooses now)
        :param episode_start: Whether each env starts an episode (forces a choice)
        :param deterministic: Mode of both levels
        :param task_group: Whose master chooses (with task groups): one group for all envs, or one per env; None:
            group 0's (a fresh process or a single env has no group of its own)
        :return: The actions and the next state
        """
        return self.policy.predict(
            observation,  # type: ignore[arg-type]
            state,
            episode_start,
            deterministic,
            macro_duration=self.macro_duration,
            task_group=task_group,
        )


def is_mlsh_model(model: BaseAlgorithm) -> bool:
    """Whether ``model`` is an :class:`MLSHPPO` (its rollout buffer has ``chosen`` / ``decisions``)."""
    return isinstance(model, MLSHPPO)


__all__ = ["MLSHPPO", "SelfMLSHPPO", "is_mlsh_model"]
