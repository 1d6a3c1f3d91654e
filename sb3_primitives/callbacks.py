"""Which primitive acts, where and when: usage recording during training and evaluation.

:class:`PrimitiveUsageCallback` records, for every rollout of ``sb3_primitives.PPO`` / ``A2C``, per primitive k:

- ``usage_k``: share of the rollout's steps where primitive k acted (``rollout_buffer.chosen``),
- ``alpha_k``: mean selection weight ``alpha_k`` (``rollout_buffer.alphas``),
- ``info_cost_k``: mean information cost ``L_k`` (``rollout_buffer.info_costs``),
- ``alpha_entropy``: mean ``H(alpha)`` over the steps,

(the same formulas as the algorithm's own ``primitives/*`` keys, which are logged after ``train()``), into

- SB3's logger under the prefix ``usage/`` (``usage/usage_0``, ``usage/alpha_0``, ..., ``usage/alpha_entropy``) and,
  when a task label is set, also under ``usage/<task>/`` (one TensorBoard curve per task),
- a JSON-lines file ``primitive_usage.jsonl`` in the log directory, one record per rollout (``phase="train"``) or
  evaluation (``phase="eval"``)::

    {"phase": "train", "timesteps": 2048, "task": "v1", "n_steps": 2048, "n_primitives": 4,
     "usage": [...], "alpha": [...], "info_cost": [...], "alpha_entropy": 1.2}

  JSON lines rather than CSV so that a file stays valid when primitives are added or removed between runs.
  :func:`load_usage` reads it back.

Tasks: ``task`` is a label (``callback.task = "v1"`` between ``learn()`` calls, continual learning), or one label per
environment of the ``VecEnv`` (multi-task training): then one record per task is written, from that task's envs.

Evaluation: :func:`evaluate_usage` runs episodes and returns a :class:`UsageEvaluation` with, per step, the
observation, the action, the acting primitive, ``alpha``, ``L_k``, the agent's grid cell and the goal (what the plots
need); the callback records the same statistics with ``phase="eval"`` when it is given as ``callback_after_eval`` of
SB3's ``EvalCallback`` (it then runs its own ``n_eval_episodes`` episodes on the ``EvalCallback``'s env and saves the
per-step data to ``usage_eval.npz`` for ``sb3-primitives plot``).
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.logger import HumanOutputFormat, Logger
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

USAGE_FILE = "primitive_usage.jsonl"
EVAL_FILE = "usage_eval.npz"
LOG_PREFIX = "usage"
PHASES = ("train", "eval")


def usage_statistics(alphas: np.ndarray, chosen: np.ndarray, info_costs: np.ndarray) -> dict[str, Any]:
    """
    Per-primitive usage statistics of a set of steps.

    :param alphas: Selection weights, ``(..., K)``
    :param chosen: Acting primitive of each step, ``(...)`` integers in ``[0, K)``
    :param info_costs: Information costs ``L_k``, ``(..., K)``
    :return: ``n_steps``, ``n_primitives``, ``usage`` (share of steps each primitive acted), ``alpha`` (mean alpha),
        ``info_cost`` (mean L_k) as lists of K floats, and ``alpha_entropy`` (mean H(alpha))
    """
    alphas = np.asarray(alphas, dtype=np.float64)
    if alphas.ndim < 1 or alphas.shape[-1] < 1:
        raise ValueError(f"alphas must have shape (..., K) with K >= 1, got {alphas.shape}")
    k = alphas.shape[-1]
    alphas = alphas.reshape(-1, k)
    chosen = np.asarray(chosen).reshape(-1)
    info_costs = np.asarray(info_costs, dtype=np.float64).reshape(-1, k)
    if chosen.shape[0] != alphas.shape[0] or info_costs.shape[0] != alphas.shape[0]:
        raise ValueError(
            f"alphas, chosen and info_costs must describe the same steps, got {alphas.shape[0]}, {chosen.shape[0]} "
            f"and {info_costs.shape[0]} steps"
        )
    if alphas.shape[0] == 0:
        raise ValueError("usage_statistics needs at least one step")
    if not np.issubdtype(chosen.dtype, np.integer) or chosen.min() < 0 or chosen.max() >= k:
        raise ValueError(f"chosen must hold integers in [0, {k}), got values in [{chosen.min()}, {chosen.max()}]")
    usage = np.bincount(chosen, minlength=k) / alphas.shape[0]
    entropy = -(alphas * np.log(np.clip(alphas, 1e-12, None))).sum(-1).mean()
    return dict(
        n_steps=int(alphas.shape[0]),
        n_primitives=int(k),
        usage=[float(v) for v in usage],
        alpha=[float(v) for v in alphas.mean(0)],
        info_cost=[float(v) for v in info_costs.mean(0)],
        alpha_entropy=float(entropy),
    )


def record_usage(logger: Logger, stats: dict[str, Any], prefix: str = LOG_PREFIX) -> None:
    """
    Write usage statistics to SB3's logger as ``{prefix}/usage_{k}``, ``{prefix}/alpha_{k}``,
    ``{prefix}/info_cost_{k}`` and ``{prefix}/alpha_entropy``.

    :param logger: SB3 logger
    :param stats: Output of :func:`usage_statistics`
    :param prefix: Key prefix
    """
    for name in ("usage", "alpha", "info_cost"):
        for i, value in enumerate(stats[name]):
            logger.record(f"{prefix}/{name}_{i}", value)
    logger.record(f"{prefix}/alpha_entropy", stats["alpha_entropy"])


def append_usage(path: str, record: dict[str, Any]) -> None:
    """Append one record to a JSON-lines usage file (created with its folder if needed)."""
    folder = os.path.dirname(path)
    if folder:
        os.makedirs(folder, exist_ok=True)
    with open(path, "a", encoding="utf-8") as file:
        file.write(json.dumps(record) + "\n")


def load_usage(path: str) -> list[dict[str, Any]]:
    """
    Read the records of a usage file.

    :param path: A ``primitive_usage.jsonl`` file, or a folder that holds one
    :return: The records, in the order they were written
    """
    if os.path.isdir(path):
        path = os.path.join(path, USAGE_FILE)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"path: no usage file at {path!r} (written by PrimitiveUsageCallback)")
    with open(path, encoding="utf-8") as file:
        return [json.loads(line) for line in file if line.strip()]


def _logger_writes_files(logger: Logger) -> bool:
    """Whether SB3's logger writes into its folder (SB3 gives every logger a folder, a fresh temporary one by default)."""
    formats = getattr(logger, "output_formats", [])
    return any(not isinstance(f, HumanOutputFormat) or getattr(f, "own_file", False) for f in formats)


