"""Faults (issue 28): a killed or interrupted command, a dead env worker, a full disk, a corrupted checkpoint, a failed
Ray task. Each test injects the fault and checks what is kept: the last saved files intact, a clear error naming the
file / env / run, and a rerun that continues."""

import dataclasses
import errno
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.vec_env import SubprocVecEnv

from sb3_primitives import A2C, MLSHPPO, PPO, OptionCriticPPO, RecurrentPrimitivesA2C, RecurrentPrimitivesPPO
from sb3_primitives.cli import main
from sb3_primitives.common import files
from sb3_primitives.common.vec_env import EnvWorkerError
from sb3_primitives.experiments import Protocol, make_specs, run_all, run_one, run_status, runner

ALGOS = [PPO, A2C, RecurrentPrimitivesPPO, RecurrentPrimitivesA2C, OptionCriticPPO, MLSHPPO]
TINY = Protocol(budget=128, eval_freq=64, n_eval_episodes=4, n_eval_envs=2, env_kwargs=dict(max_steps=20))
ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}", "OMP_NUM_THREADS": "1"}
REPRODUCE = ["reproduce", "bandits", "--methods", "primitives", "--budget", "128", "--eval-freq", "32", "--eval-episodes",
             "2", "--eval-envs", "2", "--env-kwargs", "max_steps=20", "--no-report", "--verbose", "0"]  # fmt: skip


def small_model(algo, env):
    ppo_like = algo in (PPO, RecurrentPrimitivesPPO, OptionCriticPPO, MLSHPPO)
    params = dict(n_steps=8, seed=0, **({"batch_size": 8, "n_epochs": 1} if ppo_like else {}))
    if algo is MLSHPPO:
        params.update(macro_duration=4, warmup_time=0, master_batch_size=4)
    return algo("MlpPolicy", env, device="cpu", **params)


def _default_sigint() -> None:
    # a job started in the background by a non-interactive shell ignores SIGINT, and its children inherit that: the
    # child gets SIGINT's default disposition, as a command started from a terminal has (Python then raises
    # KeyboardInterrupt on it)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def popen(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "sb3_primitives", *args],
        env=ENV,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )


def wait_for(path: Path, process: subprocess.Popen, timeout: float = 120.0) -> None:
    start = time.monotonic()
    while not path.exists():
        assert process.poll() is None, process.stderr.read()
        assert time.monotonic() - start < timeout, f"{path} never appeared"
        time.sleep(0.05)


def no_temporaries(folder: Path) -> bool:
    return not list(folder.rglob(".*.tmp*"))


