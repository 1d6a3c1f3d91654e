"""``env.step`` for the rollouts of every algorithm: a dead ``SubprocVecEnv`` worker is a clear error.

SB3's ``SubprocVecEnv`` talks to one process per env through a pipe; when one of them dies (killed, out of memory, a
crash in native code), ``env.step`` raises a bare ``EOFError`` / ``BrokenPipeError`` that says neither which env nor
what happened. :func:`step_env` turns it into a ``RuntimeError`` naming the env indices and their exit codes; the
training stops there, and the last saved model (written atomically, :mod:`sb3_primitives.common.files`) is intact.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import SubprocVecEnv, VecEnv, VecEnvWrapper


class EnvWorkerError(RuntimeError):
    """An environment worker process of a ``SubprocVecEnv`` died; the message names its env index."""


def _subproc(env: VecEnv) -> SubprocVecEnv | None:
    """:return: the ``SubprocVecEnv`` under ``env``'s wrappers, or None."""
    while isinstance(env, VecEnvWrapper):
        env = env.venv
    return env if isinstance(env, SubprocVecEnv) else None


def dead_workers(env: VecEnv) -> dict[int, int | None]:
    """
    :param env: A VecEnv (wrappers are looked through)
    :return: ``{env index: exit code}`` of the ``SubprocVecEnv`` worker processes that are no longer alive ({} for
        another VecEnv)
    """
    subproc = _subproc(env)
    if subproc is None:
        return {}
    return {index: process.exitcode for index, process in enumerate(subproc.processes) if not process.is_alive()}


def step_env(env: VecEnv, actions: np.ndarray, n_step: int) -> tuple[Any, np.ndarray, np.ndarray, list[dict]]:
    """
    ``env.step(actions)``; a worker that died is reported with its env index.

    :param env: The training VecEnv
    :param actions: The (clipped) actions of every env
    :param n_step: The rollout step (for the message)
    :return: ``env.step``'s observations, rewards, dones and infos
    :raises EnvWorkerError: when a ``SubprocVecEnv`` worker process died
    """
    try:
        return env.step(actions)
    except (EOFError, ConnectionError) as error:  # BrokenPipeError and ConnectionResetError are ConnectionErrors
        dead = dead_workers(env)
        if _subproc(env) is None:
            raise
        if not dead:  # the pipe broke first: give the process a moment to be reaped
            for process in _subproc(env).processes:  # type: ignore[union-attr]
                process.join(timeout=1.0)
            dead = dead_workers(env)
        what = ", ".join(f"{index} (exit code {code})" for index, code in dead.items()) or "unknown"
        raise EnvWorkerError(
            f"the environment worker process of env index {list(dead)} died at rollout step {n_step}: {what}; "
            "training stopped (the last saved model is intact): look for its cause in the env (a crash, the memory)"
        ) from error


__all__ = ["EnvWorkerError", "dead_workers", "step_env"]
