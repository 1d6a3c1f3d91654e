"""Which primitive acts, where and when: the usage statistics, their files, and evaluation episodes.

Statistics (:func:`usage_statistics`), per primitive k over a set of steps:

- ``usage_k``: share of the steps where primitive k acted,
- ``alpha_k``: mean selection weight ``alpha_k``,
- ``info_cost_k``: mean information cost ``L_k``,
- ``alpha_entropy``: mean ``H(alpha)`` over the steps

(the same formulas as the algorithm's own ``primitives/*`` keys). :func:`record_usage` writes them to SB3's logger;
:class:`~sb3_primitives.analysis.callbacks.PrimitiveUsageCallback` does so for every rollout.

Records: a JSON-lines file ``primitive_usage.jsonl``, one record per rollout (``phase="train"``) or evaluation
(``phase="eval"``)::

    {"phase": "train", "timesteps": 2048, "task": "v1", "n_steps": 2048, "n_primitives": 4,
     "usage": [...], "alpha": [...], "info_cost": [...], "alpha_entropy": 1.2}

JSON lines rather than CSV so that a file stays valid when primitives are added or removed between runs.
:func:`append_usage` writes a record, :func:`load_usage` reads them back; :func:`task_boundaries` and
:func:`usage_per_task` summarise them (continual and multi-task runs), :func:`usage_over_training` lays them out
against frames.

Evaluation: :func:`evaluate_usage` runs episodes and returns a :class:`UsageEvaluation` with, per step, the
observation, the action, the acting primitive, ``alpha``, ``L_k``, the agent's grid cell and the goal (what the plots
need), saved as ``usage_eval.npz``; :func:`spatial_usage` counts the acting primitive per grid cell.
"""

from __future__ import annotations

import dataclasses
import json
import os
import warnings
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from sb3_primitives.analysis.usage_stats import normalized_mutual_information, specialization_statistics, usage_statistics
from sb3_primitives.common.checks import check_choice, check_int, check_optional
from sb3_primitives.common.files import corrupt_file, save_atomic
from sb3_primitives.envs.adapters import goal, grid_position, grid_walls, task_phase

USAGE_FILE = "primitive_usage.jsonl"
EVAL_FILE = "usage_eval.npz"
LOG_PREFIX = "usage"
PHASES = ("train", "eval")
USAGE_KEYS = ("usage", "alpha", "info_cost")

# Usage records, or the path of ``primitive_usage.jsonl`` (or of its folder)
Records = Sequence[dict[str, Any]] | str


# --- the records' file ---------------------------------------------------------------------------------------------
def record_usage(logger: Logger, stats: dict[str, Any], prefix: str = LOG_PREFIX) -> None:
    """
    Write usage statistics to SB3's logger as ``{prefix}/usage_{k}``, ``{prefix}/alpha_{k}``,
    ``{prefix}/info_cost_{k}`` and ``{prefix}/alpha_entropy``.

    :param logger: SB3 logger
    :param stats: Output of :func:`usage_statistics`
    :param prefix: Key prefix
    """
    for name in USAGE_KEYS:
        for i, value in enumerate(stats[name]):
            logger.record(f"{prefix}/{name}_{i}", value)
    logger.record(f"{prefix}/alpha_entropy", stats["alpha_entropy"])


def append_usage(path: str, record: dict[str, Any]) -> None:
    """
    Append one record to a JSON-lines usage file (created with its folder if needed).

    :param path: The file
    :param record: A JSON-serialisable record
    """
    folder = os.path.dirname(path)
    if folder:
        os.makedirs(folder, exist_ok=True)
    line = json.dumps(record) + "\n"  # serialised first, written at once: a killed writer cuts the last line at most
    with open(path, "a", encoding="utf-8") as file:
        file.write(line)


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
        lines = file.read().split("\n")
    records = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
        except ValueError as error:
            if number == len(lines):  # the last record, cut by a killed writer (no newline): left out
                warnings.warn(f"{path}: the last record is incomplete (a killed run?): left out", UserWarning, stacklevel=2)
                break
            raise corrupt_file(f"{path}, line {number}", error) from None
    return records


