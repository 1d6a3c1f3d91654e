"""Reading run folders: SB3's ``progress.csv`` and ``monitor.csv`` files, and learning curves over seeds.

Run-folder convention for learning curves: ``ROOT/<method>/<seed>/`` (e.g. ``runs/primitives/0``, ``runs/ppo/1``);
inside a seed folder (or below it) the curve is read from the first source found, in this order:

1. ``evaluations.npz`` (SB3's ``EvalCallback``): ``successes`` (success rate) or ``results`` (mean return),
2. ``progress.csv`` (SB3's logger): ``eval/success_rate``, ``rollout/success_rate`` / ``eval/mean_reward``,
   ``rollout/ep_rew_mean`` against ``time/total_timesteps``,
3. ``*monitor.csv`` (SB3's ``Monitor``; success needs ``info_keywords=("is_success",)``): per-episode values against
   cumulated episode lengths, smoothed by a moving average over ``window`` episodes.

Which runs are seeds of one method: the sub-folders of one ``<method>`` folder, except that rl-zoo3's numbered run
folders (``<log folder>/<algo>/<env>_<N>/``) are grouped by env (``<algo>/<env>``) and, when their saved
hyperparameters (``<env>_<N>/<env>/config.yml``) differ, by configuration (``<algo>/<env> [config 2]``): two
unrelated runs are never averaged as seeds. Seeds are interpolated on a common grid of frames (the range all seeds
cover); the band is the normal 95% interval of the mean over seeds (``mean +- 1.96 std / sqrt(n)``), none with one
seed. :func:`curve_source` says which source a run's curve comes from and whether it counts evaluation episodes or
the training episodes themselves (``rollout/*``, monitor files).
"""

from __future__ import annotations

import csv
import glob
import json
import os
import re
from collections.abc import Sequence

import numpy as np
from stable_baselines3.common.monitor import get_monitor_files
from stable_baselines3.common.results_plotter import window_func

from sb3_primitives.common.checks import check_choice, check_int

METRICS = ("success", "reward")
SOURCES = ("auto", "evaluations", "progress", "monitor")
CURVE_FILES = ("evaluations.npz", "progress.csv", "*monitor.csv")
Z_95 = 1.959963984540054


def _find(folder: str, pattern: str) -> list[str]:
    """Files matching ``pattern`` in ``folder`` or below it, sorted."""
    return sorted(glob.glob(os.path.join(glob.escape(folder), "**", pattern), recursive=True))


def _float(value: str | None) -> float:
    """A CSV cell as a float: NaN when empty, 1 / 0 for ``True`` / ``False``."""
    try:
        return float(value) if value is not None and value != "" else np.nan
    except ValueError:  # "True" / "False" (is_success written by Monitor)
        return {"true": 1.0, "false": 0.0}.get(str(value).lower(), np.nan)


def read_progress(path: str) -> dict[str, np.ndarray]:
    """
    Read SB3's ``progress.csv`` (written by its logger's CSV format; empty cells are NaN).

    :param path: The file
    :return: column -> values
    """
    with open(path, newline="", encoding="utf-8") as file:
        rows = list(csv.DictReader(file))
    columns = rows[0].keys() if rows else []
    return {c: np.array([_float(r.get(c)) for r in rows]) for c in columns}


def read_monitor(folder: str) -> dict[str, np.ndarray]:
    """
    Read and merge the ``*monitor.csv`` files of SB3's ``Monitor`` in a folder (one per env), in the order the
    episodes ended.

    :param folder: The folder
    :return: column -> per-episode values (``r``, ``l``, ``t`` and the ``info_keywords``, e.g. ``is_success``)
    """
    rows: list[dict[str, float]] = []
    for name in get_monitor_files(folder):
        with open(name, newline="", encoding="utf-8") as file:
            header = json.loads(file.readline()[1:])
            for row in csv.DictReader(file):
                values = {k: _float(v) for k, v in row.items()}
                values["t"] += float(header.get("t_start", 0.0))
                rows.append(values)
    rows.sort(key=lambda r: r["t"])
    columns = rows[0].keys() if rows else ["r", "l", "t"]
    return {c: np.array([r.get(c, np.nan) for r in rows]) for c in columns}


def has_curve(folder: str) -> bool:
    """
    :param folder: A folder
    :return: Whether it (or a folder below it) holds a curve source: ``evaluations.npz``, ``progress.csv`` or
        ``*monitor.csv``
    """
    return any(_find(folder, pattern) for pattern in CURVE_FILES)


def is_runs_root(root: str) -> bool:
    """
    :param root: A folder
    :return: Whether it is laid out as ``ROOT/<method>/<seed>/`` with a curve source in some seed folder
    """
    for method in os.listdir(root):
        folder = os.path.join(root, method)
        if os.path.isdir(folder):
            for seed in os.listdir(folder):
                sub = os.path.join(folder, seed)
                if os.path.isdir(sub) and has_curve(sub):
                    return True
    return False


