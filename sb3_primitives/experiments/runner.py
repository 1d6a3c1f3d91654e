"""Self-describing, resumable runs of (experiment, method, seed), on a local process pool or on Ray.

One run trains its phases in chunks of ``eval_freq`` frames. Every chunk starts from the checkpoint on disk (SB3
``load``: parameters, optimizer state, step counter), on freshly made training envs seeded from (seed, phase, chunk),
with every random generator reseeded from the same numbers; it ends with an evaluation, a new checkpoint and an
atomically replaced ``state.json``. So an interrupted run (Ctrl-C, a crash, a lost machine) continues from its last
chunk and gives the same files as an uninterrupted one; the price is that the training episodes restart at each
chunk boundary (the cut episode's last rollout is bootstrapped as usual). A run folder
``<out>/<experiment>/<method>/seed_<seed>/`` holds:

- ``config.json``: the experiment's definition, the method, the seed and the protocol (a rerun with another
  configuration into the same folder is refused);
- ``versions.json``: Python / library versions, the git commit, the host (written at every (re)start);
- ``state.json`` and ``checkpoints/`` (the latest chunk's model and each finished phase's final model; not committed);
- ``curve.csv``: every evaluation (phase, frames in the phase, total frames, success rate with its Wilson interval,
  mean return, usage per primitive);
- ``result.json``, written last (a finished run is skipped on a rerun): per phase the frames, frames to the
  threshold, whether it was reached, the final success rate with its 95 % Wilson interval, zero-shot evaluations;
  ``scores`` (the keys the report aggregates);
- ``timing.json`` (wall-clock seconds: the one file that differs between two runs of the same seed) and, for a
  failed run, ``error.txt``.

Evaluation: ``n_eval_episodes`` episodes split over ``n_eval_envs`` envs, seeded per phase (every evaluation of a
phase sees the same env seeds), acting as in training by default (the paper's metric).
"""

from __future__ import annotations

import importlib
import os
import shutil
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from functools import partial
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import ProgressBarCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.analysis.evaluation import evaluate_success
from sb3_primitives.common import progress as bars
from sb3_primitives.common.checks import OptionError, check_bool, check_choice, check_int, check_optional
from sb3_primitives.common.files import save_atomic, write_text_atomic
from sb3_primitives.experiments.definitions import (
    METHODS,
    PPO_MLSH,
    PPO_OPTION_CRITIC,
    Experiment,
    Method,
    minigrid_policy_kwargs,
)
from sb3_primitives.experiments.run_files import (
    CHECKPOINTS,
    CURVE_FIELDS,
    _load_model,
    _read_json,
    _remove_temporaries,
    _save_model,
    _write_curve,
    _write_json,
    versions,
)
from sb3_primitives.experiments.specs import RunSpec, derived_seed, make_specs

_TRAIN, _EVAL, _MODEL = 0, 1, 2


# ---------------------------------------------------------------------------------------------------------------- models


def _algo_class(experiment: Experiment, method: Method) -> type[BaseAlgorithm]:
    from sb3_primitives import registry

    return registry.get_algorithm(registry.algorithm_name(method.family, experiment.algo))


def _new_model(spec: RunSpec, phase_index: int, env: VecEnv) -> BaseAlgorithm:
    experiment, method = spec.experiment, METHODS[spec.method]
    phase = experiment.phases[phase_index]
    k = phase.n_primitives or experiment.n_primitives
    if method.family in ("primitives", "recurrent"):
        base = minigrid_policy_kwargs(k) if experiment.minigrid else dict(experiment.policy_kwargs, n_primitives=k)
        policy_kwargs = dict(base, **method.policy_kwargs)
    else:
        policy_kwargs = minigrid_policy_kwargs(None) if experiment.minigrid else dict(experiment.flat_policy_kwargs)
        if method.family == "option_critic":
            policy_kwargs["n_options"] = k
        if method.family == "mlsh":
            policy_kwargs["n_subpolicies"] = k
    hyperparams = dict(experiment.hyperparams)
    if method.family == "option_critic" and experiment.algo != "ppo":
        hyperparams = dict(PPO_OPTION_CRITIC)
    if method.family == "mlsh":
        hyperparams = dict(PPO_MLSH)
    hyperparams.update(method.hyperparams)
    hyperparams.update(spec.protocol.hyperparams)
    policy = "MultiInputPolicy" if isinstance(env.observation_space, gym.spaces.Dict) else "MlpPolicy"
    cls = _algo_class(experiment, method)
    return cls(
        policy,
        env,
        seed=derived_seed(spec.seed, _MODEL, phase_index),
        policy_kwargs=policy_kwargs,
        device="cpu",
        **hyperparams,
    )


