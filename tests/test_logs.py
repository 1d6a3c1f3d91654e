"""sb3_primitives.analysis.logs on small hand-written run folders: known numbers in, known curves out (runs: test_plots)."""

import json
import os

import numpy as np
import pytest

from sb3_primitives.analysis.logs import (
    EVALUATION,
    TRAINING,
    curve_source,
    has_curve,
    is_runs_root,
    learning_curves,
    load_curve,
    read_monitor,
    read_progress,
)


def write_progress(folder, rows):
    os.makedirs(folder, exist_ok=True)
    columns = list(rows[0])
    with open(os.path.join(folder, "progress.csv"), "w", encoding="utf-8") as file:
        file.write(",".join(columns) + "\n")
        for row in rows:
            file.write(",".join("" if row[c] is None else str(row[c]) for c in columns) + "\n")


def write_monitor(folder, name, t_start, episodes, success=True):
    """``episodes``: (return, length, time, is_success) rows, as SB3's Monitor writes them."""
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, f"{name}.monitor.csv"), "w", encoding="utf-8") as file:
        file.write("#" + json.dumps({"t_start": t_start, "env_id": "x"}) + "\n")
        file.write("r,l,t,is_success\n" if success else "r,l,t\n")
        for r, length, t, ok in episodes:
            file.write(f"{r},{length},{t},{ok}\n" if success else f"{r},{length},{t}\n")


def test_read_progress_and_monitor(tmp_path):
    write_progress(
        str(tmp_path),
        [
            {"time/total_timesteps": 10, "rollout/success_rate": 0.5, "eval/mean_reward": None},
            {"time/total_timesteps": 20, "rollout/success_rate": None, "eval/mean_reward": 2.0},
        ],
    )
    progress = read_progress(str(tmp_path / "progress.csv"))
    np.testing.assert_array_equal(progress["time/total_timesteps"], [10, 20])
    np.testing.assert_array_equal(progress["rollout/success_rate"], [0.5, np.nan])
    np.testing.assert_array_equal(progress["eval/mean_reward"], [np.nan, 2.0])
    # two envs' files, merged in the order the episodes ended (t + t_start); True / False read as 1 / 0
    write_monitor(str(tmp_path), "0", 100.0, [(1.0, 5, 1.0, True), (0.0, 7, 4.0, False)])
    write_monitor(str(tmp_path), "1", 102.0, [(2.0, 3, 0.5, False)])
    monitor = read_monitor(str(tmp_path))
    np.testing.assert_array_equal(monitor["t"], [101.0, 102.5, 104.0])
    np.testing.assert_array_equal(monitor["r"], [1.0, 2.0, 0.0])
    np.testing.assert_array_equal(monitor["l"], [5, 3, 7])
    np.testing.assert_array_equal(monitor["is_success"], [1.0, 0.0, 0.0])
    empty = tmp_path / "empty"
    empty.mkdir()
    assert sorted(read_monitor(str(empty))) == ["l", "r", "t"]


def test_load_curve_sources(tmp_path):
    run = str(tmp_path / "run")
    write_monitor(run, "0", 0.0, [(float(i), 10, float(i), i % 2 == 0) for i in range(6)])
    assert has_curve(run) and not is_runs_root(str(tmp_path))
    x, y = load_curve(run, window=2)  # monitor only: moving average over 2 episodes against cumulated lengths
    np.testing.assert_array_equal(x, [20, 30, 40, 50, 60])
    np.testing.assert_array_equal(y, [0.5] * 5)
    expected = "monitor.csv is_success per training episode, moving average over 2 episodes"
    assert curve_source(run, window=2) == (TRAINING, expected)
    x, y = load_curve(run, metric="reward", window=1)
    np.testing.assert_array_equal(x, [10, 20, 30, 40, 50, 60])
    np.testing.assert_array_equal(y, np.arange(6.0))
    # progress.csv comes before the monitor files: eval/success_rate first, NaN rows dropped
    write_progress(
        run,
        [
            {"time/total_timesteps": 10, "eval/success_rate": None, "rollout/success_rate": 0.1},
            {"time/total_timesteps": 20, "eval/success_rate": 0.75, "rollout/success_rate": 0.2},
        ],
    )
    x, y = load_curve(run)
    np.testing.assert_array_equal(x, [20])
    np.testing.assert_array_equal(y, [0.75])
    assert curve_source(run) == (EVALUATION, "progress.csv eval/success_rate (EvalCallback)")
    assert curve_source(run, metric="reward") == (TRAINING, "monitor.csv r per training episode")  # no reward column
    # evaluations.npz comes first: successes averaged over the evaluation episodes
    np.savez(
        os.path.join(run, "evaluations.npz"),
        timesteps=np.array([5, 15]),
        results=np.array([[1.0, 3.0], [2.0, 2.0]]),
        successes=np.array([[1.0, 0.0], [1.0, 1.0]]),
    )
    x, y = load_curve(run)
    assert curve_source(run) == (EVALUATION, "evaluations.npz successes (EvalCallback, 2 episodes per evaluation)")
    np.testing.assert_array_equal(x, [5, 15])
    np.testing.assert_array_equal(y, [0.5, 1.0])
    np.testing.assert_array_equal(load_curve(run, metric="reward")[1], [2.0, 2.0])
    np.testing.assert_array_equal(load_curve(run, source="progress")[1], [0.75])
    with pytest.raises(ValueError, match="metric must be one of"):
        load_curve(run, metric="return")
    with pytest.raises(ValueError, match="source must be one of"):
        load_curve(run, source="tensorboard")
    no_success = str(tmp_path / "no_success")
    write_monitor(no_success, "0", 0.0, [(1.0, 10, 1.0, None)], success=False)
    with pytest.raises(ValueError, match="no is_success column"):
        load_curve(no_success)
    with pytest.raises(FileNotFoundError, match="no success curve"):
        load_curve(no_success, source="progress")


