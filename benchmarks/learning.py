"""Learning efficiency: stock SB3 PPO / A2C against ``sb3_primitives.PPO`` / ``A2C`` at equal hyperparameters and budgets.

Measures, per case (an algorithm on a task) and per variant (a configuration), over several seeds:

- the final score: mean undiscounted return of the case's ``final_episodes`` evaluation episodes at the end of the budget;
- a learning curve: the same score on ``checkpoint_episodes`` episodes at ``EVAL["n_checkpoints"]`` evenly spaced
  checkpoints (and at 0 frames, the untrained policy), taken at the start of the first rollout at or after each
  checkpoint (the policy then has been updated on every frame collected so far);
- frames to stock's final: the first checkpoint at which the variant's median-over-seeds curve reaches stock's
  median final score, and its ratio to stock's own frames (stock's median curve reaching its median final score);
- for primitives variants, evaluation usage: the share of steps each primitive acted (sorted, largest first, then
  averaged over seeds, since primitive indices are arbitrary per seed) and the mean entropy ``H(alpha)`` of the
  selection weights (nats; ln K is uniform), from ``evaluate_usage``.

One rule for every variant, stock included: the policy acts as in training (``deterministic=False``: sampled actions;
for primitives, sampled encoder noise and selection), which is the paper's metric. ``--deterministic`` switches every
variant to the mode (SB3's own tests use the mode, so their reward thresholds are not comparable with the default).

Statistics over seeds: median and IQM (mean of the middle 50%, ``floor(n / 4)`` seeds cut at each end) with 95%
percentile-bootstrap intervals (2000 resamples of the seeds). With 2-3 seeds (``--quick``) they only show the spread.

Variants: ``stock`` (stable_baselines3, the case's policy: MlpPolicy, CnnPolicy for image cases), ``k1_flat`` (one
primitive, no information cost, no reward share: "flat SB3 plus a bottleneck") and ``default`` (the primitives'
defaults: K=4, beta 0.005, reward share on). ``default`` also runs at twice the case's budget (``--x2``), because
the target is that it reaches stock's final score within 2x stock's budget (printed under each table). More variants
as JSON (keys: ``policy_kwargs``, merged into the case's, and any algorithm keyword; ``"stock": true`` builds a stock
model; ``"preset"`` names one of ``sb3_primitives.presets``, expanded under the variant's own keys)::

    --variant 'k4_gain1={"policy_kwargs": {"n_primitives": 4, "encoder_init_gain": 1.0, "encoder_log_std_init": -2},
               "beta_ind": 0.001}'      (one shell argument; JSON allows the line break)

Seeds: seed s trains with ``seed=s`` (model and ``make_vec_env``, SB3's convention); evaluation envs use
``EVAL["eval_seed"] + 100 s`` and usage envs ``EVAL["usage_seed"] + 100 s``, so they never share a training seed.
Every hyperparameter is in ``HYPERPARAMS`` (sources in each entry) and ``EVAL``; ``QUICK`` is the quick mode.

Results go to a JSON file after every run (``--out``); ``--resume`` skips the (case, variant, budget, seed) runs it
already holds with the same configuration (hyperparameters, budget, evaluation settings: a hash), ``--report`` only
prints the tables from it, and ``--compare OLD.json`` adds the median final score of an older file.

    nice -n 10 python benchmarks/learning.py --quick --out logs/learning_quick.json
    nice -n 10 python benchmarks/learning.py --out logs/learning_full.json --resume        # full: 5 seeds, every case
    python benchmarks/learning.py --cases 'identity_*' --variants stock k1_flat --x2 --seeds 0 1 2 3 4
    python benchmarks/learning.py --cases 'cartpole-*' --variant 'k4_b001={"beta_ind": 0.001, "beta_reg": 0.001}'
    python benchmarks/learning.py --report --curves --out logs/learning_full.json --compare old.json

Durations (1 torch thread, under ``nice`` on 2 cores shared with other work): ``--quick`` (seeds 0 1; the 8 identity
cases at their full budgets, CartPole PPO at 20k and Four-rooms PPO at 15k frames; 80 runs, 452k frames) took 7 min
20 s. Full mode (seeds 0-4, every case, 4 runs per case and seed) is estimated from the measured throughput at
about 2-2.5 h: the identity cases ~10 min together, CartPole PPO ~30 min, CartPole A2C ~30 min, Pendulum PPO
~40 min, Four-rooms PPO ~5 min, moving bandits PPO ~10 min. Use ``--resume``. Not part of CI. The MiniGrid cases
(opt-in: ``--cases 'minigrid_*'``) ran here at 250-375 frames/s stock and 60-120 frames/s for the defaults (FlatObs,
2835 dims) and ~155 / ~65 frames/s (42x42 images, CnnPolicy: K NatureCNNs), so their 100k budgets do not fit 2
shared cores; ``results/learning_highdim_v0_7.*`` ran them with ``--budget`` at 15k and 10k frames.
"""

from __future__ import annotations

import argparse
import copy
import fnmatch
import hashlib
import importlib
import json
import math
import os
import platform
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import stable_baselines3 as sb3
import torch as th
from stable_baselines3.common import envs as sb3_envs
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
from stable_baselines3.common.vec_env import VecEnv, VecNormalize, VecTransposeImage, sync_envs_normalization