def _is_primitives_model(model: BaseAlgorithm) -> bool:
    policy = getattr(model, "policy", None)
    return hasattr(policy, "act") and hasattr(policy, "n_primitives")


# --- evaluation ----------------------------------------------------------------------------------------------------
@dataclasses.dataclass
class UsageEvaluation:
    """
    Per-step record of evaluation episodes (N steps in all, K primitives).

    :param observations: Flattened observations ``(N, obs_dim)`` (Dict observations: their flattened parts, concatenated)
    :param actions: Actions taken ``(N, *action_shape)``
    :param action_params: Decoder outputs of the acting primitive ``(N, P)``: action probabilities (discrete actions)
        or Gaussian means (Box)
    :param chosen: Acting primitive ``(N,)``
    :param alphas: Selection weights ``(N, K)``
    :param info_costs: Information costs ``L_k`` ``(N, K)``
    :param episode: Episode index of each step ``(N,)``
    :param positions: Grid cell ``(row, col)`` of the agent before each step ``(N, 2)`` (MiniGrid: ``agent_pos``;
        Four-rooms: its cell), or None when the env has no grid
    :param goals: Goal of each step's episode ``(N, G)`` (``info["goal"]`` at reset, or MiniGrid's mission tokens),
        or None
    :param walls: Wall mask ``(rows, cols)`` of the grid (as in the first episode), or None
    :param episode_returns: Undiscounted return of each finished episode
    :param episode_lengths: Length of each finished episode
    :param successes: ``info["is_success"]`` at the end of each finished episode (NaN where the env does not set it)
    """

    observations: np.ndarray
    actions: np.ndarray
    action_params: np.ndarray
    chosen: np.ndarray
    alphas: np.ndarray
    info_costs: np.ndarray
    episode: np.ndarray
    positions: np.ndarray | None
    goals: np.ndarray | None
    walls: np.ndarray | None
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    successes: np.ndarray

    @property
    def n_primitives(self) -> int:
        return int(self.alphas.shape[1])

    def statistics(self) -> dict[str, Any]:
        """:return: :func:`usage_statistics` of all the steps."""
        return usage_statistics(self.alphas, self.chosen, self.info_costs)

    def save(self, path: str) -> None:
        """Save to a ``.npz`` file (fields that are None are left out)."""
        folder = os.path.dirname(path)
        if folder:
            os.makedirs(folder, exist_ok=True)
        arrays = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}
        np.savez_compressed(path, **arrays)

    @classmethod
    def load(cls, path: str) -> UsageEvaluation:
        """Load what :meth:`save` wrote (``path`` may be a folder holding ``usage_eval.npz``)."""
        if os.path.isdir(path):
            path = os.path.join(path, EVAL_FILE)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"path: no evaluation file at {path!r} (written by UsageEvaluation.save)")
        with np.load(path) as data:
            return cls(**{f.name: (data[f.name] if f.name in data.files else None) for f in dataclasses.fields(cls)})


