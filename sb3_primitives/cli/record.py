"""
``sb3-primitives record`` (alias ``enjoy``): a video of a run's model with the acting primitive and alpha on every
frame (:mod:`sb3_primitives.analysis.video`), the model found and the video named as rl-zoo3's ``record_video`` does.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from sb3_primitives.cli.arguments import acting_mode, add_algo, add_mode, add_model, add_vecnormalize, common_arguments, setup
from sb3_primitives.cli.envs import env_settings_beside, load_vecnormalize, vecnormalize_beside
from sb3_primitives.cli.errors import CLIError, at_least, short
from sb3_primitives.cli.models import load_model, resolve_model_path

_CHECKPOINT = re.compile(r"rl_model_([0-9]+)_steps\.zip")


def zoo_run_folder(folder: str | os.PathLike, algo: str, env_id: str, exp_id: int = 0) -> Path:
    """
    rl-zoo3's run folder ``<folder>/<algo>/<env id>_<exp_id>`` (``exp_id`` 0: the latest, rl-zoo3's
    ``get_latest_run_id``), as rl-zoo3's ``enjoy`` / ``record_video`` find it.

    :param folder: The log folder (``-f``)
    :param algo: The algorithm
    :param env_id: The env id
    :param exp_id: The run number, 0 for the latest
    :return: The run folder
    """
    algo_folder = Path(folder) / algo
    if exp_id == 0:
        numbers = [
            int(m.group(1))
            for p in algo_folder.glob(f"{env_id}_*")
            if (m := re.fullmatch(rf"{re.escape(env_id)}_([0-9]+)", p.name))
        ]
        if not numbers:
            raise CLIError(f"no run of {algo} on {env_id} in {str(algo_folder)!r} (expected {env_id}_<N>/ folders)")
        exp_id = max(numbers)
    run = algo_folder / f"{env_id}_{exp_id}"
    if not run.is_dir():
        raise CLIError(f"no run folder {str(run)!r}")
    return run


def _record_model(args: argparse.Namespace) -> tuple[Path, str]:
    """:return: the model ``record`` loads and the prefix of its video's name (rl-zoo3's: final-model, best-model, ...)."""
    if (args.model is None) == (args.folder is None):
        raise CLIError("give --model (a model .zip or a run folder) or -f LOG_FOLDER with --algo (rl-zoo3's way)")
    if args.model is not None and Path(args.model).is_file():
        if args.load_best or args.load_checkpoint is not None or args.load_last_checkpoint:
            raise CLIError("--load-best / --load-checkpoint / --load-last-checkpoint choose a model in a run folder: "
                           "--model names a .zip already")  # fmt: skip
        path = Path(args.model)
    else:
        if args.model is not None:
            run = Path(args.model)
            if not run.is_dir():
                raise CLIError(f"model file {args.model!r} not found")
        else:
            if args.algo is None:
                raise CLIError("-f LOG_FOLDER needs --algo (the runs are in <log folder>/<algo>/<env>_<N>)")
            run = zoo_run_folder(args.folder, args.algo, args.env, args.exp_id)
        if args.load_best:
            path = run / "best_model.zip"
        elif args.load_checkpoint is not None:
            path = run / f"rl_model_{args.load_checkpoint}_steps.zip"
        elif args.load_last_checkpoint:
            found = sorted(
                (int(m.group(1)), p) for p in run.glob("rl_model_*_steps.zip") if (m := _CHECKPOINT.fullmatch(p.name))
            )
            if not found:
                raise CLIError(f"no checkpoint (rl_model_<N>_steps.zip) in {str(run)!r}")
            path = found[-1][1]
        else:
            path = resolve_model_path(run, args.env)
        if not path.is_file():
            raise CLIError(f"model file {str(path)!r} not found")
    checkpoint = _CHECKPOINT.fullmatch(path.name)
    if path.name == "best_model.zip":
        prefix = "best-model"
    elif checkpoint is not None:
        prefix = f"checkpoint-{checkpoint.group(1)}"
    elif path.name in (f"{args.env}.zip", "model.zip"):
        prefix = "final-model"
    else:
        prefix = path.stem
    return path, prefix


def _record_env(args: argparse.Namespace, model_path: Path) -> tuple[Any, Path | None]:
    """:return: the env to record (``render_mode="rgb_array"``, the run's env settings) and the VecNormalize file used."""
    import gymnasium as gym

    settings = env_settings_beside(model_path, args.env)
    if settings.get("frame_stack"):
        raise CLIError("record does not handle frame_stack runs (a stack of frames per step): use eval for their success")
    try:
        env = gym.make(args.env, render_mode="rgb_array", **settings["env_kwargs"])
    except TypeError as error:
        raise CLIError(f"bad env_kwargs for {args.env!r}: {short(error)}") from None
    except (ValueError, AssertionError, gym.error.Error) as error:
        raise CLIError(f"cannot make {args.env!r} with render_mode='rgb_array': {short(error)}") from None
    if "rgb_array" not in (env.metadata.get("render_modes") or []):
        raise CLIError(f"{args.env!r} cannot render frames (its render_modes: {env.metadata.get('render_modes')})")
    if settings["wrapper_class"] is not None:
        env = settings["wrapper_class"](env)
    stats = Path(args.vecnormalize) if args.vecnormalize is not None else vecnormalize_beside(model_path, args.env)
    if stats is not None:
        from stable_baselines3.common.vec_env import DummyVecEnv

        normalize = load_vecnormalize(stats, DummyVecEnv([lambda: env]))
        env = gym.wrappers.TransformObservation(env, normalize.normalize_obs, env.observation_space)
    return env, stats


def run_record(args: argparse.Namespace) -> int:
    """
    ``sb3-primitives record`` (alias ``enjoy``): a video of a run's model, the acting primitive and alpha on every
    frame (:func:`sb3_primitives.analysis.video.record_rollout`), found and named as rl-zoo3's ``record_video`` does.
    """
    setup(args)
    model_path, prefix = _record_model(args)
    extension = f".{args.format}"
    if extension == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise CLIError("an mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg), or use --format gif")
    try:
        video = importlib.import_module("sb3_primitives.analysis.video")
    except ImportError as error:
        raise CLIError(f"record needs imageio and Pillow (pip install 'sb3-primitives[extra]'): {short(error)}") from None
    env, stats = _record_env(args, model_path)
    try:
        model, algo = load_model(model_path, args.algo, env=env, device=args.device, env_id=args.env)
        if not hasattr(getattr(model, "policy", None), "predict_primitive"):
            raise CLIError(f"{algo} has no primitives to show: record draws the acting primitive and alpha on each frame "
                           "(a flat model's video: rl-zoo3's record_video)")  # fmt: skip
        deterministic = acting_mode(args)
        folder = Path(args.output_folder) if args.output_folder is not None else model_path.parent / "videos"
        path = folder / f"{prefix}-{algo}-{args.env}{extension}"
        recording = video.record_rollout(
            model,
            env,
            str(path),
            n_episodes=args.episodes if args.episodes is not None else args.n_timesteps,
            max_steps=args.n_timesteps,
            deterministic=deterministic,
            fps=args.fps,
            seed=args.seed,
        )
    finally:
        env.close()
    frames = f"{recording.n_steps} frames"
    if recording.n_steps >= args.n_timesteps:
        frames += f" (-n {args.n_timesteps} reached)"
    n_episodes = len(np.unique(recording.episode))
    usage = np.bincount(recording.chosen, minlength=recording.alphas.shape[1]) / recording.n_steps
    normalized = f", normalized with {stats}" if stats is not None else ""
    print(f"{algo} on {args.env}, model {model_path}{normalized}, {'deterministic' if deterministic else 'stochastic'}")
    print(f"wrote {path}: {frames}, {n_episodes} episode{'s' if n_episodes != 1 else ''}")
    print("acting primitive's share of the frames: " + ", ".join(f"{k}: {u:.3f}" for k, u in enumerate(usage)))
    return 0


def register(subparsers: Any) -> None:
    """Add ``record`` (and its alias ``enjoy``) to the ``sb3-primitives`` parser."""
    record = subparsers.add_parser(
        "record",
        aliases=["enjoy"],
        help="a video (mp4 / gif) of a run's model, the acting primitive and alpha on every frame",
        description="Run a model in its env and write a video, one frame per step with the acting primitive and the "
        "selection weights alpha under it (sb3_primitives.analysis.video.record_rollout). As rl-zoo3's record_video: the "
        "model "
        "is the run's final one (or --load-best, --load-checkpoint N, --load-last-checkpoint), found with --model "
        "(a run folder or a .zip) or -f LOG_FOLDER --algo ALGO [--exp-id N] (0: the latest run); -n frames at most; "
        "the video goes to <run>/videos/<final-model|best-model|checkpoint-N>-<algo>-<env>.mp4 (-o: another folder). "
        "The env is made with the run's env_kwargs / env_wrapper and its VecNormalize statistics.",
    )
    common_arguments(record, num_threads=1, threads_why=": one observation per step")
    source = record.add_mutually_exclusive_group()
    add_model(source, required=False)
    source.add_argument("-f", "--folder", default=None, help="rl-zoo3's log folder (with --algo and --exp-id)")
    add_algo(record)
    record.add_argument("--exp-id", type=at_least(0), default=0, help="run number with -f (default 0: the latest)")
    which = record.add_mutually_exclusive_group()
    which.add_argument("--load-best", action="store_true", help="the run's best_model.zip (EvalCallback's)")
    which.add_argument("--load-checkpoint", type=at_least(0), default=None, metavar="N", help="rl_model_<N>_steps.zip")
    which.add_argument("--load-last-checkpoint", action="store_true", help="the run's last rl_model_<N>_steps.zip")
    record.add_argument("-n", "--n-timesteps", type=at_least(1), default=1000, help="frames at most (default 1000)")
    record.add_argument("--episodes", type=at_least(1), default=None, help="stop after this many episodes "
                        "(default: as many as -n frames hold)")  # fmt: skip
    record.add_argument("-o", "--output-folder", default=None, help="folder of the video (default: <model folder>/videos)")
    record.add_argument("--format", choices=("mp4", "gif"), default="mp4", help="mp4 (needs imageio-ffmpeg) or gif")
    record.add_argument("--fps", type=at_least(1), default=8, help="frames per second (default 8)")
    add_vecnormalize(record)
    add_mode(
        record,
        deterministic="act deterministically (default for tasks not of the paper, as rl-zoo3)",
        stochastic="act as in training (default for the paper's tasks)",
    )
    record.set_defaults(func=run_record)


__all__ = ["register", "run_record", "zoo_run_folder"]
