"""Usage recording during training and evaluation: :class:`PrimitiveUsageCallback`.

For every rollout of ``sb3_primitives.PPO`` / ``A2C`` it computes :func:`~sb3_primitives.analysis.usage.usage_statistics` of
the rollout buffer, per primitive k:

- ``usage_k``: share of the rollout's steps where primitive k acted (``rollout_buffer.chosen``),
- ``alpha_k``: mean selection weight ``alpha_k`` (``rollout_buffer.alphas``),
- ``info_cost_k``: mean information cost ``L_k`` (``rollout_buffer.info_costs``),
- ``alpha_entropy``: mean ``H(alpha)`` over the steps,

(the same formulas as the algorithm's own ``primitives/*`` keys, which are logged after ``train()``), into

- the JSON-lines file ``primitive_usage.jsonl`` in the log directory, one record per rollout (``phase="train"``) or
  evaluation (``phase="eval"``); the format and its reader, :func:`~sb3_primitives.analysis.usage.load_usage`, are in
  :mod:`sb3_primitives.analysis.usage`,
- SB3's logger only for what the algorithm does not log itself (each figure once, under one prefix): per task
  ``primitives/<task>/usage_0``, ... (one TensorBoard curve per task) and, after an evaluation, ``eval/usage_0``,
  ``eval/alpha_0``, ``eval/info_cost_0``, ``eval/alpha_entropy`` beside SB3's ``eval/success_rate``. The training
  statistics of all envs are the algorithm's ``primitives/*``.

Tasks: ``task`` is a label (``callback.task = "v1"`` between ``learn()`` calls, continual learning), or one label per
environment of the ``VecEnv`` (multi-task training): then one record per task is written, from that task's envs.

Evaluation: given as ``callback_after_eval`` of SB3's ``EvalCallback``, the callback runs
:func:`~sb3_primitives.analysis.usage.evaluate_usage` on the ``EvalCallback``'s env (its own ``n_eval_episodes`` episodes),
records the same statistics with ``phase="eval"`` (in its mode, stochastic for the paper's tasks under
``sb3-primitives train``) and saves the per-step data to ``usage_eval.npz`` for
``sb3-primitives plot``.

The usage functions this module used to define are re-exported here, so ``from sb3_primitives.analysis.callbacks
import evaluate_usage`` (and the others in ``__all__``) keeps working; new code imports them from
:mod:`sb3_primitives.analysis.usage`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any, cast

from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.logger import HumanOutputFormat, Logger
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

from sb3_primitives.analysis.usage import (
    EVAL_FILE,
    USAGE_FILE,
    UsageEvaluation,
    append_usage,
    evaluate_usage,
    is_primitives_model,
    load_usage,
    record_usage,
    usage_statistics,
)
from sb3_primitives.common.buffers import PrimitivesDictRolloutBuffer, PrimitivesRolloutBuffer

#: the algorithm's prefix of the training statistics (``on_policy``'s ``primitives/*``); per-task keys go below it
TRAIN_PREFIX = "primitives"
#: the prefix of the statistics of an evaluation (beside SB3's ``eval/success_rate``)
EVAL_PREFIX = "eval"


def _logger_writes_files(logger: Logger) -> bool:
    """Whether SB3's logger writes into its folder (SB3 gives every logger a folder, a fresh temporary one by default)."""
    formats = getattr(logger, "output_formats", [])
    return any(not isinstance(f, HumanOutputFormat) or getattr(f, "own_file", False) for f in formats)


