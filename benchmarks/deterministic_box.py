"""Deterministic actions of a Box action space: the rules of ``deterministic_action`` on the Box cases of learning.py.

For each Box case of ``benchmarks/learning.py`` (``identity_box-a2c``, ``identity_box-ppo``, ``pendulum-ppo``: their
``HYPERPARAMS``) and each seed, the default ``sb3_primitives.PPO`` / ``A2C`` trains ONCE at the case's budget; the same
trained model is then evaluated with each rule of ``InfoBottleneckEnsemblePolicy.deterministic_action``
(``predict(deterministic=True)``):

- ``argmax``: the Gaussian mean of the primitive with the largest alpha (the default);
- ``mean``: the mixture's mean ``sum_k alpha_k mu_k``;
- ``mode``: the mixture's mode (mean-shift from every ``mu_k``, the densest point visited);

and stochastically (``deterministic=False``: encoder noise, selection and action sampled, as in training; torch seeded
per seed). Every rule sees the same evaluation episodes: a fresh env seeded ``EVAL["eval_seed"] + 100 s`` (learning.py's
evaluation seeds), ``N_EPISODES`` episodes. Score: mean return over those episodes.

Statistics over seeds (learning.py's): median and IQM with 95% percentile-bootstrap intervals, and the paired
difference of each rule to ``argmax`` (the same model and episodes): its median over seeds with a bootstrap interval.

Results go to a JSON file after every run (``--out``); ``--resume`` skips the (case, seed) runs it already holds with
the same configuration (a hash), ``--report`` only prints the tables.

    nice -n 15 python benchmarks/deterministic_box.py --quick --out logs/deterministic_box_quick.json
    nice -n 15 python benchmarks/deterministic_box.py --out benchmarks/results/deterministic_box_v0_7.json --resume
    python benchmarks/deterministic_box.py --report --out benchmarks/results/deterministic_box_v0_7.json

Duration (1 torch thread, ``nice -n 15`` on 2 shared cores): the identity cases 15-25 s per seed, Pendulum PPO 4-6 min
per seed (100k frames); the full run (15 runs) took 1650 s. Not part of CI.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from learning import (
    EVAL,
    FULL_SEEDS,
    HYPERPARAMS,
    _algo_class,
    _fmt,
    bootstrap_ci,
    config_hash,
    evaluate,
    iqm,
    load_results,
    make_env,
    metadata,
    model_kwargs,
    save_results,
    usage,
)

from sb3_primitives.common.distributions import DETERMINISTIC_ACTIONS

CASES = ("identity_box-a2c", "identity_box-ppo", "pendulum-ppo")
RULES = (*DETERMINISTIC_ACTIONS, "stochastic")
N_EPISODES = 30  # evaluation episodes per rule
# --quick: 2 seeds, the identity cases at their budgets, Pendulum PPO at 10k frames
QUICK: dict[str, Any] = dict(seeds=(0, 1), budgets={"pendulum-ppo": 10_000})


def run_config(case: dict[str, Any]) -> dict[str, Any]:
    """Everything that defines a run besides its seed (what the resume hash covers)."""
    return dict(case=case, variant="default", rules=RULES, n_episodes=N_EPISODES, eval=EVAL)


def evaluate_rules(model: Any, case: dict[str, Any], seed: int) -> dict[str, dict[str, Any]]:
    """:return: per rule, the score on the same ``N_EPISODES`` episodes (a fresh env with the same seed per rule)."""
    scores: dict[str, dict[str, Any]] = {}
    policy = model.policy
    for rule in RULES:
        env = make_env(case, case["eval_envs"], EVAL["eval_seed"] + 100 * seed)
        try:
            if rule == "stochastic":
                th.manual_seed(EVAL["eval_seed"] + seed)
                scores[rule] = evaluate(model, env, N_EPISODES, deterministic=False)
            else:
                policy.deterministic_action = rule
                scores[rule] = evaluate(model, env, N_EPISODES, deterministic=True)
        finally:
            env.close()
    policy.deterministic_action = "argmax"
    return scores


def run_one(case_name: str, config: dict[str, Any], seed: int) -> dict[str, Any]:
    case = config["case"]
    _, kwargs = model_kwargs(case, {})
    env = make_env(case, case["n_envs"], seed)
    model = _algo_class(case["algo"], False)("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **kwargs)
    start = time.perf_counter()
    model.learn(int(case["budget"]))
    train_time = time.perf_counter() - start
    start = time.perf_counter()
    scores = evaluate_rules(model, case, seed)
    usage_record = usage(model, case, seed, True)
    eval_time = time.perf_counter() - start
    env.close()
    return dict(
        case=case_name, seed=seed, budget=int(case["budget"]), config_hash=config_hash(config), config=config,
        frames=int(model.num_timesteps), scores=scores, usage=usage_record, train_time_s=round(train_time, 2),
        eval_time_s=round(eval_time, 2), finished=time.strftime("%Y-%m-%dT%H:%M:%S"),
    )  # fmt: skip


def rule_stats(runs: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """:return: per rule, median / IQM over seeds with bootstrap intervals, and the paired difference to argmax."""
    n_resamples, boot_seed = EVAL["n_bootstrap"], EVAL["bootstrap_seed"]
    base = np.array([r["scores"]["argmax"]["mean"] for r in runs])
    stats: dict[str, dict[str, Any]] = {}
    for rule in RULES:
        values = np.array([r["scores"][rule]["mean"] for r in runs])
        diff = values - base
        stats[rule] = dict(
            n=len(values), values=values.tolist(), median=float(np.median(values)), iqm=float(iqm(values)),
            median_ci=bootstrap_ci(values, np.median, n_resamples, boot_seed),
            iqm_ci=bootstrap_ci(values, iqm, n_resamples, boot_seed),
            diff_median=float(np.median(diff)), diff_ci=bootstrap_ci(diff, np.median, n_resamples, boot_seed),
            wins=int((diff > 1e-9).sum()), losses=int((diff < -1e-9).sum()),
        )  # fmt: skip
    return stats


def print_case(case_name: str, case: dict[str, Any], runs: Sequence[dict[str, Any]]) -> None:
    env_args = ", ".join(f"{k}={v}" for k, v in case.get("env_kwargs", {}).items())
    print(f"\n== {case_name}: default {case['algo'].upper()} on {case['env']}({env_args}), budget {case['budget']:,} "
          f"frames, seeds {[r['seed'] for r in runs]}; score = mean return of {N_EPISODES} eval episodes (same "
          "episodes for every rule)")  # fmt: skip
    if not runs:
        print("(no runs)")
        return
    stats = rule_stats(runs)
    print(f"{'rule':<12}{'n':>3}{'median [95% CI]':>24}{'IQM [95% CI]':>24}{'- argmax: median [95% CI]':>30}{'+/-':>7}")
    for rule, s in stats.items():
        print(f"{rule:<12}{s['n']:>3}{_fmt(s['median'], 8)} [{_fmt(s['median_ci'][0])}, {_fmt(s['median_ci'][1])}]"
              f"{_fmt(s['iqm'], 8)} [{_fmt(s['iqm_ci'][0])}, {_fmt(s['iqm_ci'][1])}]"
              f"{_fmt(s['diff_median'], 12)} [{_fmt(s['diff_ci'][0])}, {_fmt(s['diff_ci'][1])}]"
              f"{s['wins']:>4}/{s['losses']}")  # fmt: skip
    usages = [r["usage"] for r in runs if r.get("usage")]
    if usages:
        shares = np.mean([sorted(u["usage"], reverse=True) for u in usages], axis=0)
        entropy = float(np.median([u["alpha_entropy"] for u in usages]))
        k = usages[0]["n_primitives"]
        print(f"deterministic usage (sorted): {'/'.join(f'{u:.2f}' for u in shares)}  H(alpha)={entropy:.2f} "
              f"(ln K={np.log(k):.2f}); train {np.mean([r['train_time_s'] for r in runs]):.1f} s per seed")  # fmt: skip


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="seeds 0 1; Pendulum PPO at 10k frames")
    parser.add_argument("--cases", nargs="+", choices=CASES, help=f"default: all ({', '.join(CASES)})")
    parser.add_argument("--seeds", nargs="+", type=int, help="default: 0-4 (full), 0 1 (quick)")
    parser.add_argument("--out", default="logs/deterministic_box.json", help="results JSON (written after every run)")
    parser.add_argument("--resume", action="store_true", help="skip the runs --out already holds (same configuration)")
    parser.add_argument("--report", action="store_true", help="print the tables from --out, run nothing")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    th.set_num_threads(args.threads)

    cases = {name: dict(HYPERPARAMS[name]) for name in (args.cases or CASES)}
    if args.quick:
        for name, budget in QUICK["budgets"].items():
            if name in cases:
                cases[name]["budget"] = budget
    seeds = args.seeds if args.seeds is not None else list(QUICK["seeds"] if args.quick else FULL_SEEDS)
    configs = {name: run_config(case) for name, case in cases.items()}
    data = load_results(args.out)
    if not args.report:
        done = {(r["case"], r["seed"], r["config_hash"]) for r in data["runs"]}
        todo = [
            (c, s) for c in cases for s in seeds if not (args.resume and (c, s, config_hash(configs[c])) in done)
        ]
        frames = sum(cases[c]["budget"] for c, _ in todo)
        print(f"{len(todo)} runs to do, {frames:,} training frames; cases {', '.join(cases)}; seeds {seeds}", flush=True)
        data.setdefault("meta", []).append(metadata())
        start = time.perf_counter()
        for i, (c, s) in enumerate(todo, 1):
            record = run_one(c, configs[c], s)
            key = (c, s, record["config_hash"])
            data["runs"] = [r for r in data["runs"] if (r["case"], r["seed"], r["config_hash"]) != key] + [record]
            save_results(args.out, data)
            line = ", ".join(f"{rule} {score['mean']:.4g}" for rule, score in record["scores"].items())
            print(f"[{i}/{len(todo)}, {time.perf_counter() - start:.0f} s] {c} seed {s}: {line} "
                  f"(train {record['train_time_s']:.1f} s, eval {record['eval_time_s']:.1f} s)", flush=True)  # fmt: skip
    for c, case in cases.items():
        wanted = config_hash(configs[c])
        runs = sorted((r for r in data["runs"] if r["case"] == c and r["config_hash"] == wanted and r["seed"] in seeds),
                      key=lambda r: r["seed"])  # fmt: skip
        print_case(c, case, runs)


if __name__ == "__main__":
    main()
