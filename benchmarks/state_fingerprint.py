"""Fingerprints of what the six algorithms learn: sha256 of the parameters and of greedy actions after a short seeded run.

Two trees whose arithmetic is the same print the same lines; a refactor is checked by running this script on the
tree before and after it (``PYTHONPATH=<tree> python benchmarks/state_fingerprint.py --out f.json``) and comparing
the files. Only the package's public names are used, so the script runs on every version since 0.5.

    python benchmarks/state_fingerprint.py --out before.json
    python benchmarks/state_fingerprint.py --compare before.json
    python benchmarks/state_fingerprint.py --preset competition --out competition.json  # 0.9+

``--preset NAME`` builds the primitives' algorithms (PPO, A2C and the recurrent ones) with ``preset(NAME)``'s keys;
Option-Critic and MLSH have no presets.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

import sb3_primitives
from sb3_primitives import A2C, MLSHPPO, PPO, OptionCriticPPO, RecurrentPrimitivesA2C, RecurrentPrimitivesPPO

#: name -> (class, env id, extra keyword arguments)
CASES: dict[str, tuple[type, str, dict[str, Any]]] = {
    "ppo_cartpole": (PPO, "CartPole-v1", dict(n_steps=64, batch_size=32, n_epochs=2)),
    "a2c_cartpole": (A2C, "CartPole-v1", dict(n_steps=8)),
    "ppo_pendulum": (PPO, "Pendulum-v1", dict(n_steps=64, batch_size=32, n_epochs=2)),
    "recurrent_ppo_cartpole": (RecurrentPrimitivesPPO, "CartPole-v1", dict(n_steps=64, batch_size=32, n_epochs=2)),
    "recurrent_a2c_cartpole": (RecurrentPrimitivesA2C, "CartPole-v1", dict(n_steps=8)),
    "option_critic_cartpole": (OptionCriticPPO, "CartPole-v1", dict(n_steps=64, batch_size=32, n_epochs=2)),
    "mlsh_cartpole": (MLSHPPO, "CartPole-v1", dict(n_steps=64, batch_size=32, n_epochs=2, macro_duration=4, warmup_time=1,
                                                   master_batch_size=16)),
}


def fingerprint(name: str, timesteps: int, preset: str | None = None) -> dict[str, str]:
    """:return: sha256 of the parameters (sorted names, float64 bytes) and of 32 deterministic actions."""
    cls, env_id, kwargs = CASES[name]
    if preset is not None and cls not in (OptionCriticPPO, MLSHPPO):
        kwargs = {**kwargs, **sb3_primitives.preset(preset)}
    th.manual_seed(0)
    model = cls("MlpPolicy", gym.make(env_id), seed=0, device="cpu", **kwargs)
    model.learn(timesteps)
    params = hashlib.sha256()
    for key, value in sorted(model.policy.state_dict().items()):
        params.update(key.encode())
        params.update(value.detach().cpu().double().numpy().tobytes())
    env = gym.make(env_id)
    env.reset(seed=1)
    space = env.observation_space
    space.seed(1)
    obs = np.stack([space.sample() for _ in range(32)])
    actions, _ = model.predict(obs, deterministic=True)
    actions_hash = hashlib.sha256(np.asarray(actions, dtype=np.float64).tobytes()).hexdigest()
    return {"params": params.hexdigest(), "actions": actions_hash}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--timesteps", type=int, default=1024)
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--out", help="write the fingerprints to this JSON file")
    parser.add_argument("--compare", help="compare with this JSON file; exit 1 on a difference")
    parser.add_argument("--preset", help="the primitives' algorithms with this preset's keys (0.9+)")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    result = {"version": sb3_primitives.__version__, "timesteps": args.timesteps,
              "fingerprints": {name: fingerprint(name, args.timesteps, args.preset) for name in args.cases}}
    for name, prints in result["fingerprints"].items():
        print(f"{name:26s} params {prints['params'][:16]}  actions {prints['actions'][:16]}")
    if args.out:
        with open(args.out, "w") as file:
            json.dump(result, file, indent=2)
    if args.compare:
        with open(args.compare) as file:
            other = json.load(file)["fingerprints"]
        differ = [name for name in result["fingerprints"] if other.get(name) != result["fingerprints"][name]]
        print("identical to " + args.compare if not differ else f"differ from {args.compare}: {differ}")
        return 1 if differ else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
