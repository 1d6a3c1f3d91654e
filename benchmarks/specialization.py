"""Specialisation: does the competition select, and do the primitives own parts of the task? (docs/DESIGN.md §1)

Trains ``sb3_primitives.PPO`` on tasks whose structure is known and measures, in evaluation acting as in training
(``deterministic=False``: sampled noise, selection and action), per run:

- ``return`` (mean undiscounted return) and ``success`` (where the env sets ``is_success``);
- ``max_alpha``: mean over steps of ``max_k alpha_k`` (1 / K is uniform), ``alpha_entropy``: mean ``H(alpha)``;
- ``usage``: share of steps each primitive acted (sorted, largest first) and ``least_used``, its smallest entry;
- ``nmi_<label>``: normalised mutual information of the acting primitive and a label of the step
  (``sb3_primitives.analysis.usage.normalized_mutual_information``: ``I / min(H, H)``);
- ``info_cost_spread``: mean per-step ``max_k L_k - min_k L_k`` (nats); ``coherence``: share of steps whose acting
  primitive is the previous step's.

Tasks and labels (each label read from the unwrapped env before the step's action):

- ``twocontext``: ``Primitives-TwoContext-v0`` (CartPole, actions swapped in an observed context): ``context``;
  one primitive per context is a perfect solution;
- ``bandits``: ``Primitives-MovingBandits-v0``: ``correct`` (the episode's correct point, not observed);
- ``fourrooms2`` / ``fourrooms4``: Four-rooms with 2 / 4 goals: ``room`` (the agent's room; the 4 doorways are a
  fifth label) and ``goal`` (the episode's goal);
- ``unlockpickup``: MiniGrid UnlockPickup with the paper's extractor: ``phase`` (0 key not carried and door locked,
  1 key carried and door locked, 2 door open).

Variants (``VARIANTS``; K=2 unless named): ``default`` (the package's defaults), ``k4`` (K=4), ``learned_gate``
(``gating="learned"``: the paper's explicit high-level baseline over the same primitives), ``uniform`` (a control
whose alpha is uniform: temperature 1e6, no reward share), ``paper`` and ``competition`` (``sb3_primitives.presets``;
``competition_k4`` at K=4), and the steps between them: ``tau0.02`` (a fixed sharp temperature), ``auto``
(``temperature="auto"`` alone), ``auto_balance`` (with the balance term). More as JSON, as in
``benchmarks/learning.py`` (``"preset"`` names a preset, expanded under the variant's own keys)::

    --variant 'sharper={"preset": "competition", "policy_kwargs": {"n_primitives": 2, "target_alpha_entropy": 0.1}}'

Statistics over seeds: median and IQM with 95% percentile-bootstrap intervals (``benchmarks/learning.py``'s). JSON
after every run (``--out``), ``--resume`` skips the runs it holds with the same configuration, ``--report`` prints
the tables from the file. ``--curve N`` also evaluates every N frames of the one ``learn`` (a callback; the runs'
``curve``: frames and the metrics above), to see when a partition forms and whether it holds. ``--quick``: seeds
0 1, the two-context task, Four-rooms 2 goals and the bandits.

    nice -n 10 python benchmarks/specialization.py --quick --out logs/specialization_quick.json
    nice -n 10 python benchmarks/specialization.py --out logs/specialization.json --resume       # 5 seeds, every task
    python benchmarks/specialization.py --report --out benchmarks/results/specialization.json

Not part of CI (tests/test_benchmarks.py runs one tiny end-to-end run).
"""

from __future__ import annotations

import argparse
import copy
import fnmatch
import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from learning import (
    bootstrap_ci,
    config_hash,
    expand_variant,
    iqm,
    load_results,
    metadata,
    model_kwargs,
    parse_variant,
    save_results,
)

from sb3_primitives.envs.adapters import door_phase


# --- labels ------------------------------------------------------------------------------------------------------------
def _context(env: gym.Env) -> int:
    return int(env.context)  # type: ignore[attr-defined]


def _correct(env: gym.Env) -> int:
    return int(env.correct)  # type: ignore[attr-defined]