def _flatten_obs(obs: Any, observation_space: spaces.Space) -> np.ndarray:
    """Flatten a batch of (possibly Dict) observations to ``(n_envs, dim)`` floats."""
    if isinstance(obs, dict):
        assert isinstance(observation_space, spaces.Dict)
        parts = [np.asarray(obs[key], dtype=np.float32).reshape(len(obs[key]), -1) for key in observation_space.spaces]
        return np.concatenate(parts, axis=1)
    obs = np.asarray(obs, dtype=np.float32)
    return obs.reshape(obs.shape[0], -1)


def _get_attr(env: VecEnv, name: str, index: int) -> Any:
    try:
        return env.get_attr(name, indices=[index])[0]
    except AttributeError:
        return None


def _grid_position(env: VecEnv, index: int) -> tuple[int, int] | None:
    """The agent's grid cell as (row, col): MiniGrid's ``agent_pos`` is (x, y); Four-rooms has ``cells[state]``."""
    agent_pos = _get_attr(env, "agent_pos", index)
    if agent_pos is not None:
        return int(agent_pos[1]), int(agent_pos[0])
    cells, state = _get_attr(env, "cells", index), _get_attr(env, "state", index)
    if cells is not None and isinstance(state, (int, np.integer)):
        row, col = cells[int(state)]
        return int(row), int(col)
    return None


def _grid_walls(env: VecEnv, index: int) -> np.ndarray | None:
    """Wall mask (rows, cols): MiniGrid's grid encoding, or Four-rooms' free cells (the rest of their bounding box)."""
    grid = _get_attr(env, "grid", index)
    if grid is not None and hasattr(grid, "encode"):
        from minigrid.core.constants import OBJECT_TO_IDX

        return (grid.encode()[:, :, 0] == OBJECT_TO_IDX["wall"]).T  # encode() is (width, height, 3)
    cells = _get_attr(env, "cells", index)
    if cells is not None and len(cells) > 0:
        cells = np.asarray(cells)
        walls = np.ones((cells[:, 0].max() + 2, cells[:, 1].max() + 2), dtype=bool)
        walls[cells[:, 0], cells[:, 1]] = False
        return walls
    return None


def _goal(env: VecEnv, index: int, obs: Any) -> np.ndarray | None:
    reset_infos = getattr(env, "reset_infos", None)
    if reset_infos and reset_infos[index].get("goal") is not None:
        return np.asarray(reset_infos[index]["goal"], dtype=np.float32).reshape(-1)
    if isinstance(obs, dict) and "mission" in obs:
        return np.asarray(obs["mission"][index], dtype=np.float32).reshape(-1)
    return None