def test_learning_curves_mean_and_band(tmp_path):
    root = tmp_path / "runs"
    for seed, slope in enumerate((1.0, 2.0, 3.0)):  # three seeds of y = slope * x / 100, frames 0..100 and 0..120
        stop = 100 if seed == 0 else 120
        write_progress(
            str(root / "a" / str(seed)),
            [{"time/total_timesteps": t, "rollout/success_rate": slope * t / 100} for t in range(0, stop + 1, 20)],
        )
    write_progress(str(root / "b" / "0"), [{"time/total_timesteps": t, "rollout/success_rate": 0.5} for t in (0, 50)])
    (root / "c" / "0").mkdir(parents=True)  # no curve: left out
    assert is_runs_root(str(root)) and not has_curve(str(root / "c"))
    curves = learning_curves(str(root), n_points=6)
    assert list(curves) == ["a", "b"]
    a = curves["a"]
    np.testing.assert_allclose(a["frames"], [0, 20, 40, 60, 80, 100])  # the range every seed covers
    np.testing.assert_allclose(a["mean"], 2.0 * a["frames"] / 100)
    half = 1.959963984540054 * (a["frames"] / 100) / np.sqrt(3)  # std over seeds of slope * x is x (ddof=1)
    np.testing.assert_allclose(a["high"] - a["mean"], half, atol=1e-12)
    np.testing.assert_allclose(a["mean"] - a["low"], half, atol=1e-12)
    assert int(a["n_seeds"]) == 3 and int(curves["b"]["n_seeds"]) == 1
    np.testing.assert_array_equal(curves["b"]["low"], curves["b"]["high"])  # one seed: no band
    assert str(a["episodes"]) == TRAINING and str(a["source"]).startswith("progress.csv rollout/success_rate")
    single = learning_curves(str(root / "a" / "1"), n_points=3)  # a run's own folder
    assert list(single) == ["1"]
    np.testing.assert_allclose(single["1"]["mean"], [0.0, 1.2, 2.4])
    with pytest.raises(FileNotFoundError, match="no success curve"):
        learning_curves(str(root), methods=["c"])
    with pytest.raises(FileNotFoundError, match="'d' is not a folder"):
        learning_curves(str(root), methods=["d"])
    with pytest.raises(ValueError, match="n_points must be an integer >= 2"):
        learning_curves(str(root), n_points=1)


def test_zoo_runs_are_grouped_by_env_and_config(tmp_path):
    """rl-zoo3's <algo>/<env>_<N>/ folders: seeds of one experiment only when env and saved hyperparameters agree."""
    root = tmp_path / "logs"
    runs = {"A-v0_1": "lr: 1", "A-v0_2": "lr: 1", "A-v0_3": "lr: 2", "B-v0_1": "lr: 1"}
    for name, config in runs.items():
        run = root / "algo" / name
        write_progress(str(run), [{"time/total_timesteps": t, "rollout/success_rate": 0.5} for t in (0, 10)])
        (run / name.rsplit("_", 1)[0]).mkdir()
        (run / name.rsplit("_", 1)[0] / "config.yml").write_text(config)
    expected = {"algo/A-v0 [config 1]": 2, "algo/A-v0 [config 2]": 1, "algo/B-v0": 1}
    for folder in (root, root / "algo"):  # rl-zoo3's log folder, or one algorithm's folder in it
        curves = learning_curves(str(folder), n_points=3)
        assert {label: int(c["n_seeds"]) for label, c in curves.items()} == expected
    single = learning_curves(str(root / "algo" / "A-v0_3"), n_points=3)  # one run folder: one curve
    assert list(single) == ["A-v0_3"]