# --- every hyperparameter --------------------------------------------------------------------------------------------
# algo: "a2c" / "ppo"; env: a class of stable_baselines3.common.envs or a gymnasium id; n_envs: training envs;
# budget: frames (model.learn's total_timesteps); kwargs: the algorithm's keywords, shared by every variant ("lin_X":
# linear schedule from X to 0); policy_kwargs: shared policy keywords (a variant's are merged over them);
# final_episodes / checkpoint_episodes: evaluation episodes at the end / at each checkpoint, on eval_envs envs;
# usage_episodes: episodes of evaluate_usage (primitives variants). Optional: policy (default "MlpPolicy", every variant
# the same); wrappers: [(dotted class path, kwargs), ...] applied in order to each env (inside SB3's Monitor, so scores
# are the env's own returns); normalize: VecNormalize (rl-zoo3's ``normalize: true``: observations and rewards, the
# case's gamma) on the training envs, the evaluation envs using its statistics (training=False, norm_reward=False).
_IDENTITY_EVAL = dict(final_episodes=20, checkpoint_episodes=5, eval_envs=5, usage_episodes=5)
# SB3 tests/test_identity.py (master, 2.9): test_discrete with DIM = 4, gamma=0.4, learning_rate=0.002, 1200 frames
# (PPO: n_steps=256, n_epochs=4); test_continuous with IdentityEnvBox(eps=0.5): A2C 2000 frames, net_arch [64, 64],
# gamma 0.95, log_std_init -0.5, lr 1e-3; PPO 1000 frames, n_steps=256, n_epochs=4, lr 1e-3 (SB3's PPO kwargs drop
# net_arch and gamma). SB3 passes them with reward_threshold=90 on the deterministic policy.
# rl_zoo3 hyperparams/ppo.yml minigrid-defaults (n_steps 128, batch 64, gae 0.95, gamma 0.99, 10 epochs, ent 0, lr 2.5e-4,
# clip 0.2); MiniGrid rewards are 1 - 0.9 steps / max_steps on success, else 0
_MINIGRID_PPO = dict(n_steps=128, batch_size=64, gae_lambda=0.95, gamma=0.99, n_epochs=10, ent_coef=0.0,
                     learning_rate=2.5e-4, clip_range=0.2)  # fmt: skip
