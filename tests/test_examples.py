"""Every example script of the paper's experiments runs end to end with ``--smoke`` (examples/)."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name: str, tmp_path: Path, *args: str) -> tuple[str, dict]:
    out = tmp_path / f"{name}.json"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / f"{name}.py"), "--smoke", "--seeds", "0", "--json", str(out), *args],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=EXAMPLES.parent,
    )
    assert proc.returncode == 0, f"{name} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc.stdout, json.loads(out.read_text())


def copy_gaps(stdout: str) -> list[float]:
    return [float(v) for v in re.findall(r"max \|dlog pi\| ([0-9.e+-]+)", stdout)]


def test_minigrid_retrain(tmp_path):
    stdout, report = run_example("minigrid_retrain", tmp_path)
    assert "success on B after fine-tuning" in stdout
    assert {run["method"] for run in report["runs"]} == {"primitives", "flat"}
    primitives = next(run for run in report["runs"] if run["method"] == "primitives")
    assert len(primitives["curve_b"][-1]["result"]["usage"]) == 2


def test_minigrid_copy_combine(tmp_path):
    stdout, report = run_example("minigrid_copy_combine", tmp_path)
    gaps = copy_gaps(stdout)
    assert gaps and max(gaps) < 1e-4  # the 4-primitive copy acts like the 2-primitive model
    assert report["runs"][0]["copy_gap"]["value"] < 1e-4
    assert len(report["runs"][0]["curve_b"][-1]["result"]["usage"]) == 4


def test_minigrid_zero_shot(tmp_path):
    stdout, report = run_example("minigrid_zero_shot", tmp_path, "--n-primitives", "3")
    assert "zero-shot: True" in stdout
    primitives = next(run for run in report["runs"] if run["method"] == "primitives")
    assert set(primitives["results"]) == {"A", "B", "C"} and len(primitives["results"]["A"]["usage"]) == 3


def test_fourrooms_continual(tmp_path):
    stdout, report = run_example("fourrooms_continual", tmp_path)
    assert "frames per stage" in stdout
    summary = stdout.split("frames per stage", 1)[1]
    for method in ("primitives", "flat"):  # each stage by its own name (not "v0" for every one)
        line = next(line for line in summary.splitlines() if line.strip().startswith(method))
        assert re.findall(r"(\S+): ", line) == [f"FourRooms{n}Goals" for n in (2, 4, 8)], line
    for run in report["runs"]:
        assert [s["env_id"] for s in run["result"]["stages"]] == [f"Primitives-FourRooms{n}Goals-v0" for n in (2, 4, 8)]
        assert [s["threshold"] for s in run["result"]["stages"]] == [1.0, 1.0, 0.6]


def test_bandits(tmp_path):
    stdout, report = run_example("bandits", tmp_path)
    assert "least-used primitive" in stdout
    primitives = next(run for run in report["runs"] if run["method"] == "primitives")
    assert len(primitives["checkpoints"][-1]["training_usage"]) == 2


@pytest.mark.filterwarnings("ignore")
def test_antmaze(tmp_path):
    stdout, report = run_example("antmaze", tmp_path, "--goals", "3")
    gaps = copy_gaps(stdout)
    assert len(gaps) == 2 and max(gaps) < 1e-4  # zero-initialised goal inputs: the copies act like the walker
    assert {run["method"] for run in report["runs"]} == {"primitives", "flat"}


ROOT = EXAMPLES.parent


def test_readme_quickstart_runs(tmp_path, monkeypatch):
    """The README's quickstart, as written (shorter training), runs: every name it uses is defined."""
    readme = (ROOT / "README.md").read_text()
    block = readme.split("## Quickstart", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    assert "model.learn(50_000)" in block and "obs, _ = env.reset(" in block
    monkeypatch.chdir(tmp_path)  # it saves primitives_cartpole.zip
    code = block.replace("model.learn(50_000)", "model.learn(64)").replace("verbose=1", "verbose=0")
    exec(compile(code, "README", "exec"), {})
    assert (tmp_path / "primitives_cartpole.zip").is_file()


#: the documents whose ```python blocks are run as written (with learn(N) cut to one rollout)
DOCS_WITH_SNIPPETS = ("README.md", "sb3_primitives/envs/README.md")


def python_snippets(doc: str) -> list[tuple[int, str]]:
    """:return: the ```python blocks of a document with their first line's number."""
    text = (ROOT / doc).read_text()
    return [(text[: m.start()].count("\n") + 2, m.group(1)) for m in re.finditer(r"```python\n(.*?)```", text, re.S)]


SNIPPETS = [(doc, line, code) for doc in DOCS_WITH_SNIPPETS for line, code in python_snippets(doc)]


@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize("doc, line, code", SNIPPETS, ids=[f"{doc}:{line}" for doc, line, _ in SNIPPETS])
def test_doc_python_snippets_run(doc, line, code, tmp_path, monkeypatch):
    """Every Python block of the README and the envs README runs as written: every name is defined, every call
    exists; only the training budgets are cut (learn(N) -> learn(1): one rollout) and verbose=1 quietened."""
    if "AntArena" in code or "AntCross" in code:
        pytest.importorskip("gymnasium_robotics")
    budgets = re.findall(r"\.learn\(([0-9_]+)\)", code)
    short = re.sub(r"\.learn\([0-9_]+\)", ".learn(1)", code).replace("verbose=1", "verbose=0")
    assert short.count(".learn(1)") == len(budgets)
    monkeypatch.chdir(tmp_path)  # snippets may save models
    exec(compile(short, f"{doc}:{line}", "exec"), {"__name__": "__snippet__"})


def test_docs_name_registered_env_ids():
    """Every Primitives-* id the documentation names (also as Primitives-X-v0/-v1/-v2) is a registered id."""
    import gymnasium as gym

    import sb3_primitives  # noqa: F401  (registers the ids)

    docs = [path for pattern in ("*.md", "*.yml") for path in ROOT.rglob(pattern) if ".git" not in path.parts]
    assert (ROOT / "sb3_primitives" / "hyperparams" / "README.md") in docs
    for path in docs:
        text = path.read_text(errors="replace")
        for match in re.finditer(r"(Primitives-\w+)-v(\d+)((?:/-v\d+)+)?", text):
            more = re.findall(r"/-(v\d+)", match.group(3) or "")
            for env_id in [f"{match.group(1)}-v{match.group(2)}", *(f"{match.group(1)}-{v}" for v in more)]:
                assert env_id in gym.registry, f"{path.relative_to(ROOT)}: {env_id} in {match.group(0)!r}"


def test_design_doc_is_cited_by_its_path():
    """The design document is docs/DESIGN.md; every reference in the code and docs says so."""
    assert (ROOT / "docs" / "DESIGN.md").is_file()
    for pattern in ("*.py", "*.md", "*.yml"):
        for path in ROOT.rglob(pattern):
            if ".git" in path.parts or "node_modules" in path.parts:
                continue
            text = path.read_text(errors="replace")
            where = str(path.relative_to(ROOT))
            for match in re.finditer(r"DESIGN\.md", text):
                before = text[max(match.start() - 5, 0) : match.start()]
                context = text[match.start() - 40 : match.end()]
                assert before == "docs/" or path.name == "test_examples.py", f"{where}: {context}"


def test_mlsh_bandits_example(tmp_path):
    """examples/mlsh_bandits.py: meta-training, then a fresh master against flat PPO (numbers in the JSON)."""
    _, report = run_example("mlsh_bandits", tmp_path)
    (run,) = report["runs"]
    assert [task["task"] for task in run["tasks"]] == [0, 1]  # a fresh master per bandit task
    for task in run["tasks"]:
        assert 0.0 <= task["mean_return"] <= 50.0 and sum(task["usage"][f"usage_{k}"] for k in range(2)) == 1.0