def _enter_phase(spec: RunSpec, phase_index: int, folder: Path, env: VecEnv) -> BaseAlgorithm:
    """The phase's first model: new, or made from its start phase's final model (the method's entry)."""
    from sb3_primitives.tools.transfer import combine, transfer_to_env

    experiment, method = spec.experiment, METHODS[spec.method]
    phase = experiment.phases[phase_index]
    entry = method.entry(phase)
    if entry == "new":
        return _new_model(spec, phase_index, env)
    start = experiment.start_of(phase_index)
    assert start is not None
    path = folder / CHECKPOINTS / f"final_{experiment.phases[start].name}.zip"
    cls = _algo_class(experiment, method)
    if entry == "continue":
        return _load_model(cls, path, env=env)
    model = _load_model(cls, path)
    if entry == "transfer":
        return transfer_to_env(model, env)
    if entry == "copy":
        return combine(model, model, env=env)
    assert phase.copies is not None
    return transfer_to_env(model, env, primitives=list(phase.copies))


def _train_env(spec: RunSpec, phase_index: int, chunk: int) -> tuple[VecEnv, int]:
    phase = spec.experiment.phases[phase_index]
    seed = derived_seed(spec.seed, _TRAIN, phase_index, chunk)
    env = make_vec_env(phase.env_id, n_envs=spec.experiment.n_envs, seed=seed, env_kwargs=spec.protocol.env_kwargs)
    return env, seed


def _evaluate(
    spec: RunSpec, model: BaseAlgorithm, phase_index: int, env_id: str, target: int = 0, progress_bar: bool = False
) -> dict[str, Any]:
    """The protocol's evaluation on ``env_id``: the same env seeds for every evaluation of the phase."""
    seed = derived_seed(spec.seed, _EVAL, phase_index, target)
    protocol = spec.protocol
    env = make_vec_env(env_id, n_envs=protocol.n_eval_envs, seed=seed, env_kwargs=protocol.env_kwargs)
    try:
        model.set_random_seed(seed)
        n_episodes, desc = protocol.n_eval_episodes, f"evaluation {env_id}"
        result = evaluate_success(model, env, n_episodes, protocol.deterministic, progress_bar=progress_bar, desc=desc)
    finally:
        env.close()
    keys = ("success_rate", "ci_low", "ci_high", "n_episodes", "mean_reward", "mean_length", "usage")
    return {key: value for key, value in result.to_dict().items() if key in keys}


# ------------------------------------------------------------------------------------------------------------------- run


class ConfigMismatch(OptionError):
    """A run folder holds a run of another configuration."""


def run_status(spec: RunSpec, out: str | os.PathLike) -> str:
    """:return: ``"finished"``, ``"interrupted"`` (a state to continue from) or ``"new"``"""
    folder = spec.folder(out)
    if (folder / "result.json").is_file():
        return "finished"
    return "interrupted" if (folder / "state.json").is_file() else "new"


def _check_config(folder: Path, config: dict[str, Any]) -> None:
    path = folder / "config.json"
    if not path.is_file():
        return
    old = _read_json(path)
    if old != config:
        keys = sorted(k for k in set(old) | set(config) if old.get(k) != config.get(k))
        raise ConfigMismatch(
            f"{folder} holds a run of another configuration (differs in {', '.join(keys)}): "
            "use another --out, or delete that folder to start it again"
        )