# --- summaries of the records --------------------------------------------------------------------------------------
def _records(records: Records, phase: str) -> list[dict[str, Any]]:
    """The records of one phase (loaded first when ``records`` is a path); raises when there are none."""
    check_choice("phase", phase, PHASES)
    if isinstance(records, (str, os.PathLike)):
        records = load_usage(os.fspath(records))
    selected = [r for r in records if r.get("phase", "train") == phase]
    if not selected:
        raise ValueError(
            f"records: no record with phase={phase!r} (phases present: {sorted({r.get('phase', 'train') for r in records})})"
        )
    return selected


def _timeline(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per time step: a multi-task rollout writes one record per task and an aggregate (task None)."""
    by_time: dict[int, list[dict[str, Any]]] = {}
    for r in records:
        by_time.setdefault(r["timesteps"], []).append(r)
    out = []
    for group in by_time.values():
        aggregate = [r for r in group if r.get("task") is None]
        out.append(aggregate[-1] if aggregate and len(group) > 1 else group[-1])
    return sorted(out, key=lambda r: r["timesteps"])


def _matrix(records: list[dict[str, Any]], key: str) -> np.ndarray:
    """``(n_records, K)`` values of ``key``; records with fewer primitives are padded with 0."""
    k = max(r["n_primitives"] for r in records)
    values = np.zeros((len(records), k))
    for i, r in enumerate(records):
        values[i, : len(r[key])] = r[key]
    return values


def usage_over_training(
    records: Records, key: str = "usage", phase: str = "train", task: str | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """
    Each primitive's ``key`` against frames, one point per rollout (or evaluation).

    :param records: Usage records or the path of ``primitive_usage.jsonl``
    :param key: ``"usage"``, ``"alpha"`` or ``"info_cost"``
    :param phase: ``"train"`` or ``"eval"`` records
    :param task: Only this task's records (default: all; of a multi-task rollout, its aggregate record)
    :return: frames ``(n,)`` and values ``(n, K)`` (records with fewer primitives padded with 0)
    """
    check_choice("key", key, USAGE_KEYS)
    selected = _records(records, phase)
    if task is not None:
        selected = [r for r in selected if r.get("task") == task]
        if not selected:
            raise ValueError(f"task: no {phase} record with task={task!r}")
    selected = _timeline(selected)
    return np.array([r["timesteps"] for r in selected], dtype=np.float64), _matrix(selected, key)


def task_boundaries(records: Records) -> list[tuple[float, str]]:
    """
    Where the task label of a continual run changes, from all its records (training and evaluation).

    :param records: Usage records or the path of ``primitive_usage.jsonl``
    :return: ``(frame, task)`` for each segment of one task, in order: the first starts at the first record, the
        others halfway between the last record of the previous task and the first of the new one. Empty when no
        record has a task label
    """
    if isinstance(records, (str, os.PathLike)):
        records = load_usage(os.fspath(records))
    timeline = [r for r in _timeline(list(records)) if r.get("task") is not None]
    out: list[tuple[float, str]] = []
    for previous, record in zip([None, *timeline[:-1]], timeline):
        if previous is None:
            out.append((float(record["timesteps"]), str(record["task"])))
        elif record["task"] != previous["task"]:
            out.append((0.5 * (previous["timesteps"] + record["timesteps"]), str(record["task"])))
    return out


def usage_per_task(
    records: Records, key: str = "usage", phase: str = "train", last: int | None = None
) -> dict[str, np.ndarray]:
    """
    Mean of ``key`` per task, weighted by the records' step counts.

    :param records: Usage records or the path of ``primitive_usage.jsonl``
    :param key: ``"usage"``, ``"alpha"`` or ``"info_cost"``
    :param phase: ``"train"`` or ``"eval"``
    :param last: Only the last ``last`` records of each task (e.g. the end of its training), or None for all
    :return: task label (``"all"`` when unlabelled) -> ``(K,)`` values, in order of first appearance
    """
    check_choice("key", key, USAGE_KEYS)
    check_optional(check_int, "last", last, minimum=1)
    selected = _records(records, phase)
    labelled = [r for r in selected if r.get("task") is not None]
    selected = labelled or selected
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in selected:
        groups.setdefault(str(r.get("task") or "all"), []).append(r)
    out = {}
    for label, group in groups.items():
        group = group[-last:] if last is not None else group
        weights = np.array([r["n_steps"] for r in group], dtype=np.float64)
        out[label] = (_matrix(group, key) * weights[:, None]).sum(0) / weights.sum()
    return out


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
    :param task_phases: Sub-task phase of each step ``(N,)`` (MiniGrid tasks with a locked door:
        :func:`~sb3_primitives.envs.adapters.door_phase`), or None (other envs; files saved before 0.9)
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
    task_phases: np.ndarray | None = None

    @property
    def n_primitives(self) -> int:
        """Number of primitives K."""
        return int(self.alphas.shape[1])

    def statistics(self) -> dict[str, Any]:
        """:return: :func:`usage_statistics` of all the steps."""
        return usage_statistics(self.alphas, self.chosen, self.info_costs)

    def save(self, path: str) -> None:
        """
        Save to a ``.npz`` file (fields that are None are left out).

        :param path: The file
        """
        folder = os.path.dirname(path)
        if folder:
            os.makedirs(folder, exist_ok=True)
        arrays = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}
        if not str(path).endswith(".npz"):  # np.savez's rule
            path = f"{path}.npz"
        save_atomic(path, lambda tmp: np.savez_compressed(tmp, **arrays))  # the old file or the new one, never half

    @classmethod
    def load(cls, path: str) -> UsageEvaluation:
        """
        Load what :meth:`save` wrote.

        :param path: The ``.npz`` file, or a folder holding ``usage_eval.npz``
        :return: The evaluation
        """
        if os.path.isdir(path):
            path = os.path.join(path, EVAL_FILE)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"path: no evaluation file at {path!r} (written by UsageEvaluation.save)")
        with np.load(path) as data:
            fields: dict[str, Any] = {
                f.name: (data[f.name] if f.name in data.files else None) for f in dataclasses.fields(cls)
            }
            return cls(**fields)


def load_evaluation(evaluation: UsageEvaluation | str) -> UsageEvaluation:
    """
    :param evaluation: A :class:`UsageEvaluation`, or the path of its ``.npz`` (or of the folder holding it)
    :return: The evaluation itself, or the one loaded from the path
    """
    if isinstance(evaluation, (str, os.PathLike)):
        return UsageEvaluation.load(os.fspath(evaluation))
    if not isinstance(evaluation, UsageEvaluation):
        raise TypeError(f"evaluation must be a UsageEvaluation or a path to its .npz, got {type(evaluation).__name__}")
    return evaluation


def spatial_usage(evaluation: UsageEvaluation | str) -> tuple[np.ndarray, np.ndarray]:
    """
    Count, for every grid cell, how often each primitive acted there.

    :param evaluation: A :class:`UsageEvaluation` with positions, or its ``.npz``
    :return: ``counts`` ``(rows, cols, K)`` and the wall mask ``(rows, cols)`` (all False when unknown)
    """
    evaluation = load_evaluation(evaluation)
    if evaluation.positions is None:
        raise ValueError("evaluation has no grid positions: the env exposes neither agent_pos (MiniGrid) nor cells/state")
    positions = np.asarray(evaluation.positions, dtype=np.int64)
    shape = tuple(positions.max(0) + 1)
    walls = evaluation.walls
    if walls is not None:
        shape = (max(shape[0], walls.shape[0]), max(shape[1], walls.shape[1]))
    counts = np.zeros((*shape, evaluation.n_primitives))
    np.add.at(counts, (positions[:, 0], positions[:, 1], evaluation.chosen), 1)
    mask = np.zeros(shape, dtype=bool)
    if walls is not None:
        mask[: walls.shape[0], : walls.shape[1]] = walls
    return counts, mask


def is_primitives_model(model: BaseAlgorithm) -> bool:
    """
    :param model: An SB3 model
    :return: Whether its policy is an ensemble of primitives (has ``act`` and ``n_primitives``)
    """
    policy = getattr(model, "policy", None)
    return hasattr(policy, "act") and hasattr(policy, "n_primitives")


def _flatten_obs(obs: Any, observation_space: spaces.Space) -> np.ndarray:
    """Flatten a batch of (possibly Dict) observations to ``(n_envs, dim)`` floats."""
    if isinstance(obs, dict):
        assert isinstance(observation_space, spaces.Dict)
        parts = [np.asarray(obs[key], dtype=np.float32).reshape(len(obs[key]), -1) for key in observation_space.spaces]
        return np.concatenate(parts, axis=1)
    obs = np.asarray(obs, dtype=np.float32)
    return obs.reshape(obs.shape[0], -1)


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
    if not is_primitives_model(model):
        raise TypeError(
            f"model must have an InfoBottleneckEnsemblePolicy, got {type(getattr(model, 'policy', None)).__name__}"
        )
    check_int("n_episodes", n_episodes, minimum=1)
    check_int("max_steps", max_steps, minimum=1)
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
    ep_returns: list[float] = []
    ep_lengths: list[int] = []
    ep_success: list[float] = []
    walls = None
    targets = np.array([(n_episodes + i) // n_envs for i in range(n_envs)])
    counts = np.zeros(n_envs, dtype=np.int64)
    obs = env.reset()
    policy.set_training_mode(False)
    # recurrent policies carry their cells' states (reset where an episode starts); None for feed-forward ones
    states, episode_starts = policy.initial_state(n_envs), th.ones(n_envs)
    assert env.action_space.shape is not None  # the policy acts in it: Box, Discrete, MultiDiscrete, MultiBinary
    for _ in range(max_steps):
        obs_t = policy.obs_to_tensor(obs)[0]
        with th.no_grad():
            starts = episode_starts.to(policy.device)
            step = policy.act(obs_t, deterministic=deterministic, states=states, episode_starts=starts)
            states = step.states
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
                    positions=grid_position(env, i),
                    goals=goal(env, i, obs),
                    task_phases=task_phase(env, i),
                )
            )
        step_actions = actions_np
        if isinstance(env.action_space, spaces.Box):
            step_actions = np.clip(actions_np, env.action_space.low, env.action_space.high)
        if walls is None:
            walls = grid_walls(env, 0)
        obs, rewards, dones, infos = env.step(step_actions)
        episode_starts = th.as_tensor(dones, dtype=th.float32)
        returns += rewards
        for i in np.flatnonzero(dones).tolist():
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

    # every step has these (stack's None is for positions / goals)
    arrays = {
        name: np.stack([np.asarray(s[name]) for s in steps])
        for name in ("observations", "actions", "action_params", "alphas", "info_costs")
    }
    return UsageEvaluation(
        chosen=np.array([s["chosen"] for s in steps], dtype=np.int64),
        episode=np.array([s["episode"] for s in steps], dtype=np.int64),
        positions=stack("positions"),
        goals=stack("goals"),
        walls=walls,
        task_phases=stack("task_phases"),
        episode_returns=np.array(ep_returns),
        episode_lengths=np.array(ep_lengths, dtype=np.int64),
        successes=np.array(ep_success),
        **arrays,
    )


__all__ = [
    "EVAL_FILE",
    "LOG_PREFIX",
    "PHASES",
    "USAGE_FILE",
    "USAGE_KEYS",
    "Records",
    "UsageEvaluation",
    "append_usage",
    "evaluate_usage",
    "is_primitives_model",
    "load_evaluation",
    "load_usage",
    "normalized_mutual_information",
    "record_usage",
    "spatial_usage",
    "specialization_statistics",
    "task_boundaries",
    "usage_over_training",
    "usage_per_task",
    "usage_statistics",
]
