"""Models saved by old sb3-primitives releases still load and act the same with the current package.

The zips in ``tests/data`` were made by ``scripts/make_old_fixtures.py`` under 0.5.0 and 0.7.0 (one ``<tag>_expected.json``
per release). Their ``data`` pickles the classes by the module paths of those releases (e.g.
``sb3_primitives.transfer.PrimitiveFreezingAdam``, ``sb3_primitives.policies.InfoBottleneckEnsemblePolicy``), so these
tests check that moving modules keeps those paths importable.
"""

from __future__ import annotations

import base64
import json
import pathlib
import pickletools
import re
import zipfile
from typing import Any

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_primitives import A2C, MLSHPPO, PPO, OptionCriticPPO, RecurrentPrimitivesPPO

DATA = pathlib.Path(__file__).parent / "data"
ALGOS = {
    "PPO": PPO,
    "A2C": A2C,
    "RecurrentPrimitivesPPO": RecurrentPrimitivesPPO,
    "OptionCriticPPO": OptionCriticPPO,
    "MLSHPPO": MLSHPPO,
}
RTOL, ATOL = 1e-5, 1e-6


def _expected() -> dict[str, dict[str, Any]]:
    paths = sorted(DATA.glob("v0_[57]_0_expected.json"))  # the releases this file covers (0.1-0.3: test_compat.py)
    return {path.name[: -len("_expected.json")]: json.loads(path.read_text()) for path in paths}


EXPECTED = _expected()
CASES = [(tag, key) for tag, expected in EXPECTED.items() for key in expected["fixtures"]]
FROZEN_CASES = [(tag, key) for tag, key in CASES if key == "transfer_frozen"]


def _entry(tag: str, key: str) -> dict[str, Any]:
    return EXPECTED[tag]["fixtures"][key]


def _load(tag: str, key: str, env: str | None = None) -> Any:
    """``<Algo>.load`` of a fixture; ``env``: an env id to train on (one env, seeded)."""
    entry = _entry(tag, key)
    vec_env = None if env is None else make_vec_env(env, n_envs=1, seed=0)
    return ALGOS[entry["algo"]].load(DATA / entry["file"], env=vec_env, device="cpu")


# --- what a zip's "data" pickles (read with pickletools: nothing is imported) ----------------------------------------
_STRING_OPS = {"SHORT_BINUNICODE", "BINUNICODE", "BINUNICODE8", "UNICODE", "SHORT_BINSTRING", "BINSTRING", "STRING"}
_GET_OPS = {"GET", "BINGET", "LONG_BINGET"}
_PUT_OPS = {"PUT", "BINPUT", "LONG_BINPUT"}
_NAME = re.compile(r"\bsb3_primitives(?:\.[A-Za-z_]\w*)+")


def _pickle_globals(payload: bytes) -> set[str]:
    found: set[str] = set()
    memo: dict[int, Any] = {}
    pushed: list[Any] = []
    for opcode, arg, _ in pickletools.genops(payload):
        name = opcode.name
        if name in _STRING_OPS:
            pushed.append(arg)
        elif name in _GET_OPS:
            assert isinstance(arg, int)
            pushed.append(memo.get(arg))
        elif name == "MEMOIZE":
            memo[len(memo)] = pushed[-1] if pushed else None
        elif name in _PUT_OPS:
            assert isinstance(arg, int)
            memo[arg] = pushed[-1] if pushed else None
        elif name == "STACK_GLOBAL":
            module, qualname = (pushed[-2], pushed[-1]) if len(pushed) >= 2 else (None, None)
            if isinstance(module, str) and isinstance(qualname, str):
                found.add(f"{module}.{qualname}")
            pushed.append(None)
        elif name in ("GLOBAL", "INST"):
            module, qualname = str(arg).split(" ", 1)
            found.add(f"{module}.{qualname}")
            pushed.append(None)
        elif name not in ("FRAME", "PROTO", "STOP", "MARK", "POP", "POP_MARK"):
            pushed.append(None)
    return found


def _strings(value: Any) -> list[str]:
    if isinstance(value, str):
        return [value]
    if isinstance(value, dict):
        return [s for item in value.values() for s in _strings(item)]
    if isinstance(value, list):
        return [s for item in value for s in _strings(item)]
    return []


def _zip_class_paths(path: pathlib.Path) -> tuple[set[str], set[str]]:
    """:return: the sb3_primitives globals pickled in ``data``, and the sb3_primitives names in its readable strings"""
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data").decode())
    pickled: set[str] = set()
    readable: set[str] = set()
    for entry in data.values():
        if isinstance(entry, dict) and ":serialized:" in entry:
            pickled |= _pickle_globals(base64.b64decode(entry[":serialized:"]))
            texts = [s for k, v in entry.items() if k not in (":serialized:", "__doc__") for s in _strings(v)]
        else:
            texts = _strings(entry)
        readable |= {m for text in texts for m in _NAME.findall(text)}
    return {p for p in pickled if p.startswith("sb3_primitives.")}, readable