class _FramesBar(ProgressBarCallback):
    """SB3's progress bar callback on one bar for a whole run (every chunk's ``learn`` adds to it)."""

    def __init__(self, frames: Any) -> None:
        super().__init__()
        self.pbar = frames

    def _on_training_start(self) -> None:
        pass  # the run's bar, not one per learn()

    def _on_step(self) -> bool:
        after = self.pbar.n + self.training_env.num_envs
        if after > self.pbar.total:  # a rollout longer than the budget's rest: learn() ends past it
            self.pbar.total = after
        return super()._on_step()

    def _on_training_end(self) -> None:
        self.pbar.refresh()


def run_one(
    spec: RunSpec,
    out: str | os.PathLike,
    on_checkpoint: Callable[[dict[str, Any]], None] | None = None,
    verbose: int = 0,
    progress_bar: bool = False,
) -> dict[str, Any]:
    """
    Run (or finish, or skip) one run; its files are described in the module docstring.

    :param spec: The run
    :param out: The results folder (shared storage when the runs are spread over machines)
    :param on_checkpoint: Called with the state after every checkpoint (tests interrupt a run there)
    :param verbose: Print one line per evaluation
    :param progress_bar: Show tqdm bars on stderr: the run's frames (all its phases; a phase stopped at its threshold
        counts its whole budget) with the last success rate, and each evaluation's episodes
    :return: The run's ``result.json`` content
    """
    th.set_num_threads(1)
    folder = spec.folder(out)
    config = spec.config()
    _check_config(folder, config)
    if (folder / "result.json").is_file():
        return _read_json(folder / "result.json")
    (folder / CHECKPOINTS).mkdir(parents=True, exist_ok=True)
    _remove_temporaries(folder)
    _write_json(folder / "config.json", config)
    _write_json(folder / "versions.json", versions())
    state_path = folder / "state.json"
    state: dict[str, Any] = (
        _read_json(state_path)
        if state_path.is_file()
        else dict(
            phase=0, chunk=0, checkpoint=None, phase_start_timesteps=0, phase_frames=0, frames_done=0, curve=[], phases=[]
        )
    )
    timing_path = folder / "timing.json"
    timing = _read_json(timing_path) if timing_path.is_file() else dict(seconds=0.0, restarts=-1)
    timing["restarts"] += 1
    started = time.perf_counter()
    experiment = spec.experiment
    budgets = [max(round(spec.protocol.budget * phase.budget_scale), 1) for phase in experiment.phases]
    done_before = sum(budgets[: state["phase"]]) + state["phase_frames"]
    name = f"{experiment.name} {spec.method} seed {spec.seed}"
    frames = bars.bar(progress_bar and bars.has_tqdm(), sum(budgets), name, unit="frame", initial=done_before)

    def save_state() -> None:
        _write_json(state_path, state)
        _write_curve(folder / "curve.csv", state["curve"])
        _write_json(timing_path, dict(timing, seconds=timing["seconds"] + time.perf_counter() - started))

    def record(model: BaseAlgorithm, phase_index: int) -> dict[str, Any]:
        phase = spec.experiment.phases[phase_index]
        result = _evaluate(spec, model, phase_index, phase.env_id, progress_bar=progress_bar)
        row = dict(
            phase=phase.name,
            env_id=phase.env_id,
            frames=state["phase_frames"],
            total_frames=state["frames_done"] + state["phase_frames"],
            **{k: result[k] for k in CURVE_FIELDS[4:]},
        )
        state["curve"].append(row)
        rate = row["success_rate"]
        frames.set_postfix_str(f"{phase.name}: success {'n/a' if rate is None else f'{rate:.3f}'}")
        if verbose:
            bars.write(
                f"[{spec.experiment.name} {spec.method} seed {spec.seed}] {phase.name} {row['frames']:>9d} frames: "
                f"success {row['success_rate']}"
            )
        return row

    with frames:
        _run_phases(spec, folder, state, budgets, record, save_state, frames, on_checkpoint, progress_bar)
    return _finish(spec, folder, state)


