"""The experiment harness (sb3_primitives.experiments): resume, backends, aggregation, bad arguments, the CLI."""

import io
import json
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th

from sb3_primitives.cli import main
from sb3_primitives.common.checks import OptionError
from sb3_primitives.experiments import (
    Phase,
    Protocol,
    RunSpec,
    get_experiment,
    make_specs,
    run_all,
    run_one,
    run_status,
    runner,
    stats,
)
from sb3_primitives.experiments.definitions import check_methods
from sb3_primitives.experiments.report import frames_claim, load_runs, summarise, verdict, write_report

#: tiny: 20-step episodes, 2 chunks per phase, 4 evaluation episodes over 2 envs
TINY = Protocol(budget=128, eval_freq=64, n_eval_episodes=4, n_eval_envs=2, env_kwargs=dict(max_steps=20))
RESULT_FILES = ("config.json", "curve.csv", "result.json", "state.json")


def parameters(path: Path) -> dict:
    with zipfile.ZipFile(path) as archive, archive.open("policy.pth") as file:
        return th.load(io.BytesIO(file.read()), map_location="cpu")


def same_files(a: Path, b: Path) -> None:
    for name in RESULT_FILES:
        assert (a / name).read_text() == (b / name).read_text(), name
    for final in sorted((a / "checkpoints").glob("final_*.zip")):  # and the same trained models
        left, right = parameters(final), parameters(b / "checkpoints" / final.name)
        assert left.keys() == right.keys() and all(th.equal(left[k], right[k]) for k in left), final.name


class Interrupt(Exception):
    pass


def test_resume_skips_finished_and_continues_interrupted(tmp_path):
    spec = RunSpec(get_experiment("fourrooms_continual"), "primitives", 0, TINY)
    whole = run_one(spec, tmp_path / "whole")
    assert [p["name"] for p in whole["phases"]] == ["2goals", "4goals", "8goals"]
    assert [p["threshold"] for p in whole["phases"]] == [1.0, 1.0, 0.6]
    assert all(p["frames"] >= 128 or p["reached"] for p in whole["phases"])
    models = spec.folder(tmp_path / "whole") / "checkpoints"
    start, end = parameters(models / "final_2goals.zip"), parameters(models / "final_8goals.zip")
    assert any(not th.equal(start[k], end[k]) for k in start)  # it trained

    # interrupted after its third checkpoint (inside the second phase): the state is kept, no result yet
    count = [0]

    def stop(state):
        count[0] += 1
        if count[0] == 3:
            raise Interrupt

    with pytest.raises(Interrupt):
        run_one(spec, tmp_path / "cut", on_checkpoint=stop)
    folder = spec.folder(tmp_path / "cut")
    assert run_status(spec, tmp_path / "cut") == "interrupted" and not (folder / "result.json").exists()
    state = json.loads((folder / "state.json").read_text())
    assert state["phase"] == 1 and len(state["phases"]) == 1
    assert sorted(p.name for p in (folder / "checkpoints").iterdir()) == ["final_2goals.zip", f"p1_c{state['chunk']}.zip"]

    # the rerun continues from the checkpoint and gives the uninterrupted run's files
    [outcome] = run_all([spec], tmp_path / "cut")
    assert outcome["status"] == "finished" and outcome["before"] == "interrupted"
    same_files(spec.folder(tmp_path / "whole"), folder)
    assert json.loads((folder / "timing.json").read_text())["restarts"] == 1

    # a finished run is skipped (its files untouched); another configuration in its folder is refused
    mtime = (folder / "result.json").stat().st_mtime_ns
    [outcome] = run_all([spec], tmp_path / "cut")
    assert outcome["status"] == "skipped" and (folder / "result.json").stat().st_mtime_ns == mtime
    other = RunSpec(spec.experiment, "primitives", 0, Protocol(**{**TINY.__dict__, "budget": 64}))
    with pytest.raises(runner.ConfigMismatch, match=r"another configuration.*protocol"):
        run_one(other, tmp_path / "cut")