#: rl-zoo3's run folder name, ``<env id>_<N>``
_ZOO_RUN = re.compile(r"(.+)_([0-9]+)")


def _sub_folders(folder: str) -> list[str]:
    return [os.path.join(folder, d) for d in sorted(os.listdir(folder)) if os.path.isdir(os.path.join(folder, d))]


def _zoo_config(run_dir: str, env_id: str) -> str | None:
    """:return: the text of rl-zoo3's ``<run>/<env id>/config.yml`` (the run's hyperparameters), or None."""
    path = os.path.join(run_dir, env_id, "config.yml")
    if not os.path.isfile(path):
        return None
    with open(path, encoding="utf-8", errors="replace") as file:
        return file.read()


def group_runs(method: str, run_dirs: Sequence[str]) -> dict[str, list[str]]:
    """
    Group the run folders of one method into seeds of the same experiment.

    :param method: The method's label
    :param run_dirs: Its run folders
    :return: label -> run folders: ``method`` for plain seed folders; rl-zoo3's ``<env>_<N>`` folders by env
        (``method/<env>``) and by saved configuration (``method/<env> [config k]`` when they differ)
    """
    plain: list[str] = []
    zoo: dict[str, dict[str | None, list[str]]] = {}  # env id -> config text -> runs
    for run_dir in run_dirs:
        match = _ZOO_RUN.fullmatch(os.path.basename(os.path.normpath(run_dir)))
        if match is None or not os.path.isdir(os.path.join(run_dir, match.group(1))):
            plain.append(run_dir)
        else:
            zoo.setdefault(match.group(1), {}).setdefault(_zoo_config(run_dir, match.group(1)), []).append(run_dir)
    out: dict[str, list[str]] = {method: plain} if plain else {}
    for env_id, by_config in zoo.items():
        for k, dirs in enumerate(by_config.values()):
            out[f"{method}/{env_id}" + (f" [config {k + 1}]" if len(by_config) > 1 else "")] = dirs
    return out


#: what each source of :func:`curve_source` measures: evaluation episodes, or the training episodes themselves
EVALUATION, TRAINING = "evaluation episodes", "training rollouts"


def curve_source(run_dir: str, metric: str = "success", source: str = "auto", window: int = 20) -> tuple[str, str]:
    """
    Which file and column :func:`load_curve` reads, and which episodes they count.

    :param run_dir: A seed folder
    :param metric: ``"success"`` or ``"reward"``
    :param source: See :func:`load_curve`
    :param window: Moving-average window of monitor curves
    :return: ``(episodes, description)``: :data:`EVALUATION` or :data:`TRAINING`, and e.g.
        ``"progress.csv rollout/success_rate (SB3's mean over the last 100 training episodes)"``
    """
    return _read_curve(run_dir, metric, source, window)[2:]