def _run_phases(
    spec: RunSpec,
    folder: Path,
    state: dict[str, Any],
    budgets: list[int],
    record: Callable[[BaseAlgorithm, int], dict[str, Any]],
    save_state: Callable[[], None],
    frames: Any,
    on_checkpoint: Callable[[dict[str, Any]], None] | None,
    progress_bar: bool,
) -> None:
    """:func:`run_one`'s phases, from where ``state`` stands (``frames``: the run's bar)."""
    experiment = spec.experiment
    while state["phase"] < len(experiment.phases):
        index = state["phase"]
        phase = experiment.phases[index]
        budget = budgets[index]
        if state["checkpoint"] is None:  # enter the phase
            env, _ = _train_env(spec, index, 0)
            model = _enter_phase(spec, index, folder, env)
            path = folder / CHECKPOINTS / f"p{index}_c0.zip"
            _save_model(model, path)
            state.update(checkpoint=path.name, chunk=0, phase_start_timesteps=int(model.num_timesteps), phase_frames=0)
            record(model, index)
            env.close()
            save_state()
        rows = [row for row in state["curve"] if row["phase"] == phase.name]

        def reached(rows: list[dict[str, Any]] = rows, phase: Any = phase) -> bool:
            rate = rows[-1]["success_rate"]
            return phase.threshold is not None and rate is not None and rate >= phase.threshold

        while state["phase_frames"] < budget and not (phase.stop_at_threshold and reached()):
            chunk = state["chunk"]
            env, seed = _train_env(spec, index, chunk + 1)
            cls = _algo_class(experiment, METHODS[spec.method])
            model = _load_model(cls, folder / CHECKPOINTS / state["checkpoint"], env=env)
            model.set_random_seed(seed)
            callback = _FramesBar(frames) if progress_bar and bars.has_tqdm() else None
            model.learn(
                min(spec.protocol.eval_freq, budget - state["phase_frames"]), callback=callback, reset_num_timesteps=False
            )
            env.close()
            state["phase_frames"] = int(model.num_timesteps) - state["phase_start_timesteps"]
            rows.append(record(model, index))
            path = folder / CHECKPOINTS / f"p{index}_c{chunk + 1}.zip"
            _save_model(model, path)
            old = folder / CHECKPOINTS / state["checkpoint"]
            state.update(checkpoint=path.name, chunk=chunk + 1)
            save_state()
            old.unlink(missing_ok=True)
            if on_checkpoint is not None:
                on_checkpoint(state)
        # the phase's end: its final model, zero-shot evaluations, its result
        final = folder / CHECKPOINTS / f"final_{phase.name}.zip"
        model = _load_model(_algo_class(experiment, METHODS[spec.method]), folder / CHECKPOINTS / state["checkpoint"])
        zero_shot = {
            env_id: _evaluate(spec, model, index, env_id, target, progress_bar)
            for target, env_id in enumerate(phase.evaluate_on, 1)
        }
        frames.update(max(budget - state["phase_frames"], 0))  # a phase stopped at its threshold: the rest of its budget
        frames.refresh()
        hits = [row["frames"] for row in rows if phase.threshold is not None and (row["success_rate"] or 0) >= phase.threshold]
        last = rows[-1]
        state["phases"].append(
            dict(
                name=phase.name,
                env_id=phase.env_id,
                entry=METHODS[spec.method].entry(phase),
                budget=budget,
                frames=state["phase_frames"],
                threshold=phase.threshold,
                reached=None if phase.threshold is None else bool(hits),
                frames_to_threshold=hits[0] if hits else None,
                final={k: last[k] for k in CURVE_FIELDS[4:]},
                zero_shot=zero_shot,
                n_evaluations=len(rows),
            )
        )
        last_checkpoint = folder / CHECKPOINTS / state["checkpoint"]
        # copy, then the state, then delete: a crash in between redoes this end
        save_atomic(final, partial(shutil.copyfile, last_checkpoint))
        state.update(
            phase=index + 1, checkpoint=None, chunk=0, frames_done=state["frames_done"] + state["phase_frames"], phase_frames=0
        )
        save_state()
        last_checkpoint.unlink(missing_ok=True)