def test_crash_of_one_run_loses_nothing_else(tmp_path, monkeypatch):
    specs = make_specs("bandits", ["primitives"], [0, 1], TINY)
    enter = runner._enter_phase

    def failing(spec, *args):
        if spec.seed == 1:
            raise RuntimeError("boom")
        return enter(spec, *args)

    monkeypatch.setattr(runner, "_enter_phase", failing)
    outcomes = run_all(specs, tmp_path)
    assert [o["status"] for o in outcomes] == ["finished", "failed"]
    assert "boom" in outcomes[1]["error"] and "RuntimeError: boom" in (specs[1].folder(tmp_path) / "error.txt").read_text()
    monkeypatch.setattr(runner, "_enter_phase", enter)
    outcomes = run_all(specs, tmp_path)
    assert [o["status"] for o in outcomes] == ["skipped", "finished"]
    assert not (specs[1].folder(tmp_path) / "error.txt").exists()


def test_ray_and_local_backends_give_the_same_files(tmp_path):
    ray = pytest.importorskip("ray")  # the optional extra sb3-primitives[ray] (part of [all])
    specs = make_specs("bandits", ["primitives", "flat_transfer"], [3], TINY)
    run_all(specs, tmp_path / "local", n_jobs=2)  # a process pool
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        outcomes = run_all(specs, tmp_path / "ray", backend="ray")
    finally:
        ray.shutdown()
    assert [o["status"] for o in outcomes] == ["finished", "finished"]
    for spec in specs:
        same_files(spec.folder(tmp_path / "local"), spec.folder(tmp_path / "ray"))


def test_stats_hand_checked():
    assert stats.iqm(np.arange(1, 9) / 10) == pytest.approx(0.45)  # 8 values: 2 cut each end, mean(.3 .4 .5 .6)
    assert stats.iqm([0.0, 0.5, 0.6, 0.7, 1.0]) == pytest.approx(0.6)  # 5 values: 1 cut each end
    assert stats.iqm([[0.0, 0.9], [0.2, 0.4], [0.3, 1.0], [0.1, 0.5]]) == pytest.approx(0.35)  # mean(.2 .3 .4 .5)
    assert stats.median([[0.0, 0.9], [0.2, 0.4], [0.3, 1.0]]) == pytest.approx(0.35)
    # P(X > Y) + P(X = Y) / 2 over pairs: task 1: (0.5 + 2 + 2) / 6 = 0.75; task 2: 0; mean 0.375
    x, y = [[0.5, 0.0], [0.8, 0.0], [0.9, 0.0]], [[0.5, 1.0], [0.6, 1.0]]
    assert stats.probability_of_improvement(x, y) == pytest.approx(0.375)
    assert stats.probability_of_improvement(y, x) == pytest.approx(0.625)
    # stratified: each task keeps its own runs, so a resample of [[0, 1]] * 3 always has mean 0.5
    assert stats.bootstrap_ci([[0.0, 1.0]] * 3, stats.mean, reps=200) == (0.5, 0.5)
    low, high = stats.bootstrap_ci(np.arange(1, 9) / 10, stats.iqm, reps=500)
    assert low < 0.45 < high and low >= 0.1 and high <= 0.8
    assert stats.curve_at([0, 10, 20], [0.1, 0.5, 0.9], [0, 5, 10, 25]).tolist() == [0.1, 0.1, 0.5, 0.9]
    with pytest.raises(OptionError, match="same tasks"):
        stats.probability_of_improvement([[1.0, 2.0]], [[1.0]])
    with pytest.raises(OptionError, match="finite"):
        stats.iqm([0.1, float("nan")])


