"""MLSH's task schedule, and its concurrent task groups (openai/mlsh: MPI workers, each on its own task).

In openai/mlsh every worker has its own env, its own task (redrawn at its own task change) and its own master
(re-initialised then, trained alone for ``warmup_time`` rollouts, then jointly for ``train_time``); the sub-policies
are shared and their gradients averaged over the workers in their joint phase (MpiAdam over all workers; a worker in
warm-up adds none). Here ``MLSHPPO(n_task_groups=G)`` splits the VecEnv's ``n_envs`` envs into G groups: envs
``[g * n / G, (g + 1) * n / G)`` form group ``g``, with

- its own task: the task distribution is called per group with ``indices`` (:mod:`sb3_primitives.mlsh.tasks`),
- its own master: master ``g`` of the policy (``MLSHPolicy(n_masters=G)``) chooses for the group's envs,
- its own phase counter, staggered: group ``g`` starts at rollout ``g * (warmup_time + train_time) // G`` of its
  task cycle (a fresh task and master at the start of ``learn``), so some groups are in their joint phase while others
  warm up.

An update trains every master on its own group's decisions (one loss, each master's term the mean over its own
decisions: their parameters are disjoint; gradients clipped per master; ``master_batch_size`` is per master, so a
master minibatch holds ``G * master_batch_size`` decisions) and, when some group is in its joint phase, the
sub-policies on those groups' steps only: each sub-policy's loss is the mean over a group's samples of it, averaged
over the joint-phase groups (MLSH's gradient average over workers), advantages normalised per group and sub-policy.
SB3's VecEnv has no partial reset, so when a group changes task all envs are reset (the other groups keep their
tasks, masters and counters; with rollouts of whole episodes, as on the bandits, nothing is cut).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import torch as th
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.common.checks import OptionError, check_int
from sb3_primitives.mlsh.tasks import UniformTasks, env_num_tasks, keep_env_tasks

if TYPE_CHECKING:
    from sb3_primitives.mlsh.policies import MLSHPolicy


def check_task_groups(n_task_groups: Any, n_envs: int | None) -> int:
    """
    :param n_task_groups: G
    :param n_envs: The VecEnv's number of envs (None: not known yet)
    :return: G, checked (>= 1, divides ``n_envs``)
    """
    g = check_int("n_task_groups", n_task_groups, minimum=1)
    if n_envs is not None and n_envs % g != 0:
        raise OptionError(f"n_task_groups={g} must divide the VecEnv's n_envs={n_envs} (each group gets n_envs / G envs)")
    return g


def group_offsets(n_groups: int, warmup_time: int, train_time: int) -> np.ndarray:
    """:return: The staggered start of each group in its task cycle, ``g * (warmup_time + train_time) // G``."""
    return np.arange(n_groups, dtype=np.int64) * (warmup_time + train_time) // n_groups


def group_mean_weights(groups: th.Tensor, n_groups: int, dtype: th.dtype = th.float32) -> th.Tensor:
    """:return: Per-sample weights making a weighted sum the sum over groups of each group's mean."""
    counts = th.bincount(groups, minlength=n_groups).to(dtype)
    return 1.0 / counts[groups]


def subpolicy_group_weights(
    chosen: th.Tensor, groups: th.Tensor, n_subpolicies: int, n_groups: int, dtype: th.dtype = th.float32
) -> th.Tensor:
    """
    :return: Per-sample weights: for each sub-policy, the mean over a group's samples of it, averaged over the groups
        that have samples of it (MLSH averages each worker's sub-policy gradient over the workers)
    """
    cells = groups * n_subpolicies + chosen
    counts = th.bincount(cells, minlength=n_groups * n_subpolicies).to(dtype)
    groups_per_subpolicy = (counts.view(n_groups, n_subpolicies) > 0).sum(0).to(dtype)
    return 1.0 / (counts[cells] * groups_per_subpolicy[chosen])


def clip_per_master(policy: MLSHPolicy, max_norm: float) -> None:
    """Clip each master's gradient to norm ``max_norm`` (each MLSH worker clips its own master)."""
    for g in range(policy.n_masters):
        th.nn.utils.clip_grad_norm_(policy.master_parameters(g), max_norm)