def _finish(spec: RunSpec, folder: Path, state: dict[str, Any]) -> dict[str, Any]:
    """:func:`run_one`'s end: ``result.json`` from the finished phases."""
    experiment = spec.experiment
    scores: dict[str, float | None] = {}
    for result in state["phases"]:
        scores[result["name"]] = result["final"]["success_rate"]
        for env_id, evaluation in result["zero_shot"].items():
            scores[f"{result['name']}->{env_id}"] = evaluation["success_rate"]
    payload = dict(
        experiment=experiment.name,
        method=spec.method,
        seed=spec.seed,
        budget=spec.protocol.budget,
        phases=state["phases"],
        total_frames=state["frames_done"],
        scores=scores,
        frames={result["name"]: result["frames"] for result in state["phases"]},
    )
    _write_json(folder / "result.json", payload)
    (folder / "error.txt").unlink(missing_ok=True)
    return payload


# -------------------------------------------------------------------------------------------------------------- backends


def _run_spec(spec: RunSpec, out: str, progress_bar: bool = False) -> dict[str, Any]:
    """One run in a worker (process pool or Ray task): never raises; a failure is written to ``error.txt``."""
    import sb3_primitives  # noqa: F401  (registers the paper's envs in the worker)

    folder = spec.folder(out)
    before = run_status(spec, out)
    try:
        run_one(spec, out, progress_bar=progress_bar)
        return dict(folder=str(folder), status="skipped" if before == "finished" else "finished", before=before)
    except Exception as error:  # one run's crash loses nothing else
        folder.mkdir(parents=True, exist_ok=True)
        write_text_atomic(folder / "error.txt", traceback.format_exc())
        return dict(folder=str(folder), status="failed", before=before, error=f"{type(error).__name__}: {error}")


BACKENDS = ("local", "ray")


def run_all(
    specs: Sequence[RunSpec],
    out: str | os.PathLike,
    n_jobs: int = 1,
    backend: str = "local",
    address: str | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    progress_bar: bool = False,
) -> list[dict[str, Any]]:
    """
    Run every spec (finished ones are skipped, interrupted ones continue).

    :param specs: The runs
    :param out: The results folder (for Ray on several machines: storage every node sees at the same path)
    :param n_jobs: Local backend: parallel processes (1: in this process)
    :param backend: ``"local"`` (a process pool) or ``"ray"`` (one task per run)
    :param address: Ray: the cluster's address (``ray.init(address=...)``; None: a running ``ray.init`` of this
        process, else a local instance)
    :param progress: Called with each run's outcome as it ends (print with :func:`sb3_primitives.common.progress.write`
        when ``progress_bar`` is on, so that the line goes above the bars)
    :param progress_bar: Show tqdm bars on stderr: the finished runs; with ``n_jobs=1`` also the running one's frames
        and evaluations (:func:`run_one`); nothing without tqdm
    :return: One outcome per run (``folder``, ``status``: finished / skipped / failed, ``error``). With Ray, a run
        whose task failed (raised, or its worker process died) is reported to ``progress`` with the status
        ``"retrying"`` and run once more, from its last checkpoint; its outcome then has ``attempts=2``
    """
    backend = check_choice("backend", backend, BACKENDS)
    n_jobs = check_int("n_jobs", n_jobs, minimum=1)
    address = check_optional(_check_str, "address", address)
    if backend == "local" and address is not None:
        raise OptionError("address is a Ray option: use backend='ray' with it")
    if not specs:
        raise OptionError("specs must name at least one run")
    out = str(out)
    Path(out).mkdir(parents=True, exist_ok=True)
    outcomes: list[dict[str, Any]] = []
    runs = bars.bar(check_bool("progress_bar", progress_bar), len(specs), "runs", unit="run")

    def done(outcome: dict[str, Any]) -> None:
        outcomes.append(outcome)
        if progress is not None:
            progress(outcome)
        runs.update(1)
        failed = sum(o["status"] == "failed" for o in outcomes)
        if failed:
            runs.set_postfix_str(f"{failed} failed")

    def retrying(outcome: dict[str, Any]) -> None:
        if progress is not None:
            progress(dict(outcome, status="retrying"))

    with runs:
        _run_specs(specs, out, n_jobs, backend, address, done, progress_bar, retrying)
    order = {str(spec.folder(out)): i for i, spec in enumerate(specs)}
    return sorted(outcomes, key=lambda o: order[o["folder"]])


