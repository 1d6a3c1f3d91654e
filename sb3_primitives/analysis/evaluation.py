"""The paper's evaluation: success rate over many episodes, with a Wilson interval and per-primitive usage.

The episodes are run by SB3's :func:`~stable_baselines3.common.evaluation.evaluate_policy`, which splits the
``n_episodes`` evenly over the envs of a ``VecEnv`` (each env gets a target count), so the sample is not biased
towards short episodes. Success is read from ``info["is_success"]`` at the end of an episode, like SB3's
``EvalCallback``. The policy acts as in training by default (stochastic: the paper's metric); ``deterministic=True``
is the other mode (``sb3-primitives eval`` reports both). The acting primitive of every counted step is read from
the ensemble's distribution (``policy.predict_primitive``) to give the share of steps each primitive acted.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, cast

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.common import progress
from sb3_primitives.common.checks import check_bool, check_float, check_int
from sb3_primitives.common.policies import InfoBottleneckEnsemblePolicy

#: two-sided 95% normal quantile
Z_95 = 1.959963984540054


def wilson_interval(n_success: int, n_trials: int, z: float = Z_95) -> tuple[float, float]:
    """
    Wilson score interval for a binomial proportion (E. B. Wilson, 1927).

    :param n_success: Number of successes (``0 <= n_success <= n_trials``)
    :param n_trials: Number of trials (``> 0``)
    :param z: Normal quantile (1.96 for a 95% interval)
    :return: ``(low, high)``, both in ``[0, 1]``
    """
    n_trials = check_int("n_trials", n_trials, minimum=1)
    n_success = check_int("n_success", n_success, minimum=0, maximum=n_trials)  # at most n_trials
    z = check_float("z", z, minimum=0.0, min_inclusive=False)
    p_hat = n_success / n_trials
    z2 = z * z
    denom = 1.0 + z2 / n_trials
    center = (p_hat + z2 / (2 * n_trials)) / denom
    half = z * math.sqrt(p_hat * (1.0 - p_hat) / n_trials + z2 / (4 * n_trials * n_trials)) / denom
    low = 0.0 if n_success == 0 else max(0.0, center - half)
    high = 1.0 if n_success == n_trials else min(1.0, center + half)
    return low, high


@dataclass
class SuccessResult:
    """
    Result of :func:`evaluate_success`.

    :param success_rate: Share of episodes with ``info["is_success"]`` true (nan if the env never reports it)
    :param ci_low: Lower end of the 95% Wilson interval of the success rate (nan if no success information)
    :param ci_high: Upper end of the 95% Wilson interval
    :param n_episodes: Number of episodes run
    :param mean_length: Mean episode length (steps)
    :param mean_reward: Mean undiscounted episode return
    :param usage: Share of the counted steps each primitive acted (sums to 1), None for a flat (non-primitive) model
    :param n_success_reported: Number of episodes whose last ``info`` had ``is_success``
    :param std_reward: Standard deviation of the episode return
    """

    success_rate: float
    ci_low: float
    ci_high: float
    n_episodes: int
    mean_length: float
    mean_reward: float
    usage: list[float] | None = None
    n_success_reported: int = 0
    std_reward: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """:return: a JSON-serialisable dict (nan becomes None)."""

        def clean(value: Any) -> Any:
            if isinstance(value, float) and math.isnan(value):
                return None
            if isinstance(value, list):
                return [clean(v) for v in value]
            return value

        return {key: clean(value) for key, value in asdict(self).items()}

    def summary(self) -> str:
        """:return: a few human-readable lines."""
        if math.isnan(self.success_rate):
            success = "success rate: n/a (the env reports no info['is_success'])"
        else:
            success = (
                f"success rate: {self.success_rate:.3f} (95% Wilson CI [{self.ci_low:.3f}, {self.ci_high:.3f}], "
                f"{self.n_episodes} episodes)"
            )
        lines = [
            success,
            f"mean episode length: {self.mean_length:.1f}",
            f"mean reward: {self.mean_reward:.3f} +/- {self.std_reward:.3f}",
        ]
        if self.usage is not None:
            lines.append(
                f"primitive usage (share of the steps of these {self.n_episodes} episodes): "
                + ", ".join(f"{k}: {u:.3f}" for k, u in enumerate(self.usage))
            )
        return "\n".join(lines)


class _ChosenRecorder:
    """
    A ``PolicyPredictor`` for ``evaluate_policy``: the policy's ``predict_primitive`` (SB3's ``predict`` through the
    ensemble's one way to act), keeping the acting primitive of each env of the last call.

    :param model: A model whose policy is an :class:`InfoBottleneckEnsemblePolicy`
    """

    def __init__(self, model: BaseAlgorithm) -> None:
        self.policy = cast(InfoBottleneckEnsemblePolicy, model.policy)
        self.last_chosen: np.ndarray | None = None

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        # recurrent policies carry their state through evaluate_policy (None for feed-forward ones)
        actions, self.last_chosen, _, state = self.policy.predict_primitive(observation, deterministic, state, episode_start)
        return actions, state


def evaluate_success(
    model: BaseAlgorithm,
    env: gym.Env | VecEnv,
    n_episodes: int = 500,
    deterministic: bool = False,
    progress_bar: bool = False,
    desc: str = "evaluation",
) -> SuccessResult:
    """
    Run ``n_episodes`` episodes and measure the success rate (the paper's metric), with a 95% Wilson interval,
    the mean episode length / return and, for a primitives model, the share of steps each primitive acted.

    :param model: A trained model (``sb3_primitives.PPO`` / ``A2C`` or any SB3 algorithm)
    :param env: The evaluation env (a ``VecEnv`` is used as is; wrap it in ``Monitor`` / ``VecMonitor`` so that
        rewards and lengths are the env's own)
    :param n_episodes: Number of episodes, split evenly over the envs (``>= 1``)
    :param deterministic: Act deterministically (``z = mu``, ``k = argmax alpha``, mode of ``pi_k``). Default False:
        the paper's success rate is the trained policy acting as in training (sampled noise, selection and action);
        a deterministic policy can loop forever where the sampled one succeeds (MiniGrid, slippery Four-rooms)
    :param progress_bar: Show a tqdm bar of the finished episodes on stderr, with the success rate so far (needs
        tqdm, ``pip install 'sb3-primitives[extra]'``; nothing is shown without it)
    :param desc: The bar's text
    :return: The result
    """
    n_episodes = check_int("n_episodes", n_episodes, minimum=1)
    deterministic = check_bool("deterministic", deterministic)
    is_primitives = isinstance(model.policy, InfoBottleneckEnsemblePolicy)
    predictor: Any = _ChosenRecorder(model) if is_primitives else model
    n_primitives = model.policy.n_primitives if isinstance(model.policy, InfoBottleneckEnsemblePolicy) else 0
    usage_counts = np.zeros(n_primitives, dtype=np.int64)
    successes: list[bool] = []
    episodes = progress.bar(check_bool("progress_bar", progress_bar), n_episodes, desc, unit="episode")

    def callback(locals_: dict[str, Any], _globals: dict[str, Any]) -> None:
        i = locals_["i"]
        if is_primitives:
            assert predictor.last_chosen is not None
            usage_counts[predictor.last_chosen[i]] += 1
        if locals_["done"]:
            info = locals_["info"]
            # same rule as evaluate_policy's episode count: with Monitor, only real episode ends
            if locals_["is_monitor_wrapped"] and "episode" not in info:
                return
            if info.get("is_success") is not None:
                successes.append(bool(info["is_success"]))
                episodes.set_postfix_str(f"success {np.mean(successes):.3f}", refresh=False)
            episodes.update(1)

    # return_episode_rewards=True: lists (SB3 annotates the union of both return forms)
    with episodes:
        rewards, lengths = cast(
            tuple[list[float], list[int]],
            evaluate_policy(
                predictor,
                env,
                n_eval_episodes=n_episodes,
                deterministic=deterministic,
                callback=callback,
                return_episode_rewards=True,
                warn=False,
            ),
        )
    n_done = len(rewards)
    if successes:
        n_success = int(np.sum(successes))
        success_rate = n_success / len(successes)
        ci_low, ci_high = wilson_interval(n_success, len(successes))
    else:
        success_rate = ci_low = ci_high = float("nan")
    usage = None
    if is_primitives:
        total = max(int(usage_counts.sum()), 1)
        usage = [float(c) / total for c in usage_counts]
    return SuccessResult(
        success_rate=float(success_rate),
        ci_low=float(ci_low),
        ci_high=float(ci_high),
        n_episodes=n_done,
        mean_length=float(np.mean(lengths)),
        mean_reward=float(np.mean(rewards)),
        usage=usage,
        n_success_reported=len(successes),
        std_reward=float(np.std(rewards)),
    )


__all__ = ["Z_95", "SuccessResult", "evaluate_success", "wilson_interval"]
