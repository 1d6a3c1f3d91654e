"""benchmarks/learning.py: its statistics, and one tiny end-to-end run (the benchmark itself is not part of CI)."""

from __future__ import annotations

import importlib.util
import json
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _runs(path: str) -> list[dict]:
    with open(path) as f:
        return json.load(f)["runs"]


@pytest.fixture(scope="module")
def learning():
    spec = importlib.util.spec_from_file_location("benchmarks_learning", os.path.join(ROOT, "benchmarks", "learning.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_iqm(learning):
    assert learning.iqm(np.array([1.0, 2.0, 3.0, 4.0])) == pytest.approx(2.5)  # cuts 1 each end
    assert learning.iqm(np.array([0.0, 10.0, 11.0, 12.0, 100.0])) == pytest.approx(11.0)
    assert learning.iqm(np.array([5.0, 7.0])) == pytest.approx(6.0)  # nothing cut below 4 values
    rows = np.array([[1.0, 2.0, 3.0, 4.0], [4.0, 3.0, 2.0, 1.0]])
    np.testing.assert_allclose(learning.iqm(rows, axis=-1), [2.5, 2.5])


def test_bootstrap_ci(learning):
    low, high = learning.bootstrap_ci([3.0, 3.0, 3.0], np.median)
    assert low == high == 3.0
    values = np.arange(10.0)
    low, high = learning.bootstrap_ci(values, np.median, n_resamples=2000, seed=0)
    assert low < np.median(values) < high
    assert (low, high) == learning.bootstrap_ci(values, np.median, n_resamples=2000, seed=0)  # seeded


def test_frames_to_reach(learning):
    frames = [0, 100, 200, 300]
    assert learning.frames_to_reach(frames, [50.0, 10.0, 60.0, 70.0], 60.0) == 200
    assert learning.frames_to_reach(frames, [90.0, 10.0, 20.0, 30.0], 60.0) is None  # frame 0 does not count
    np.testing.assert_allclose(learning.median_curve([[1, 2, 3], [3, 4, 5], [2, 9]]), [2, 4])


def test_model_kwargs(learning):
    case = dict(kwargs=dict(gamma=0.9, learning_rate="lin_1e-3"), policy_kwargs=dict(net_arch=[8]))
    stock, kwargs = learning.model_kwargs(case, {"policy_kwargs": {"n_primitives": 2}, "beta_ind": 0.0})
    assert not stock
    assert kwargs["policy_kwargs"] == {"net_arch": [8], "n_primitives": 2}
    assert kwargs["beta_ind"] == 0.0 and kwargs["gamma"] == 0.9
    assert kwargs["learning_rate"](0.5) == pytest.approx(5e-4)
    stock, kwargs = learning.model_kwargs(case, {"stock": True})
    assert stock and "stock" not in kwargs
    name, value = learning.parse_variant('k2={"policy_kwargs": {"n_primitives": 2}}')
    assert name == "k2" and value == {"policy_kwargs": {"n_primitives": 2}}



def test_model_kwargs_preset(learning, monkeypatch):
    """A variant's "preset" is expanded under its own keys, and the resume hash covers the preset's keys."""
    from sb3_primitives import presets

    case = dict(kwargs=dict(gamma=0.9), policy_kwargs=dict(net_arch=[8]))
    variant = {"preset": "competition", "policy_kwargs": {"n_primitives": 2}, "balance_coef": 0.5}
    _, kwargs = learning.model_kwargs(case, variant)
    assert kwargs["balance_coef"] == 0.5 and kwargs["coherence_coef"] == presets.PRESETS["competition"]["coherence_coef"]
    assert kwargs["policy_kwargs"] == {"net_arch": [8], "temperature": "auto", "target_alpha_entropy": 0.2, "n_primitives": 2}
    plain = learning.config_hash(learning.run_config(case, {"beta_ind": 0.0}, 1, False))
    assert plain == learning.config_hash(dict(case=case, variant={"beta_ind": 0.0}, mult=1, deterministic=False,
                                              eval=learning.EVAL))  # fmt: skip  (hashes of older results unchanged)
    before = learning.config_hash(learning.run_config(case, variant, 1, False))
    monkeypatch.setitem(presets.PRESETS, "competition", dict(presets.PRESETS["competition"], coherence_coef=0.5))
    assert learning.config_hash(learning.run_config(case, variant, 1, False)) != before


@pytest.mark.slow
def test_end_to_end_and_resume(learning, tmp_path, monkeypatch, capsys):
    tiny = dict(learning.HYPERPARAMS["identity_discrete-a2c"], budget=100, final_episodes=2, checkpoint_episodes=1)
    tiny.update(eval_envs=1, usage_episodes=1, env_kwargs=dict(dim=2, ep_length=10))
    monkeypatch.setitem(learning.HYPERPARAMS, "tiny-a2c", tiny)
    out = str(tmp_path / "results.json")
    args = ["--cases", "tiny-a2c", "--seeds", "0", "--variants", "stock", "k1_flat", "--x2", "k1_flat", "--out", out]
    learning.main(args)
    runs = _runs(out)
    assert sorted((r["variant"], r["mult"]) for r in runs) == [("k1_flat", 1), ("k1_flat", 2), ("stock", 1)]
    for r in runs:
        assert len(r["curve"]) == len(r["checkpoints"]) == 10 * r["mult"] + 1
        assert r["curve"][-1] == r["final"]["mean"]
        assert (r["usage"] is None) == (r["variant"] == "stock")
    assert "tiny-a2c" in capsys.readouterr().out
    learning.main([*args, "--resume"])
    assert "0 runs to do" in capsys.readouterr().out
    assert len(_runs(out)) == 3
    # --x2-only: the doubled variants at 2x only (stock keeps its 1x run)
    only = str(tmp_path / "x2_only.json")
    learning.main([*args[:-1], only, "--x2-only"])
    assert sorted((r["variant"], r["mult"]) for r in _runs(only)) == [("k1_flat", 2), ("stock", 1)]


def test_specialization_benchmark_end_to_end(tmp_path, capsys, monkeypatch):
    """benchmarks/specialization.py: one tiny run per variant kind writes every metric, resumes, and reports."""
    spec = importlib.util.spec_from_file_location(
        "benchmarks_specialization", os.path.join(ROOT, "benchmarks", "specialization.py")
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = str(tmp_path / "spec.json")
    argv = ["--tasks", "twocontext", "--variants", "default", "competition", "--seeds", "0", "--budget", "256", "--out", out]
    module.main(argv)
    runs = _runs(out)
    assert [r["variant"] for r in runs] == ["default", "competition"]
    for record in runs:
        assert 0.5 <= record["max_alpha"] <= 1.0 and 0.0 <= record["least_used"] <= 0.5
        assert 0.0 <= record["nmi_context"] <= 1.0 and record["return"] > 0 and record["n_episodes"] == 20
        assert sorted(record["usage"], reverse=True) == record["usage"]
    module.main([*argv, "--resume"])  # nothing left to run
    assert len(_runs(out)) == 2
    # a changed preset is another configuration: its runs are run again on resume, the others kept
    from sb3_primitives import presets

    hashes = {r["variant"]: r["config_hash"] for r in _runs(out)}
    monkeypatch.setitem(presets.PRESETS, "competition", dict(presets.PRESETS["competition"], coherence_coef=0.5))
    module.main([*argv, "--resume"])
    rerun = {r["variant"]: r["config_hash"] for r in _runs(out)}
    assert rerun["default"] == hashes["default"] and rerun["competition"] != hashes["competition"]
    capsys.readouterr()
    module.main(["--report", "--markdown", "--out", out])
    table = capsys.readouterr().out
    assert "| twocontext | competition | 1 |" in table


def test_specialization_benchmark_curve(tmp_path):
    """--curve N: the metrics every N frames of the one learn, in the run's record (and in its configuration)."""
    spec = importlib.util.spec_from_file_location(
        "benchmarks_specialization", os.path.join(ROOT, "benchmarks", "specialization.py")
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = str(tmp_path / "curve.json")
    base = ["--tasks", "twocontext", "--variants", "default", "--seeds", "0", "--budget", "512", "--out", out]
    module.main([*base, "--curve", "256"])
    (record,) = _runs(out)
    assert [point["frames"] for point in record["curve"]] == [256, 512]
    assert all(0.5 <= point["max_alpha"] <= 1.0 and 0.0 <= point["nmi_context"] <= 1.0 for point in record["curve"])
    module.main([*base, "--resume"])  # another configuration: run again, without a curve
    (record,) = _runs(out)
    assert "curve" not in record


MINIGRID_CASES = ("minigrid_empty-ppo", "minigrid_doorkey-ppo", "minigrid_unlock-ppo", "minigrid_empty_rgb-ppo")


@pytest.mark.parametrize("case_name", MINIGRID_CASES)
def test_minigrid_cases_build_and_evaluate(learning, case_name):
    """Each MiniGrid case trains stock and default on its policy, wrappers and normalisation for one tiny rollout."""
    pytest.importorskip("minigrid")
    case = learning.HYPERPARAMS[case_name]
    tiny = dict(case, n_envs=2, budget=256, final_episodes=2, checkpoint_episodes=1, eval_envs=1, usage_episodes=1)
    tiny["kwargs"] = dict(case["kwargs"], n_epochs=1)
    for variant in ("stock", "default"):
        record = learning.run_one(case_name, variant, learning.run_config(tiny, learning.VARIANTS[variant], 1, False), 0)
        assert record["frames"] == 256 and 0.0 <= record["final"]["mean"] <= 1.0  # MiniGrid returns lie in [0, 1]
        assert (record["usage"] is None) == (variant == "stock")


def test_minigrid_observations_and_normalization(learning):
    """FlatObs cases: ~2.8k-dim observations under VecNormalize, evaluated with the training statistics (frozen, raw
    rewards); the image case: channel-first 42x42 uint8 images for CnnPolicy, not normalised."""
    pytest.importorskip("minigrid")
    import stable_baselines3 as sb3
    from stable_baselines3.common.vec_env import VecNormalize

    case = dict(learning.HYPERPARAMS["minigrid_doorkey-ppo"], n_envs=2)
    env, eval_env = learning.make_env(case, 2, 0), learning.make_env(case, 1, 1, training=False)
    assert isinstance(env, VecNormalize) and env.training and env.norm_reward and env.gamma == 0.99
    assert isinstance(eval_env, VecNormalize) and not eval_env.training and not eval_env.norm_reward
    assert env.observation_space.shape == (2835,)
    model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(128)
    learning.evaluate(model, eval_env, 1, False)
    np.testing.assert_array_equal(eval_env.obs_rms.mean, env.obs_rms.mean)
    image_env = learning.make_env(learning.HYPERPARAMS["minigrid_empty_rgb-ppo"], 1, 0)
    assert not isinstance(image_env, VecNormalize) and image_env.observation_space.shape == (3, 42, 42)
    assert learning.HYPERPARAMS["minigrid_empty_rgb-ppo"]["policy"] == "CnnPolicy"
    for e in (env, eval_env, image_env):
        e.close()


def test_minigrid_cases_opt_in_and_budget_override(learning, tmp_path, capsys):
    """The MiniGrid cases run only when --cases names them; --budget CASE=FRAMES replaces a case's budget."""
    out = str(tmp_path / "none.json")
    learning.main(["--report", "--out", out])
    text = capsys.readouterr().out
    assert "== cartpole-ppo" in text and "minigrid_" not in text
    learning.main(["--report", "--out", out, "--cases", "minigrid_*", "--budget", "minigrid_empty-ppo=15360"])
    text = capsys.readouterr().out
    assert "== minigrid_empty-ppo" in text and "budget 15,360 frames" in text and "== minigrid_empty_rgb-ppo" in text
    assert learning.parse_budget("x=1e4") == ("x", 10_000)
    with pytest.raises(Exception, match="CASE=FRAMES"):
        learning.parse_budget("x=0")


@pytest.fixture(scope="module")
def throughput():
    spec = importlib.util.spec_from_file_location("benchmarks_throughput", os.path.join(ROOT, "benchmarks", "throughput.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


def test_throughput_marginal_bounds(throughput):
    """The marginal cost of a primitive and each target's allowance, on hand-made times (us per frame)."""
    case = throughput.CASES["cartpole"]()
    us = {"SB3 PPO": 200.0, "PrimitivesPPO K=1": 250.0, "PrimitivesPPO K=4": 400.0, "PrimitivesPPO K=16": 880.0}
    best = {name: throughput.Measurement(1e6 / t, 0.0, 0.0) for name, t in us.items()}
    lines = throughput.marginal_bounds(case, best)
    assert lines[0].endswith(": 40.0 us/frame")  # (880 - 400) / 12
    # K=4 >= 0.8x stock: 200 + 3 m <= 250, so m <= 16.7; K=16 >= 0.5x K=1: 250 + 15 m <= 500, so m <= 16.7
    assert "needs a marginal cost <= 16.7 us/frame (ABOVE" in lines[1]
    assert "needs a marginal cost <= 16.7 us/frame (ABOVE" in lines[2]
    cheap = dict(us, **{"PrimitivesPPO K=16": 520.0})  # m = 10: within both
    lines = throughput.marginal_bounds(case, {n: throughput.Measurement(1e6 / t, 0.0, 0.0) for n, t in cheap.items()})
    assert all("(within)" in line for line in lines[1:]) and len(lines) == 3
    assert throughput.marginal_bounds(throughput.CASES["minigrid"](), best) == []  # no rows of several K
    # the matmul FLOPs one primitive adds ((5.3M - 1.3M) / 12 per frame) at 50 GFLOP/s: 6.7 us of the 40 us marginal
    flops = {"PrimitivesPPO K=4": 1.3e6, "PrimitivesPPO K=16": 5.3e6}
    counted = {n: throughput.Measurement(1e6 / t, 1.0, 1000.0, 0.0, flops.get(n, 0.0)) for n, t in us.items()}
    lines = throughput.marginal_bounds(case, counted, matmul_gflops=50.0)
    assert len(lines) == 4 and lines[1].startswith("matmul arithmetic of one primitive: 0.33 MFLOP/frame = 6.7 us/frame")
    assert "(17% of its marginal cost" in lines[1]
    assert counted["PrimitivesPPO K=16"].update_gflops == pytest.approx(5.3)  # 5.3 MFLOP per 1 ms of update


def test_state_fingerprint_preset():
    """benchmarks/state_fingerprint.py: a seeded run's fingerprint repeats; --preset changes the primitives' runs only."""
    spec = importlib.util.spec_from_file_location(
        "benchmarks_state_fingerprint", os.path.join(ROOT, "benchmarks", "state_fingerprint.py")
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    plain = module.fingerprint("ppo_cartpole", 64)
    assert module.fingerprint("ppo_cartpole", 64) == plain
    assert module.fingerprint("ppo_cartpole", 64, "competition")["params"] != plain["params"]
    assert module.fingerprint("option_critic_cartpole", 64, "competition") == module.fingerprint("option_critic_cartpole", 64)


def test_mlsh_bandits_benchmark_prints_each_seed(tmp_path, capsys):
    """benchmarks/mlsh_bandits.py at a tiny budget: each seed's JSON line before the summary, the result files."""
    spec = importlib.util.spec_from_file_location("benchmarks_mlsh", os.path.join(ROOT, "benchmarks", "mlsh_bandits.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = str(tmp_path / "mlsh")
    args = ["--seeds", "2", "--first-seed", "3", "--n-envs", "2", "--meta-tasks", "1", "--warmup", "1", "--train", "1"]
    assert module.main([*args, "--adapt-budget", "100", "--eval-episodes", "2", "--batch-size", "100", "--out", out]) == 0
    lines = capsys.readouterr().out.splitlines()
    seeds = [json.loads(line)["seed"] for line in lines if line.startswith("{")]
    assert seeds == [3, 4] and lines[2].startswith("MLSH vs flat PPO")
    with open(out + ".json") as f:
        saved = json.load(f)
    assert [r["seed"] for r in saved["seeds"]] == [3, 4] and saved["summary"]["n_seeds"] == 2
    assert os.path.exists(out + ".txt")
