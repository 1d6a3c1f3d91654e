"""Continual learning over a sequence of tasks (paper appendix E, the Four-rooms 2 -> 4 -> 8 goals protocol).

One model trains on each task in turn until its evaluated success rate reaches the task's threshold (or the task's step
budget runs out), then moves on to the next task with everything it has learned. The runner records, per stage, the
frames it took, the success-rate evaluations and the share of steps each primitive acted. The same runner trains the
flat baseline (a stock ``stable_baselines3.A2C`` / ``PPO``): the paper compares the frames both need per stage.

Paper protocol: thresholds 100 % (2 goals), 100 % (4 goals), 60 % (8 goals), see :func:`four_rooms_stages`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.analysis.evaluation import evaluate_success
from sb3_primitives.common.checks import OptionError, check_bool, check_float, check_int, check_int_list, check_optional
from sb3_primitives.common.files import write_json_atomic

EvaluateFn = Callable[..., Any]  # (model, env, n_episodes=..., deterministic=...) -> SuccessResult


@dataclass
class Stage:
    """
    One task of the sequence.

    :param env_id: Gymnasium id (or a callable returning an env, as ``make_vec_env`` accepts)
    :param threshold: Success rate in ``[0, 1]`` that ends the stage
    :param max_timesteps: Step budget of the stage (frames, summed over the training envs)
    :param env_kwargs: Keyword arguments of the env
    """

    env_id: str | Callable[..., gym.Env]
    threshold: float
    max_timesteps: int
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (isinstance(self.env_id, str) or callable(self.env_id)):
            raise OptionError(f"env_id must be a gymnasium id or a callable returning an env, got {self.env_id!r}")
        self.threshold = check_float("threshold", self.threshold, minimum=0.0, maximum=1.0)  # a success rate
        self.max_timesteps = check_int("max_timesteps", self.max_timesteps, minimum=1)
        self.env_kwargs = {} if self.env_kwargs is None else self.env_kwargs
        if not isinstance(self.env_kwargs, dict):
            raise OptionError(f"env_kwargs must be None or a dict, got {self.env_kwargs!r}")

    @property
    def name(self) -> str:
        return self.env_id if isinstance(self.env_id, str) else getattr(self.env_id, "__name__", repr(self.env_id))


#: The paper's Four-rooms curriculum (appendix E): 2, 4, 8 goals; thresholds 100 %, 100 %, 60 %.
FOUR_ROOMS_THRESHOLDS = (
    ("Primitives-FourRooms2Goals-v0", 1.0),
    ("Primitives-FourRooms4Goals-v0", 1.0),
    ("Primitives-FourRooms8Goals-v0", 0.6),
)


def four_rooms_stages(max_timesteps: int | Sequence[int] = 1_000_000) -> list[Stage]:
    """
    :param max_timesteps: Step budget of each stage (one for all, or one per stage)
    :return: The paper's Four-rooms stages, 2 -> 4 -> 8 goals
    """
    if isinstance(max_timesteps, (int, np.integer, np.bool_)):  # bools too: check_int refuses them
        budgets = [check_int("max_timesteps", max_timesteps, minimum=1)] * 3
    else:
        budgets = check_int_list("max_timesteps", max_timesteps, minimum=1)
    if len(budgets) != 3:
        raise OptionError(f"max_timesteps must be an integer or 3 integers (one per stage), got {max_timesteps!r}")
    return [
        Stage(env_id, threshold, budget) for (env_id, threshold), budget in zip(FOUR_ROOMS_THRESHOLDS, budgets, strict=True)
    ]


@dataclass
class Evaluation:
    """One evaluation during a stage. :param timesteps: frames of the stage so far"""

    timesteps: int
    success_rate: float
    ci_low: float
    ci_high: float
    mean_reward: float
    usage: list[float] | None


@dataclass
class StageResult:
    """
    :param env_id: The task
    :param threshold: Its success threshold
    :param frames: Frames trained on it (the paper's "number of samples")
    :param reached: Whether the threshold was reached within the budget
    :param success_rate: The last evaluated success rate
    :param usage: Share of the last evaluation's steps each primitive acted (None for a flat model)
    :param evaluations: Every evaluation of the stage
    """

    env_id: str
    threshold: float
    frames: int
    reached: bool
    success_rate: float
    usage: list[float] | None
    evaluations: list[Evaluation]


@dataclass
class ContinualResult:
    """
    :param algorithm: The model's class name
    :param stages: One result per stage, in order
    """

    algorithm: str
    stages: list[StageResult]
    if TYPE_CHECKING:  # set by train_continual after construction: not a dataclass field (kept out of to_dict / JSON)
        model: BaseAlgorithm = field(init=False)

    @property
    def total_frames(self) -> int:
        return sum(stage.frames for stage in self.stages)

    @property
    def frames_per_stage(self) -> list[int]:
        return [stage.frames for stage in self.stages]

    def to_dict(self) -> dict[str, Any]:
        """:return: A JSON-serialisable dict (NaN becomes None)."""

        def clean(value: Any) -> Any:
            if isinstance(value, float) and not math.isfinite(value):
                return None
            if isinstance(value, dict):
                return {k: clean(v) for k, v in value.items()}
            if isinstance(value, list):
                return [clean(v) for v in value]
            return value

        return clean(dict(asdict(self), total_frames=self.total_frames))

    def save_json(self, path: str | os.PathLike) -> None:
        """Write :meth:`to_dict` as JSON to ``path`` (atomically: the old file or the new one, never half of one)."""
        write_json_atomic(path, self.to_dict(), indent=2)


class _StageCallback(BaseCallback):
    """Evaluate every ``eval_freq`` frames of the stage; stop training when the threshold is reached."""

    def __init__(
        self, eval_env: VecEnv, stage: Stage, eval_freq: int, n_eval_episodes: int, deterministic: bool, evaluate: EvaluateFn
    ) -> None:
        super().__init__()
        self.eval_env = eval_env
        self.stage = stage
        self.eval_freq = eval_freq
        self.n_eval_episodes = n_eval_episodes
        self.deterministic = deterministic
        self.evaluate = evaluate
        self.start = 0
        self.next_eval = eval_freq
        self.evaluations: list[Evaluation] = []
        self.reached = False

    def _on_training_start(self) -> None:
        self.start = self.model.num_timesteps

    def run_evaluation(self) -> bool:
        """:return: whether the threshold is reached"""
        result = self.evaluate(self.model, self.eval_env, n_episodes=self.n_eval_episodes, deterministic=self.deterministic)
        rate = float(result.success_rate)
        self.evaluations.append(
            Evaluation(
                self.num_timesteps - self.start,
                rate,
                float(result.ci_low),
                float(result.ci_high),
                float(result.mean_reward),
                None if result.usage is None else [float(u) for u in result.usage],
            )
        )
        self.logger.record("continual/success_rate", rate)
        self.reached = math.isfinite(rate) and rate >= self.stage.threshold
        return self.reached

    def _on_step(self) -> bool:
        if self.num_timesteps - self.start >= self.next_eval:
            self.next_eval += self.eval_freq
            return not self.run_evaluation()
        return True


def run_continual(
    model: BaseAlgorithm,
    stages: Sequence[Stage],
    eval_freq: int = 10_000,
    n_eval_episodes: int = 100,
    deterministic: bool = False,
    seed: int | None = None,
    json_path: str | os.PathLike | None = None,
    evaluate: EvaluateFn | None = None,
    between_stages: Callable[[BaseAlgorithm, Stage, VecEnv], BaseAlgorithm] | None = None,
    verbose: int = 0,
) -> ContinualResult:
    """
    Train ``model`` on each stage in turn until its success rate reaches the stage's threshold or its budget runs out.

    Each stage builds ``model.n_envs`` training envs with ``make_vec_env`` (``model.set_env``, so every stage must have
    the model's observation and action spaces; use :func:`sb3_primitives.tools.transfer.transfer_to_env` between stages
    otherwise) and one evaluation env. The model is evaluated every ``eval_freq`` frames and once more at the end of
    the stage if the last chunk was not evaluated. The frames of a stage count from its start.

    :param model: A primitives model or a flat SB3 on-policy model (the baseline)
    :param stages: The tasks, in order
    :param eval_freq: Frames between evaluations
    :param n_eval_episodes: Episodes per evaluation
    :param deterministic: Evaluate deterministically (default: the policy acting as in training, the paper's metric)
    :param seed: Seed of the envs (stage i uses ``seed + 1000 * i``); None: unseeded
    :param json_path: If given, write the result there as JSON
    :param evaluate: Evaluation function with the signature of :func:`sb3_primitives.analysis.evaluation.evaluate_success`
        (default: that function)
    :param between_stages: Called before every stage but the first with (model, stage, its training env); returns
        the model to train on it, e.g. ``lambda m, s, env: transfer_to_env(add_primitives(m, copies=[0]), env)``
        (``sb3_primitives.tools.transfer``). Default: the same model continues
    :param verbose: Print one line per stage
    :return: The result; the final model is ``result.model`` (not part of the JSON)
    """
    if not isinstance(model, BaseAlgorithm):
        raise OptionError(f"model must be an SB3 algorithm, got {type(model).__name__}")
    stages = list(stages)
    if not stages or not all(isinstance(stage, Stage) for stage in stages):
        raise OptionError(f"stages must be a non-empty sequence of Stage, got {stages!r}")
    eval_freq = check_int("eval_freq", eval_freq, minimum=1)
    n_eval_episodes = check_int("n_eval_episodes", n_eval_episodes, minimum=1)
    deterministic = check_bool("deterministic", deterministic)
    seed = check_optional(check_int, "seed", seed, minimum=0)
    if evaluate is not None and not callable(evaluate):
        raise OptionError(f"evaluate must be None or a callable, got {evaluate!r}")
    if between_stages is not None and not callable(between_stages):
        raise OptionError(f"between_stages must be None or a callable, got {between_stages!r}")
    if evaluate is None:
        evaluate = evaluate_success

    results = []
    for i, stage in enumerate(stages):
        stage_seed = None if seed is None else seed + 1000 * i
        train_env = make_vec_env(stage.env_id, n_envs=model.n_envs, seed=stage_seed, env_kwargs=stage.env_kwargs)
        eval_env = make_vec_env(
            stage.env_id, n_envs=1, seed=None if stage_seed is None else stage_seed + 500, env_kwargs=stage.env_kwargs
        )
        if between_stages is not None and i > 0:
            model = between_stages(model, stage, train_env)
            if not isinstance(model, BaseAlgorithm):
                raise TypeError(f"between_stages must return an SB3 algorithm, got {type(model).__name__}")
        model.set_env(train_env)  # checks the spaces; forces a reset
        callback = _StageCallback(eval_env, stage, eval_freq, n_eval_episodes, deterministic, evaluate)
        start = model.num_timesteps
        model.learn(stage.max_timesteps, callback=callback, reset_num_timesteps=(i == 0 and start == 0))
        frames = model.num_timesteps - start
        if not callback.evaluations or callback.evaluations[-1].timesteps != frames:
            callback.num_timesteps = model.num_timesteps  # final evaluation at the end of the budget
            callback.run_evaluation()
        last = callback.evaluations[-1]
        results.append(
            StageResult(
                stage.name, stage.threshold, frames, callback.reached, last.success_rate, last.usage, callback.evaluations
            )
        )
        if verbose:
            usage = "" if last.usage is None else " usage " + ", ".join(f"{u:.2f}" for u in last.usage)
            print(
                f"[continual] {stage.name}: {frames} frames, success {last.success_rate:.2f} "
                f"(threshold {stage.threshold:.2f}, {'reached' if callback.reached else 'not reached'}){usage}"
            )
        train_env.close()
        eval_env.close()
    result = ContinualResult(type(model).__name__, results)
    result.model = model  # not a dataclass field (see ContinualResult)
    if json_path is not None:
        result.save_json(json_path)
    return result


__all__ = [
    "FOUR_ROOMS_THRESHOLDS",
    "ContinualResult",
    "Evaluation",
    "Stage",
    "StageResult",
    "four_rooms_stages",
    "run_continual",
]