def evaluate_usage(
    model: BaseAlgorithm,
    env: gym.Env | VecEnv,
    n_episodes: int = 10,
    deterministic: bool = True,
    max_steps: int = 100_000,
) -> UsageEvaluation:
    """
    Run ``n_episodes`` episodes and record, per step, which primitive acts and with which weights.

    Deterministic: ``z = mu``, the most informed primitive (``argmax alpha``) acts with its mode (``model.predict``'s
    rule). Otherwise the encoder noise is sampled and the primitive is selected as in training.

    :param model: A ``sb3_primitives`` model (its policy has ``act``)
    :param env: A gymnasium env or a VecEnv (observations as the model sees them)
    :param n_episodes: Number of finished episodes to record, split evenly over the envs of a VecEnv as SB3's
        ``evaluate_policy`` does (so short episodes are not favoured); the steps of unfinished ones are dropped
    :param deterministic: Noise-free encoder and argmax selection
    :param max_steps: Safety bound on the number of vectorised steps
    :return: The per-step record
    """
    if not _is_primitives_model(model):
        raise TypeError(
            f"model must have an InfoBottleneckEnsemblePolicy, got {type(getattr(model, 'policy', None)).__name__}"
        )
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
        raise ValueError(f"n_episodes must be an integer >= 1, got {n_episodes!r}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ValueError(f"max_steps must be an integer >= 1, got {max_steps!r}")
    if isinstance(env, gym.Env):
        env = DummyVecEnv([lambda: env])  # type: ignore[list-item, return-value]
    if not isinstance(env, VecEnv):
        raise TypeError(f"env must be a gymnasium.Env or a VecEnv, got {type(env).__name__}")
    policy: Any = model.policy
    n_envs = env.num_envs
    # per env: the steps of its current episode (committed when the episode ends)
    current: list[list[dict[str, Any]]] = [[] for _ in range(n_envs)]
    returns = np.zeros(n_envs)
    steps: list[dict[str, Any]] = []
    ep_returns, ep_lengths, ep_success = [], [], []
    walls = None
    targets = np.array([(n_episodes + i) // n_envs for i in range(n_envs)])
    counts = np.zeros(n_envs, dtype=np.int64)
    obs = env.reset()
    policy.set_training_mode(False)
    for _ in range(max_steps):
        obs_t = policy.obs_to_tensor(obs)[0]
        with th.no_grad():
            step = policy.act(obs_t, deterministic=deterministic)
            chosen = step.chosen
            params = step.action_params.gather(
                1, chosen.reshape(-1, 1, 1).expand(-1, 1, step.action_params.shape[-1])
            ).squeeze(1)
            if isinstance(env.action_space, spaces.Discrete):
                params = th.softmax(params, dim=-1)
        actions_np = step.actions.cpu().numpy().reshape((n_envs, *env.action_space.shape))
        flat_obs = _flatten_obs(obs, env.observation_space)
        for i in range(n_envs):
            current[i].append(
                dict(
                    observations=flat_obs[i],
                    actions=actions_np[i],
                    action_params=params[i].cpu().numpy(),
                    chosen=int(chosen[i]),
                    alphas=step.alpha[i].cpu().numpy(),
                    info_costs=step.info_costs[i].cpu().numpy(),
                    positions=_grid_position(env, i),
                    goals=_goal(env, i, obs),
                )
            )
        step_actions = actions_np
        if isinstance(env.action_space, spaces.Box):
            step_actions = np.clip(actions_np, env.action_space.low, env.action_space.high)
        if walls is None:
            walls = _grid_walls(env, 0)
        obs, rewards, dones, infos = env.step(step_actions)
        returns += rewards
        for i in np.flatnonzero(dones):
            if counts[i] < targets[i]:
                counts[i] += 1
                episode_index = len(ep_returns)
                for record in current[i]:
                    record["episode"] = episode_index
                steps.extend(current[i])
                ep_returns.append(float(returns[i]))
                ep_lengths.append(len(current[i]))
                ep_success.append(float(infos[i]["is_success"]) if "is_success" in infos[i] else np.nan)
            current[i], returns[i] = [], 0.0
        if (counts >= targets).all():
            break
    else:
        raise RuntimeError(f"evaluate_usage: only {len(ep_returns)} of {n_episodes} episodes ended within {max_steps} steps")

    def stack(name: str) -> np.ndarray | None:
        values = [s[name] for s in steps]
        if any(v is None for v in values):
            return None
        return np.stack([np.asarray(v) for v in values])

    arrays = {name: stack(name) for name in ("observations", "actions", "action_params", "alphas", "info_costs")}
    return UsageEvaluation(
        chosen=np.array([s["chosen"] for s in steps], dtype=np.int64),
        episode=np.array([s["episode"] for s in steps], dtype=np.int64),
        positions=stack("positions"),
        goals=stack("goals"),
        walls=walls,
        episode_returns=np.array(ep_returns),
        episode_lengths=np.array(ep_lengths, dtype=np.int64),
        successes=np.array(ep_success),
        **arrays,  # type: ignore[arg-type]
    )


# --- the callback --------------------------------------------------------------------------------------------------
class PrimitiveUsageCallback(BaseCallback):
    """
    Record which primitives act, per rollout (and per evaluation), into SB3's logger and ``primitive_usage.jsonl``.

    Does nothing for models without an ``InfoBottleneckEnsemblePolicy`` trained by ``sb3_primitives`` (a flat SB3
    model): safe to add to every run.

    As ``callback_after_eval`` of SB3's ``EvalCallback``, it also runs :func:`evaluate_usage` on the
    ``EvalCallback``'s env (``n_eval_episodes`` episodes, its ``deterministic`` flag), records the statistics with
    ``phase="eval"`` under the logger prefix ``eval_usage/`` and saves the per-step data to ``usage_eval.npz``.

    :param log_dir: Folder of ``primitive_usage.jsonl`` (and ``usage_eval.npz``); None: the logger's folder when the
        logger writes files there (``tensorboard_log``, ``configure(folder, ["csv", ...])``), else no file (the
        records stay in ``self.records``)
    :param task: Task label of the coming steps (settable between ``learn()`` calls), one label per env of the
        VecEnv for multi-task training, or None
    :param verbose: Verbosity level (1: print where the file goes)
    """

    def __init__(self, log_dir: str | None = None, task: str | Sequence[str] | None = None, verbose: int = 0):
        super().__init__(verbose)
        if log_dir is not None and not isinstance(log_dir, (str, os.PathLike)):
            raise TypeError(f"log_dir must be a path or None, got {type(log_dir).__name__}")
        self.log_dir = None if log_dir is None else os.fspath(log_dir)
        self.task = task
        self.records: list[dict[str, Any]] = []
        self.last_evaluation: UsageEvaluation | None = None
        self._warned = False

    @property
    def task(self) -> str | list[str] | None:
        """Task label(s) of the coming steps."""
        return self._task

    @task.setter
    def task(self, value: str | Sequence[str] | None) -> None:
        if value is None or isinstance(value, str):
            self._task: str | list[str] | None = value
        elif isinstance(value, Sequence) and len(value) > 0 and all(isinstance(v, str) for v in value):
            self._task = list(value)
        else:
            raise TypeError(f"task must be None, a str, or a sequence of str (one per env), got {value!r}")

    @property
    def usage_path(self) -> str | None:
        """Where the records go (None: no file)."""
        folder = self.log_dir
        if folder is None and self.model is not None and _logger_writes_files(self.model.logger):
            folder = self.model.logger.get_dir()
        return None if folder is None else os.path.join(folder, USAGE_FILE)

    def _enabled(self) -> bool:
        if self.model is None or not _is_primitives_model(self.model):
            return False
        return all(hasattr(self.model.rollout_buffer, name) for name in ("alphas", "chosen", "info_costs"))

    def _init_callback(self) -> None:
        if not _is_primitives_model(self.model) and self.verbose >= 1 and not self._warned:
            self._warned = True
            print(f"PrimitiveUsageCallback: {type(self.model.policy).__name__} has no primitives, nothing is recorded")

    def _write(self, stats: dict[str, Any], phase: str, task: str | None, prefix: str) -> dict[str, Any]:
        record = dict(phase=phase, timesteps=int(self.num_timesteps), task=task, **stats)
        self.records.append(record)
        record_usage(self.logger, stats, prefix)
        if task is not None:
            record_usage(self.logger, stats, f"{prefix}/{task}")
        path = self.usage_path
        if path is not None:
            append_usage(path, record)
        return record

    def _on_rollout_end(self) -> None:
        if not self._enabled():
            return
        buffer = self.model.rollout_buffer
        # (n_steps, n_envs, ...) here: train() flattens the buffer later
        alphas, chosen, costs = buffer.alphas, buffer.chosen, buffer.info_costs
        task = self.task
        if isinstance(task, list):
            if len(task) != buffer.n_envs:
                raise ValueError(f"task: {len(task)} labels given for {buffer.n_envs} envs")
            for label in dict.fromkeys(task):
                envs = [i for i, t in enumerate(task) if t == label]
                stats = usage_statistics(alphas[:, envs], chosen[:, envs], costs[:, envs])
                self._write(stats, "train", label, LOG_PREFIX)
            self._write(usage_statistics(alphas, chosen, costs), "train", None, LOG_PREFIX)
        else:
            self._write(usage_statistics(alphas, chosen, costs), "train", task, LOG_PREFIX)

    def _on_step(self) -> bool:
        # Called by EvalCallback after each evaluation when used as its callback_after_eval
        parent = self.parent
        if isinstance(parent, EvalCallback) and _is_primitives_model(self.model):
            evaluation = evaluate_usage(self.model, parent.eval_env, parent.n_eval_episodes, parent.deterministic)
            self.last_evaluation = evaluation
            task = self.task if isinstance(self.task, str) else None
            self._write(evaluation.statistics(), "eval", task, f"eval_{LOG_PREFIX}")
            path = self.usage_path
            if path is not None:
                evaluation.save(os.path.join(os.path.dirname(path), EVAL_FILE))
        return True


__all__ = [
    "EVAL_FILE",
    "USAGE_FILE",
    "PrimitiveUsageCallback",
    "UsageEvaluation",
    "append_usage",
    "evaluate_usage",
    "load_usage",
    "record_usage",
    "usage_statistics",
]
