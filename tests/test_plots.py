"""Every plot writes a non-empty PNG of the expected size from the logs of a real short run; the numbers behind them."""

import argparse
import dataclasses
import os

import imageio.v3 as iio
import numpy as np
import pytest
import stable_baselines3 as sb3
import torch as th
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

import sb3_primitives
import sb3_primitives.analysis.logs
import sb3_primitives.analysis.plots
import sb3_primitives.analysis.usage
from sb3_primitives.analysis.callbacks import PrimitiveUsageCallback
from sb3_primitives.analysis.logs import learning_curves, load_curve
from sb3_primitives.analysis.plots import (
    embed_2d,
    episode_to_show,
    information_over_training,
    plot_embedding,
    plot_episode_activation,
    plot_information_over_training,
    plot_learning_curves,
    plot_spatial_usage,
    plot_usage_over_training,
    plot_usage_per_task,
    primitive_colors,
)
from sb3_primitives.analysis.usage import evaluate_usage, load_usage, spatial_usage, task_boundaries, usage_per_task

K = 3
RUN_KWARGS = dict(n_steps=32, batch_size=64, n_epochs=1, learning_rate=3e-3)
POLICY_KWARGS = dict(n_primitives=K, latent_dim=4, net_arch=[16])
ENV_KWARGS = dict(max_steps=20)  # short episodes: many monitor rows in a few hundred steps


@pytest.fixture
def figures(monkeypatch):
    """The matplotlib figures the plots save (to look at their titles, legends and artists), in order."""
    saved = []
    save = sb3_primitives.analysis.figures.save_figure
    monkeypatch.setattr(
        sb3_primitives.analysis.figures, "save_figure", lambda fig, path, dpi: (saved.append(fig), save(fig, path, dpi))[1]
    )
    return saved


