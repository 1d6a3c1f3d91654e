"""Task distributions for MLSH (Frans et al. 2018, §4: the sub-policies are shared across tasks drawn from a distribution).

A task distribution is any callable ``(env, rng) -> task`` that puts every environment of a ``VecEnv`` into a newly
drawn task and returns the task (a label for logs; any picklable value). :class:`~sb3_primitives.mlsh.MLSHPPO` calls
it at the start of every task, before it resets the environment and re-initialises the master policy. With task
groups (``MLSHPPO(n_task_groups=G)``, G > 1) it is called once per group as ``(env, rng, indices=...)``: it puts only
the envs ``indices`` (the group's) into the drawn task; a distribution used with G > 1 must take ``indices``.

An environment takes part through two members (the protocol :class:`TaskEnv`): ``num_tasks`` (int) and
``set_task(task)`` (an int in ``[0, num_tasks)`` fixes the task for the coming episodes, ``None`` returns to the
env's own per-episode draw). ``MovingBanditsEnv`` (task = which point is correct; positions are still drawn per
episode, as in MLSH's ``movement_bandits``) and ``AntCrossMazeEnv`` (task = which goal) implement it;
:class:`UniformTasks` draws uniformly among them; :class:`BalancedTasks` keeps the task groups' mixture balanced.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.common.checks import OptionError, check_int


@runtime_checkable
class TaskEnv(Protocol):
    """An environment with a settable task."""

    num_tasks: int

    def set_task(self, task: int | None) -> None: ...


@runtime_checkable
class TaskDistribution(Protocol):
    """Puts every env of ``env`` (or the envs ``indices``) into a newly drawn task and returns the task."""

    def __call__(self, env: VecEnv, rng: np.random.Generator, indices: list[int] | None = None) -> Any: ...


def env_num_tasks(env: VecEnv) -> int | None:
    """
    :param env: A VecEnv
    :return: The ``num_tasks`` its (first) environment declares, or None when it has no task interface
    """
    try:
        has = env.has_attr("set_task") and env.has_attr("num_tasks")
    except AttributeError:  # a VecEnv wrapper without has_attr forwarding
        return None
    if not has:
        return None
    return int(env.get_attr("num_tasks", indices=[0])[0])


class UniformTasks:
    """
    Draw a task uniformly among the env's ``num_tasks`` (or among ``tasks``) and set it on every sub-env (or on the
    sub-envs ``indices``).

    :param tasks: The tasks to draw from; None: ``range(env.num_tasks)``
    """

    def __init__(self, tasks: list[int] | None = None) -> None:
        if tasks is not None:
            if not isinstance(tasks, (list, tuple)) or len(tasks) == 0:
                raise OptionError(f"tasks must be None or a non-empty list of task indices, got {tasks!r}")
            tasks = [check_int("tasks entry", t, minimum=0) for t in tasks]
        self.tasks = tasks

    def _choices(self, env: VecEnv) -> list[int]:
        """:return: The tasks to draw from, checked against the env's ``num_tasks``"""
        n = env_num_tasks(env)
        if n is None:
            raise OptionError(
                f"{type(self).__name__} needs an env with a task interface (num_tasks and set_task(task), "
                "see sb3_primitives.mlsh.tasks); pass task_distribution=None to keep the env's own tasks"
            )
        choices = self.tasks if self.tasks is not None else list(range(n))
        if max(choices) >= n:
            raise OptionError(f"tasks must be in [0, {n}) for this env, got {choices}")
        return choices

    def __call__(self, env: VecEnv, rng: np.random.Generator, indices: list[int] | None = None) -> int:
        choices = self._choices(env)
        task = int(choices[int(rng.integers(len(choices)))])
        env.env_method("set_task", task, indices=indices)
        return task

    def __repr__(self) -> str:
        return f"UniformTasks(tasks={self.tasks!r})"


class BalancedTasks(UniformTasks):
    """
    With task groups: each group draws uniformly among the tasks the *other* groups hold least, so at every moment each
    task is held by ``floor(G / n)`` or ``ceil(G / n)`` of the G groups (n tasks). One group (no ``indices``): the same
    draw as :class:`UniformTasks`.

    Why (not in openai/mlsh): MLSH's ~120 workers draw their tasks independently, so the mixture of tasks the shared
    sub-policies learn from stays within a few percent of uniform. With a few groups an independent draw does not
    (G = 4, two tasks: all groups on one task an eighth of the time), and the swings push every sub-policy towards the
    task in the majority at once (benchmarks/mlsh_bandits.py ``--tasks``). With G a multiple of n a group's redraw is
    its own task again: the groups keep their tasks while their masters restart every cycle.

    :param tasks: The tasks to draw from; None: ``range(env.num_tasks)``
    """

    def __init__(self, tasks: list[int] | None = None) -> None:
        super().__init__(tasks)
        self.held: dict[tuple[int, ...], int] = {}  # the task of each group (its env indices), as last drawn

    def __call__(self, env: VecEnv, rng: np.random.Generator, indices: list[int] | None = None) -> int:
        if indices is None:
            return super().__call__(env, rng, indices)
        choices = self._choices(env)
        key = tuple(int(i) for i in indices)
        others = [task for group, task in self.held.items() if group != key]
        counts = [others.count(c) for c in choices]
        least = [c for c, count in zip(choices, counts) if count == min(counts)]  # all tied: UniformTasks' draw
        task = int(least[int(rng.integers(len(least)))])
        env.env_method("set_task", task, indices=indices)
        self.held[key] = task
        return task

    def __repr__(self) -> str:
        return f"BalancedTasks(tasks={self.tasks!r})"


class FixedTask:
    """
    Always the same task (the adaptation phase of a benchmark: a fresh master on one held-out task).

    :param task: The task index
    """

    def __init__(self, task: int) -> None:
        self.task = check_int("task", task, minimum=0)

    def __call__(self, env: VecEnv, rng: np.random.Generator, indices: list[int] | None = None) -> int:
        if env_num_tasks(env) is None:
            raise OptionError("FixedTask needs an env with a task interface (num_tasks and set_task(task))")
        env.env_method("set_task", self.task, indices=indices)
        return self.task

    def __repr__(self) -> str:
        return f"FixedTask({self.task})"


def keep_env_tasks(env: VecEnv, rng: np.random.Generator, indices: list[int] | None = None) -> None:
    """No task change: the env keeps drawing its own tasks (the master is still re-initialised per task period)."""
    return None


__all__ = ["BalancedTasks", "FixedTask", "TaskDistribution", "TaskEnv", "UniformTasks", "env_num_tasks", "keep_env_tasks"]