# --- predictions, as make_old_fixtures.py made them -------------------------------------------------------------------
def _values(model: Any, obs: np.ndarray) -> np.ndarray | None:
    policy = model.policy
    if getattr(policy, "recurrent", False):
        return None
    with th.no_grad():
        obs_tensor, _ = policy.obs_to_tensor(obs)
        if isinstance(model, MLSHPPO):
            out = policy.master_values(obs_tensor)
        elif isinstance(model, OptionCriticPPO):
            out = policy.state_values(policy.outputs(obs_tensor))
        else:
            out = policy.predict_values(obs_tensor)
    return out.cpu().numpy().reshape(-1)


def _assert_states(actual: Any, expected: list[Any], what: str) -> None:
    assert len(actual) == len(expected), what
    for got, want in zip(actual, expected, strict=True):
        np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=RTOL, atol=ATOL, err_msg=what)


def test_old_version_fixtures_present():
    assert CASES, f"no old-version fixtures (*_expected.json) in {DATA}"
    assert {"v0_5_0", "v0_7_0"} <= set(EXPECTED)
    for tag, expected in EXPECTED.items():
        for entry in expected["fixtures"].values():
            assert (DATA / entry["file"]).is_file(), entry["file"]
            assert entry["file"].endswith(f"_{tag}.zip")


@pytest.mark.parametrize("tag,key", CASES)
def test_load_old_version_model(tag, key):
    entry = _entry(tag, key)
    model = _load(tag, key)
    assert isinstance(model, ALGOS[entry["algo"]])
    obs = np.asarray(entry["observations"], dtype=np.float32)

    values = _values(model, obs)
    if "values" in entry:
        assert values is not None
        np.testing.assert_allclose(values, entry["values"], rtol=RTOL, atol=ATOL)

    if not entry["stateful"]:
        actions, _ = model.predict(obs, deterministic=True)
        np.testing.assert_allclose(actions, entry["actions"], rtol=RTOL, atol=ATOL)
        return

    # a sequence in one env: the state predict returned, an episode start at the first step only
    state = None
    actions_seq = []
    for i in range(len(obs)):
        action, state = model.predict(obs[i : i + 1], state=state, episode_start=np.array([i == 0]), deterministic=True)
        actions_seq.append(np.asarray(action)[0])
    np.testing.assert_allclose(np.asarray(actions_seq), entry["actions"], rtol=RTOL, atol=ATOL)
    _assert_states(state, entry["final_state"], "final_state")
    # a batch: every observation starts an episode in its own env
    actions, state = model.predict(obs, state=None, episode_start=np.ones(len(obs), dtype=bool), deterministic=True)
    np.testing.assert_allclose(actions, entry["batch_actions"], rtol=RTOL, atol=ATOL)
    _assert_states(state, entry["batch_state"], "batch_state")


@pytest.mark.parametrize("tag,key", CASES)
def test_old_version_class_paths(tag, key):
    entry = _entry(tag, key)
    assert entry["class_paths"], "the fixture pickles no sb3_primitives class"
    pickled, readable = _zip_class_paths(DATA / entry["file"])
    # the old module paths were really pickled into the zip (not a fixture regenerated with new paths)
    assert set(entry["class_paths"]) <= pickled
    assert set(entry["data_names"]) <= readable


@pytest.mark.parametrize("tag,key", CASES)
def test_old_version_model_continues_training(tag, key):
    entry = _entry(tag, key)
    model = _load(tag, key, env=entry["env_id"])
    steps = model.n_steps * model.n_envs
    model.learn(steps, reset_num_timesteps=False)
    assert model.num_timesteps >= steps


@pytest.mark.parametrize("tag,key", FROZEN_CASES)
def test_load_old_version_frozen_optimizer(tag, key):
    entry = _entry(tag, key)
    assert entry["optimizer_class"] == "sb3_primitives.transfer.PrimitiveFreezingAdam"
    assert "sb3_primitives.transfer.PrimitiveFreezingAdam" in entry["class_paths"]
    model = _load(tag, key, env=entry["env_id"])
    optimizer = model.policy.optimizer
    assert type(optimizer).__name__ == "PrimitiveFreezingAdam"
    assert isinstance(optimizer, th.optim.Adam)
    assert list(optimizer.frozen_primitives) == entry["frozen_primitives"]
    assert model.policy.optimizer_kwargs["frozen_primitives"] == entry["frozen_primitives"]
    # the frozen primitive's slices stay fixed while the rest trains
    specs = model.policy.optimizer_kwargs["frozen_slices"]
    before = {name: param.detach().clone() for name, param in model.policy.named_parameters()}
    model.learn(model.n_steps, reset_num_timesteps=False)
    moved = False
    n_frozen = 0
    for (name, param), spec in zip(model.policy.named_parameters(), specs, strict=True):
        if spec is None:
            continue
        index = th.as_tensor(spec[1])
        np.testing.assert_array_equal(
            param.detach().index_select(spec[0], index).numpy(), before[name].index_select(spec[0], index).numpy()
        )
        moved |= not th.equal(param.detach(), before[name])
        n_frozen += 1
    assert n_frozen > 0
    assert moved, "no parameter trained besides the frozen primitive"