_MINIGRID_EVAL = dict(final_episodes=40, checkpoint_episodes=16, eval_envs=8, usage_episodes=8)
_DISCRETE_A2C = dict(gamma=0.4, learning_rate=0.002)
_DISCRETE_PPO = dict(gamma=0.4, learning_rate=0.002, n_steps=256, n_epochs=4)
HYPERPARAMS: dict[str, dict[str, Any]] = {
    **{
        f"identity_{space}-{algo}": dict(
            algo=algo, env=env, env_kwargs=dict(dim=4), n_envs=1, budget=1200,
            kwargs=_DISCRETE_A2C if algo == "a2c" else _DISCRETE_PPO, policy_kwargs={}, **_IDENTITY_EVAL,
            source="SB3 tests/test_identity.py::test_discrete",
        )
        for space, env in (
            ("discrete", "IdentityEnv"),
            ("multidiscrete", "IdentityEnvMultiDiscrete"),
            ("multibinary", "IdentityEnvMultiBinary"),
        )
        for algo in ("a2c", "ppo")
    },
    "identity_box-a2c": dict(
        algo="a2c", env="IdentityEnvBox", env_kwargs=dict(eps=0.5), n_envs=1, budget=2000,
        kwargs=dict(gamma=0.95, learning_rate=1e-3), policy_kwargs=dict(net_arch=[64, 64], log_std_init=-0.5),
        **_IDENTITY_EVAL, source="SB3 tests/test_identity.py::test_continuous",
    ),
    "identity_box-ppo": dict(
        algo="ppo", env="IdentityEnvBox", env_kwargs=dict(eps=0.5), n_envs=1, budget=1000,
        kwargs=dict(n_steps=256, n_epochs=4, learning_rate=1e-3), policy_kwargs={},
        **_IDENTITY_EVAL, source="SB3 tests/test_identity.py::test_continuous",
    ),
    "cartpole-ppo": dict(
        algo="ppo", env="CartPole-v1", env_kwargs={}, n_envs=8, budget=100_000,
        kwargs=dict(n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98, n_epochs=20, ent_coef=0.0,
                    learning_rate="lin_1e-3", clip_range="lin_0.2"),
        policy_kwargs={}, final_episodes=20, checkpoint_episodes=8, eval_envs=4, usage_episodes=4,
        source="rl_zoo3 hyperparams/ppo.yml CartPole-v1",
    ),
    "cartpole-a2c": dict(
        algo="a2c", env="CartPole-v1", env_kwargs={}, n_envs=8, budget=500_000, kwargs=dict(ent_coef=0.0),
        policy_kwargs={}, final_episodes=20, checkpoint_episodes=8, eval_envs=4, usage_episodes=4,
        source="rl_zoo3 hyperparams/a2c.yml CartPole-v1",
    ),
    "pendulum-ppo": dict(
        algo="ppo", env="Pendulum-v1", env_kwargs={}, n_envs=4, budget=100_000,
        kwargs=dict(n_steps=1024, gae_lambda=0.95, gamma=0.9, n_epochs=10, ent_coef=0.0, learning_rate=1e-3,
                    clip_range=0.2),
        policy_kwargs={}, final_episodes=20, checkpoint_episodes=8, eval_envs=4, usage_episodes=4,
        source="rl_zoo3 hyperparams/ppo.yml Pendulum-v1 without gSDE (use_sde, sde_sample_freq: the primitives have none)",
    ),
    "fourrooms-ppo": dict(
        algo="ppo", env="Primitives-FourRooms2Goals-v0", env_kwargs={}, n_envs=8, budget=30_000,
        kwargs=dict(n_steps=128, batch_size=256, n_epochs=4, learning_rate=1e-3, ent_coef=0.01),
        policy_kwargs={}, final_episodes=40, checkpoint_episodes=16, eval_envs=8, usage_episodes=8,
        source="tests/test_envs_learning.py FOURROOMS_PPO (stock PPO: ~0.99 success at 25k frames)",
    ),
    "bandits-ppo": dict(
        algo="ppo", env="Primitives-MovingBandits-v0", env_kwargs={}, n_envs=8, budget=60_000,
        kwargs=dict(n_steps=256, batch_size=256, n_epochs=4, learning_rate=1e-3, ent_coef=0.01, gamma=0.95),
        policy_kwargs={}, final_episodes=40, checkpoint_episodes=16, eval_envs=8, usage_episodes=8,
        source="tests/test_envs_learning.py BANDITS_PPO",
    ),
    **{
        f"minigrid_{short}-ppo": dict(
            algo="ppo", env=env_id, env_kwargs={}, wrappers=[("minigrid.wrappers.FlatObsWrapper", {})], normalize=True,
            n_envs=8, budget=100_000, kwargs=_MINIGRID_PPO, policy_kwargs={}, **_MINIGRID_EVAL,
            source=f"rl_zoo3 hyperparams/ppo.yml {env_id} (minigrid-defaults: FlatObsWrapper, normalize, 8 envs, "
                   "n_timesteps 1e5)",
        )
        for short, env_id in (
            ("empty", "MiniGrid-Empty-Random-5x5-v0"), ("doorkey", "MiniGrid-DoorKey-5x5-v0"),
            ("unlock", "MiniGrid-Unlock-v0"),
        )
    },
    "minigrid_empty_rgb-ppo": dict(
        algo="ppo", env="MiniGrid-Empty-Random-5x5-v0", env_kwargs={}, policy="CnnPolicy", normalize=False,
        wrappers=[("minigrid.wrappers.RGBImgPartialObsWrapper", dict(tile_size=6)), ("minigrid.wrappers.ImgObsWrapper", {})],
        n_envs=8, budget=100_000, kwargs=_MINIGRID_PPO, policy_kwargs={}, **_MINIGRID_EVAL,
        source="rl_zoo3 hyperparams/ppo.yml MiniGrid-Empty-Random-5x5-v0 (minigrid-defaults) with CnnPolicy on the "
               "agent's 7x7-cell view rendered at 6 px a cell (42x42x3 uint8, NatureCNN's minimum is 36x36) instead of "
               "FlatObsWrapper, and without VecNormalize (CnnPolicy scales images by 1/255, as the zoo's Atari entries); "
               "(the zoo has no image MiniGrid entry); n_timesteps 1e5 as the zoo's entry",
    ),
}  # fmt: skip

# Configurations compared on every case (each with the case's policy: "MlpPolicy" unless the case names another)
VARIANTS: dict[str, dict[str, Any]] = {
    "stock": dict(stock=True),
    "k1_flat": dict(policy_kwargs=dict(n_primitives=1), beta_ind=0.0, beta_reg=0.0, reward_share_coef=0.0),
    "default": {},
}
X2_VARIANTS = ("default",)  # also run at 2x the case's budget
# run only when --cases names them (at their budgets, with 5 seeds, they alone would take over a day on 2 shared cores)
OPT_IN_CASES = tuple(name for name in HYPERPARAMS if name.startswith("minigrid_"))
EVAL: dict[str, Any] = dict(n_checkpoints=10, eval_seed=10_000, usage_seed=20_000, n_bootstrap=2000, bootstrap_seed=0)
FULL_SEEDS = (0, 1, 2, 3, 4)
# --quick: 2 seeds, these cases at these budgets (frames; the identity cases at their full budgets)
QUICK: dict[str, Any] = dict(
    seeds=(0, 1),
    budgets={**{name: spec["budget"] for name, spec in HYPERPARAMS.items() if name.startswith("identity_")},
             "cartpole-ppo": 20_000, "fourrooms-ppo": 15_000},
)  # fmt: skip