def _run_specs(
    specs: Sequence[RunSpec],
    out: str,
    n_jobs: int,
    backend: str,
    address: str | None,
    done: Callable[[dict[str, Any]], None],
    progress_bar: bool,
    retrying: Callable[[dict[str, Any]], None] | None = None,
) -> None:
    """:func:`run_all`'s runs on its backend; ``done`` gets each outcome (Ray: ``retrying`` each first failure)."""

    if backend == "ray":
        try:
            ray = importlib.import_module("ray")  # optional: the extra sb3-primitives[ray]
        except ImportError as error:
            raise OptionError("backend='ray' needs Ray: pip install 'sb3-primitives[ray]'") from error
        if not ray.is_initialized():
            ray.init(address=address, ignore_reinit_error=True)
        # no Ray retries of its own: a failed run (its task raised, or its worker died) is reported, then retried once
        task = ray.remote(num_cpus=1, max_retries=0)(_run_spec)
        pending = {task.remote(spec, out): (spec, 0) for spec in specs}
        while pending:
            [ref], _ = ray.wait(list(pending), num_returns=1)
            spec, attempt = pending.pop(ref)
            try:
                outcome = ray.get(ref)
            except Exception as error:  # the worker died (or Ray failed the task): the run's checkpoints are on disk
                outcome = dict(
                    folder=str(spec.folder(out)), status="failed", before=run_status(spec, out), error=_one_line(error)
                )
            if outcome["status"] == "failed" and attempt == 0:
                if retrying is not None:
                    retrying(outcome)
                pending[task.remote(spec, out)] = (spec, 1)  # continues from the run's last checkpoint
                continue
            done(dict(outcome, attempts=attempt + 1))
    elif n_jobs == 1:
        for spec in specs:
            done(_run_spec(spec, out, progress_bar))
    else:
        with ProcessPoolExecutor(max_workers=n_jobs, mp_context=get_context("spawn")) as pool, _terminate_raises():
            futures = [pool.submit(_run_spec, spec, out) for spec in specs]
            try:
                for future in as_completed(futures):
                    done(future.result())
            except KeyboardInterrupt:  # the runs keep their last checkpoints; a rerun continues them
                for future in futures:
                    future.cancel()
                _stop_workers(pool)
                raise


class Terminated(KeyboardInterrupt):
    """SIGTERM reached :func:`run_all`'s process pool: handled as an interrupt (the workers are stopped too)."""


@contextmanager
def _terminate_raises() -> Iterator[None]:
    """
    SIGTERM raises :class:`Terminated` in this process while the pool runs (main thread only). By default it ended
    the parent alone: its workers ran on as orphans, writing into the results folder, and took the runs already
    queued to them.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise Terminated(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's worker processes now (an interrupted run continues from its last checkpoint)."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    for process in list((getattr(pool, "_processes", None) or {}).values()):  # Python < 3.14: the pool's own table
        process.terminate()


def _one_line(error: BaseException, limit: int = 300) -> str:
    """:return: ``"Type: message"`` on one line (a Ray task's own error), at most ``limit`` characters."""
    cause = getattr(error, "cause", None)  # ray.exceptions.RayTaskError: what the task raised
    if isinstance(cause, BaseException):
        error = cause
    lines = str(error).strip().splitlines()
    text = f"{type(error).__name__}: {lines[0] if lines else ''}"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _check_str(name: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise OptionError(f"{name} must be a non-empty string, got {value!r}")
    return value


__all__ = [
    "BACKENDS",
    "ConfigMismatch",
    "RunSpec",
    "Terminated",
    "derived_seed",
    "make_specs",
    "run_all",
    "run_one",
    "run_status",
    "versions",
]