class TaskSchedule:
    """
    The task schedule of :class:`~sb3_primitives.mlsh.MLSHPPO` (mixed in): one task at a time, or G task groups.

    With one group: ``task_index``, ``current_task`` and ``_task_iteration`` (rollouts done in the task; None: a new
    task at the next rollout). With G > 1: ``group_tasks``, ``group_iterations`` (per group; None: new tasks at the
    next rollout), ``task_index`` counts the tasks started in all groups and ``current_task`` is group 0's.
    """

    env: VecEnv | None
    n_envs: int
    n_steps: int
    n_task_groups: int
    warmup_time: int
    train_time: int
    verbose: int
    task_index: int
    current_task: Any
    group_tasks: list[Any]
    group_iterations: np.ndarray | None
    task_distribution: Any
    policy: MLSHPolicy
    _task_iteration: int | None
    _task_rng: np.random.Generator
    _last_obs: Any
    _last_episode_starts: Any

    @property
    def timesteps_per_task(self) -> int:
        """Environment steps per task (of each group): ``(warmup_time + train_time) * n_steps * n_envs``."""
        return (self.warmup_time + self.train_time) * self.n_steps * self.n_envs

    @property
    def in_warmup(self) -> bool:
        """Whether the next update trains the masters only (with task groups: no group is in its joint phase)."""
        if self.n_task_groups > 1:
            return len(self.joint_groups()) == 0
        return self._task_iteration is None or self._task_iteration < self.warmup_time

    def joint_groups(self) -> np.ndarray:
        """:return: The task groups whose next update is a joint one (sub-policies too)."""
        iterations = self.group_iterations
        if iterations is None:
            iterations = group_offsets(self.n_task_groups, self.warmup_time, self.train_time)
        return np.flatnonzero(iterations >= self.warmup_time)

    def group_indices(self, group: int) -> list[int]:
        """:return: The env indices of task group ``group``."""
        size = self.n_envs // self.n_task_groups
        return list(range(group * size, (group + 1) * size))

    def _resolve_task_distribution(self, env: VecEnv) -> Callable[..., Any]:
        if self.task_distribution is not None:
            return self.task_distribution
        return UniformTasks() if env_num_tasks(env) is not None else keep_env_tasks

    def _reset_env(self, env: VecEnv) -> None:
        self._last_obs = env.reset()
        self._last_episode_starts = np.ones((env.num_envs,), dtype=bool)

    def start_task(self, env: VecEnv | None = None, group: int | None = None) -> Any:
        """
        Begin a new task: draw it (task distribution), reset the envs, re-initialise the master; the next
        ``warmup_time`` updates train the master only. With task groups: ``group``'s task and master only (the
        caller resets the envs), or, None, every group's, each at its staggered place in its cycle.

        :param env: The training env (default ``self.env``)
        :param group: The task group (G > 1 only); None: all
        :return: The task (None and G > 1: the list of the groups' tasks)
        """
        env = self.env if env is None else env
        if env is None:
            raise OptionError("start_task needs an env: set one with set_env(env)")
        if self.n_task_groups == 1:
            self.current_task = self._resolve_task_distribution(env)(env, self._task_rng)
            self._reset_env(env)
            self.policy.reset_master()
            self.task_index += 1
            self._task_iteration = 0
            if self.verbose >= 2:
                print(f"MLSH task {self.task_index}: {self.current_task!r}")
            return self.current_task
        distribution = self._resolve_task_distribution(env)
        groups = range(self.n_task_groups) if group is None else [check_int("group", group, 0, self.n_task_groups - 1)]
        for g in groups:
            self.group_tasks[g] = distribution(env, self._task_rng, indices=self.group_indices(g))
            self.policy.reset_master(g)
            self.task_index += 1
            if self.verbose >= 2:
                print(f"MLSH task {self.task_index} (group {g}): {self.group_tasks[g]!r}")
        if group is None:
            self.group_iterations = group_offsets(self.n_task_groups, self.warmup_time, self.train_time)
            self._reset_env(env)
        else:
            assert self.group_iterations is not None
            self.group_iterations[group] = 0
        self.current_task = self.group_tasks[0]
        return list(self.group_tasks) if group is None else self.group_tasks[group]

    def _start_due_tasks(self, env: VecEnv) -> None:
        """At a rollout's start: a new task for each group (or the one task) whose cycle is over."""
        period = self.warmup_time + self.train_time
        if self.n_task_groups == 1:
            if self._task_iteration is None or self._task_iteration >= period:
                self.start_task(env)
            return
        if self.group_iterations is None:
            self.start_task(env)
            return
        due = np.flatnonzero(self.group_iterations >= period)
        for g in due:
            self.start_task(env, int(g))
        if len(due) > 0:
            self._reset_env(env)

    def _advance_schedule(self) -> None:
        if self.n_task_groups == 1:
            assert self._task_iteration is not None
            self._task_iteration += 1
        else:
            assert self.group_iterations is not None
            self.group_iterations += 1


__all__ = [
    "TaskSchedule",
    "check_task_groups",
    "clip_per_master",
    "group_mean_weights",
    "group_offsets",
    "subpolicy_group_weights",
]
