"""Saved-model fixtures made by an OLD sb3-primitives, for tests/test_old_versions.py.

Run it with the old version first on the path (a worktree of the release commit), e.g.::

    git worktree add --detach ../v0.5.0 1fd943a
    PYTHONPATH=../v0.5.0 OMP_NUM_THREADS=1 python scripts/make_old_fixtures.py --out tests/data
    PYTHONPATH=../v0.5.0 OMP_NUM_THREADS=1 python scripts/make_old_fixtures.py --out tests/data --verify

For the version it runs under (tag ``v<major>_<minor>_<patch>``) it trains tiny models (seeded, CPU, a few hundred
steps), saves ``<key>_<tag>.zip`` and writes ``<tag>_expected.json``: per fixture key the observations, the
deterministic actions of ``model.predict`` (stateful models: a sequence with the state threaded through, and a batch
with every env starting an episode, and the states predict returned), the values (``policy.predict_values`` for the
feed-forward primitives policies; Option-Critic's ``V_Omega``, MLSH's master value; none for the recurrent policy),
and the class paths the zip's ``data`` pickles (``class_paths``: the ``sb3_primitives.*`` globals of its
cloudpickled entries, read with pickletools) and names in its readable strings (``data_names``).

Only names that exist in 0.5.0 and 0.7.0 are used (``OptionCriticPPO`` / ``MLSHPPO`` are skipped where absent).
``--verify`` reloads every zip with ``<Algo>.load`` in this process and compares with the json.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import pathlib
import pickletools
import re
import sys
import zipfile
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch as th

import sb3_primitives
from sb3_primitives import A2C, PPO, RecurrentPrimitivesPPO, transfer

OptionCriticPPO = getattr(sb3_primitives, "OptionCriticPPO", None)
MLSHPPO = getattr(sb3_primitives, "MLSHPPO", None)

SEED = 0
N_OBS = 8
TAG = "v" + sb3_primitives.__version__.replace(".", "_")
ALGOS: dict[str, Any] = {"PPO": PPO, "A2C": A2C, "RecurrentPrimitivesPPO": RecurrentPrimitivesPPO}
if OptionCriticPPO is not None:
    ALGOS["OptionCriticPPO"] = OptionCriticPPO
if MLSHPPO is not None:
    ALGOS["MLSHPPO"] = MLSHPPO
SMALL = [16]


# --- what the zip's "data" pickles ------------------------------------------------------------------------------------
_STRING_OPS = {"SHORT_BINUNICODE", "BINUNICODE", "BINUNICODE8", "UNICODE", "SHORT_BINSTRING", "BINSTRING", "STRING"}
_GET_OPS = {"GET", "BINGET", "LONG_BINGET"}
_PUT_OPS = {"PUT", "BINPUT", "LONG_BINPUT"}


def pickle_globals(payload: bytes) -> set[str]:
    """``module.qualname`` of every global a pickle refers to (read with pickletools: nothing is imported)."""
    found: set[str] = set()
    memo: dict[int, Any] = {}
    pushed: list[Any] = []  # values of the latest pushes (strings; None for anything else)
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


_NAME = re.compile(r"\bsb3_primitives(?:\.[A-Za-z_]\w*)+")


def zip_class_paths(path: pathlib.Path) -> tuple[list[str], list[str]]:
    """
    :return: the ``sb3_primitives.*`` globals pickled in the zip's ``data`` (its cloudpickled entries), and the
        ``sb3_primitives.*`` dotted names in its readable strings (``"<class 'sb3_primitives....'>"``, ``__module__``;
        docstrings left out)
    """
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data").decode())
    pickled: set[str] = set()
    readable: set[str] = set()
    for entry in data.values():
        if isinstance(entry, dict) and ":serialized:" in entry:
            pickled |= pickle_globals(base64.b64decode(entry[":serialized:"]))
            texts = [s for k, v in entry.items() if k not in (":serialized:", "__doc__") for s in _strings(v)]
        else:
            texts = _strings(entry)
        readable |= {m for text in texts for m in _NAME.findall(text)}
    return sorted(p for p in pickled if p.startswith("sb3_primitives.")), sorted(readable)


# --- observations and predictions ------------------------------------------------------------------------------------
def observations(env_id: str, seed: int) -> np.ndarray:
    """``N_OBS`` observations of one seeded episode under a fixed action sequence (reset when it ends)."""
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    out = []
    rng = np.random.default_rng(seed)
    for _ in range(N_OBS):
        out.append(np.asarray(obs, dtype=np.float32))
        env.action_space.seed(int(rng.integers(2**31)))
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            obs, _ = env.reset(seed=seed + 1)
    env.close()
    return np.stack(out)


def _state_list(state: Any) -> list[Any]:
    return [np.asarray(s).tolist() for s in state]


def values(model: Any, obs: np.ndarray) -> np.ndarray | None:
    """
    Values of ``obs``: ``policy.predict_values`` (feed-forward primitives policies), ``V_Omega`` (Option-Critic:
    ``state_values(outputs(obs))``), the master's value (MLSH: ``master_values``); None for the recurrent policy.
    """
    policy = model.policy
    if getattr(policy, "recurrent", False):
        return None
    with th.no_grad():
        obs_tensor, _ = policy.obs_to_tensor(obs)
        if hasattr(policy, "master_values"):  # MLSHPolicy
            out = policy.master_values(obs_tensor)
        elif hasattr(policy, "state_values"):  # OptionCriticPolicy
            out = policy.state_values(policy.outputs(obs_tensor))
        else:
            out = policy.predict_values(obs_tensor)
    return out.cpu().numpy().reshape(-1)


def predictions(model: Any, obs: np.ndarray, stateful: bool) -> dict[str, Any]:
    """Deterministic actions (and values / states) of ``model`` on ``obs``."""
    result: dict[str, Any] = {}
    value = values(model, obs)
    if value is not None:
        result["values"] = value.tolist()
    if not stateful:
        actions, _ = model.predict(obs, deterministic=True)
        result["actions"] = np.asarray(actions).tolist()
        return result
    # a sequence (one env): the state the previous call returned, an episode start at the first step only
    state = None
    actions_seq = []
    for i in range(len(obs)):
        action, state = model.predict(obs[i : i + 1], state=state, episode_start=np.array([i == 0]), deterministic=True)
        actions_seq.append(np.asarray(action)[0].tolist())
    result["actions"] = actions_seq
    result["final_state"] = _state_list(state)
    # a batch: every observation starts an episode in its own env
    batch_actions, batch_state = model.predict(
        obs, state=None, episode_start=np.ones(len(obs), dtype=bool), deterministic=True
    )
    result["batch_actions"] = np.asarray(batch_actions).tolist()
    result["batch_state"] = _state_list(batch_state)
    return result


# --- the models -----------------------------------------------------------------------------------------------------
def _ppo_kwargs() -> dict[str, Any]:
    return dict(n_steps=64, batch_size=32, n_epochs=2, seed=SEED, device="cpu")


def make_ppo() -> Any:
    model = PPO("MlpPolicy", "CartPole-v1", policy_kwargs=dict(n_primitives=2, net_arch=SMALL), **_ppo_kwargs())
    return model.learn(256)


def make_a2c() -> Any:
    model = A2C(
        "MlpPolicy", "Pendulum-v1", n_steps=8, seed=SEED, device="cpu", policy_kwargs=dict(n_primitives=2, net_arch=SMALL)
    )
    return model.learn(400)


def make_transfer_frozen() -> Any:
    model = PPO("MlpPolicy", "CartPole-v1", policy_kwargs=dict(n_primitives=2, net_arch=SMALL), **_ppo_kwargs())
    model.learn(128)
    transfer.freeze_primitives(model, [0])  # swaps in transfer.PrimitiveFreezingAdam, saved in policy_kwargs
    assert type(model.policy.optimizer).__name__ == "PrimitiveFreezingAdam", type(model.policy.optimizer)
    assert type(model.policy.optimizer).__module__ == "sb3_primitives.transfer"
    frozen = {n: p.detach().clone() for n, p in model.policy.named_parameters()}
    model.learn(128, reset_num_timesteps=False)
    # the frozen primitive's slices did not move, the other primitive's did
    specs = model.policy.optimizer_kwargs["frozen_slices"]
    moved_other = False
    for (name, param), spec in zip(model.policy.named_parameters(), specs, strict=True):
        if spec is None:
            continue
        index = th.as_tensor(spec[1])
        assert th.equal(param.detach().index_select(spec[0], index), frozen[name].index_select(spec[0], index)), name
        moved_other |= not th.equal(param.detach(), frozen[name])
    assert moved_other, "nothing trained besides the frozen primitive"
    assert transfer.frozen_primitives(model) == [0]
    return model


def make_recurrent() -> Any:
    model = RecurrentPrimitivesPPO(
        "MlpPolicy",
        "CartPole-v1",
        policy_kwargs=dict(n_primitives=2, net_arch=SMALL, rnn_hidden_size=16),
        **_ppo_kwargs(),
    )
    return model.learn(256)


def make_option_critic() -> Any:
    assert OptionCriticPPO is not None
    model = OptionCriticPPO("MlpPolicy", "CartPole-v1", policy_kwargs=dict(n_options=2, net_arch=SMALL), **_ppo_kwargs())
    return model.learn(256)


def make_mlsh() -> Any:
    assert MLSHPPO is not None
    model = MLSHPPO(
        "MlpPolicy",
        "CartPole-v1",
        n_steps=30,
        batch_size=10,
        master_batch_size=4,
        n_epochs=2,
        macro_duration=3,
        warmup_time=1,
        train_time=1,
        seed=SEED,
        device="cpu",
        policy_kwargs=dict(n_subpolicies=2, net_arch=SMALL, master_net_arch=SMALL),
    )
    return model.learn(4 * 30)  # two tasks: warm-up and joint update each


# key: (algorithm name, env id, builder, stateful)
FIXTURES: dict[str, tuple[str, str, Any, bool]] = {
    "ppo_cartpole": ("PPO", "CartPole-v1", make_ppo, False),
    "a2c_pendulum": ("A2C", "Pendulum-v1", make_a2c, False),
    "transfer_frozen": ("PPO", "CartPole-v1", make_transfer_frozen, False),
    "recurrent_ppo_cartpole": ("RecurrentPrimitivesPPO", "CartPole-v1", make_recurrent, True),
}
if OptionCriticPPO is not None:
    FIXTURES["option_critic_cartpole"] = ("OptionCriticPPO", "CartPole-v1", make_option_critic, True)
if MLSHPPO is not None:
    FIXTURES["mlsh_cartpole"] = ("MLSHPPO", "CartPole-v1", make_mlsh, True)


def generate(out: pathlib.Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    th.set_num_threads(1)
    expected: dict[str, Any] = {
        "tag": TAG,
        "sb3_primitives_version": sb3_primitives.__version__,
        "stable_baselines3_version": stable_baselines3.__version__,
        "torch_version": th.__version__,
        "numpy_version": np.__version__,
        "gymnasium_version": gym.__version__,
        "fixtures": {},
    }
    for key, (algo, env_id, build, stateful) in FIXTURES.items():
        model = build()
        path = out / f"{key}_{TAG}.zip"
        model.save(path)
        obs = observations(env_id, seed=100)
        entry: dict[str, Any] = {
            "file": path.name,
            "algo": algo,
            "env_id": env_id,
            "stateful": stateful,
            "observations": obs.tolist(),
        }
        entry.update(predictions(model, obs, stateful))
        entry["class_paths"], entry["data_names"] = zip_class_paths(path)
        if key == "transfer_frozen":
            entry["optimizer_class"] = f"{type(model.policy.optimizer).__module__}.{type(model.policy.optimizer).__qualname__}"
            entry["frozen_primitives"] = transfer.frozen_primitives(model)
        expected["fixtures"][key] = entry
        print(f"{path.name}: {path.stat().st_size} bytes; pickled {entry['class_paths']}", flush=True)
    (out / f"{TAG}_expected.json").write_text(json.dumps(expected, indent=1) + "\n")


def verify(out: pathlib.Path) -> int:
    expected = json.loads((out / f"{TAG}_expected.json").read_text())
    failures = 0
    for key, entry in expected["fixtures"].items():
        before = failures
        model = ALGOS[entry["algo"]].load(out / entry["file"], device="cpu")
        obs = np.asarray(entry["observations"], dtype=np.float32)
        got = predictions(model, obs, entry["stateful"])
        for field, value in got.items():
            if field.endswith("state"):
                ok = all(np.allclose(g, e, rtol=1e-5, atol=1e-6) for g, e in zip(value, entry[field], strict=True))
            else:
                ok = np.allclose(value, entry[field], rtol=1e-5, atol=1e-6)
            if not ok:
                failures += 1
                print(f"MISMATCH {key}.{field}: {value} != {entry[field]}")
        paths, strings = zip_class_paths(out / entry["file"])
        if paths != entry["class_paths"] or strings != entry["data_names"]:
            failures += 1
            print(f"MISMATCH {key}: class paths")
        if key == "transfer_frozen" and type(model.policy.optimizer).__name__ != "PrimitiveFreezingAdam":
            failures += 1
            print(f"MISMATCH {key}: optimizer {type(model.policy.optimizer)}")
        print(f"{key}: {'ok' if failures == before else 'FAILED'} ({type(model).__name__}.load, {sorted(got)})")
    print(f"{TAG}: {len(expected['fixtures'])} fixtures, {failures} mismatches")
    return 1 if failures else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("data"))
    parser.add_argument("--verify", action="store_true", help="reload the saved zips and compare with the json")
    args = parser.parse_args()
    print(f"sb3_primitives {sb3_primitives.__version__} from {sb3_primitives.__file__} (tag {TAG})", flush=True)
    if args.verify:
        return verify(args.out)
    generate(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