class PrimitiveUsageCallback(BaseCallback):
    """
    Record which primitives act, per rollout (and per evaluation), into SB3's logger and ``primitive_usage.jsonl``.

    Does nothing for models without an ``InfoBottleneckEnsemblePolicy`` trained by ``sb3_primitives`` (a flat SB3
    model): safe to add to every run.

    As ``callback_after_eval`` of SB3's ``EvalCallback``, it also runs :func:`~sb3_primitives.analysis.usage.evaluate_usage`
    on the ``EvalCallback``'s env (``n_eval_episodes`` episodes, its ``deterministic`` flag), records the statistics
    with ``phase="eval"`` under the logger prefix ``eval/`` and saves the per-step data to ``usage_eval.npz``.

    :param log_dir: Folder of ``primitive_usage.jsonl`` (and ``usage_eval.npz``); None: the logger's folder when the
        logger writes files there (``tensorboard_log``, ``configure(folder, ["csv", ...])``), else no file (the
        records stay in ``self.records``)
    :param task: Task label of the coming steps (settable between ``learn()`` calls), one label per env of the
        VecEnv for multi-task training, or None
    :param verbose: Verbosity level (1: say so when the model has no primitives)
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
        if self.model is None or not is_primitives_model(self.model):
            return False
        # an ensemble policy is an ActorCriticPolicy: only on-policy algorithms train it
        buffer = cast(OnPolicyAlgorithm, self.model).rollout_buffer
        return all(hasattr(buffer, name) for name in ("alphas", "chosen", "info_costs"))

    def _init_callback(self) -> None:
        if not is_primitives_model(self.model) and self.verbose >= 1 and not self._warned:
            self._warned = True
            print(f"PrimitiveUsageCallback: {type(self.model.policy).__name__} has no primitives, nothing is recorded")

    def _write(self, stats: dict[str, Any], phase: str, task: str | None, prefix: str | None) -> dict[str, Any]:
        record = dict(phase=phase, timesteps=int(self.num_timesteps), task=task, **stats)
        self.records.append(record)
        if prefix is not None:
            record_usage(self.logger, stats, prefix)
        if task is not None and phase == "train":
            record_usage(self.logger, stats, f"{TRAIN_PREFIX}/{task}")
        path = self.usage_path
        if path is not None:
            append_usage(path, record)
        return record

    def _options_buffer(self) -> Any:
        """:return: the rollout buffer of an options algorithm (Option-Critic: ``chosen`` and ``redrawn``), or None."""
        buffer = getattr(self.model, "rollout_buffer", None)
        if buffer is None or hasattr(buffer, "alphas") or not all(hasattr(buffer, n) for n in ("chosen", "redrawn")):
            return None
        return buffer

    def _on_rollout_end(self) -> None:
        from sb3_primitives.mlsh import is_mlsh_model, subpolicy_usage_statistics

        if self.model is not None and is_mlsh_model(self.model):  # sub-policy usage, decision and switch rates
            buffer: Any = cast(OnPolicyAlgorithm, self.model).rollout_buffer
            n_subpolicies = int(getattr(self.model.policy, "n_subpolicies"))  # noqa: B009 (an int, not a Module)
            stats = subpolicy_usage_statistics(buffer.chosen, n_subpolicies, buffer.decisions)
            self._write(stats, "train", self.task if isinstance(self.task, str) else None, None)
            return
        options_buffer = self._options_buffer()
        if options_buffer is not None:  # option usage (usage_k), mean option duration, redraw rate
            from sb3_primitives.option_critic import option_usage_statistics

            label = self.task if isinstance(self.task, str) else None
            self._write(option_usage_statistics(options_buffer), "train", label, None)
            return
        if not self._enabled():
            return
        # _enabled: an on-policy model whose buffer has the per-primitive fields
        rollout_buffer = cast(OnPolicyAlgorithm, self.model).rollout_buffer
        buffer = cast(PrimitivesRolloutBuffer | PrimitivesDictRolloutBuffer, rollout_buffer)
        # (n_steps, n_envs, ...) here: train() flattens the buffer later
        alphas, chosen, costs = buffer.alphas, buffer.chosen, buffer.info_costs
        task = self.task
        if isinstance(task, list):
            if len(task) != buffer.n_envs:
                raise ValueError(f"task: {len(task)} labels given for {buffer.n_envs} envs")
            for label in dict.fromkeys(task):
                envs = [i for i, t in enumerate(task) if t == label]
                stats = usage_statistics(alphas[:, envs], chosen[:, envs], costs[:, envs])
                self._write(stats, "train", label, None)
            self._write(usage_statistics(alphas, chosen, costs), "train", None, None)
        else:  # the statistics of all envs are the algorithm's own primitives/* keys
            self._write(usage_statistics(alphas, chosen, costs), "train", task, None)

    def _on_step(self) -> bool:
        # Called by EvalCallback after each evaluation when used as its callback_after_eval
        parent = self.parent
        if isinstance(parent, EvalCallback) and is_primitives_model(self.model):
            evaluation = evaluate_usage(self.model, parent.eval_env, parent.n_eval_episodes, parent.deterministic)
            self.last_evaluation = evaluation
            task = self.task if isinstance(self.task, str) else None
            self._write(evaluation.statistics(), "eval", task, EVAL_PREFIX)
            path = self.usage_path
            if path is not None:
                evaluation.save(os.path.join(os.path.dirname(path), EVAL_FILE))
        return True


# PrimitiveUsageCallback, and the names of sb3_primitives.analysis.usage that were defined here (their old import path)
__all__ = [
    "EVAL_FILE",
    "EVAL_PREFIX",
    "TRAIN_PREFIX",
    "USAGE_FILE",
    "PrimitiveUsageCallback",
    "UsageEvaluation",
    "append_usage",
    "evaluate_usage",
    "load_usage",
    "record_usage",
    "usage_statistics",
]