# --- statistics ------------------------------------------------------------------------------------------------------
def iqm(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean: the mean of the middle 50% (``floor(n / 4)`` values cut at each end, as scipy's trim_mean)."""
    values = np.sort(np.asarray(values, dtype=np.float64), axis=axis)
    n = values.shape[axis]
    cut = int(0.25 * n)
    return np.take(values, np.arange(cut, n - cut), axis=axis).mean(axis=axis)


def bootstrap_ci(
    values: Sequence[float], statistic: Callable[..., np.ndarray], n_resamples: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """95% percentile-bootstrap interval of ``statistic(values, axis=-1)``, resampling the values (seeds)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    samples = values[rng.integers(0, values.size, size=(n_resamples, values.size))]
    stats = statistic(samples, axis=-1)
    low, high = np.percentile(stats, [2.5, 97.5])
    return float(low), float(high)


def median_curve(curves: Sequence[Sequence[float]]) -> np.ndarray:
    """Median over seeds of curves on the same checkpoints (shorter curves: the common prefix)."""
    length = min(len(c) for c in curves)
    return np.median(np.array([list(c)[:length] for c in curves], dtype=np.float64), axis=0)


def frames_to_reach(frames: Sequence[int], curve: Sequence[float], target: float) -> int | None:
    """First checkpoint (frames > 0) at which ``curve`` reaches ``target``, or None."""
    for f, value in zip(frames, curve):
        if f > 0 and value >= target - 1e-9:
            return int(f)
    return None


# --- models and envs -------------------------------------------------------------------------------------------------
def _algo_class(algo: str, stock: bool) -> type[BaseAlgorithm]:
    from sb3_primitives import registry

    return registry.get_algorithm(algo if stock else registry.algorithm_name("primitives", algo))


def _env_source(case: dict[str, Any]) -> str | Callable[[], gym.Env]:
    name, env_kwargs = case["env"], dict(case.get("env_kwargs", {}))
    if hasattr(sb3_envs, name):
        env_class = getattr(sb3_envs, name)
        return lambda: env_class(**env_kwargs)
    if name.startswith("Primitives-"):
        import sb3_primitives.envs  # noqa: F401  (registers the ids)
    if name.startswith("MiniGrid-"):
        import minigrid  # noqa: F401  (registers the ids)
    return name


def _wrapper_class(case: dict[str, Any]) -> Callable[[gym.Env], gym.Env] | None:
    """The case's ``wrappers`` as one ``make_vec_env`` wrapper_class (None: none)."""
    specs = []
    for path, kwargs in case.get("wrappers", ()):
        module, _, name = path.rpartition(".")
        specs.append((getattr(importlib.import_module(module), name), dict(kwargs)))
    if not specs:
        return None

    def wrap(env: gym.Env) -> gym.Env:
        for wrapper, kwargs in specs:
            env = wrapper(env, **kwargs)
        return env

    return wrap


def make_env(case: dict[str, Any], n_envs: int, seed: int, training: bool = True) -> VecEnv:
    """The case's envs; image observations channel-first (VecTransposeImage); VecNormalize where ``normalize``."""
    source = _env_source(case)
    env_kwargs = case.get("env_kwargs") if isinstance(source, str) else None
    env = make_vec_env(source, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs, wrapper_class=_wrapper_class(case))
    if is_image_space(env.observation_space) and not is_image_space_channels_first(env.observation_space):
        env = VecTransposeImage(env)
    if case.get("normalize"):
        gamma = case.get("kwargs", {}).get("gamma", 0.99)
        env = VecNormalize(env, gamma=gamma) if training else VecNormalize(env, training=False, norm_reward=False)
    return env


def _sync_normalization(model: BaseAlgorithm, env: VecEnv) -> None:
    """Give an evaluation env the training envs' VecNormalize statistics (no-op without VecNormalize)."""
    if model.get_vec_normalize_env() is not None and isinstance(env, VecNormalize):
        sync_envs_normalization(model.get_env(), env)


def _schedule(value: Any) -> Any:
    """``"lin_X"`` -> linear schedule from X to 0 (rl-zoo3's notation); anything else unchanged."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return value


def expand_variant(variant: dict[str, Any]) -> dict[str, Any]:
    """:return: the variant with its ``"preset"`` expanded (``sb3_primitives.presets``; the variant's own keys win)"""
    from sb3_primitives.presets import preset

    variant = copy.deepcopy(variant)
    if "preset" in variant:
        expanded = preset(variant.pop("preset"), variant.pop("policy_kwargs", None))
        variant = {**expanded, **variant}
    return variant


def model_kwargs(case: dict[str, Any], variant: dict[str, Any]) -> tuple[bool, dict[str, Any]]:
    """:return: whether the variant is stock, and the algorithm's keywords (case's, then the variant's over them)."""
    variant = expand_variant(variant)
    stock = bool(variant.pop("stock", False))
    policy_kwargs = {**case.get("policy_kwargs", {}), **variant.pop("policy_kwargs", {})}
    kwargs = {**case.get("kwargs", {}), **variant}
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    return stock, {key: _schedule(value) for key, value in kwargs.items()}


def run_config(case: dict[str, Any], variant: dict[str, Any], mult: int, deterministic: bool) -> dict[str, Any]:
    """Everything that defines a run besides its seed (what the resume hash covers; a preset expanded)."""
    return dict(case=case, variant=expand_variant(variant), mult=mult, deterministic=deterministic, eval=EVAL)


def config_hash(config: dict[str, Any]) -> str:
    return hashlib.sha1(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()[:12]


# --- evaluation ------------------------------------------------------------------------------------------------------
def evaluate(model: BaseAlgorithm, env: VecEnv, n_episodes: int, deterministic: bool) -> dict[str, Any]:
    """Mean / std return over ``n_episodes`` episodes, and the success rate where the env sets ``is_success``."""
    successes: list[float] = []
    _sync_normalization(model, env)

    def on_step(local: dict[str, Any], _: dict[str, Any]) -> None:
        if local["done"] and "is_success" in local["info"]:
            successes.append(float(local["info"]["is_success"]))

    returns, _ = evaluate_policy(
        model, env, n_eval_episodes=n_episodes, deterministic=deterministic, return_episode_rewards=True, callback=on_step
    )
    return dict(
        mean=float(np.mean(returns)), std=float(np.std(returns)), success=float(np.mean(successes)) if successes else None
    )


class CheckpointEvaluation(BaseCallback):
    """Evaluate at the start of the first rollout at or after each checkpoint (frames); the rest: after training."""

    def __init__(self, env: VecEnv, checkpoints: Sequence[int], n_episodes: int, deterministic: bool):
        super().__init__()
        self.env, self.checkpoints, self.n_episodes, self.deterministic = env, list(checkpoints), n_episodes, deterministic
        self.scores: list[float | None] = [None] * len(self.checkpoints)
        self.at_frames: list[int | None] = [None] * len(self.checkpoints)
        self.eval_time = 0.0
        self._next = 0

    def _on_rollout_start(self) -> None:
        if self._next < len(self.checkpoints) and self.num_timesteps >= self.checkpoints[self._next]:
            start = time.perf_counter()
            score = evaluate(self.model, self.env, self.n_episodes, self.deterministic)["mean"]
            self.eval_time += time.perf_counter() - start
            while self._next < len(self.checkpoints) and self.num_timesteps >= self.checkpoints[self._next]:
                self.scores[self._next], self.at_frames[self._next] = score, self.num_timesteps
                self._next += 1

    def _on_step(self) -> bool:
        return True


def _evaluate_usage_fn() -> Callable[..., Any] | None:
    for module in ("sb3_primitives.analysis.usage", "sb3_primitives.analysis.callbacks"):
        try:
            return importlib.import_module(module).evaluate_usage
        except (ImportError, AttributeError):
            continue
    return None


def _usage_summary(alphas: np.ndarray, chosen: np.ndarray) -> dict[str, Any]:
    k = alphas.shape[-1]
    alphas = np.asarray(alphas, dtype=np.float64).reshape(-1, k)
    usage = np.bincount(np.asarray(chosen).reshape(-1), minlength=k) / alphas.shape[0]
    entropy = -(alphas * np.log(np.clip(alphas, 1e-12, None))).sum(-1).mean()
    return dict(n_primitives=int(k), n_steps=int(alphas.shape[0]), usage=usage.tolist(), alpha_entropy=float(entropy))


def usage(model: BaseAlgorithm, case: dict[str, Any], seed: int, deterministic: bool) -> dict[str, Any] | None:
    """Evaluation usage per primitive and H(alpha) (None for stock models, or when evaluate_usage is missing)."""
    evaluate_usage = _evaluate_usage_fn()
    if evaluate_usage is None or not hasattr(model.policy, "n_primitives"):
        return None
    env = make_env(case, case["eval_envs"], EVAL["usage_seed"] + 100 * seed, training=False)
    _sync_normalization(model, env)
    try:
        record = evaluate_usage(model, env, n_episodes=case["usage_episodes"], deterministic=deterministic)
    finally:
        env.close()
    return _usage_summary(np.asarray(record.alphas), np.asarray(record.chosen))


def training_usage(model: BaseAlgorithm) -> dict[str, Any] | None:
    """Usage in the last rollout (the primitives' buffer stores ``alphas`` and ``chosen``)."""
    buffer = getattr(model, "rollout_buffer", None)
    if buffer is None or not hasattr(buffer, "alphas") or not hasattr(buffer, "chosen"):
        return None
    return _usage_summary(np.asarray(buffer.alphas), np.asarray(buffer.chosen))


# --- one run ---------------------------------------------------------------------------------------------------------
def run_one(case_name: str, variant_name: str, config: dict[str, Any], seed: int) -> dict[str, Any]:
    case, variant, mult, deterministic = config["case"], config["variant"], config["mult"], config["deterministic"]
    stock, kwargs = model_kwargs(case, variant)
    base_budget = int(case["budget"])
    budget = mult * base_budget
    n_checkpoints = int(EVAL["n_checkpoints"])
    checkpoints = [round(i * base_budget / n_checkpoints) for i in range(mult * n_checkpoints + 1)]
    env = make_env(case, case["n_envs"], seed)
    eval_env = make_env(case, case["eval_envs"], EVAL["eval_seed"] + 100 * seed, training=False)
    policy = case.get("policy", "MlpPolicy")
    model = _algo_class(case["algo"], stock)(policy, env, seed=seed, device="cpu", verbose=0, **kwargs)
    callback = CheckpointEvaluation(eval_env, checkpoints[:-1], case["checkpoint_episodes"], deterministic)
    start = time.perf_counter()
    model.learn(budget, callback=callback)
    train_time = time.perf_counter() - start - callback.eval_time
    start = time.perf_counter()
    final = evaluate(model, eval_env, case["final_episodes"], deterministic)
    # checkpoints no rollout started after (the last rollout overshot them) see the final policy
    scores = [final["mean"] if s is None else s for s in callback.scores] + [final["mean"]]
    at_frames = [model.num_timesteps if f is None else f for f in callback.at_frames] + [model.num_timesteps]
    usage_record = usage(model, case, seed, deterministic)
    eval_time = callback.eval_time + time.perf_counter() - start
    record = dict(
        case=case_name, variant=variant_name, mult=mult, seed=seed, budget=budget, base_budget=base_budget,
        config_hash=config_hash(config), config=config, frames=int(model.num_timesteps),
        checkpoints=checkpoints, curve=scores, curve_frames=at_frames, final=final, usage=usage_record,
        train_usage=training_usage(model), train_time_s=round(train_time, 2), eval_time_s=round(eval_time, 2),
        finished=time.strftime("%Y-%m-%dT%H:%M:%S"),
    )  # fmt: skip
    env.close()
    eval_env.close()
    return record


# --- results file ----------------------------------------------------------------------------------------------------
def _git(*args: str) -> str | None:
    try:
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        out = subprocess.run(["git", "-C", root, *args], capture_output=True, text=True, timeout=10, check=False)
        return out.stdout.strip() if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def metadata() -> dict[str, Any]:
    try:
        import sb3_primitives

        version = sb3_primitives.__version__
    except ImportError:
        version = None
    return dict(
        command=" ".join(sys.argv), sb3_primitives=version, stable_baselines3=sb3.__version__, torch=th.__version__,
        python=platform.python_version(), threads=th.get_num_threads(), commit=_git("rev-parse", "HEAD"),
        package_changes=_git("status", "--porcelain", "--", "sb3_primitives"),
    )  # fmt: skip


def load_results(path: str | None) -> dict[str, Any]:
    if path and os.path.isfile(path):
        with open(path) as f:
            data = json.load(f)
        data.setdefault("runs", [])
        return data
    return dict(meta=[], runs=[])


def save_results(path: str | None, data: dict[str, Any]) -> None:
    if not path:
        return
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1, default=str)
    os.replace(tmp, path)


def _key(record: dict[str, Any]) -> tuple[Any, ...]:
    return record["case"], record["variant"], record["mult"], record["seed"], record["config_hash"]


# --- tables ----------------------------------------------------------------------------------------------------------
def _fmt(value: float | None, width: int = 6) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return f"{'-':>{width}}"
    digits = 0 if abs(value) >= 100 else (1 if abs(value) >= 10 else 2)
    return f"{value:>{width}.{digits}f}"


def _frames(value: int | None) -> str:
    if value is None:
        return "never"
    return f"{value / 1000:.3g}k" if value >= 1000 else str(value)


def _group_stats(runs: list[dict[str, Any]], n_resamples: int) -> dict[str, Any]:
    finals = np.array([r["final"]["mean"] for r in runs])
    successes = [r["final"]["success"] for r in runs if r["final"].get("success") is not None]
    stats: dict[str, Any] = dict(
        n=len(runs), finals=finals, median=float(np.median(finals)), iqm=float(iqm(finals)),
        median_ci=bootstrap_ci(finals, np.median, n_resamples, EVAL["bootstrap_seed"]),
        iqm_ci=bootstrap_ci(finals, iqm, n_resamples, EVAL["bootstrap_seed"]),
        curve=median_curve([r["curve"] for r in runs]), checkpoints=runs[0]["checkpoints"],
        success=float(np.median(successes)) if successes else None,
        train_time=float(np.mean([r["train_time_s"] for r in runs])),
    )  # fmt: skip
    usages = [r["usage"] for r in runs if r.get("usage")]
    if usages:
        stats["usage"] = np.mean([sorted(u["usage"], reverse=True) for u in usages], axis=0)
        stats["alpha_entropy"] = float(np.median([u["alpha_entropy"] for u in usages]))
        stats["n_primitives"] = usages[0]["n_primitives"]
    return stats


def print_case(
    case_name: str,
    case: dict[str, Any],
    groups: dict[tuple[str, int], list[dict[str, Any]]],
    order: Sequence[tuple[str, int]],
    deterministic: bool,
    previous: dict[tuple[str, int, int], list[float]] | None = None,
    curves: bool = False,
) -> None:
    env_args = ", ".join(f"{k}={v}" for k, v in case.get("env_kwargs", {}).items())
    rule = "deterministic" if deterministic else "stochastic, as in training"
    extras = [path.rpartition(".")[2] for path, _ in case.get("wrappers", ())]
    extras += ["VecNormalize"] if case.get("normalize") else []
    if case.get("policy", "MlpPolicy") != "MlpPolicy" or extras:
        env_args += ("; " if env_args else "") + " + ".join([*extras, case.get("policy", "MlpPolicy")])
    print(f"\n== {case_name}: {case['algo'].upper()} on {case['env']}({env_args}), {case['n_envs']} env(s), "
          f"budget {case['budget']:,} frames; score = mean return of {case['final_episodes']} eval episodes "
          f"({rule})")  # fmt: skip
    stats = {key: _group_stats(groups[key], EVAL["n_bootstrap"]) for key in order if groups.get(key)}
    stock = stats.get(("stock", 1))
    target = stock["median"] if stock else None
    stock_frames = frames_to_reach(stock["checkpoints"], stock["curve"], target) if stock else None
    has_success = any(s["success"] is not None for s in stats.values())
    header = (f"{'variant':<16}{'budget':>8}{'n':>3}{'init':>7}{'median [95% CI]':>24}{'IQM [95% CI]':>24}"
              f"{'->stock':>8}{'ratio':>7}" + (f"{'succ':>6}" if has_success else "") + f"{'train s':>8}"
              + (f"{'prev':>7}" if previous is not None else "") + "  usage (sorted) / H(alpha)")  # fmt: skip
    print(header)
    for key in order:
        if key not in stats:
            continue
        s, (name, mult) = stats[key], key
        reached = frames_to_reach(s["checkpoints"], s["curve"], target) if target is not None else None
        ratio = reached / stock_frames if reached is not None and stock_frames else None
        label = name if mult == 1 else f"{name} x{mult}"
        line = (f"{label:<16}{_frames(case['budget'] * mult):>8}{s['n']:>3}{_fmt(s['curve'][0], 7)}"
                f"{_fmt(s['median'])} [{_fmt(s['median_ci'][0])}, {_fmt(s['median_ci'][1])}]"
                f"{_fmt(s['iqm'])} [{_fmt(s['iqm_ci'][0])}, {_fmt(s['iqm_ci'][1])}]"
                f"{(_frames(reached) if target is not None else '-'):>8}{_fmt(ratio, 7)}")  # fmt: skip
        if has_success:
            line += _fmt(s["success"])
        line += f"{s['train_time']:>8.1f}"
        if previous is not None:
            old = previous.get((name, mult, case["budget"]))
            line += _fmt(float(np.median(old)), 7) if old else f"{'-':>7}"
        if "usage" in s:
            line += "  " + "/".join(f"{u:.2f}" for u in s["usage"])
            line += f"  H={s['alpha_entropy']:.2f} (ln K={math.log(s['n_primitives']):.2f})"
        print(line)
    if curves:
        longest = max((s["checkpoints"] for s in stats.values()), key=len)
        print(f"median curves at {', '.join(_frames(f) for f in longest)} frames")
        for (name, mult), s in stats.items():
            label = name if mult == 1 else f"{name} x{mult}"
            print(f"  {label:<14}" + " ".join(_fmt(v, 5) for v in s["curve"]))
    for key in order:
        if key[0] != "stock" and key[1] > 1 and key in stats and target is not None:
            reached = frames_to_reach(stats[key]["checkpoints"], stats[key]["curve"], target)
            met = reached is not None and reached <= key[1] * case["budget"]
            where = f"at {_frames(reached)} = {reached / case['budget']:.1f}x stock's budget" if reached else "not reached"
            print(f"target: {key[0]} reaches stock's median final ({target:.3g}) within {key[1]}x stock's budget: "
                  f"{'met' if met else 'NOT met'} ({where})")  # fmt: skip
    if stock is None:
        print("(no stock runs: frames to stock's final need the stock variant)")


# --- main ------------------------------------------------------------------------------------------------------------
def parse_variant(text: str) -> tuple[str, dict[str, Any]]:
    name, sep, spec = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"--variant must be NAME=JSON, got {text!r}")
    try:
        value = json.loads(spec)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"--variant {name}: invalid JSON ({error})") from error
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"--variant {name}: the JSON must be an object")
    return name.strip(), value


def parse_budget(text: str) -> tuple[str, int]:
    name, sep, frames = text.partition("=")
    try:
        value = int(float(frames))
    except ValueError:
        value = 0
    if not sep or not name.strip() or value <= 0:
        raise argparse.ArgumentTypeError(f"--budget must be CASE=FRAMES (a positive number), got {text!r}")
    return name.strip(), value


def select_cases(patterns: Sequence[str] | None, names: Sequence[str]) -> list[str]:
    if not patterns:
        return list(names)
    selected = [n for n in names if any(fnmatch.fnmatch(n, p) for p in patterns)]
    unknown = [p for p in patterns if not any(fnmatch.fnmatch(n, p) for n in HYPERPARAMS)]
    if unknown:
        raise SystemExit(f"--cases: no case matches {unknown}; cases: {', '.join(HYPERPARAMS)}")
    return selected


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="2 seeds; identity, CartPole PPO, Four-rooms PPO; small budgets")
    parser.add_argument("--cases", nargs="+", help=f"case names or shell patterns ({', '.join(HYPERPARAMS)})")
    parser.add_argument("--seeds", nargs="+", type=int, help="default: 0-4 (full), 0 1 (quick)")
    parser.add_argument("--variants", nargs="+", help="variant names to run (default: all defined)")
    parser.add_argument("--variant", action="append", type=parse_variant, default=[], metavar="NAME=JSON")
    parser.add_argument("--x2", nargs="*", default=list(X2_VARIANTS), metavar="VARIANT",
                        help="variants also run at 2x the budget (default: default; no names: none)")  # fmt: skip
    parser.add_argument("--x2-only", action="store_true",
                        help="the --x2 variants run at 2x only (their curves pass through the 1x budget)")  # fmt: skip
    parser.add_argument("--budget", action="append", type=parse_budget, default=[], metavar="CASE=FRAMES",
                        help="a case's budget instead of its own (over --quick's; part of the configuration)")  # fmt: skip
    parser.add_argument("--deterministic", action="store_true", help="evaluate every variant with its mode")
    parser.add_argument("--out", default="logs/learning_results.json", help="results JSON (written after every run)")
    parser.add_argument("--resume", action="store_true", help="skip the runs --out already holds (same configuration)")
    parser.add_argument("--report", action="store_true", help="print the tables from --out, run nothing")
    parser.add_argument("--compare", help="an older results JSON: its median final score per variant and budget")
    parser.add_argument("--curves", action="store_true", help="also print the median-over-seeds learning curves")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    th.set_num_threads(args.threads)
    warnings.filterwarnings("ignore", message=".*is out of date.*")  # Primitives-FourRooms2Goals-v0 (v0/v1/v2 differ)

    variants = {**VARIANTS, **dict(args.variant)}
    data = load_results(args.out)
    if args.report:  # variants only the file knows
        for record in data["runs"]:
            variants.setdefault(record["variant"], record["config"]["variant"])
    names = args.variants or list(variants)
    unknown = [n for n in names if n not in variants]
    if unknown:
        raise SystemExit(f"--variants: unknown {unknown}; defined: {', '.join(variants)} (add some with --variant)")
    cases = {n: dict(HYPERPARAMS[n]) for n in HYPERPARAMS}
    if args.quick:  # QUICK's cases at QUICK's budgets; others only when --cases names them (at their full budget)
        for name, budget in QUICK["budgets"].items():
            cases[name]["budget"] = budget
    for name, budget in args.budget:
        if name not in cases:
            raise SystemExit(f"--budget: unknown case {name!r}; cases: {', '.join(HYPERPARAMS)}")
        cases[name]["budget"] = budget
    default_cases = QUICK["budgets"] if args.quick else [n for n in cases if n not in OPT_IN_CASES]
    selected = select_cases(args.cases, list(cases if args.cases else default_cases))
    seeds = args.seeds if args.seeds is not None else list(QUICK["seeds"] if args.quick else FULL_SEEDS)
    doubled = [n for n in names if n in args.x2 and n != "stock"]
    order = [(n, 1) for n in names if not (args.x2_only and n in doubled)] + [(n, 2) for n in doubled]
    configs = {
        (c, v, m): run_config(cases[c], variants[v], m, args.deterministic) for c in selected for v, m in order
    }

    done = {_key(r) for r in data["runs"]}
    plan = [(c, v, m, s) for c in selected for s in seeds for v, m in order]
    if not args.report:
        todo = [p for p in plan if not (args.resume and (*p, config_hash(configs[p[:3]])) in done)]
        frames = sum(cases[c]["budget"] * m for c, _, m, _ in todo)
        print(f"{len(todo)} runs to do ({len(plan) - len(todo)} already in {args.out}), {frames:,} training frames; "
              f"cases {', '.join(selected)}; variants {', '.join(f'{v} x{m}' for v, m in order)}; seeds {seeds}; "
              f"{args.threads} torch thread(s)", flush=True)  # fmt: skip
        data.setdefault("meta", []).append(metadata())
        start = time.perf_counter()
        for i, (c, v, m, s) in enumerate(todo, 1):
            record = run_one(c, v, configs[(c, v, m)], s)
            data["runs"] = [r for r in data["runs"] if _key(r) != _key(record)] + [record]
            save_results(args.out, data)
            print(f"[{i}/{len(todo)}, {time.perf_counter() - start:.0f} s] {c} {v} x{m} seed {s}: final "
                  f"{record['final']['mean']:.3g} (train {record['train_time_s']:.1f} s, eval {record['eval_time_s']:.1f} s)",
                  flush=True)  # fmt: skip
        print(f"total {time.perf_counter() - start:.0f} s")

    previous = None
    if args.compare:
        previous = {}
        for r in load_results(args.compare)["runs"]:
            previous.setdefault((r["variant"], r["mult"], r["base_budget"]), {}).setdefault(r["case"], []).append(
                r["final"]["mean"]
            )
    for c in selected:
        groups: dict[tuple[str, int], list[dict[str, Any]]] = {}
        for v, m in order:
            wanted = config_hash(configs[(c, v, m)])
            groups[(v, m)] = sorted(
                (r for r in data["runs"] if r["case"] == c and r["variant"] == v and r["mult"] == m
                 and r["config_hash"] == wanted and r["seed"] in seeds),
                key=lambda r: r["seed"],
            )  # fmt: skip
        old = None if previous is None else {k: by_case[c] for k, by_case in previous.items() if c in by_case}
        print_case(c, cases[c], groups, order, args.deterministic, old, args.curves)


if __name__ == "__main__":
    main()