def _room(env: gym.Env) -> int:
    """Four-rooms: 0 top-left, 1 top-right, 2 bottom-left, 3 bottom-right, 4 a doorway (the 13x13 layout)."""
    row, col = env.cells[env.state]  # type: ignore[attr-defined]
    if col == 6 or (col < 6 and row == 6) or (col > 6 and row == 7):
        return 4
    return (0 if row < 6 or (col > 6 and row < 7) else 2) + (1 if col > 6 else 0)


def _goal(env: gym.Env) -> int:
    return int(np.flatnonzero(env.goal_states == env.goal_state)[0])  # type: ignore[attr-defined]


def _phase(env: gym.Env) -> int:
    """UnlockPickup: 0 key not carried and the door locked, 1 key carried and the door locked, 2 the door open."""
    phase = door_phase(env.grid, env.carrying)  # type: ignore[attr-defined]
    return 0 if phase is None else phase


LABELS: dict[str, Callable[[gym.Env], int]] = dict(context=_context, correct=_correct, room=_room, goal=_goal, phase=_phase)

# --- every hyperparameter --------------------------------------------------------------------------------------------
# env: gymnasium id; n_envs: training envs; budget: frames; kwargs: PPO's keywords ("lin_X": linear schedule);
# labels: what nmi_<label> is computed for; eval_episodes / eval_envs: the evaluation (acting as in training).
_CARTPOLE_PPO = dict(
    n_steps=32,
    batch_size=256,
    gae_lambda=0.8,
    gamma=0.98,
    n_epochs=20,
    ent_coef=0.0,
    learning_rate="lin_1e-3",
    clip_range="lin_0.2",
)  # rl_zoo3 hyperparams/ppo.yml CartPole-v1
_FOURROOMS_PPO = dict(n_steps=128, batch_size=256, n_epochs=4, learning_rate=1e-3, ent_coef=0.01)  # learning.py
TASKS: dict[str, dict[str, Any]] = {
    "twocontext": dict(env="Primitives-TwoContext-v0", n_envs=8, budget=50_000, kwargs=_CARTPOLE_PPO, policy_kwargs={},
                       labels=("context",), eval_episodes=20, eval_envs=4),
    "fourrooms2": dict(env="Primitives-FourRooms2Goals-v0", n_envs=8, budget=30_000, kwargs=_FOURROOMS_PPO,
                       policy_kwargs={}, labels=("room", "goal"), eval_episodes=40, eval_envs=8),
    "fourrooms4": dict(env="Primitives-FourRooms4Goals-v0", n_envs=8, budget=60_000, kwargs=_FOURROOMS_PPO,
                       policy_kwargs={}, labels=("room", "goal"), eval_episodes=40, eval_envs=8),
    "bandits": dict(env="Primitives-MovingBandits-v0", n_envs=8, budget=60_000,
                    kwargs=dict(n_steps=256, batch_size=256, n_epochs=4, learning_rate=1e-3, ent_coef=0.01, gamma=0.95),
                    policy_kwargs={}, labels=("correct",), eval_episodes=40, eval_envs=8),
    "unlockpickup": dict(env="Primitives-UnlockPickup-v0", n_envs=8, budget=200_000,
                         kwargs=dict(n_steps=128, batch_size=256, n_epochs=4, learning_rate=7e-4, ent_coef=0.01,
                                     gamma=0.99),
                         policy_kwargs=dict(features_extractor_class="MiniGridFeaturesExtractor"),
                         policy="MultiInputPolicy", labels=("phase",), eval_episodes=20, eval_envs=4),
}  # fmt: skip
# "preset": a name of sb3_primitives.presets.PRESETS, expanded under the variant's own keys
VARIANTS: dict[str, dict[str, Any]] = {
    "default": dict(policy_kwargs=dict(n_primitives=2)),
    "k4": dict(policy_kwargs=dict(n_primitives=4)),
    "learned_gate": dict(policy_kwargs=dict(n_primitives=2, gating="learned")),
    "uniform": dict(policy_kwargs=dict(n_primitives=2, temperature=1e6), reward_share_coef=0.0),
    "paper": dict(preset="paper", policy_kwargs=dict(n_primitives=2)),
    "tau0.02": dict(policy_kwargs=dict(n_primitives=2, temperature=0.02)),
    "auto": dict(policy_kwargs=dict(n_primitives=2, temperature="auto")),
    "auto_balance": dict(policy_kwargs=dict(n_primitives=2, temperature="auto"), balance_coef=1.0),
    "competition": dict(preset="competition", policy_kwargs=dict(n_primitives=2)),
    "competition_k4": dict(preset="competition", policy_kwargs=dict(n_primitives=4)),
}
DEFAULT_VARIANTS = ("default", "k4", "learned_gate", "uniform", "paper", "competition", "competition_k4")
EVAL: dict[str, Any] = dict(eval_seed=10_000, n_bootstrap=2000, bootstrap_seed=0)
FULL_SEEDS = (0, 1, 2, 3, 4)
QUICK: dict[str, Any] = dict(seeds=(0, 1), tasks=("twocontext", "fourrooms2", "bandits"))
METRICS = ("return", "success", "max_alpha", "alpha_entropy", "least_used", "info_cost_spread", "coherence")