# --- a dead SubprocVecEnv worker -------------------------------------------------------------------------------------
class DyingEnv(gym.Env):
    """CartPole-like observations; the env of rank ``dies`` kills its process at its 5th step."""

    observation_space = spaces.Box(-1, 1, (3,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def __init__(self, rank: int = 0, dies: int = 1):
        self.rank, self.dies, self.n = rank, dies, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(3, dtype=np.float32), {}

    def step(self, action):
        self.n += 1
        if self.rank == self.dies and self.n == 5:
            os._exit(3)
        return np.zeros(3, dtype=np.float32), 1.0, False, self.n % 8 == 0, {}


@pytest.mark.parametrize("algo", ALGOS, ids=lambda algo: algo.__name__)
def test_subproc_worker_death_names_the_env(algo, tmp_path):
    # forkserver (SB3's default): with "fork", a later worker holds the dead one's pipe open and step() waits forever
    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # DyingEnv, in the worker processes
    env = SubprocVecEnv([lambda rank=rank: DyingEnv(rank) for rank in range(2)], start_method="forkserver")
    model = small_model(algo, env)
    model.save(tmp_path / "model.zip")
    saved = (tmp_path / "model.zip").read_bytes()
    with pytest.raises(EnvWorkerError, match=r"worker process of env index \[1\] died at rollout step 4: 1 \(exit code 3\)"):
        model.learn(64)
    assert (tmp_path / "model.zip").read_bytes() == saved
    type(model).load(tmp_path / "model.zip")  # the last saved model loads
    for process in env.processes:
        process.kill()


# --- a full disk ------------------------------------------------------------------------------------------------------
def disk_full(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.parametrize("algo", ALGOS, ids=lambda algo: algo.__name__)
def test_disk_full_keeps_the_previous_model(algo, tmp_path, monkeypatch):
    model = small_model(algo, DyingEnv(dies=-1))
    model.save(tmp_path / "model")  # SB3 appends .zip
    saved = (tmp_path / "model.zip").read_bytes()
    monkeypatch.setattr(zipfile.ZipFile, "writestr", disk_full)
    with pytest.raises(OSError, match=r"cannot write .*model\.zip: No space left on device \(the previous file is kept\)"):
        model.save(tmp_path / "model")
    assert (tmp_path / "model.zip").read_bytes() == saved and sorted(os.listdir(tmp_path)) == ["model.zip"]


def test_disk_full_text_files_and_usage(tmp_path, monkeypatch):
    from sb3_primitives.analysis.usage import UsageEvaluation

    files.write_json_atomic(tmp_path / "result.json", {"a": 1})

    def usage(value):
        return UsageEvaluation(**{field.name: np.full((4, 2), value) for field in dataclasses.fields(UsageEvaluation)})

    usage(0.5).save(str(tmp_path / "usage_eval.npz"))
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    monkeypatch.setattr(files.os, "fsync", disk_full)
    with pytest.raises(OSError, match=r"cannot write .*result\.json: No space left on device \(the previous file is kept\)"):
        files.write_json_atomic(tmp_path / "result.json", {"a": 2})
    with pytest.raises(OSError, match=r"usage_eval\.npz: No space left on device"):
        usage(1.0).save(str(tmp_path / "usage_eval.npz"))
    with pytest.raises(OSError, match=r"cannot write .*new\.txt: No space left on device \(no file was written\)"):
        files.write_text_atomic(tmp_path / "new.txt", "x")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # nothing else, no temporary file


def test_disk_full_during_a_run_then_resume(tmp_path, monkeypatch):
    [spec] = make_specs("bandits", ["primitives"], [0], TINY)
    whole = run_one(spec, tmp_path / "whole")
    folder = spec.folder(tmp_path / "cut")
    kept = {}

    def fill_disk(state):
        kept.update({p: p.read_bytes() for p in folder.rglob("*") if p.is_file() and p.name != "timing.json"})
        monkeypatch.setattr(files.os, "fsync", disk_full)

    with pytest.raises(OSError, match=r"cannot write .*: No space left on device"):
        run_one(spec, tmp_path / "cut", on_checkpoint=fill_disk)
    assert all(path.read_bytes() == content for path, content in kept.items())  # the last state and checkpoint
    assert run_status(spec, tmp_path / "cut") == "interrupted" and no_temporaries(folder)
    monkeypatch.undo()  # space again: the run continues from its last checkpoint
    assert run_one(spec, tmp_path / "cut") == whole


# --- a corrupted checkpoint -------------------------------------------------------------------------------------------
class Interrupt(Exception):
    pass


def interrupted_run(out: Path):
    [spec] = make_specs("bandits", ["primitives"], [0], TINY)

    def stop(state):
        raise Interrupt

    with pytest.raises(Interrupt):
        run_one(spec, out, on_checkpoint=stop)
    return spec, spec.folder(out)


@pytest.mark.parametrize("damaged", ["checkpoint", "state"])
def test_corrupted_file_on_reproduce_resume(damaged, tmp_path, capsys):
    _spec, folder = interrupted_run(tmp_path)
    path = folder / "checkpoints" / "p0_c1.zip" if damaged == "checkpoint" else folder / "state.json"
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])  # truncated
    kept = {p: p.read_bytes() for p in [folder / "state.json", folder / "curve.csv", *(folder / "checkpoints").iterdir()]}
    argv = [*REPRODUCE, "--seeds", "0", "--budget", "128", "--eval-freq", "64", "--eval-episodes", "4", "--out", str(tmp_path)]
    assert main(argv) == 1
    out = capsys.readouterr().out
    [line] = [line for line in out.splitlines() if "failed" in line]
    assert f"CorruptFileError: {path} is corrupted or incomplete (" in line
    assert all(p.read_bytes() == content for p, content in kept.items())  # nothing overwritten
    assert not (folder / "result.json").exists()


def test_corrupted_model_on_train_resume(tmp_path, capsys):
    PPO("MlpPolicy", "CartPole-v1", n_steps=8, batch_size=8, device="cpu").save(tmp_path / "model.zip")
    model = tmp_path / "model.zip"
    model.write_bytes(model.read_bytes()[:-200])
    damaged = model.read_bytes()
    argv = ["train", "--algo", "primitives_ppo", "--env", "CartPole-v1", "--resume", str(model), "--timesteps", "8",
            "--log-dir", str(tmp_path / "logs")]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(model) in err and "error" in err
    assert model.read_bytes() == damaged and not (tmp_path / "logs" / "primitives_ppo").exists()


# --- SIGKILL and SIGINT -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_sigkill_reproduce_resumes_to_the_same_files(seed, tmp_path):
    rng = np.random.default_rng(seed)
    argv = [*REPRODUCE, "--seeds", "0"]
    clean = subprocess.run([sys.executable, "-m", "sb3_primitives", *argv, "--out", str(tmp_path / "clean")], env=ENV)
    assert clean.returncode == 0
    folder = Path("bandits", "primitives", "seed_0")
    process = popen(*argv, "--out", str(tmp_path / "cut"))
    wait_for(tmp_path / "cut" / folder / "config.json", process)
    time.sleep(float(rng.uniform(0.0, 2.5)))  # somewhere in the run's chunks
    process.send_signal(signal.SIGKILL)
    process.wait()
    cut = tmp_path / "cut" / folder
    if (cut / "result.json").exists():  # finished before the kill: complete
        assert json.loads((cut / "result.json").read_text())["phases"]
    for checkpoint in (cut / "checkpoints").glob("*.zip"):  # every model there loads
        if not checkpoint.name.startswith("."):
            PPO.load(checkpoint, device="cpu")
    resumed = subprocess.run([sys.executable, "-m", "sb3_primitives", *argv, "--out", str(tmp_path / "cut")], env=ENV)
    assert resumed.returncode == 0
    for name in ("result.json", "curve.csv", "state.json"):
        assert (cut / name).read_text() == (tmp_path / "clean" / folder / name).read_text(), name
    assert no_temporaries(cut)


@pytest.mark.parametrize("seed", range(3))
def test_sigkill_train_leaves_only_complete_models(seed, tmp_path):
    rng = np.random.default_rng(seed)
    process = popen(
        "train", "--algo", "primitives_ppo", "--env", "CartPole-v1", "--timesteps", "4096", "--log-dir", str(tmp_path),
        "--save-freq", "64", "--eval-freq", "-1", "--n-envs", "1", "--num-threads", "1", "--verbose", "0",
        "n_steps=32", "batch_size=32", "n_epochs=1",
    )  # fmt: skip
    run = tmp_path / "primitives_ppo" / "CartPole-v1_1"
    wait_for(run / "rl_model_64_steps.zip", process)
    time.sleep(float(rng.uniform(0.0, 1.5)))
    process.send_signal(signal.SIGKILL)
    process.wait()
    models = sorted(p for p in run.rglob("*.zip") if not p.name.startswith("."))
    assert models
    for path in models:  # each one complete (never half a zip under a model's name)
        with zipfile.ZipFile(path) as archive:
            assert archive.testzip() is None
        PPO.load(path, device="cpu")
    last = max((p for p in models if p.name.startswith("rl_model_")), key=lambda p: int(p.name.split("_")[2]))
    assert main(["train", "--algo", "primitives_ppo", "--env", "CartPole-v1", "--resume", str(last), "--timesteps", "64",
                 "--log-dir", str(tmp_path), "--eval-freq", "-1", "--verbose", "0", "n_steps=32", "batch_size=32",
                 "n_epochs=1"]) == 0  # fmt: skip


def test_sigint_reproduce_keeps_finished_runs(tmp_path):
    # runs of 2048 frames (seconds each): the second is still running when the signal comes, even on a loaded machine
    argv = [*REPRODUCE, "--budget", "2048", "--seeds", "0", "1", "--out", str(tmp_path)]
    process = popen(*argv)
    first, second = (tmp_path / "bandits" / "primitives" / f"seed_{s}" for s in (0, 1))
    wait_for(second / "state.json", process)
    result = (first / "result.json").read_text()
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130 and "interrupted: every run keeps its last checkpoint" in err
    assert (first / "result.json").read_text() == result
    assert (second / "state.json").is_file() and not (second / "result.json").exists()  # resumable, not finished
    resumed = subprocess.run([sys.executable, "-m", "sb3_primitives", *argv], env=ENV, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert f"skipped  {first}" in resumed.stdout and f"finished {second}" in resumed.stdout
    assert (first / "result.json").read_text() == result


def _alive(pid: int) -> bool:
    """Whether process ``pid`` still runs (a zombie does not: a container's init may never reap it)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads the workers' pids from Linux's /proc")
def test_sigterm_reproduce_stops_its_workers(tmp_path):
    """SIGTERM to `reproduce --n-jobs 2` stops its pool's workers too (they ran on as orphans, writing results)."""
    argv = [*REPRODUCE, "--budget", "4096", "--seeds", "0", "1", "--n-jobs", "2", "--out", str(tmp_path)]
    process = popen(*argv)
    for seed in (0, 1):
        wait_for(tmp_path / "bandits" / "primitives" / f"seed_{seed}" / "state.json", process)
    children = Path(f"/proc/{process.pid}/task/{process.pid}/children").read_text().split()
    workers = [int(pid) for pid in children if b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()]
    assert len(workers) == 2
    try:
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=60)  # (orphaned workers would hold its stderr open)
        assert process.returncode == 128 + signal.SIGTERM and "interrupted: every run keeps its last checkpoint" in err
        deadline = time.monotonic() + 10
        while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(pid) for pid in workers)
    finally:  # a failure leaves no process behind
        for pid in filter(_alive, workers):
            os.kill(pid, signal.SIGKILL)
        process.kill()
    assert not (tmp_path / "bandits" / "primitives" / "seed_1" / "result.json").exists()  # stopped, resumable


