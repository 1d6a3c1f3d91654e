"""
``sb3-primitives eval``: the paper's success rate (N episodes over parallel envs) in both acting modes, written beside
the model.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from sb3_primitives.analysis.evaluation import evaluate_success
from sb3_primitives.analysis.usage import EVAL_FILE
from sb3_primitives.cli.arguments import acting_mode, add_algo, add_mode, add_model, add_vecnormalize, common_arguments, setup
from sb3_primitives.cli.envs import env_settings_beside, load_vecnormalize, make_env, vecnormalize_beside
from sb3_primitives.cli.errors import CLIError, at_least, short, warn
from sb3_primitives.cli.models import load_model, resolve_model_path
from sb3_primitives.common import files, progress

#: ``eval``'s default episodes per mode: both modes in about a minute on Pickup (44 s measured for a barely trained
#: model, whose deterministic episodes all run to the 500-step limit); the paper's number is ``--paper``
EVAL_EPISODES = 50
PAPER_EPISODES = 500
#: ``eval`` writes its results beside the model as ``<model stem>`` + this
EVAL_RESULT_SUFFIX = "_eval.json"


def _eval_env(args: argparse.Namespace, model_path: Path, seed: int) -> Any:
    """:return: the evaluation VecEnv of a model: its run's env settings, and its VecNormalize statistics if any."""
    settings = env_settings_beside(model_path, args.env)
    env = make_env(args.env, args.n_envs, seed, settings)
    if settings.get("frame_stack"):
        from stable_baselines3.common.vec_env import VecFrameStack

        env = VecFrameStack(env, settings["frame_stack"])
    stats = Path(args.vecnormalize) if args.vecnormalize is not None else vecnormalize_beside(model_path, args.env)
    if stats is not None:
        env = load_vecnormalize(stats, env)
    return env, stats


def run_eval(args: argparse.Namespace) -> int:
    """``sb3-primitives eval``: the paper's success rate (N episodes over parallel envs) in both acting modes."""
    setup(args)
    model_path = resolve_model_path(args.model, args.env)  # said before the envs are made
    deterministic = acting_mode(args)
    modes = [deterministic] if args.one_mode else [deterministic, not deterministic]
    env, stats = _eval_env(args, model_path, args.seed)
    model, algo = load_model(model_path, args.algo, env=env, device=args.device, env_id=args.env)
    show = progress.wants_progress(args.progress_bar, args.verbose)
    if args.progress_bar and not progress.has_tqdm():
        raise CLIError("--progress-bar needs tqdm: pip install 'sb3-primitives[extra]' (or tqdm)")
    results = {}
    for mode in modes:
        if mode != modes[0]:
            env.close()
            env, _ = _eval_env(args, model_path, args.seed)
        name = "deterministic" if mode else "stochastic"
        results[mode] = evaluate_success(model, env, args.episodes, mode, progress_bar=show, desc=name)
    env.close()
    normalized = f", normalized with {stats}" if stats is not None else ""
    print(f"{algo} on {args.env}, {args.n_envs} envs, model {model_path}{normalized}")
    for mode, result in results.items():
        main_mode = " (the reported mode)" if mode == deterministic and len(results) > 1 else ""
        print(f"-- {'deterministic' if mode else 'stochastic'}{main_mode}")
        print(result.summary())
    usage_file = model_path.parent / EVAL_FILE
    if any(result.usage is not None for result in results.values()) and usage_file.is_file():
        with np.load(usage_file) as saved:  # `plot` draws the usage of the run's last evaluation, not of these episodes
            n_saved = len(saved["episode_returns"]) if "episode_returns" in saved.files else "its"
        print(
            f"(the usage figures of `sb3-primitives plot` count the {n_saved} episodes of the run's last evaluation "
            f"during training, {usage_file}, not these)"
        )
    out = {"env": args.env, "model": str(model_path), "algo": algo, "deterministic": deterministic}
    out.update(seed=args.seed, n_envs=args.n_envs, vecnormalize=None if stats is None else str(stats))
    out.update(results[deterministic].to_dict())
    out["modes"] = {"deterministic" if mode else "stochastic": result.to_dict() for mode, result in results.items()}
    if args.save:
        path = model_path.with_name(model_path.stem + EVAL_RESULT_SUFFIX)
        try:
            write_json_atomic(path, out)
            print(f"results: {path}")
        except OSError as error:  # a read-only run folder: the results are on stdout all the same
            warn("eval", f"cannot write {path}: {short(error)}")
    if args.json:
        print(json.dumps(out))
    return 0


def write_json_atomic(path: str | os.PathLike, payload: Any) -> None:
    """
    Write ``payload`` as JSON to ``path`` atomically: into a temporary file in the same folder, then ``os.replace``
    (a reader never sees half a file; an interrupted write leaves the old one).

    :param path: The file
    :param payload: A JSON-serialisable object
    """
    files.write_json_atomic(path, payload, indent=1)


def register(subparsers: Any) -> None:
    """Add ``eval`` to the ``sb3-primitives`` parser (``subparsers``: what ``add_subparsers`` returned)."""
    evaluate = subparsers.add_parser(
        "eval", help="success rate with a 95%% Wilson interval, episode stats, usage; stochastic and deterministic"
    )
    common_arguments(evaluate, num_threads=1, threads_why=": a batch of a few observations gains nothing from more, and "
                     "torch's threads slow it down many times on a busy machine")  # fmt: skip
    add_model(evaluate, required=True)
    add_algo(evaluate)
    episodes = evaluate.add_mutually_exclusive_group()
    episodes.add_argument(
        "--episodes", type=at_least(1), default=EVAL_EPISODES,
        help=f"number of episodes per mode (default {EVAL_EPISODES}: about a minute on Pickup for both modes, a Wilson "
        f"interval of about +/- 0.14; --paper: {PAPER_EPISODES})",
    )  # fmt: skip
    episodes.add_argument(
        "--paper", dest="episodes", action="store_const", const=PAPER_EPISODES,
        help=f"the paper's {PAPER_EPISODES} episodes (about ten times as long as the default)",
    )  # fmt: skip
    evaluate.add_argument("--n-envs", type=at_least(1), default=10, help="parallel envs (paper: 10 processes)")
    add_vecnormalize(evaluate, "VecNormalize statistics to evaluate with", ", rl-zoo3's layout, if there is one")
    add_mode(
        evaluate,
        deterministic="report the deterministic mode (default for tasks not of the paper, as rl-zoo3)",
        stochastic="report the stochastic mode: the policy acting as in training (default for the paper's tasks)",
    )
    evaluate.add_argument("--one-mode", action="store_true", help="evaluate only the reported mode (default: both)")
    evaluate.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    evaluate.add_argument(
        "--no-save", dest="save", action="store_false",
        help="do not write the results (the --json object) to <model>_eval.json beside the model (default: written)",
    )  # fmt: skip
    evaluate.add_argument(
        "--progress-bar", action=argparse.BooleanOptionalAction, default=None,
        help="a bar of the finished episodes on stderr (default: when stderr is a terminal and --verbose >= 1)",
    )  # fmt: skip
    evaluate.add_argument("--verbose", type=at_least(0), default=1, help="0: no progress bar")
    evaluate.set_defaults(func=run_eval)


__all__ = ["EVAL_EPISODES", "EVAL_RESULT_SUFFIX", "PAPER_EPISODES", "register", "run_eval", "write_json_atomic"]