# --- one run -----------------------------------------------------------------------------------------------------------
def _resolve(kwargs: dict[str, Any]) -> dict[str, Any]:
    policy_kwargs = dict(kwargs.get("policy_kwargs", {}))
    if policy_kwargs.get("features_extractor_class") == "MiniGridFeaturesExtractor":
        from sb3_primitives.envs import MiniGridFeaturesExtractor

        policy_kwargs["features_extractor_class"] = MiniGridFeaturesExtractor
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    return kwargs


def evaluate_specialization(model: Any, task: dict[str, Any], seed: int) -> dict[str, Any]:
    """
    Episodes acting as in training, with every step's alpha, acting primitive, ``L_k`` and labels.

    :return: the metrics of one run (module docstring)
    """
    import sb3_primitives.envs  # noqa: F401  (registers the ids)
    from sb3_primitives.analysis.usage import specialization_statistics

    n_envs, n_episodes = task["eval_envs"], task["eval_episodes"]
    venv = DummyVecEnv([lambda: gym.make(task["env"]) for _ in range(n_envs)])
    venv.seed(EVAL["eval_seed"] + 100 * seed)
    obs = venv.reset()
    labels: dict[str, list[np.ndarray]] = {name: [] for name in task["labels"]}
    alphas, chosen, costs, starts, active = [], [], [], [], []
    returns: list[float] = []
    successes: list[float] = []
    episode_return = np.zeros(n_envs)
    episode_start = np.ones(n_envs, dtype=bool)
    # Each env runs its share of the episodes (SB3's evaluate_policy's rule), so no env's short episodes dominate
    targets = np.array([(n_episodes + i) // n_envs for i in range(n_envs)])
    counts = np.zeros(n_envs, dtype=int)
    while (counts < targets).any():
        envs = [env.unwrapped for env in venv.envs]
        for name in task["labels"]:
            labels[name].append(np.array([LABELS[name](env) for env in envs]))
        with th.no_grad():
            step = model.policy.act(model.policy.obs_to_tensor(obs)[0], deterministic=False)
        alphas.append(step.alpha.cpu().numpy())
        chosen.append(step.chosen.cpu().numpy())
        costs.append(step.info_costs.cpu().numpy())
        starts.append(episode_start.copy())
        active.append(counts < targets)
        obs, rewards, dones, infos = venv.step(step.actions.cpu().numpy())
        episode_return += rewards
        episode_start = dones.copy()
        for i in np.flatnonzero(dones):
            if counts[i] < targets[i]:
                returns.append(float(episode_return[i]))
                if "is_success" in infos[i]:
                    successes.append(float(infos[i]["is_success"]))
                counts[i] += 1
            episode_return[i] = 0.0
    venv.close()
    # Steps in env-major order (each env's episodes consecutive), only those of the counted episodes
    mask = np.stack(active).T.reshape(-1)

    def env_major(rows: list[np.ndarray]) -> np.ndarray:
        stacked = np.stack(rows)  # (T, n_envs, ...)
        return np.swapaxes(stacked, 0, 1).reshape(-1, *stacked.shape[2:])[mask]

    stats = specialization_statistics(env_major(alphas), env_major(chosen), env_major(costs), None, env_major(starts))
    result = dict(
        {key: stats[key] for key in ("max_alpha", "alpha_entropy", "least_used", "info_cost_spread", "coherence")},
        usage=sorted(stats["usage"], reverse=True),
        info_cost_range=[float(v) for v in (env_major(costs).min(), env_major(costs).max())],
        n_steps=stats["n_steps"],
        n_episodes=len(returns),
    )
    result["return"] = float(np.mean(returns))
    result["success"] = float(np.mean(successes)) if successes else None
    from sb3_primitives.analysis.usage import normalized_mutual_information

    step_chosen = env_major(chosen)
    for name in task["labels"]:
        result[f"nmi_{name}"] = normalized_mutual_information(step_chosen, env_major(labels[name]))
    return result


def run_hash(config: dict[str, Any]) -> str:
    """:return: the configuration's hash with its preset expanded, so that a changed preset is a new configuration"""
    return config_hash(dict(config, variant=expand_variant(config["variant"])))


def run_one(task_name: str, variant_name: str, config: dict[str, Any], seed: int) -> dict[str, Any]:
    import sb3_primitives
    import sb3_primitives.envs

    task, variant = config["task"], expand_variant(config["variant"])
    _, kwargs = model_kwargs(task, variant)
    kwargs = _resolve(kwargs)
    th.set_num_threads(1)
    env = make_vec_env(task["env"], n_envs=task["n_envs"], seed=seed)
    start = time.perf_counter()
    model = sb3_primitives.PPO(task.get("policy", "MlpPolicy"), env, seed=seed, **kwargs)
    curve: list[dict[str, Any]] = []
    every = config.get("curve")
    model.learn(task["budget"], callback=CurveCallback(task, seed, every, curve) if every else None)
    train_s = time.perf_counter() - start
    result = evaluate_specialization(model, task, seed)
    env.close()
    return dict(
        task=task_name,
        variant=variant_name,
        seed=seed,
        config_hash=run_hash(config),
        train_s=round(train_s, 1),
        **result,
        **(dict(curve=curve) if every else {}),
    )


class CurveCallback(BaseCallback):
    """``--curve N``: the run's metrics (``evaluate_specialization``) every N frames of one ``learn``, into ``curve``."""

    def __init__(self, task: dict[str, Any], seed: int, every: int, curve: list[dict[str, Any]]) -> None:
        super().__init__()
        self.task, self.seed, self.every, self.curve = task, seed, every, curve
        self.next_at = every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_at:
            self.next_at += self.every
            metrics = evaluate_specialization(self.model, self.task, self.seed)
            self.curve.append(
                dict(
                    frames=self.num_timesteps, **{k: v for k, v in metrics.items() if k in CURVE_KEYS or k.startswith("nmi_")}
                )
            )
        return True


CURVE_KEYS = ("return", "success", "max_alpha", "least_used", "coherence")


# --- tables ------------------------------------------------------------------------------------------------------------
def _stat(values: list[float], n_resamples: int) -> str:
    arr = np.array([v for v in values if v is not None], dtype=float)
    if arr.size == 0:
        return "-"
    low, high = bootstrap_ci(arr, np.median, n_resamples=n_resamples, seed=EVAL["bootstrap_seed"])
    return f"{np.median(arr):.3g} [{low:.3g}, {high:.3g}]"


def print_report(data: dict[str, Any], n_resamples: int = EVAL["n_bootstrap"]) -> None:
    """Per task, one row per variant: median [95% bootstrap CI] over seeds of every metric; IQM of the return."""
    runs = data["runs"]
    for task_name in dict.fromkeys(r["task"] for r in runs):
        task_runs = [r for r in runs if r["task"] == task_name]
        nmi_keys = sorted({key for r in task_runs for key in r if key.startswith("nmi_")})
        print(f"\n== {task_name} (median [95% CI] over seeds; usage sorted, mean over seeds)")
        for variant in dict.fromkeys(r["variant"] for r in task_runs):
            group = [r for r in task_runs if r["variant"] == variant]
            usage = np.mean([r["usage"] for r in group], axis=0)
            print(
                f"  {variant}  (seeds {sorted(r['seed'] for r in group)}; IQM return "
                f"{float(iqm(np.array([r['return'] for r in group]))):.3g}; usage {np.round(usage, 2).tolist()})"
            )
            for key in (*METRICS, *nmi_keys):
                print(f"    {key:18s} {_stat([r.get(key) for r in group], n_resamples)}")


def markdown_table(data: dict[str, Any]) -> str:
    """One row per task and variant: medians over seeds of the score and of the selection's measures (README)."""
    lines = [
        "| task | variant | seeds | return (success) | max alpha | least used | coherence | NMI |",
        "|---|---|---|---|---|---|---|---|",
    ]
    runs = data["runs"]
    for task_name in dict.fromkeys(r["task"] for r in runs):
        task_runs = [r for r in runs if r["task"] == task_name]
        for variant in dict.fromkeys(r["variant"] for r in task_runs):
            group = [r for r in task_runs if r["variant"] == variant]

            def median(key: str, group: list[dict[str, Any]] = group) -> float | None:
                values = [r[key] for r in group if r.get(key) is not None]
                return float(np.median(values)) if values else None

            score = f"{median('return'):.3g}"
            if median("success") is not None:
                score += f" ({median('success'):.2f})"
            nmi = ", ".join(f"{key[4:]} {median(key):.2f}" for key in sorted(k for k in group[0] if k.startswith("nmi_")))
            coherence = median("coherence")
            selection = f"{median('max_alpha'):.2f} | {median('least_used'):.2f}"
            lines.append(
                f"| {task_name} | {variant} | {len(group)} | {score} | {selection} | "
                f"{'-' if coherence is None else f'{coherence:.2f}'} | {nmi} |"
            )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", help="task names or patterns (default: all; --quick: its tasks)")
    parser.add_argument("--variants", nargs="+", help=f"variant names (default: {' '.join(DEFAULT_VARIANTS)})")
    parser.add_argument("--variant", action="append", default=[], help="NAME=JSON: an extra variant")
    parser.add_argument("--seeds", nargs="+", type=int)
    parser.add_argument("--budget", type=int, help="frames per run (overrides every task's)")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--curve", type=int, default=0, help="also evaluate every N frames of training (runs' 'curve')")
    parser.add_argument("--out", help="results JSON (written after every run)")
    parser.add_argument("--resume", action="store_true", help="skip the runs the JSON already holds")
    parser.add_argument("--report", action="store_true", help="only print the tables of --out")
    parser.add_argument("--markdown", action="store_true", help="with --report: one markdown table of medians")
    args = parser.parse_args(argv)
    data = load_results(args.out)
    if args.report:
        print(markdown_table(data)) if args.markdown else print_report(data)
        return
    variants = dict(VARIANTS)
    for text in args.variant:
        name, spec = parse_variant(text)
        variants[name] = spec
    variant_names = args.variants or (list(DEFAULT_VARIANTS) + [parse_variant(t)[0] for t in args.variant])
    unknown = sorted(set(variant_names) - set(variants))
    if unknown:
        parser.error(f"unknown variants {unknown}; known: {sorted(variants)}")
    task_names = list(QUICK["tasks"] if args.quick else TASKS)
    if args.tasks:
        task_names = [name for name in TASKS if any(fnmatch.fnmatch(name, p) for p in args.tasks)]
        if not task_names:
            parser.error(f"--tasks: no task matches {args.tasks}; tasks: {', '.join(TASKS)}")
    seeds = args.seeds or list(QUICK["seeds"] if args.quick else FULL_SEEDS)
    data["meta"].append(dict(metadata(), argv=list(sys.argv[1:] if argv is None else argv)))
    done = {(r["task"], r["variant"], r["seed"], r["config_hash"]) for r in data["runs"]} if args.resume else set()
    for task_name in task_names:
        task = copy.deepcopy(TASKS[task_name])
        if args.budget:
            task["budget"] = args.budget
        for variant_name in variant_names:
            config = dict(
                task=task, variant=variants[variant_name], eval=EVAL, **(dict(curve=args.curve) if args.curve else {})
            )
            for seed in seeds:
                if (task_name, variant_name, seed, run_hash(config)) in done:
                    continue
                record = run_one(task_name, variant_name, config, seed)
                data["runs"] = [
                    r for r in data["runs"] if (r["task"], r["variant"], r["seed"]) != (task_name, variant_name, seed)
                ]
                data["runs"].append(record)
                save_results(args.out, data)
                nmi = {k: round(v, 3) for k, v in record.items() if k.startswith("nmi_")}
                print(f"{task_name} {variant_name} seed {seed}: return {record['return']:.3g} max_alpha "
                      f"{record['max_alpha']:.3f} least_used {record['least_used']:.3f} {nmi} "
                      f"spread {record['info_cost_spread']:.3g} ({record['train_s']} s)", flush=True)  # fmt: skip
    print_report(data)


if __name__ == "__main__":
    main()