def write_fixture(out: Path, method: str, seed: int, scores: list[float], frames: list[int], reached: list[bool], budget: int):
    """A hand-made finished run of the Four-rooms experiment (only what the report reads)."""
    experiment = get_experiment("fourrooms_continual")
    folder = RunSpec(experiment, method, seed, Protocol(budget=budget, eval_freq=budget)).folder(out)
    folder.mkdir(parents=True)
    spec = RunSpec(experiment, method, seed, Protocol(budget=budget, eval_freq=budget))
    (folder / "config.json").write_text(json.dumps(spec.config()))
    names = ["2goals", "4goals", "8goals"]
    phases = [dict(name=n, reached=r, frames=f) for n, r, f in zip(names, reached, frames)]
    result = dict(experiment=experiment.name, method=method, seed=seed, budget=budget, phases=phases,
                  scores=dict(zip(names, scores)), frames=dict(zip(names, frames)))  # fmt: skip
    (folder / "result.json").write_text(json.dumps(result))
    rows = ["phase,env_id,frames,total_frames,success_rate,ci_low,ci_high,mean_reward,usage"]
    for name, score, f in zip(names, scores, frames):
        rows += [f"{name},x,0,0,0.0,0,0,0,null", f"{name},x,{f},{f},{score},0,0,0,null"]
    (folder / "curve.csv").write_text("\n".join(rows) + "\n")


def test_aggregation_on_a_fixture(tmp_path):
    budget = 1000
    for seed, (s, f) in enumerate([([1.0, 1.0, 0.7], 200), ([1.0, 0.9, 0.5], 400), ([1.0, 1.0, 0.6], 600)]):
        write_fixture(tmp_path, "primitives", seed, s, [f, f, f], [True, s[1] >= 1.0, s[2] >= 0.6], budget)
    for seed, (s, f) in enumerate([([1.0, 0.8, 0.3], 800), ([1.0, 0.9, 0.2], 1000), ([0.9, 0.7, 0.1], 1000)]):
        write_fixture(tmp_path, "flat_transfer", seed, s, [f, f, f], [s[0] >= 1.0, False, False], budget)
    summary = summarise(load_runs(tmp_path)["fourrooms_continual"], reps=500)
    prim, flat = summary["methods"]["primitives"], summary["methods"]["flat_transfer"]
    # 9 scores 0.5 0.6 0.7 0.9 1 1 1 1 1: 2 cut each end -> mean(0.7 0.9 1 1 1) = 0.92
    assert prim["iqm"] == pytest.approx(0.92) and prim["median"] == pytest.approx(1.0)
    assert prim["per_key"]["8goals"]["iqm"] == pytest.approx(0.6)  # 3 values, none cut (floor(0.75) = 0): mean
    assert prim["frames"]["2goals"]["median"] == 400 and prim["frames"]["4goals"]["reached"] == 2
    assert flat["frames"]["8goals"]["median"] == 1000 and flat["frames"]["2goals"]["reached"] == 2
    # fewer frames: every primitives run needed fewer than every flat run, in every phase
    p, (low, high) = summary["improvement"][("primitives", "flat_transfer")]
    assert p == pytest.approx(1.0)
    assert summary["improvement"][("flat_transfer", "primitives")][0] == pytest.approx(0.0)
    assert 0.5 < low <= high <= 1.0
    # reaching the threshold at the end of the budget ranks above never reaching it (their frames are equal)
    flat_runs = load_runs(tmp_path)["fourrooms_continual"]["flat_transfer"]
    assert frames_claim(flat_runs, ["2goals"]).ravel().tolist() == [-800, -1000, -11000]
    assert verdict(summary, "primitives", "flat_transfer") == (
        "primitives better",
        "not yet run at the paper's budget (primitives better at 1000 per phase)",
    )
    scaled = dict(summary, experiment=dict(summary["experiment"]))  # a phase with budget_scale: its own frames
    scaled["experiment"]["phases"] = [
        dict(phase, budget_scale=2.0 if i == 0 else 1.0) for i, phase in enumerate(scaled["experiment"]["phases"])
    ]
    assert verdict(scaled, "primitives", "flat_transfer")[1].endswith("at 2goals 2000, 4goals 1000, 8goals 1000)")
    summary["budget"] = summary["experiment"]["paper_budget"]
    assert verdict(summary, "primitives", "flat_transfer")[1] == "reproduced"
    written = write_report(tmp_path, reps=200)
    assert {p.name for p in written} == {"report.md", "curves.png", "scores.png", "README_table.md"}
    text = (tmp_path / "fourrooms_continual" / "report.md").read_text()
    assert "| primitives | 3 | 1.00 [1.00, 1.00] |" in text and "400 [200, 600] (3/3)" in text
    table = (tmp_path / "README_table.md").read_text()
    assert "| fourrooms_continual |" in table and "1.00 [" in table and "not yet run at the paper's budget" in table