def png_shape(path):
    assert os.path.getsize(path) > 0
    return iio.imread(path).shape


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A continual run (v0 then v1), its evaluation, and ROOT/<method>/<seed>/ runs of two methods, two seeds."""
    th.set_num_threads(1)
    root = tmp_path_factory.mktemp("plots")
    log_dir = str(root / "continual")
    usage = PrimitiveUsageCallback(log_dir=log_dir)
    model = None
    for version, env_id in (("v0", "Primitives-FourRooms2Goals-v0"), ("v1", "Primitives-FourRooms4Goals-v0")):
        env = make_vec_env(env_id, n_envs=2, seed=0, env_kwargs=ENV_KWARGS)
        if model is None:
            model = sb3_primitives.PPO("MlpPolicy", env, policy_kwargs=POLICY_KWARGS, seed=0, **RUN_KWARGS)
        else:
            model.set_env(env)
        usage.task = version
        model.learn(3 * 64, callback=usage, reset_num_timesteps=False)
    eval_env = make_vec_env("Primitives-FourRooms4Goals-v0", n_envs=2, seed=1, env_kwargs=ENV_KWARGS)
    evaluation = evaluate_usage(model, eval_env, 6)
    evaluation.save(os.path.join(log_dir, "usage_eval.npz"))

    runs = root / "runs"
    for method in ("primitives", "ppo"):
        for seed in (0, 1):
            run_dir = str(runs / method / str(seed))
            env = make_vec_env(
                "Primitives-FourRooms2Goals-v0",
                n_envs=2,
                seed=seed,
                env_kwargs=ENV_KWARGS,
                monitor_dir=run_dir,
                monitor_kwargs=dict(info_keywords=("is_success",)),
            )
            if method == "primitives":
                run = sb3_primitives.PPO("MlpPolicy", env, policy_kwargs=POLICY_KWARGS, seed=seed, **RUN_KWARGS)
            else:
                run = sb3.PPO("MlpPolicy", env, policy_kwargs=dict(net_arch=[16]), seed=seed, **RUN_KWARGS)
            run.set_logger(configure(run_dir, ["csv"]))
            eval_env = make_vec_env("Primitives-FourRooms2Goals-v0", n_envs=1, seed=seed + 10, env_kwargs=ENV_KWARGS)
            callback = EvalCallback(eval_env, n_eval_episodes=2, eval_freq=64, log_path=run_dir, verbose=0)
            run.learn(6 * 64, callback=callback)
    return dict(log_dir=log_dir, evaluation=evaluation, runs=str(runs), model=model)


def test_usage_over_training(logs, tmp_path, figures):
    # v0: rollouts ending at 64, 128, 192 frames; v1: 256, 320, 384
    assert task_boundaries(logs["log_dir"]) == [(64.0, "v0"), (224.0, "v1")]
    path = plot_usage_over_training(logs["log_dir"], str(tmp_path / "a.png"), figsize=(6, 3.5), dpi=100)
    assert png_shape(path) == (350, 600, 4)
    assert figures[-1].axes[0].get_title() == "primitive usage over training (training rollouts)"
    path = plot_usage_over_training(
        logs["log_dir"], str(tmp_path / "b.png"), key="info_cost", task="v1", figsize=(4, 3), dpi=50
    )
    assert png_shape(path) == (150, 200, 4)
    with pytest.raises(ValueError, match=r"no record with phase='eval'"):
        plot_usage_over_training(logs["log_dir"], str(tmp_path / "c.png"), phase="eval")
    with pytest.raises(ValueError, match="key must be one of"):
        plot_usage_over_training(logs["log_dir"], str(tmp_path / "c.png"), key="usages")


@pytest.mark.parametrize("key", ["usage", "info_cost"])
def test_usage_over_training_with_one_record_is_not_empty(tmp_path, figures, key):
    """A run shorter than the evaluation frequency has one phase='eval' record: a stacked bar, the title saying so
    (a stack plot of one point is empty axes)."""
    record = dict(phase="eval", timesteps=8192, task=None, n_steps=100, n_primitives=3, usage=[0.2, 0.3, 0.5],
                  alpha=[0.3, 0.3, 0.4], info_cost=[0.1, 0.2, 0.3])  # fmt: skip
    path = plot_usage_over_training([record], str(tmp_path / "one.png"), key=key, phase="eval")
    assert png_shape(path) == (350, 600, 4)
    (ax,) = figures[0].axes
    assert ax.get_title().endswith("(evaluation episodes): one record, at 8192 frames")
    heights = [patch.get_height() for patch in ax.patches]
    np.testing.assert_allclose(heights, record[key])


def test_usage_per_task(logs, tmp_path):
    records = load_usage(logs["log_dir"])
    per_task = usage_per_task(records)
    assert list(per_task) == ["v0", "v1"]
    v1 = [r for r in records if r["task"] == "v1"]
    expected = np.average([r["usage"] for r in v1], axis=0, weights=[r["n_steps"] for r in v1])
    np.testing.assert_allclose(per_task["v1"], expected)
    np.testing.assert_allclose(usage_per_task(records, last=1)["v0"], [r for r in records if r["task"] == "v0"][-1]["usage"])
    assert all(v.sum() == pytest.approx(1.0) for v in per_task.values())
    path = plot_usage_per_task(records, str(tmp_path / "bars.png"), figsize=(5, 3), dpi=80)
    assert png_shape(path) == (240, 400, 4)


def test_spatial_usage(logs, tmp_path):
    evaluation = logs["evaluation"]
    counts, walls = spatial_usage(evaluation)
    assert counts.shape == (13, 13, K) and counts.sum() == len(evaluation.chosen)
    assert not (counts.sum(-1) > 0)[walls].any()  # nobody acts inside a wall
    row, col = evaluation.positions[0]
    assert counts[row, col, evaluation.chosen[0]] >= 1
    path = plot_spatial_usage(os.path.join(logs["log_dir"], "usage_eval.npz"), str(tmp_path / "map.png"), figsize=(4, 4))
    assert png_shape(path) == (400, 400, 4)


def test_embedding(logs, tmp_path):
    rng = np.random.default_rng(0)
    points = rng.normal(size=(50, 2)) @ np.array([[3.0, 1.0], [0.0, 0.5]])
    coords = embed_2d(points)  # PCA of 2-D data is a rotation: distances are kept
    np.testing.assert_allclose(np.linalg.norm(coords[0] - coords[1]), np.linalg.norm(points[0] - points[1]))
    assert coords[:, 0].var() >= coords[:, 1].var()
    line = np.outer(np.arange(10.0), [1.0, 2.0, 3.0])
    np.testing.assert_allclose(embed_2d(line)[:, 1], 0, atol=1e-9)
    try:
        import sklearn  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="scikit-learn"):
            embed_2d(points, method="tsne")
    path = plot_embedding(logs["evaluation"], str(tmp_path / "emb.png"), figsize=(9, 3), dpi=60)
    assert png_shape(path) == (180, 540, 4)
    path = plot_embedding(logs["evaluation"], str(tmp_path / "emb1.png"), kinds=["actions"], dpi=50)
    assert png_shape(path) == (170, 230, 4)  # default figsize (3.2 * 1 + 1.4, 3.4)
    with pytest.raises(ValueError, match="kinds must be"):
        plot_embedding(logs["evaluation"], str(tmp_path / "x.png"), kinds=["rewards"])


def test_learning_curves(logs, tmp_path):
    run_dir = os.path.join(logs["runs"], "primitives", "0")
    x_eval, y_eval = load_curve(run_dir, source="evaluations")
    np.testing.assert_array_equal(x_eval, np.load(os.path.join(run_dir, "evaluations.npz"))["timesteps"])
    assert ((y_eval >= 0) & (y_eval <= 1)).all()
    x_prog, y_prog = load_curve(run_dir, metric="reward", source="progress")  # eval/mean_reward, from the eval rows
    np.testing.assert_array_equal(x_prog, x_eval)
    np.testing.assert_allclose(y_prog, load_curve(run_dir, metric="reward", source="evaluations")[1])
    x_mon, y_mon = load_curve(run_dir, source="monitor", window=5)
    assert x_mon[-1] <= 6 * 64 and np.isin(y_mon * 5, np.arange(6)).all()  # moving average of 0/1 over 5 episodes
    curves = learning_curves(logs["runs"], source="monitor", window=5, n_points=30)
    assert set(curves) == {"primitives", "ppo"}
    for c in curves.values():
        assert int(c["n_seeds"]) == 2 and c["frames"].shape == (30,)
        assert (c["low"] <= c["mean"] + 1e-12).all() and (c["mean"] <= c["high"] + 1e-12).all()
    path = plot_learning_curves(logs["runs"], str(tmp_path / "curves.png"), figsize=(5, 3), dpi=100)
    assert png_shape(path) == (300, 500, 4)
    single = learning_curves(run_dir, n_points=10)  # a run's own folder: one method of one seed
    assert list(single) == ["0"] and int(single["0"]["n_seeds"]) == 1
    with pytest.raises(FileNotFoundError, match="no method folder"):
        learning_curves(str(tmp_path))


def test_cli_plots_every_figure(logs, tmp_path, capsys):
    from sb3_primitives.cli import main
    from sb3_primitives.cli.plot import register

    parser = argparse.ArgumentParser(prog="sb3-primitives")
    register(parser.add_subparsers(dest="command"))
    out = tmp_path / "out"
    args = parser.parse_args(["plot", logs["log_dir"], "--out", str(out), "--dpi", "50"])
    assert args.func(args) == 0
    expected = ["embedding.png", "episode_activation.png", "information_over_training.png", "spatial_usage.png"]
    expected.append("usage_over_training.png")
    assert sorted(os.listdir(out)) == [*expected, "usage_per_task.png"]
    args = parser.parse_args(["plot", logs["runs"], "--out", str(out), "--metric", "reward"])
    assert args.func(args) == 0 and os.path.getsize(out / "learning_curves.png") > 0
    empty = tmp_path / "empty"
    empty.mkdir()
    args = parser.parse_args(["plot", str(empty)])
    assert args.func(args) == 1
    capsys.readouterr()
    assert main(["plot", str(tmp_path / "missing")]) == 2
    assert capsys.readouterr().err == f"sb3-primitives plot: error: log_dir: {str(tmp_path / 'missing')!r} is not a folder\n"


def test_cli_names_what_the_plots_take():
    """``sb3-primitives plot`` names the metrics, embedding methods and description without importing the plots."""
    from sb3_primitives.cli import plot

    assert plot.METRICS == sb3_primitives.analysis.logs.METRICS
    assert plot.EMBEDDING_METHODS == sb3_primitives.analysis.plots.EMBEDDING_METHODS
    summary = sb3_primitives.analysis.plots.plot_log_dir.__doc__.split(":param")[0]  # type: ignore[union-attr]
    assert plot.DESCRIPTION.split() == summary.split()


def test_colors():
    assert len(set(primitive_colors(10))) == 10 and len(primitive_colors(12)) == 12
    with pytest.raises(ValueError, match="n_primitives"):
        primitive_colors(0)


def test_old_import_paths():
    """The data functions plots.py defined before logs.py / usage.py existed still import from it, as the same objects."""
    from sb3_primitives.analysis.plots import learning_curves as old_learning_curves

    assert old_learning_curves is sb3_primitives.analysis.logs.learning_curves
    moved = dict.fromkeys(["load_curve", "read_monitor", "read_progress"], sb3_primitives.analysis.logs)
    moved.update(dict.fromkeys(["spatial_usage", "task_boundaries", "usage_per_task"], sb3_primitives.analysis.usage))
    for name, module in moved.items():
        assert name in sb3_primitives.analysis.plots.__all__
        assert getattr(sb3_primitives.analysis.plots, name) is getattr(module, name), name


def test_plot_a_cli_run_folder_every_figure(tmp_path, capsys):
    """`sb3-primitives train` writes what every figure needs; `plot` draws them from the run folder alone."""
    from sb3_primitives.cli import main

    env_id = "Primitives-FourRooms2Goals-v0"
    argv = ["train", "--algo", "primitives_ppo", "--env", env_id, "--seed", "0", "--timesteps", "256", "--log-dir",
            str(tmp_path), "--eval-freq", "128", "--eval-episodes", "2", "--n-envs", "2", "--verbose", "0",
            "n_steps=64", "batch_size=64", "n_epochs=1", "env_kwargs={'max_steps': 40}"]  # fmt: skip
    assert main(argv) == 0
    run = tmp_path / "primitives_ppo" / f"{env_id}_1"
    capsys.readouterr()
    assert main(["plot", str(run), "--out", str(tmp_path / "figs"), "--dpi", "40"]) == 0
    expected = {"usage_over_training", "usage_per_task", "usage_over_training_eval", "usage_per_task_eval",
                "information_over_training", "spatial_usage", "embedding", "episode_activation",
                "learning_curves"}  # fmt: skip
    assert {name[:-4] for name in os.listdir(tmp_path / "figs")} == expected
    assert capsys.readouterr().err == ""  # nothing missing: nothing said


def test_plot_says_what_it_cannot_draw(tmp_path, capsys):
    """A flat model's run: the learning curve (the return: CartPole reports no success) and a reason for the rest."""
    from sb3_primitives.cli import main

    argv = ["train", "--algo", "ppo", "--env", "CartPole-v1", "--seed", "0", "--timesteps", "128", "--log-dir",
            str(tmp_path), "--eval-freq", "64", "--eval-episodes", "1", "--n-envs", "2", "--verbose", "0",
            "n_steps=32", "batch_size=64"]  # fmt: skip
    assert main(argv) == 0
    run = tmp_path / "ppo" / "CartPole-v1_1"
    capsys.readouterr()
    assert main(["plot", str(run)]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip().splitlines() == [str(run / "learning_curves.png")]
    assert "learning curve: episode return (the runs report no success rate" in captured.err
    assert "no usage over training / per task: no primitive_usage.jsonl" in captured.err
    assert "no information cost / H(alpha) figure" in captured.err and "no spatial map / embedding" in captured.err
    assert main(["plot", str(run), "--metric", "success"]) == 1  # asked for success only: nothing, and why
    assert "no learning curve (try --metric reward)" in capsys.readouterr().err


def test_information_over_training_from_records_and_progress(logs, tmp_path):
    frames, costs, entropy = information_over_training(logs["log_dir"] + "/primitive_usage.jsonl")
    assert costs.shape == (len(frames), K) and entropy.shape == frames.shape
    assert ((entropy >= 0) & (entropy <= np.log(K) + 1e-6)).all()
    progress = tmp_path / "progress.csv"
    progress.write_text(
        "time/total_timesteps,primitives/info_cost_0,primitives/info_cost_1,primitives/alpha_entropy\n"
        "64,,,\n128,0.5,0.25,0.6\n"
    )
    frames, costs, entropy = information_over_training(str(progress))
    np.testing.assert_array_equal(frames, [128])
    np.testing.assert_array_equal(costs, [[0.5, 0.25]])
    path = plot_information_over_training(str(progress), str(tmp_path / "info.png"), figsize=(6, 3), dpi=50)
    assert png_shape(path) == (150, 300, 4)
    progress.write_text("time/total_timesteps,train/loss\n64,1.0\n")
    with pytest.raises(ValueError, match="no primitives/info_cost_<k>"):
        information_over_training(str(progress))


def _legend_texts(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_spatial_usage_explains_its_shading_and_marks_the_goals(logs, tmp_path, figures):
    """The shade has a colour bar (1/K: a tie .. 1), walls / unvisited cells / goals are in the legend, the goal cells
    (Four-rooms' info["goal"]) are starred, and the title says which episodes are counted."""
    evaluation = logs["evaluation"]
    plot_spatial_usage(evaluation, str(tmp_path / "map.png"))
    fig = figures[-1]
    ax, bar = fig.axes
    assert "share of the cell's steps" in bar.get_xlabel()
    assert [t.get_text() for t in bar.get_xticklabels()] == [f"1/{K} (a tie)", "1"]
    assert _legend_texts(ax) == [*(f"primitive {i}" for i in range(K)), "wall", "not visited", "goal"]
    (stars,) = ax.collections
    goals = np.unique(evaluation.goals.astype(int), axis=0)
    np.testing.assert_array_equal(stars.get_offsets(), goals[:, ::-1])  # (col, row): x is the column
    n = len(evaluation.episode_returns)
    assert f"{n} evaluation episodes, {len(evaluation.chosen)} steps" in ax.get_title()
    # goals that are not grid cells (MiniGrid's mission tokens), or none: nothing starred, no "goal" entry
    for goals in (None, np.tile(np.arange(5.0), (len(evaluation.chosen), 1))):
        plot_spatial_usage(dataclasses.replace(evaluation, goals=goals), str(tmp_path / "map2.png"))
        ax = figures[-1].axes[0]
        assert not ax.collections and "goal" not in _legend_texts(ax)


def test_embedding_labels_its_axes_and_shows_few_goals_as_bars(logs, tmp_path, figures):
    """PCA panels name the components and their share of the variance; a handful of distinct goals (Four-rooms) is
    a bar per goal of the acting primitives' shares, many goals an embedding."""
    evaluation = logs["evaluation"]
    plot_embedding(evaluation, str(tmp_path / "emb.png"))
    states, goals_ax, actions = figures[-1].axes
    for ax in (states, actions):
        assert ax.get_xlabel().startswith("PC 1 (") and "of the variance" in ax.get_xlabel()
        assert ax.get_ylabel().startswith("PC 2 (")
    goals = np.unique(evaluation.goals.astype(int), axis=0)
    assert goals_ax.get_title() == f"acting primitive per goal ({len(goals)} goals)"
    assert [t.get_text() for t in goals_ax.get_xticklabels()] == [f"({r}, {c})" for r, c in goals]
    heights = np.array([p.get_height() for p in goals_ax.patches]).reshape(K, len(goals))
    np.testing.assert_allclose(heights.sum(0), 1.0)  # each goal's steps, shared among the primitives
    first = np.all(evaluation.goals == goals[0], axis=1)
    np.testing.assert_allclose(heights[:, 0], np.bincount(evaluation.chosen[first], minlength=K) / first.sum())
    assert f"{len(evaluation.episode_returns)} evaluation episodes" in figures[-1].get_suptitle()
    # MiniGrid's goals are its missions' word ids: a bar per mission, labelled with its words
    from sb3_primitives.envs.minigrid import MISSION_VOCAB

    words = [["go", "fetch", "a", "yellow", "box"], ["get", "a", "green", "key"]]
    ids = np.array([[MISSION_VOCAB.index(w) for w in m] + [0] * (8 - len(m)) for m in words], dtype=np.float32)
    missions = ids[np.arange(len(evaluation.chosen)) % 2]
    plot_embedding(dataclasses.replace(evaluation, goals=missions), str(tmp_path / "emb3.png"), kinds=["goals"])
    (ax,) = figures[-1].axes
    assert ax.get_title() == "acting primitive per mission (2)"
    assert sorted(t.get_text() for t in ax.get_yticklabels()) == ["get a green key", "go fetch a yellow box"]
    many = np.random.default_rng(0).normal(size=(len(evaluation.chosen), 3))
    plot_embedding(dataclasses.replace(evaluation, goals=many), str(tmp_path / "emb2.png"), kinds=["goals"])
    (ax,) = figures[-1].axes
    assert ax.get_title() == "goals (PCA)" and ax.get_xlabel().startswith("PC 1 (")


def test_learning_curves_say_which_episodes_and_band_only_with_two_seeds(logs, tmp_path, figures):
    """Two seeds: a band, the title says so; one seed: no band promised nor drawn; a run without evaluations: the
    title says the curve is of the training rollouts, and a note names the file and column."""
    plot_learning_curves(logs["runs"], str(tmp_path / "two.png"))  # evaluations.npz of two seeds per method
    ax = figures[-1].axes[0]
    assert ax.get_title() == "success rate of evaluation episodes\n(mean over seeds, 95% band)"
    assert len(ax.collections) == 2  # a band per method
    assert "evaluations.npz successes (EvalCallback, 2 episodes per evaluation)" in figures[-1].texts[0].get_text()
    plot_learning_curves(os.path.join(logs["runs"], "ppo", "0"), str(tmp_path / "one.png"))
    ax = figures[-1].axes[0]
    assert ax.get_title() == "success rate of evaluation episodes\n(one seed, no band)" and not ax.collections
    assert _legend_texts(ax) == ["0 (1 seed)"]
    run = tmp_path / "rollouts"
    run.mkdir()
    (run / "progress.csv").write_text("time/total_timesteps,rollout/success_rate\n128,1.0\n256,0.5\n384,0.25\n")
    plot_learning_curves(str(run), str(tmp_path / "rollouts.png"))
    ax, note = figures[-1].axes[0], figures[-1].texts[0].get_text()
    assert ax.get_title().startswith("success rate of training rollouts")
    assert "progress.csv rollout/success_rate" in note and "the first points average the few episodes" in note


def test_episode_activation(logs, tmp_path, figures):
    """One episode's alpha, stacked, and the acting primitive; sub-task phases marked where the evaluation has them."""
    evaluation = logs["evaluation"]
    assert evaluation.task_phases is None  # Four-rooms has no door
    first = int(np.flatnonzero(np.nan_to_num(evaluation.successes) > 0)[0]) if np.nansum(evaluation.successes) else 0
    assert episode_to_show(evaluation) == first
    path = plot_episode_activation(evaluation, str(tmp_path / "episode.png"), episode=1, dpi=40)
    assert png_shape(path)[:2] == (128, 280)  # 7 x 3.2 inches at 40 dpi
    ax, strip = figures[-1].axes[:2]
    assert f"episode 1 of {len(evaluation.episode_returns)}" in ax.get_title()
    assert f"({evaluation.episode_lengths[1]} steps" in ax.get_title()
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [f"primitive {i}" for i in range(K)]
    acted = evaluation.chosen[evaluation.episode == 1]
    np.testing.assert_allclose(strip.images[0].get_array()[0], np.array(primitive_colors(K))[acted])  # who acted, in order
    with pytest.raises(ValueError, match="episode must be below the number of episodes"):
        plot_episode_activation(evaluation, str(tmp_path / "bad.png"), episode=len(evaluation.episode_returns))
    # hand-made phases: key not carried for 3 steps of episode 0, carried for 2, then the door open
    steps = int(evaluation.episode_lengths[0])
    phases = np.zeros(len(evaluation.chosen), dtype=np.int64)
    phases[np.flatnonzero(evaluation.episode == 0)[3:5]] = 1
    phases[np.flatnonzero(evaluation.episode == 0)[5:]] = 2
    phased = dataclasses.replace(evaluation, task_phases=phases, successes=np.full_like(evaluation.successes, np.nan))
    assert episode_to_show(phased) == 0  # no success: the first episode that reaches the furthest phase
    plot_episode_activation(phased, str(tmp_path / "phases.png"), dpi=40)
    ax, strip = figures[-1].axes[:2]
    rows = strip.images[0].get_array()  # (2, steps, 3): who acted, then the phase's grey
    np.testing.assert_allclose(rows[1, :, 0], np.array([0.85, 0.55, 0.25])[phases[evaluation.episode == 0]])
    assert [t.get_text() for t in strip.get_legend().get_texts()] == [
        "key not carried, door locked",
        "key carried, door locked",
        "door open",
    ]
    assert [line.get_xdata()[0] for line in ax.lines] == [x for x in (3, 5) if x < steps]  # the phase changes
    assert "success" not in ax.get_title()