# --- Ray: a task that raises, a worker that dies ------------------------------------------------------------------------
def flaky_run_spec(spec, out, progress_bar=False):
    """Seed 1 fails its first attempt (seed 1: the task raises; seed 2: its worker process dies)."""
    from sb3_primitives.experiments import runner as worker_runner

    marker = Path(out) / f"failed_once_{spec.seed}"
    if spec.seed in (1, 2) and not marker.exists():
        marker.write_text("")
        if spec.seed == 1:
            raise RuntimeError("task boom")
        os._exit(1)
    return worker_runner._run_spec(spec, out, progress_bar)


def test_ray_failed_task_reported_and_retried_once(tmp_path, monkeypatch):
    ray = pytest.importorskip("ray")
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    monkeypatch.setattr(runner, "_run_spec", flaky_run_spec)
    specs = make_specs("bandits", ["primitives"], [0, 1, 2], Protocol(**{**TINY.__dict__, "budget": 64}))
    seen = []
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        outcomes = run_all(specs, tmp_path, backend="ray", progress=seen.append)
    finally:
        ray.shutdown()
    assert [o["status"] for o in outcomes] == ["finished"] * 3 and [o["attempts"] for o in outcomes] == [1, 2, 2]
    retried = {o["folder"]: o["error"] for o in seen if o["status"] == "retrying"}
    assert set(retried) == {str(specs[1].folder(tmp_path)), str(specs[2].folder(tmp_path))}
    assert retried[str(specs[1].folder(tmp_path))] == "RuntimeError: task boom"
    assert "died" in retried[str(specs[2].folder(tmp_path))]
    assert all((spec.folder(tmp_path) / "result.json").is_file() for spec in specs)