def load_curve(run_dir: str, metric: str = "success", source: str = "auto", window: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """
    Read one run's learning curve (see the module docstring for the sources and their order; :func:`curve_source`
    says which one was read).

    :param run_dir: A seed folder
    :param metric: ``"success"`` (success rate) or ``"reward"`` (episode return)
    :param source: ``"auto"`` (first found), ``"evaluations"``, ``"progress"`` or ``"monitor"``
    :param window: Moving-average window (episodes) of monitor curves
    :return: frames and values, both ``(n,)``
    """
    x, y, _, _ = _read_curve(run_dir, metric, source, window)
    return x, y


def _read_curve(run_dir: str, metric: str, source: str, window: int) -> tuple[np.ndarray, np.ndarray, str, str]:
    """:func:`load_curve`'s frames and values, and :func:`curve_source`'s episodes and description."""
    check_choice("metric", metric, METRICS)
    check_choice("source", source, SOURCES)
    if not os.path.isdir(run_dir):
        raise FileNotFoundError(f"run_dir: {run_dir!r} is not a folder")
    if source in ("auto", "evaluations"):
        for file in _find(run_dir, "evaluations.npz"):
            with np.load(file) as data:
                key = "successes" if metric == "success" else "results"
                if key in data.files and len(data[key]) > 0 and np.size(data[key][0]) > 0:
                    n = np.shape(data[key])[1] if np.ndim(data[key]) > 1 else 1
                    what = f"evaluations.npz {key} (EvalCallback, {n} episode{'s' if n != 1 else ''} per evaluation)"
                    values = data[key].reshape(len(data[key]), -1).mean(1)
                    return data["timesteps"].astype(np.float64), values, EVALUATION, what
    if source in ("auto", "progress"):
        columns = (
            ("eval/success_rate", "rollout/success_rate")
            if metric == "success"
            else ("eval/mean_reward", "rollout/ep_rew_mean")
        )
        for file in _find(run_dir, "progress.csv"):
            progress = read_progress(file)
            for column in columns:
                if column in progress and "time/total_timesteps" in progress:
                    x, y = progress["time/total_timesteps"], progress[column]
                    valid = ~(np.isnan(x) | np.isnan(y))
                    if valid.any():
                        if column.startswith("eval/"):
                            return x[valid], y[valid], EVALUATION, f"progress.csv {column} (EvalCallback)"
                        what = f"progress.csv {column} (SB3's mean over the last 100 training episodes)"
                        return x[valid], y[valid], TRAINING, what
    if source in ("auto", "monitor") and _find(run_dir, "*monitor.csv"):
        folder = sorted({os.path.dirname(f) for f in _find(run_dir, "*monitor.csv")})[0]
        monitor = read_monitor(folder)
        column = "is_success" if metric == "success" else "r"
        if column not in monitor:
            raise ValueError(f"{folder}: monitor.csv has no is_success column (Monitor(info_keywords=('is_success',)))")
        x, y = np.cumsum(monitor["l"]), monitor[column]
        what = f"monitor.csv {column} per training episode"
        if len(x) >= window > 1:  # moving average over the last `window` episodes (SB3's results_plotter)
            x, y = window_func(x, y, window, np.mean)
            what += f", moving average over {window} episodes"
        return x, y, TRAINING, what
    raise FileNotFoundError(f"run_dir: no {metric} curve in {run_dir!r} (source={source!r})")


def learning_curves(
    root: str,
    metric: str = "success",
    source: str = "auto",
    methods: Sequence[str] | None = None,
    n_points: int = 100,
    window: int = 20,
) -> dict[str, dict[str, np.ndarray]]:
    """
    Mean and 95% band over seeds of every method under ``root`` (``ROOT/<method>/<seed>/``); a single run's folder
    (one that holds a curve source itself) gives one method of one seed.

    :param root: The root folder
    :param metric: ``"success"`` or ``"reward"``
    :param source: See :func:`load_curve`
    :param methods: Methods to read (default: every sub-folder with at least one readable seed)
    :param n_points: Size of the common grid of frames
    :param window: Moving-average window of monitor curves
    :return: method -> ``frames``, ``mean``, ``low``, ``high`` (``(n_points,)``), ``n_seeds`` and, as 0-d string
        arrays, ``episodes`` (:data:`EVALUATION` or :data:`TRAINING`; both, joined by " and ", when the seeds differ)
        and ``source`` (:func:`curve_source`'s descriptions, joined by "; "). With one seed ``low == high == mean``:
        no band
    """
    if not os.path.isdir(root):
        raise FileNotFoundError(f"root: {root!r} is not a folder")
    check_int("n_points", n_points, minimum=2)
    groups: dict[str, list[str]] = {}
    children = _sub_folders(root)
    if methods is None and not is_runs_root(root) and any(_ZOO_RUN.fullmatch(os.path.basename(c)) for c in children):
        groups.update(group_runs(os.path.basename(os.path.normpath(root)), [c for c in children if has_curve(c)]))
    elif methods is None and not is_runs_root(root) and has_curve(root):
        groups[os.path.basename(os.path.normpath(root))] = [root]  # a single run: one method, one seed
    else:
        names = [os.path.basename(c) for c in children] if methods is None else methods
        for method in names:
            folder = os.path.join(root, method)
            if not os.path.isdir(folder):
                raise FileNotFoundError(f"methods: {method!r} is not a folder of {root!r}")
            groups.update(group_runs(method, _sub_folders(folder)))
    out = {}
    for method, run_dirs in groups.items():
        read = []
        for run_dir in run_dirs:
            try:
                read.append(_read_curve(run_dir, metric, source, window))
            except (FileNotFoundError, ValueError):
                if methods is not None:
                    raise
        read = [r for r in read if len(r[0]) > 0]
        if not read:
            continue
        curves = [(x, y) for x, y, _, _ in read]
        episodes = " and ".join(dict.fromkeys(r[2] for r in read))
        sources = "; ".join(dict.fromkeys(r[3] for r in read))
        start, stop = max(x[0] for x, _ in curves), min(x[-1] for x, _ in curves)
        frames = np.linspace(start, stop, n_points) if stop > start else np.array([start, start])
        values = np.stack([np.interp(frames, x, y) for x, y in curves])
        mean = values.mean(0)
        half = Z_95 * values.std(0, ddof=1) / np.sqrt(len(curves)) if len(curves) > 1 else np.zeros_like(mean)
        out[method] = dict(
            frames=frames,
            mean=mean,
            low=mean - half,
            high=mean + half,
            n_seeds=np.array(len(curves)),
            episodes=np.array(episodes),
            source=np.array(sources),
        )
    if not out:
        raise FileNotFoundError(f"root: no method folder with a readable {metric} curve in {root!r} (ROOT/<method>/<seed>/)")
    return out


__all__ = [
    "CURVE_FILES",
    "EVALUATION",
    "METRICS",
    "SOURCES",
    "TRAINING",
    "curve_source",
    "group_runs",
    "has_curve",
    "is_runs_root",
    "learning_curves",
    "load_curve",
    "read_monitor",
    "read_progress",
]