def test_report_of_one_seed_warns_and_curves_show_every_method(tmp_path, capsys, monkeypatch):
    """One seed per method: `reproduce --report` warns, the report writes "1 seed" where an interval would be
    degenerate ([0.40, 0.40]) and gives no verdict; curves.png draws no band, labels the thresholds, and a method
    that reached a threshold at its first evaluation (frame 0) is a line across the phase, not an invisible point."""
    import matplotlib.figure

    budget = 1000
    write_fixture(tmp_path, "primitives", 0, [1.0, 1.0, 0.4], [0, 300, 1000], [True, True, False], budget)
    write_fixture(tmp_path, "flat_transfer", 0, [1.0, 0.5, 0.2], [800, 1000, 1000], [True, False, False], budget)
    folder = tmp_path / "fourrooms_continual" / "primitives" / "seed_0"
    rows = (folder / "curve.csv").read_text().splitlines()
    # 2goals reached at its first evaluation: its only row is at frame 0
    (folder / "curve.csv").write_text("\n".join(r for r in rows if not r.startswith("2goals,x,0,0,0.0")) + "\n")
    figures = []
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", lambda fig, *args, **kwargs: figures.append(fig))
    assert main(["reproduce", "--report", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    warning = captured.err.strip()
    assert len(warning.splitlines()) == 1 and "sb3-primitives reproduce: warning: fourrooms_continual: one seed for" in warning
    assert "primitives, flat_transfer" in warning and "--seeds 0 1 2 3 4" in warning
    text = (tmp_path / "fourrooms_continual" / "report.md").read_text()
    assert "**One seed** for primitives, flat_transfer" in text
    assert "[0.40, 0.40]" not in text and "0.40 (1 seed)" in text and "| 0.50 (1 seed) |" in text  # P(improvement)
    assert "not tested (one seed" in (tmp_path / "README_table.md").read_text()
    curves = figures[0]
    assert curves.axes[0].get_ylabel() == "success rate (one seed, no CI)"
    for ax, threshold in zip(curves.axes, ("100%", "100%", "60%")):
        assert not ax.collections  # no band
        assert [t.get_text() for t in ax.texts] == [f"threshold {threshold}"]
        for line in ax.get_lines()[:2]:  # the methods (the threshold's line comes last)
            assert np.ptp(line.get_xdata()) > 0, (ax.get_title(), line.get_label())
    first = curves.axes[0]
    assert [line.get_label() for line in first.get_lines()[:2]] == ["primitives (1 seed)", "flat_transfer (1 seed)"]
    np.testing.assert_array_equal(first.get_lines()[0].get_ydata(), 1.0)  # reached at frame 0: 1.0 all along


def test_bad_arguments(tmp_path, capsys, monkeypatch):
    experiment = get_experiment("antmaze")
    with pytest.raises(OptionError, match="experiment must be one of"):
        get_experiment("four_rooms")
    with pytest.raises(OptionError, match="option_critic does not apply to antmaze"):
        check_methods(experiment, ["option_critic"])
    with pytest.raises(OptionError, match="methods must be one of"):
        make_specs("bandits", ["ppo"], [0], TINY)
    with pytest.raises(OptionError, match="seeds must not repeat"):
        make_specs("bandits", None, [0, 0], TINY)
    with pytest.raises(OptionError, match="budget must be an integer >= 1"):
        Protocol(budget=0, eval_freq=1)
    with pytest.raises(OptionError, match="stop_at_threshold needs a threshold"):
        Phase("a", "CartPole-v1", entry="new", stop_at_threshold=True)
    with pytest.raises(OptionError, match="backend must be one of"):
        run_all(make_specs("bandits", None, [0], TINY), tmp_path, backend="slurm")
    with pytest.raises(OptionError, match="address is a Ray option"):
        run_all(make_specs("bandits", None, [0], TINY), tmp_path, address="auto")
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    with pytest.raises(OptionError, match=r"needs Ray: pip install 'sb3-primitives\[ray\]'"):
        run_all(make_specs("bandits", None, [0], TINY), tmp_path / "ray", backend="ray")
    monkeypatch.undo()
    for argv, message in (
        (["reproduce"], "give an EXPERIMENT"),
        (["reproduce", "bandits"], "--out DIR is required"),
        (["reproduce", "bandits", "--report", str(tmp_path)], "give no EXPERIMENT"),
        (["reproduce", "bandits", "--out", str(tmp_path), "--address", "auto"], "--address is a Ray option"),
        (["reproduce", "bandits", "--out", str(tmp_path), "--methods", "dqn"], "methods must be one of"),
        (["reproduce", "--report", str(tmp_path)], "no finished run"),
        (["reproduce", "bandits", "--out", str(tmp_path), "--env-kwargs", "max_steps"], "KEY=VALUE"),
    ):
        assert main(argv) == 2
        assert message in capsys.readouterr().err, argv
    assert not list(tmp_path.glob("*/*/seed_*"))  # nothing was run


def test_reproduce_command_at_its_old_path():
    """``reproduce`` moved from sb3_primitives.experiments.cli to sb3_primitives.cli.reproduce; the old path imports it."""
    import sb3_primitives.cli.reproduce as reproduce

    with pytest.warns(DeprecationWarning, match="moved to sb3_primitives.cli.reproduce"):
        from sb3_primitives.experiments.cli import list_experiments, register_reproduce_cli
    assert list_experiments is reproduce.list_experiments and register_reproduce_cli is reproduce.register


def test_cli_reproduce(tmp_path, capsys):
    argv = ["reproduce", "bandits", "--seeds", "0", "1", "--budget", "64", "--eval-freq", "64", "--eval-episodes", "2",
            "--eval-envs", "2", "--env-kwargs", "max_steps=20", "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.count("finished") == 4 and "README_table.md" in out
    result = json.loads((tmp_path / "bandits" / "primitives" / "seed_1" / "result.json").read_text())
    assert result["frames"]["bandits"] >= 64 and len(result["phases"][0]["final"]["usage"]) == 2
    config = json.loads((tmp_path / "bandits" / "primitives" / "seed_1" / "config.json").read_text())
    assert config["protocol"]["n_eval_episodes"] == 2 and config["protocol"]["env_kwargs"] == {"max_steps": 20}
    assert main(argv) == 0 and capsys.readouterr().out.count("skipped") == 4
    assert main(["reproduce", "--report", str(tmp_path)]) == 0
    assert (tmp_path / "bandits" / "curves.png").is_file()
    usage = (tmp_path / "bandits" / "report.md").read_text().split("Least-used primitive", 1)[1].split("\n\n")[1]
    assert "| primitives | 0." in usage and "flat_transfer" not in usage  # a flat model has no primitives
    assert main(["reproduce", "--list"]) == 0 and "minigrid_copy_combine" in capsys.readouterr().out


def test_cli_reproduce_progress_bars(tmp_path, capsys):
    """--progress-bar: the runs, the running one's frames (whole budget) and its evaluations, on stderr; the lines of
    the finished runs on stdout; no bar when stderr is not a terminal (capsys) or with --verbose 0."""
    argv = ["reproduce", "bandits", "--methods", "primitives", "--seeds", "0", "--budget", "64", "--eval-freq", "32",
            "--eval-episodes", "2", "--eval-envs", "2", "--env-kwargs", "max_steps=20", "--no-report"]  # fmt: skip
    assert main([*argv, "--out", str(tmp_path / "a"), "--progress-bar"]) == 0
    captured = capsys.readouterr()
    assert "runs: 100%" in captured.err and "1/1" in captured.err
    frames = [line for line in captured.err.replace("\r", "\n").splitlines() if "bandits primitives seed 0:" in line]
    assert frames and "0/64" in frames[0] and "bandits: success 0." in frames[-1]  # the budget, then every frame done
    assert frames[-1].split("|")[2].split()[0] == "{0}/{0}".format(frames[-1].split("/")[1].split()[0])
    assert "evaluation Primitives-MovingBandits-v0" in captured.err
    assert "finished" in captured.out and "100%" not in captured.out
    assert main([*argv, "--out", str(tmp_path / "b")]) == 0
    assert "100%" not in capsys.readouterr().err
    assert main([*argv, "--out", str(tmp_path / "c"), "--verbose", "0"]) == 0
    assert "100%" not in capsys.readouterr().err


def test_mlsh_method(tmp_path):
    """MLSH is a method of the bandits experiment (the one task distribution here) and refused elsewhere."""
    protocol = Protocol(budget=800, eval_freq=400, n_eval_episodes=4, n_eval_envs=2)  # rollouts: 8 envs x 50 steps
    result = run_one(RunSpec(get_experiment("bandits"), "mlsh", 0, protocol), tmp_path)
    (phase,) = result["phases"]
    assert phase["frames"] == 800 and 0.0 <= phase["final"]["success_rate"] <= 1.0
    assert (RunSpec(get_experiment("bandits"), "mlsh", 0, protocol).folder(tmp_path) / "result.json").is_file()
    with pytest.raises(OptionError, match="MLSH meta-trains over a distribution of tasks"):
        check_methods(get_experiment("fourrooms_continual"), ["mlsh"])


def test_competition_method(tmp_path):
    """`competition` is the paper's method with preset("competition"): its model has the preset's keys (over the
    experiment's), `--hyperparams` still override them, and the README table gives it rows of its own against the
    baselines, beside `primitives` (not against it)."""
    from sb3_primitives import preset

    spec = RunSpec(get_experiment("bandits"), "competition", 0, TINY)
    env, _ = runner._train_env(spec, 0, TINY.eval_freq)
    model = runner._new_model(spec, 0, env)
    keys = preset("competition")
    assert model.selection_grad_ratio == keys["selection_grad_ratio"] and model.balance_horizon == keys["balance_horizon"]
    assert model.coherence_coef == keys["coherence_coef"] and model.policy.ensemble.auto_temperature
    assert (
        model.policy.ensemble.n_primitives == 2
        and model.learning_rate == get_experiment("bandits").hyperparams["learning_rate"]
    )
    override = RunSpec(
        get_experiment("bandits"), "competition", 0, Protocol(budget=128, eval_freq=64, hyperparams=dict(coherence_coef=0.0))
    )
    assert runner._new_model(override, 0, env).coherence_coef == 0.0
    assert runner._new_model(RunSpec(get_experiment("bandits"), "primitives", 0, TINY), 0, env).selection_grad_ratio is None
    env.close()
    budget = 1000
    for method, offset in (("primitives", 0.0), ("competition", 0.05), ("flat_transfer", 0.3)):
        for seed in range(3):
            s = [1.0 - offset, 0.9 - offset, 0.6 - offset]
            write_fixture(tmp_path, method, seed, s, [budget] * 3, [False] * 3, budget)
    table = tmp_path / "README_table.md"
    write_report(tmp_path, reps=100, figures=False)
    rows = [line for line in table.read_text().splitlines() if line.startswith("| fourrooms_continual")]
    assert len(rows) == 2  # primitives vs flat_transfer, competition vs flat_transfer
    assert "| competition: " in rows[1] and "| flat_transfer: " in rows[1] and "| competition: " not in rows[0]


@pytest.mark.parametrize("name", ["minigrid_retrain", "minigrid_copy_combine"])
def test_minigrid_transfer_claims_frames_to_threshold_on_b(name):
    """The claim "more sample efficient on B" is ranked by frames to B's threshold (B ends there, as Four-rooms' stages do):
    at 1M frames per phase every method's final success on B is 1.0 and cannot rank them."""
    from sb3_primitives.experiments.definitions import B_THRESHOLD

    experiment = get_experiment(name)
    a, b = experiment.phases
    assert experiment.claim_metric == "frames" and experiment.score_keys == ("B",)
    assert a.threshold is None and (b.threshold, b.stop_at_threshold) == (B_THRESHOLD, True)
